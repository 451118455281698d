"""Hand visibility from the mask colour: synthetic images and a MuJoCo render."""

from __future__ import annotations

import os

import numpy as np
import pytest

os.environ.setdefault("MUJOCO_GL", "egl")  # headless rendering (before mujoco is imported)

from genhoi.perception.visibility import G1_HAND_RGB, Visibility, VisibilityThresholds, hand_visibility
from genhoi.errors import InvalidInputError, ShapeError
from genhoi.perception.visibility import ColourThresholds, colour_matches, disk_mask

BOX_RGB = (0.62, 0.45, 0.28)  # cardboard brown
FLOOR_RGB = (0.85, 0.85, 0.85)


def shaded(rgb, shape, rng, low=0.6, high=1.3) -> np.ndarray:
    """An image region of colour `rgb` with per-pixel shading (brightness scaled by U[low, high])."""
    scale = rng.uniform(low, high, size=shape + (1,))
    return np.clip(np.asarray(rgb) * scale * 255.0, 0, 255).astype(np.uint8)


def scene_image(hand_fraction_visible: float, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """A 120×160 frame: floor, a box, and a hand disk of which the left `hand_fraction_visible`
    (by columns) is drawn in front of the box, the rest hidden behind it. Returns (frame, mask)."""
    rng = np.random.default_rng(seed)
    frame = shaded(FLOOR_RGB, (120, 160), rng)
    frame[20:110, 30:140] = shaded(BOX_RGB, (90, 110), rng)
    mask = disk_mask((120, 160), (80, 60), 25)
    columns = np.nonzero(mask.any(axis=0))[0]
    cut = columns[0] + hand_fraction_visible * (columns[-1] + 1 - columns[0])
    drawn = mask & (np.arange(160)[None, :] < cut)
    frame[drawn] = shaded(G1_HAND_RGB, (int(drawn.sum()),), rng)
    return frame, mask


def test_hand_in_front_is_visible():
    frame, mask = scene_image(1.0)
    result = hand_visibility(frame, mask, object_rgb=BOX_RGB)
    assert isinstance(result, Visibility) and result.visible
    assert result.confidence > 0.95 and result.object_fraction < 0.05
    assert result.pixel_count == mask.sum()


def test_hand_behind_the_box_is_occluded():
    frame, mask = scene_image(0.0)
    result = hand_visibility(frame, mask, object_rgb=BOX_RGB)
    assert not result.visible
    assert result.confidence < 0.05 and result.object_fraction > 0.95


@pytest.mark.parametrize("fraction, visible", [(0.2, False), (0.3, False), (0.6, True), (0.8, True)])
def test_partial_occlusion_uses_the_documented_threshold(fraction, visible):
    frame, mask = scene_image(fraction, seed=1)
    result = hand_visibility(frame, mask, object_rgb=BOX_RGB)
    assert result.confidence == pytest.approx(colour_matches(frame[mask], G1_HAND_RGB).mean())
    assert abs(result.confidence - fraction) < 0.1
    assert result.visible is visible
    strict = hand_visibility(frame, mask, object_rgb=BOX_RGB, thresholds=VisibilityThresholds(min_hand_fraction=0.9))
    assert not strict.visible


def test_keypoint_and_radius_equal_the_disk_mask():
    frame, mask = scene_image(0.7, seed=2)
    by_mask = hand_visibility(frame, mask, object_rgb=BOX_RGB)
    by_keypoint = hand_visibility(frame, keypoint=(80, 60), radius=25, object_rgb=BOX_RGB)
    assert by_mask == by_keypoint
    assert hand_visibility(frame, keypoint=(80, 60), radius=25).visible  # no object colour given


def test_colour_rules():
    grey = np.array([[31, 31, 31], [10, 10, 10], [70, 70, 70], [200, 200, 200], [40, 25, 15]], dtype=np.uint8)
    np.testing.assert_array_equal(colour_matches(grey, G1_HAND_RGB), [True, True, True, False, False])
    # Hue is compared circularly: a reddish 355° reference matches 5°, not 40°.
    reds = np.array([[0.8, 0.0, 0.07], [0.8, 0.07, 0.0], [0.8, 0.55, 0.0]])
    np.testing.assert_array_equal(colour_matches(reds, (0.8, 0.0, 0.07)), [True, True, False])
    # A grey pixel never matches a chromatic colour; 0-255 and RGBA references are accepted.
    assert not colour_matches(np.array([[0.5, 0.5, 0.5]]), (0.6, 0.4, 0.2))[0]
    assert colour_matches(np.array([[158, 115, 71]], dtype=np.uint8), (158, 115, 71, 255))[0]
    tight = ColourThresholds(value_ratio=(0.9, 1.1))
    assert not colour_matches(np.array([[15, 15, 15]], dtype=np.uint8), G1_HAND_RGB, tight)[0]
    # No pixels: an empty answer for grey and chromatic references alike (OpenCV refuses an empty image).
    for reference in (G1_HAND_RGB, (0.6, 0.4, 0.2)):
        empty = colour_matches(np.zeros((0, 3), dtype=np.uint8), reference)
        assert empty.shape == (0,) and empty.dtype == bool


def test_bad_inputs_and_empty_masks():
    frame, mask = scene_image(1.0)
    with pytest.raises(ShapeError):
        hand_visibility(frame[..., 0], mask)
    with pytest.raises(ShapeError):
        hand_visibility(frame, mask[:-1])
    with pytest.raises(InvalidInputError):
        hand_visibility(frame)
    with pytest.raises(InvalidInputError):
        hand_visibility(frame, keypoint=(10, 10), radius=0)
    off_image = hand_visibility(frame, keypoint=(-100, -100), radius=5)
    assert off_image == Visibility(visible=False, confidence=0.0, object_fraction=0.0, pixel_count=0)


SCENE = """
<mujoco>
  <visual><headlight ambient="0.3 0.3 0.3" diffuse="0.5 0.5 0.5"/></visual>
  <asset><material name="rubber_hand" rgba="0.12 0.12 0.12 1"/></asset>
  <worldbody>
    <light pos="0 -1 3" dir="0 0.3 -1" diffuse="0.6 0.6 0.6"/>
    <geom name="floor" type="plane" size="5 5 0.1" rgba="0.85 0.85 0.85 1"/>
    <geom name="box" type="box" pos="1.8 0 0.3" size="0.115 0.13 0.21" rgba="0.62 0.45 0.28 1"/>
    <body name="hand" pos="{x} 0.02 0.35" mocap="true">
      <geom type="sphere" size="0.05" material="rubber_hand" contype="0" conaffinity="0"/>
    </body>
    <camera name="front" pos="0.2 0 0.6" xyaxes="0 -1 0 0.17 0 1"/>
  </worldbody>
</mujoco>
"""


def _renderer(mujoco, model, height: int, width: int):
    """A MuJoCo renderer; only its creation (a GL context) may skip the test, nothing after it."""
    try:
        return mujoco.Renderer(model, height, width)
    except Exception as error:  # no GL context on this machine
        pytest.skip(f"MuJoCo rendering unavailable: {error}")


def render_hand(x: float) -> tuple[np.ndarray, tuple[float, float], float]:
    """Renders the scene with the hand sphere at depth `x`; returns (frame, keypoint, radius px)."""
    import mujoco  # a dependency of genhoi: never a skip

    model = mujoco.MjModel.from_xml_string(SCENE.format(x=x))
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    height, width = 120, 160
    with _renderer(mujoco, model, height, width) as renderer:
        renderer.update_scene(data, camera="front")
        frame = renderer.render()
    camera = model.camera("front").id
    rotation = data.cam_xmat[camera].reshape(3, 3)  # columns: camera x, y, z (looking along -z)
    local = rotation.T @ (data.body("hand").xpos - data.cam_xpos[camera])
    focal = 0.5 * height / np.tan(np.radians(model.cam_fovy[camera]) / 2)
    keypoint = (width / 2 + focal * local[0] / -local[2], height / 2 - focal * local[1] / -local[2])
    radius = 0.8 * focal * 0.05 / -local[2]
    return frame, keypoint, radius


def test_mujoco_render_in_front_and_behind():
    in_front, keypoint, radius = render_hand(1.55)  # between the camera and the box
    seen = hand_visibility(in_front, keypoint=keypoint, radius=radius, object_rgb=BOX_RGB)
    behind, keypoint, radius = render_hand(2.05)  # hidden behind the box
    hidden = hand_visibility(behind, keypoint=keypoint, radius=radius, object_rgb=BOX_RGB)
    assert seen.visible and seen.confidence > 0.8, seen
    assert not hidden.visible and hidden.confidence < 0.1 and hidden.object_fraction > 0.8, hidden


def render_g1(box_positions) -> list[tuple[np.ndarray, tuple[float, float], float]]:
    """The G1 in its default pose, seen from the front, with a cardboard box at each of
    `box_positions` in turn; per position (frame, left palm keypoint px, 2.5 cm radius in px)."""
    import mujoco  # a dependency of genhoi: never a skip
    from genhoi import Robot

    robot = Robot.g1()
    spec = mujoco.MjSpec.from_file(str(robot.mjcf_path))
    spec.worldbody.add_geom(name="floor", type=mujoco.mjtGeom.mjGEOM_PLANE, size=[0, 0, 0.05])
    box = spec.worldbody.add_body(name="box", mocap=True)
    box.add_geom(type=mujoco.mjtGeom.mjGEOM_BOX, size=[0.06, 0.08, 0.1], rgba=[*BOX_RGB, 1.0], contype=0, conaffinity=0)
    spec.worldbody.add_light(pos=[1, 0, 3], dir=[-0.3, 0, -1], diffuse=[0.6, 0.6, 0.6])
    spec.worldbody.add_camera(name="front", pos=[1.6, 0.0, 1.0], xyaxes=[0, 1, 0, -0.2, 0, 1])
    model = spec.compile()
    data = mujoco.MjData(model)
    data.qpos[:] = robot.default_qpos()
    height, width = 240, 320
    camera = model.camera("front").id
    focal = 0.5 * height / np.tan(np.radians(model.cam_fovy[camera]) / 2)
    renders = []
    with _renderer(mujoco, model, height, width) as renderer:
        for position in box_positions:
            data.mocap_pos[0] = position
            mujoco.mj_forward(model, data)
            renderer.update_scene(data, camera="front")
            frame = renderer.render()
            rotation = data.cam_xmat[camera].reshape(3, 3)
            local = rotation.T @ (data.site("left_palm").xpos - data.cam_xpos[camera])
            keypoint = (width / 2 + focal * local[0] / -local[2], height / 2 - focal * local[1] / -local[2])
            renders.append((frame, keypoint, focal * 0.025 / -local[2]))
    return renders


def test_mujoco_render_of_the_g1_hand_in_front_and_behind_a_box():
    # The camera looks at the robot from 1.6 m in front; the box sits off to the side, or on the
    # line of sight between the camera and the left palm.
    (frame, keypoint, radius), (occluded, occluded_keypoint, occluded_radius) = render_g1(
        [[0.55, -0.9, 0.75], [0.55, 0.12, 0.91]]
    )
    seen = hand_visibility(frame, keypoint=keypoint, radius=radius, object_rgb=BOX_RGB)
    hidden = hand_visibility(occluded, keypoint=occluded_keypoint, radius=occluded_radius, object_rgb=BOX_RGB)
    assert seen.visible and seen.confidence > 0.5 and seen.object_fraction < 0.05, seen
    assert not hidden.visible and hidden.confidence < 0.1 and hidden.object_fraction > 0.8, hidden


def test_dark_grey_with_codec_noise_still_matches_the_hand():
    """The saturation of a dark pixel is a ratio of small numbers: ±5 levels of chroma noise on the shaded
    0.12-grey hand (values 9–30, as in the demonstrator's decoded videos: median chroma 8) give S up to ~0.6;
    the chroma rule (max − min < 0.05) keeps such pixels grey, and a dark blue stays blue."""
    rng = np.random.default_rng(4)
    base = np.array(G1_HAND_RGB) * 255 * rng.uniform(0.3, 1.0, (500, 1))
    noisy = np.clip(base + rng.integers(-5, 6, (500, 3)), 0, 255).astype(np.uint8)
    saturation = (noisy.max(1) - noisy.min(1)) / np.maximum(noisy.max(1), 1)
    assert (saturation >= 0.25).mean() > 0.2  # the saturation test alone would reject these
    assert colour_matches(noisy, G1_HAND_RGB).mean() > 0.95
    assert not colour_matches(noisy, G1_HAND_RGB, ColourThresholds(achromatic_chroma=0.0)).mean() > 0.95
    dark_blue = np.array([[20, 45, 100], [14, 30, 70]], np.uint8)  # the cylinder's blue in shade
    assert not colour_matches(dark_blue, G1_HAND_RGB).any()
    assert colour_matches(dark_blue, (0.22, 0.42, 0.78)).all()
