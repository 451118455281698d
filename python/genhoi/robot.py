"""The robot: one typed :class:`RobotSpec` holding every robot fact, and :class:`Robot`,
its kinematics (computed by the Rust core).

Conventions (see ``DESIGN.md``):

- ``qpos`` is MuJoCo's layout, shape ``(7 + n_joints,)`` = ``(36,)`` for the G1: root position
  (m, world), root quaternion **wxyz**, then the joints in :attr:`RobotSpec.joint_names` order
  (rad).
- Poses are 4×4 homogeneous matrices, world frame, metres.
- Jacobians are world-frame with rows ``[v (3); ω (3)]``: the linear velocity of the frame
  origin and the angular velocity, like MuJoCo's ``mj_jac``.
- The reduced terminal state (paper eq. 2) is ``[x, y, z, yaw, waist_pitch, q_L (7), q_R (7)]``,
  with yaw the ZYX-Euler yaw of the root; root roll/pitch and all other joints are held.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path

import numpy as np

from . import _core
from .errors import InvalidInputError, ShapeError

G1_ASSETS = "assets/unitree_g1"

#: The 29 G1 joints in URDF/MuJoCo order.
G1_JOINT_NAMES: tuple[str, ...] = tuple(
    f"{name}_joint"
    for name in (
        "left_hip_pitch", "left_hip_roll", "left_hip_yaw", "left_knee", "left_ankle_pitch", "left_ankle_roll",
        "right_hip_pitch", "right_hip_roll", "right_hip_yaw", "right_knee", "right_ankle_pitch", "right_ankle_roll",
        "waist_yaw", "waist_roll", "waist_pitch",
        "left_shoulder_pitch", "left_shoulder_roll", "left_shoulder_yaw", "left_elbow",
        "left_wrist_roll", "left_wrist_pitch", "left_wrist_yaw",
        "right_shoulder_pitch", "right_shoulder_roll", "right_shoulder_yaw", "right_elbow",
        "right_wrist_roll", "right_wrist_pitch", "right_wrist_yaw",
    )
)  # fmt: skip


#: Distance from the G1 palm site (hand capsule axis) to the palm surface (the capsule radius), m.
PALM_HALF_THICKNESS = 0.05
#: The G1's hand links [left, right]: the wrist yaw links, which carry the rubber hands (their bodies are the
#: hands' segment in renders) and the hand contact frames.
G1_HAND_LINKS = ("left_wrist_yaw_link", "right_wrist_yaw_link")
#: Colour of the G1's rubber hands (MJCF material ``rubber_hand``), RGB in [0, 1].
G1_HAND_RGB: tuple[float, float, float] = (0.12, 0.12, 0.12)
#: Colour of the G1's wrist links (MJCF material ``silver``), part of the hand's segment, RGB in [0, 1].
G1_WRIST_RGB: tuple[float, float, float] = (0.7, 0.7, 0.7)
#: Palm facing direction in the G1's hand contact frames [left, right]: the palms face −y on the left hand and
#: +y on the right (they face each other in the zero pose); a palm on a surface faces along −normal.
G1_PALM_AXES: tuple[tuple[float, float, float], tuple[float, float, float]] = ((0.0, -1.0, 0.0), (0.0, 1.0, 0.0))

#: Half of each G1 sole (y ≤ 0, mirrored in y for the other half) in the ankle-roll link frame (m):
#: the hull of the MJCF's seven foot collision capsules' axis end points, at their bottom z.
G1_SOLE_HALF: tuple[tuple[float, float], ...] = (
    (-0.054, 0.0), (-0.052, -0.01), (-0.044, -0.018), (0.05, -0.026),
    (0.1, -0.026), (0.123, -0.018), (0.13, -0.01), (0.132, 0.0),
)  # fmt: skip
G1_SOLE_HEIGHT = -0.035


@dataclass(frozen=True)
class ContactFrame:
    """A hand contact frame: a link plus a fixed offset at the palm surface.

    ``link_from_frame`` is a 4×4 homogeneous transform (m). ``mjcf_site`` names the MuJoCo
    site at the same place, if the MJCF has one. ``palm_axis`` is the unit direction the palm faces in
    this frame (None: unknown).
    """

    link: str
    link_from_frame: np.ndarray
    mjcf_site: str | None = None
    palm_axis: tuple[float, float, float] | None = None

    @staticmethod
    def at(
        link: str,
        offset: tuple[float, float, float],
        mjcf_site: str | None = None,
        palm_axis: tuple[float, float, float] | None = None,
    ) -> ContactFrame:
        """A frame translated by ``offset`` (m, link frame) with the link's orientation."""
        matrix = np.eye(4)
        matrix[:3, 3] = offset
        return ContactFrame(link, matrix, mjcf_site, palm_axis)


