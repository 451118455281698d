"""The digital twin: robot + object + support + camera as a MuJoCo model (paper Sec. III-A).

:class:`Scene` is the record (robot start pose, :class:`~genhoi.objects.ObjectModel` and its world
pose, :class:`~genhoi.camera.CameraSpec`); :func:`build_spec` turns it into an ``mujoco.MjSpec``:

- the G1 from the vendored MJCF (its spec is the base of the scene, so every robot name —
  bodies, joints, ``left_palm``/``right_palm`` sites, actuators — is kept unprefixed);
- ``floor``: an infinite plane (the G1's explicit foot–floor contact pairs reference it; MuJoCo
  then generates those geom pairs once, through the tuned pairs — measured: 24 foot contacts
  either way — and the rest of the robot, e.g. a kneeling knee, collides with it normally);
- lights and a sky;
- ``object``: a free body (free joint ``object_joint``) with the object's mass and inertia at
  its centroid, primitive collision geoms ``object_collision_<i>`` (group 3, hidden in renders)
  and the visual mesh ``object_visual`` (group 2);
- ``support``: a static body + box geom (the stand, group 0) when the object is above the floor
  (:attr:`Scene.support`: the stand reaches up to the object's lowest point);
- a fixed camera named ``CameraSpec.name`` looking at the robot–object midpoint;
- keyframe ``initial`` = the scene's start state.

``qpos`` layout of the scene model: ``[0:36]`` the robot (root position, root quaternion
**wxyz**, 29 joints), ``[36:43]`` the object's free joint (position of its centroid, quaternion
**wxyz**), world frame.

Rendering (:class:`SceneRenderer`) gives RGB ``(H, W, 3) uint8``, metric depth ``(H, W) float32``
(m along the optical axis; ``np.inf`` where no geometry is hit, i.e. the sky — the floor has a
depth) and a segmentation ``(H, W) uint8`` of :class:`SegmentLabel` values. Colour comes in two
qualities (:class:`RenderQuality`): FAST (no shadows, no multisampling, ~0.1 s per 640×480 frame
with the software renderer: videos) and FINE (shadows, 4× multisampling, ~1 s: the first frame).
"""

from .export import ExportedScene, export_scene, write_png
from .render import RenderedFrame, RenderQuality, RenderLayers, SceneRenderer, render_scene, segmentation_lut
from .spec import (
    FLOOR_GEOM,
    GROUP_COLLISION,
    GROUP_ENVIRONMENT,
    GROUP_OBJECT,
    GROUP_ROBOT,
    INITIAL_KEYFRAME,
    OBJECT_BODY,
    OBJECT_JOINT,
    OBJECT_MESH,
    OBJECT_VISUAL_GEOM,
    SUPPORT_BODY,
    SUPPORT_TOLERANCE,
    MeshAssets,
    Scene,
    SegmentLabel,
    VisualDetail,
    build_model,
    build_spec,
    camera_from_model,
    free_joint_to_pose,
    get_object_pose,
    object_dof_address,
    object_qpos_address,
    pose_to_free_joint,
    set_object_pose,
    set_robot_qpos,
)

__all__ = [
    "Scene",
    "SegmentLabel",
    "RenderLayers",
    "MeshAssets",
    "RenderQuality",
    "VisualDetail",
    "RenderedFrame",
    "ExportedScene",
    "SceneRenderer",
    "build_spec",
    "build_model",
    "camera_from_model",
    "segmentation_lut",
    "render_scene",
    "export_scene",
    "write_png",
    "pose_to_free_joint",
    "free_joint_to_pose",
    "object_qpos_address",
    "object_dof_address",
    "set_object_pose",
    "get_object_pose",
    "set_robot_qpos",
    "OBJECT_BODY",
    "OBJECT_JOINT",
    "SUPPORT_BODY",
    "FLOOR_GEOM",
    "INITIAL_KEYFRAME",
    "OBJECT_MESH",
    "OBJECT_VISUAL_GEOM",
    "SUPPORT_TOLERANCE",
    "GROUP_ENVIRONMENT",
    "GROUP_ROBOT",
    "GROUP_OBJECT",
    "GROUP_COLLISION",
]