@dataclass(frozen=True)
class RobotSpec:
    """Every fact about a robot that genhoi uses.

    Attributes:
        name: model name.
        urdf_path: URDF read by the Rust kinematics.
        mjcf_path: MJCF simulated and rendered by MuJoCo (kinematically identical to the URDF),
            or ``None`` for a kinematics-only robot.
        joint_names: driven joints in ``qpos`` order.
        left_hand, right_hand: hand contact frames.
        waist_pitch_joint: the waist joint of the reduced state.
        left_arm_joints, right_arm_joints: arm joints of the reduced state, shoulder to wrist.
        root_link: floating-base link (the URDF root).
        standing_height: nominal root height when standing (m).
        floor_geom: name of the floor geom the MJCF's contact pairs expect.
        hand_rgb: colours of the hands' segment in renders, RGB in [0, 1], the hand's own colour first (the
            others, e.g. a wrist's metal, may be shared with the rest of the body).
        sole_points: points of both soles (frames on the foot links) whose ground-plane convex
            hull is the support polygon with both feet down; empty = no balance model.
    """

    name: str
    urdf_path: Path
    mjcf_path: Path | None
    joint_names: tuple[str, ...]
    left_hand: ContactFrame
    right_hand: ContactFrame
    waist_pitch_joint: str
    left_arm_joints: tuple[str, ...]
    right_arm_joints: tuple[str, ...]
    root_link: str = "pelvis"
    standing_height: float = 0.793
    floor_geom: str = "floor"
    hand_rgb: tuple[tuple[float, float, float], ...] = ()
    extra: dict = field(default_factory=dict)
    sole_points: tuple[ContactFrame, ...] = ()

    @property
    def qpos_len(self) -> int:
        """7 root coordinates + one per joint."""
        return 7 + len(self.joint_names)

    @property
    def reduced_state_names(self) -> tuple[str, ...]:
        """Names of the reduced-state coordinates, in order."""
        return ("x", "y", "z", "yaw", self.waist_pitch_joint, *self.left_arm_joints, *self.right_arm_joints)

    @property
    def hand_links(self) -> tuple[str, str]:
        """The [left, right] hand contact frames' links (the hands' bodies)."""
        return self.left_hand.link, self.right_hand.link

    @property
    def palm_axes(self) -> tuple[tuple[float, float, float], tuple[float, float, float]] | None:
        """The [left, right] palm facing directions in the contact frames (None if a hand has none)."""
        left, right = self.left_hand.palm_axis, self.right_hand.palm_axis
        return None if left is None or right is None else (left, right)

    def replace(self, **changes) -> RobotSpec:
        """A copy with some fields changed."""
        return dataclasses.replace(self, **changes)


def g1_spec() -> RobotSpec:
    """The vendored 29-DoF Unitree G1 (holosoma 0.0.3).

    Hand contact frames are on the palm surface: the MJCF ``*_palm`` site (on the wrist yaw
    link's x axis, 0.08 m out) moved 0.05 m along the palm normal (−y on the left hand, +y on
    the right; the palms face each other in the zero pose) onto the surface of the hand's
    collision capsule — the MJCF sites ``*_palm_contact``. Orientation: the wrist yaw link's
    (x along the fingers)."""
    root = Path(str(resources.files("genhoi").joinpath(G1_ASSETS)))
    arm = ("shoulder_pitch", "shoulder_roll", "shoulder_yaw", "elbow", "wrist_roll", "wrist_pitch", "wrist_yaw")
    return RobotSpec(
        name="unitree_g1_29dof",
        urdf_path=root / "g1_29dof.urdf",
        mjcf_path=root / "g1_29dof.xml",
        joint_names=G1_JOINT_NAMES,
        left_hand=ContactFrame.at(
            G1_HAND_LINKS[0], (0.08, -PALM_HALF_THICKNESS, 0.0), "left_palm_contact", G1_PALM_AXES[0]
        ),
        right_hand=ContactFrame.at(
            G1_HAND_LINKS[1], (0.08, PALM_HALF_THICKNESS, 0.0), "right_palm_contact", G1_PALM_AXES[1]
        ),
        waist_pitch_joint="waist_pitch_joint",
        left_arm_joints=tuple(f"left_{j}_joint" for j in arm),
        right_arm_joints=tuple(f"right_{j}_joint" for j in arm),
        hand_rgb=(G1_HAND_RGB, G1_WRIST_RGB),
        sole_points=tuple(
            ContactFrame.at(f"{side}_ankle_roll_link", (x, sign * y, G1_SOLE_HEIGHT))
            for side in ("left", "right")
            for x, y in G1_SOLE_HALF
            for sign in (1.0, -1.0)
        ),
    )


class Robot:
    """Kinematics of a floating-base humanoid (Rust core), described by a :class:`RobotSpec`."""

    def __init__(self, spec: RobotSpec):
        self.spec = spec
        try:
            urdf = Path(spec.urdf_path).read_text()
        except OSError as error:
            raise InvalidInputError(f"urdf_path: cannot read {spec.urdf_path}: {error}") from error
        self._core = _core.Humanoid(
            urdf,
            list(spec.joint_names),
            spec.left_hand.link,
            np.asarray(spec.left_hand.link_from_frame, dtype=float),
            spec.right_hand.link,
            np.asarray(spec.right_hand.link_from_frame, dtype=float),
            spec.waist_pitch_joint,
            list(spec.left_arm_joints),
            list(spec.right_arm_joints),
            [p.link for p in spec.sole_points] if spec.sole_points else None,
            np.array([p.link_from_frame for p in spec.sole_points], dtype=float) if spec.sole_points else None,
        )
        self.link_names: list[str] = self._core.link_names
        self.joint_limits: np.ndarray = self._core.joint_limits
        self._link_index = {name: i for i, name in enumerate(self.link_names)}
        waist, left, right = self._core.reduced_joints
        #: joint indices of the reduced state after the 4 root coordinates
        self.reduced_joint_indices = np.array([waist, *left, *right], dtype=int)

    @classmethod
    def g1(cls) -> Robot:
        """The vendored Unitree G1 29-DoF."""
        return cls(g1_spec())

    @classmethod
    def from_urdf(
        cls,
        path: str | Path,
        *,
        joint_names: list[str] | tuple[str, ...],
        left_hand: ContactFrame,
        right_hand: ContactFrame,
        waist_pitch_joint: str,
        left_arm_joints: list[str] | tuple[str, ...],
        right_arm_joints: list[str] | tuple[str, ...],
        mjcf_path: str | Path | None = None,
        name: str | None = None,
        root_link: str | None = None,
        standing_height: float = 0.8,
    ) -> Robot:
        """Any humanoid URDF: name its driven joints (``qpos`` order), hand frames and the
        joints of the reduced state."""
        path = Path(path)
        spec = RobotSpec(
            name=name or path.stem,
            urdf_path=path,
            mjcf_path=Path(mjcf_path) if mjcf_path else None,
            joint_names=tuple(joint_names),
            left_hand=left_hand,
            right_hand=right_hand,
            waist_pitch_joint=waist_pitch_joint,
            left_arm_joints=tuple(left_arm_joints),
            right_arm_joints=tuple(right_arm_joints),
            standing_height=standing_height,
        )
        robot = cls(spec)
        if root_link is None:
            spec = spec.replace(root_link=robot.link_names[0])
            robot.spec = spec
        return robot

    # -- facts ---------------------------------------------------------------------------
    @property
    def joint_names(self) -> tuple[str, ...]:
        """Driven joints in ``qpos`` order."""
        return self.spec.joint_names

    @property
    def urdf_path(self) -> Path:
        return Path(self.spec.urdf_path)

    @property
    def mjcf_path(self) -> Path | None:
        return Path(self.spec.mjcf_path) if self.spec.mjcf_path else None

    @property
    def qpos_len(self) -> int:
        return self.spec.qpos_len

    @property
    def state_len(self) -> int:
        """Length of the reduced terminal state (19 for the G1)."""
        return self._core.state_len

    def link_index(self, name: str) -> int:
        from .errors import UnknownNameError

        try:
            return self._link_index[name]
        except KeyError:
            raise UnknownNameError(f"link '{name}' not found in the model") from None

    def default_qpos(self) -> np.ndarray:
        """Standing at the origin facing +x, all joints zero: ``(qpos_len,)``."""
        qpos = np.zeros(self.qpos_len)
        qpos[2] = self.spec.standing_height
        qpos[3] = 1.0
        return qpos

    # -- kinematics ----------------------------------------------------------------------
    def forward_kinematics(self, qpos: np.ndarray, links: list[str] | None = None) -> np.ndarray:
        """World poses of links.

        Args:
            qpos: ``(36,)`` or ``(T, 36)``.
            links: link names (default: all, in :attr:`link_names` order).

        Returns:
            ``(n, 4, 4)`` or ``(T, n, 4, 4)``.
        """
        indices = None if links is None else [self.link_index(name) for name in links]
        return self._core.forward_kinematics(_as_f64(qpos, "qpos"), indices)

    def hand_poses(self, qpos: np.ndarray) -> np.ndarray:
        """World poses of the [left, right] hand contact frames: ``(2, 4, 4)`` or ``(T, 2, 4, 4)``."""
        return self._core.hand_poses(_as_f64(qpos, "qpos"))

    def hand_jacobian(self, qpos: np.ndarray) -> np.ndarray:
        """Jacobians of both hand frames w.r.t. the reduced state: ``(2, 6, 19)``, rows
        ``[v; ω]`` in the world frame."""
        return self._core.hand_jacobian(_as_f64(qpos, "qpos"))

    def state_from_qpos(self, qpos: np.ndarray) -> np.ndarray:
        """Reduced state ``(19,)`` of a configuration ``(36,)``."""
        return self._core.state_from_qpos(_as_f64(qpos, "qpos"))

    def qpos_from_state(self, qpos_ref: np.ndarray, state: np.ndarray) -> np.ndarray:
        """Configuration ``(36,)`` with the reduced ``state`` and everything else from ``qpos_ref``."""
        return self._core.qpos_from_state(_as_f64(qpos_ref, "qpos_ref"), _as_f64(state, "state"))

    def __repr__(self) -> str:
        return f"Robot({self.spec.name!r}, {len(self.joint_names)} joints, {len(self.link_names)} links)"


def _as_f64(array, name: str) -> np.ndarray:
    try:
        if np.asarray(array).dtype.kind not in "biuf":  # strings, objects, complex: refused, never cast
            raise TypeError(f"dtype {np.asarray(array).dtype}")
        out = np.ascontiguousarray(array, dtype=np.float64)
    except (TypeError, ValueError) as error:
        raise ShapeError(f"{name}: not a numeric array ({error})") from error
    return out


__all__ = ["ContactFrame", "RobotSpec", "Robot", "g1_spec", "G1_JOINT_NAMES"]
