"""Key-frame selection: sampling, the labelled composite, the VLM client (against a loopback server),
answer parsing and the offline selector on synthetic hand tracks."""

from __future__ import annotations

import base64
import json
import threading
from dataclasses import dataclass
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer

import cv2
import numpy as np
import pytest

from genhoi.errors import InvalidInputError, KeyframeSelectionError, UnknownNameError
from genhoi.perception.hands import HandDetections, HandDetector, HandKeypoint
from genhoi.perception.keyframe import (
    Composite,
    EarlyContact,
    KeyframeChoice,
    KeyframeSelector,
    KeyframeSampling,
    VlmKeyframeSelector,
    get_keyframe_selector,
    make_composite,
    parse_tile_index,
)
from genhoi.perception.keyframe_offline import OfflineKeyframeSelector


@dataclass
class FakeVideo:
    frames: np.ndarray
    fps: float


def numbered_video(count=150, fps=30.0, height=48, width=64):
    """Each frame's pixel values encode its index (R = index % 256, G = index // 256)."""
    frames = np.zeros((count, height, width, 3), dtype=np.uint8)
    frames[..., 0] = (np.arange(count) % 256)[:, None, None]
    frames[..., 1] = (np.arange(count) // 256)[:, None, None]
    frames[..., 2] = 128
    return FakeVideo(frames, fps)


def test_sampling_last_three_seconds_every_half_second():
    indices = KeyframeSampling().frame_indices(150, 30.0)
    np.testing.assert_array_equal(indices, [60, 75, 90, 105, 120, 135])
    indices = KeyframeSampling(window_s=2.0, interval_s=0.25).frame_indices(120, 24.0)
    np.testing.assert_array_equal(indices, np.rint(np.arange(3.0, 5.0 - 1e-9, 0.25) * 24).astype(int))
    # shorter than the window: starts at the first frame
    np.testing.assert_array_equal(KeyframeSampling().frame_indices(30, 30.0), [0, 15])
    with pytest.raises(InvalidInputError, match="window_s"):
        KeyframeSampling(window_s=0)
    with pytest.raises(InvalidInputError, match="video"):
        KeyframeSampling().frame_indices(0, 30.0)


def test_composite_tiles_in_temporal_order_with_labels():
    video = numbered_video()
    indices = KeyframeSampling().frame_indices(150, 30.0)
    composite = make_composite(video.frames, indices, 30.0, tile_width=None)
    assert composite.image.shape == (2 * 48, 3 * 64, 3)
    for tile, box in enumerate(composite.tile_boxes):
        x0, y0, x1, y1 = box
        patch = composite.image[y0:y1, x0:x1]
        # bottom-right corner is untouched by the label and holds the frame's own value
        assert patch[-1, -1, 0] == indices[tile] % 256
        # the label area is drawn (black box with white text)
        label = patch[:14, :14]
        assert label.max() == 255 and label.min() == 0
    # different labels are drawn differently
    first = composite.image[:14, :14]
    second = composite.image[:14, 64:78]
    assert not np.array_equal(first, second)
    marked = composite.marked(4)
    x0, y0, x1, y1 = composite.tile_boxes[4]
    assert not np.array_equal(marked[y0:y1, x0:x1], composite.image[y0:y1, x0:x1])
    np.testing.assert_array_equal(marked[: composite.tile_boxes[0][3]], composite.image[: composite.tile_boxes[0][3]])
    # PNG round trip
    decoded = cv2.imdecode(np.frombuffer(base64.b64decode(composite.png_base64()), np.uint8), cv2.IMREAD_COLOR)
    np.testing.assert_array_equal(decoded[..., ::-1], composite.image)


def test_choice_maps_tile_to_video_and_trajectory_frames():
    video = numbered_video(count=120, fps=24.0)
    indices = KeyframeSampling().frame_indices(120, 24.0)
    composite = make_composite(video.frames, indices, 24.0, tile_width=32)
    choice = KeyframeChoice.from_tile(2, composite)
    assert choice.video_frame == indices[2] == 72
    assert choice.time_s == pytest.approx(3.0)
    assert choice.trajectory_frame == 90  # 3.0 s at 30 fps
    assert KeyframeChoice.from_tile(5, composite, trajectory_length=100).trajectory_frame == min(
        99, round(indices[5] / 24 * 30)
    )
    with pytest.raises(InvalidInputError, match="tile_index"):
        KeyframeChoice.from_tile(6, composite)


@pytest.mark.parametrize(
    "answer, expected",
    [
        ("3", 3),
        (" 3\n", 3),
        ("Frame 3.", 3),
        ("The answer is **2**", 2),
        ("index: 4 (0-based)", 4),
        ("<think>maybe 1 or 5</think>5", 5),
        ("three", 3),
        ("Frame three", 3),
        ("7", None),
        ("-1", None),
        ("I cannot tell.", None),
        ("", None),
        ("between 2 and 4", None),
        ("2.5", None),
        ("frame 9", None),
    ],
)
def test_parse_tile_index(answer, expected):
    assert parse_tile_index(answer, 6) == expected


class _ChatServer:
    """A loopback server answering ``POST /chat/completions`` with scripted answers."""

    def __init__(self, answers):
        self.answers = list(answers)
        self.requests = []
        outer = self

        class Handler(BaseHTTPRequestHandler):
            def do_POST(self):  # noqa: N802 - http.server API
                body = json.loads(self.rfile.read(int(self.headers["Content-Length"])))
                outer.requests.append(
                    {"path": self.path, "body": body, "authorization": self.headers.get("Authorization")}
                )
                answer = outer.answers.pop(0) if outer.answers else "no idea"
                if answer is None:
                    payload, status = {"error": {"message": "boom", "type": "server_error"}}, 400
                else:
                    payload, status = (
                        {
                            "id": "chatcmpl-test",
                            "object": "chat.completion",
                            "created": 0,
                            "model": body["model"],
                            "choices": [
                                {
                                    "index": 0,
                                    "finish_reason": "stop",
                                    "message": {"role": "assistant", "content": answer},
                                }
                            ],
                            "usage": {"prompt_tokens": 1, "completion_tokens": 1, "total_tokens": 2},
                        },
                        200,
                    )
                data = json.dumps(payload).encode()
                self.send_response(status)
                self.send_header("Content-Type", "application/json")
                self.send_header("Content-Length", str(len(data)))
                self.end_headers()
                self.wfile.write(data)

            def log_message(self, *args):
                pass

        self.server = ThreadingHTTPServer(("127.0.0.1", 0), Handler)
        self.thread = threading.Thread(target=self.server.serve_forever, daemon=True)

    @property
    def url(self):
        return f"http://127.0.0.1:{self.server.server_address[1]}/api/v3"

    def __enter__(self):
        self.thread.start()
        return self

    def __exit__(self, *exc):
        self.server.shutdown()
        self.server.server_close()


def test_vlm_selector_against_loopback_server():
    video = numbered_video()
    with _ChatServer(["Frame 2."]) as server:
        selector = VlmKeyframeSelector(
            model="doubao-seed-test", base_url=server.url, api_key="secret-key", tile_width=64
        )
        choice = selector.select(video)
    assert choice.tile_index == 2 and choice.video_frame == 90 and choice.trajectory_frame == 90
    assert choice.time_s == pytest.approx(3.0)
    (request,) = server.requests
    assert request["path"] == "/api/v3/chat/completions"
    assert request["authorization"] == "Bearer secret-key"
    body = request["body"]
    assert body["model"] == "doubao-seed-test"
    text, image = body["messages"][0]["content"]
    assert "earliest frame in which both hands" in text["text"] and "only the index" in text["text"]
    assert "0 to 5" in text["text"]
    url = image["image_url"]["url"]
    assert url.startswith("data:image/png;base64,")
    decoded = cv2.imdecode(np.frombuffer(base64.b64decode(url.split(",", 1)[1]), np.uint8), cv2.IMREAD_COLOR)
    np.testing.assert_array_equal(decoded[..., ::-1], selector.last_composite.image)


def test_vlm_selector_retries_then_raises(monkeypatch):
    video = numbered_video()
    with _ChatServer(["I think it is frame 12", "4"]) as server:
        selector = VlmKeyframeSelector(model="m", base_url=server.url, api_key="k", attempts=3, tile_width=64)
        assert selector.select(video).tile_index == 4
    assert len(server.requests) == 2 and selector.answers == ["I think it is frame 12", "4"]
    with _ChatServer(["none of them", "between 1 and 3", "99"]) as server:
        selector = VlmKeyframeSelector(model="m", base_url=server.url, api_key="k", attempts=3, tile_width=64)
        with pytest.raises(KeyframeSelectionError, match="after 3 attempts"):
            selector.select(video)
    assert len(server.requests) == 3
    with _ChatServer([None]) as server:
        selector = VlmKeyframeSelector(model="m", base_url=server.url, api_key="k", sdk_retries=0, tile_width=64)
        with pytest.raises(KeyframeSelectionError, match="request"):
            selector.select(video)


def test_vlm_configuration_from_environment(monkeypatch):
    monkeypatch.delenv("GENHOI_VLM_MODEL", raising=False)
    monkeypatch.delenv("GENHOI_VLM_API_KEY", raising=False)
    monkeypatch.delenv("OPENAI_API_KEY", raising=False)
    with pytest.raises(InvalidInputError, match="GENHOI_VLM_MODEL"):
        VlmKeyframeSelector(api_key="k")
    monkeypatch.setenv("GENHOI_VLM_MODEL", "gpt-test")
    with pytest.raises(InvalidInputError, match="GENHOI_VLM_API_KEY"):
        VlmKeyframeSelector()
    monkeypatch.setenv("OPENAI_API_KEY", "from-env")
    monkeypatch.setenv("GENHOI_VLM_BASE_URL", "http://127.0.0.1:1/v1")
    selector = get_keyframe_selector("vlm")
    assert selector.model == "gpt-test" and selector.base_url == "http://127.0.0.1:1/v1"
    with pytest.raises(UnknownNameError):
        get_keyframe_selector("oracle")


class ScriptedHands(HandDetector):
    """Hand points from a script ``{frame_index: (left (2,), right (2,))}``."""

    def __init__(self, tracks, shape):
        self.tracks, self.shape = tracks, shape

    def detect(self, image, *, frame_index=None, person_box=None):
        left, right = self.tracks(frame_index)
        empty = np.zeros(self.shape, bool)
        return HandDetections(HandKeypoint(left, 1.0, empty), HandKeypoint(right, 1.0, empty))


def test_offline_selector_picks_first_tile_with_both_hands_at_the_object_and_still():
    height, width = 120, 160
    video = numbered_video(height=height, width=width)
    mask = np.zeros((height, width), bool)
    mask[50:90, 70:100] = True  # the object's silhouette, columns 70..99

    def tracks(frame):  # hands approach from both sides, touch at frame 95, hold, then lift slowly
        t = min(frame, 95)
        left = np.array([20 + (68 - 20) * t / 95, 70.0])
        right = np.array([150 - (150 - 101) * t / 95, 70.0])
        lift = max(0, frame - 110) * 0.1
        return left - [0, lift], right - [0, lift]

    selector = OfflineKeyframeSelector(mask, ScriptedHands(tracks, (height, width)), tile_width=64)
    choice = selector.select(video)
    # tiles at 60, 75, 90, 105, ...: frame 90 is 2 px short of the silhouette and still moving; 105 holds
    assert choice.video_frame == 105
    assert selector.hand_distances.shape == (6, 2)

    def never(frame):
        return np.array([5.0, 5.0]), np.array([150.0, 5.0])

    with pytest.raises(KeyframeSelectionError, match="both hands"):
        OfflineKeyframeSelector(mask, ScriptedHands(never, (height, width))).select(video)
    with pytest.raises(KeyframeSelectionError, match="empty"):
        OfflineKeyframeSelector(np.zeros_like(mask), ScriptedHands(never, (height, width)))


def test_offline_selector_uses_the_object_starting_to_move():
    height, width = 120, 160
    colour = np.array([200, 120, 40], np.uint8)  # an orange object on a grey floor
    frames = np.full((150, height, width, 3), 110, np.uint8)
    mask = np.zeros((height, width), bool)
    mask[50:90, 70:100] = True
    for frame in range(150):
        lift = 0 if frame < 110 else min(15, (frame - 110) // 2)  # the object rises from frame 110
        frames[frame, 50 - lift : 90 - lift, 70:100] = colour
    video = FakeVideo(frames, 30.0)

    def tracks(frame):  # both hands at the object from frame 70 on (the 2D test alone would stop at 75)
        t = min(frame, 70)
        return np.array([20 + 48 * t / 70, 70.0]), np.array([150 - 49 * t / 70, 70.0])

    hands = ScriptedHands(tracks, (height, width))
    assert OfflineKeyframeSelector(mask, hands, tile_width=64).select(video).video_frame == 75
    selector = OfflineKeyframeSelector(mask, hands, object_rgb=colour / 255.0, tile_width=64)
    choice = selector.select(video)
    assert choice.video_frame == 105  # the last tile before the object moves (frame 120 shows it lifted)
    np.testing.assert_array_equal(selector.moved, [False, False, False, False, True, True])


def test_offline_selector_finds_the_motion_onset_between_tiles():
    """A tile sampled just after the lift began shows less motion than ``motion_pixels``: the onset is found
    frame by frame back from the first tile that shows it, and that tile is not the key frame."""
    height, width = 120, 160
    colour = np.array([200, 120, 40], np.uint8)
    frames = np.full((150, height, width, 3), 110, np.uint8)
    mask = np.zeros((height, width), bool)
    mask[50:90, 70:100] = True
    for frame in range(150):
        lift = 0 if frame < 100 else min(15, frame - 100)  # 1 px per frame from frame 100
        frames[frame, 50 - lift : 90 - lift, 70:100] = colour
    video = FakeVideo(frames, 30.0)

    def tracks(frame):
        t = min(frame, 70)
        return np.array([20 + 48 * t / 70, 70.0]), np.array([150 - 49 * t / 70, 70.0])

    hands = ScriptedHands(tracks, (height, width))
    # the tile test's 3 px margin: the rise shows outside it from 4 px up, one 30 px row per pixel of rise
    selector = OfflineKeyframeSelector(mask, hands, object_rgb=colour / 255.0, tile_width=64, motion_pixels=100)
    choice = selector.select(video)
    np.testing.assert_array_equal(selector.moved, [False, False, False, False, True, True])  # 105: 60 px only
    assert selector.motion_onset == 102  # the first frame with the object more than 1 px out of its silhouette
    assert choice.video_frame == 90


def minimum_jerk_lift_video(lift_start: int, rise_px: float, *, mask_offset_px: int = 0):
    """A 5 s, 30 fps video of an orange box (rows 50..89, columns 70..99 at rest, antialiased edges) on a grey
    floor, lifted from frame ``lift_start`` by ``rise_px`` over 30 frames along a minimum-jerk profile (from
    rest, as hands lift it), and its silhouette mask shifted right by ``mask_offset_px`` (a twin off by some
    pixels). Returns ``(video, mask, colour, rise per frame (px))``."""
    height, width = 120, 160
    colour, floor = np.array([200.0, 120.0, 40.0]), np.array([110.0, 110.0, 110.0])
    progress = np.clip((np.arange(150) - lift_start) / 30.0, 0.0, 1.0)
    rise = rise_px * (10 * progress**3 - 15 * progress**4 + 6 * progress**5)
    rows = np.arange(height)[:, None] + 0.5
    frames = np.empty((150, height, width, 3), np.uint8)
    for frame in range(150):
        top, bottom = 50.0 - rise[frame], 90.0 - rise[frame]
        cover = np.clip(np.minimum(rows - top, bottom - rows) + 0.5, 0.0, 1.0)  # row coverage of the box
        image = np.broadcast_to(floor, (height, width, 3)).copy()
        image[:, 70:100] = cover[:, :, None] * colour + (1 - cover[:, :, None]) * floor
        frames[frame] = np.rint(image).astype(np.uint8)
    mask = np.zeros((height, width), bool)
    mask[50:90, 70 + mask_offset_px : 100 + mask_offset_px] = True
    return FakeVideo(frames, 30.0), mask, colour, rise


@pytest.mark.parametrize("mask_offset_px", [0, 1])
def test_offline_selector_key_frame_precedes_a_slow_lift_start(mask_offset_px):
    """Issue 15 item 3 (box at 120°/150°, seed 3): hands on the box from frame 95, the lift from frame 111
    starting from rest. Tile 120 shows the box 3.3 px up — inside the tile test's 3 px margin — so a
    margin-based onset (≈ frame 122) let tile 120 pass for "before the motion". The key frame is the last tile
    before the lift: 105."""
    video, mask, colour, rise = minimum_jerk_lift_video(111, 20.0, mask_offset_px=mask_offset_px)
    assert 3.0 < rise[120] < 3.5 and rise[110] == 0.0  # the independent truth: tile 120 is 9 frames into the lift
    height, width = mask.shape

    def tracks(frame):  # at the box's sides from frame 95 on, moving up with it after the lift
        t = min(frame, 95)
        up = [0.0, rise[frame]]
        return np.array([20 + 48 * t / 95, 70.0]) - up, np.array([150 - 49 * t / 95, 70.0]) - up

    selector = OfflineKeyframeSelector(mask, ScriptedHands(tracks, (height, width)), object_rgb=colour / 255.0,
                                       tile_width=64)  # fmt: skip
    choice = selector.select(video)
    np.testing.assert_array_equal(selector.moved, [False, False, False, False, False, True])
    beyond_ring = int(np.argmax(rise > 2.0))  # the first frame with the edge wholly past the 1 px onset ring
    assert 111 < selector.motion_onset <= beyond_ring
    assert choice.video_frame == 105


def test_offline_selector_onset_ignores_colour_drift_across_the_colour_test():
    """Pixels beside the object whose colour drifts by a few levels across the colour test's boundary while
    the hands hold (video compression, the robot's shading: seen on the cylinder at 150°, 2 m) are not the
    object moving: with them counted the onset would run back into the hold and the key frame before the
    contact (tile 90)."""
    video, mask, colour, rise = minimum_jerk_lift_video(111, 20.0)
    frames = video.frames.copy()
    frames[:, 60:66, 102] = (200, 178, 40)  # hue 51°: 21° from the box's 30°, not the box's colour
    frames[92:, 60:66, 102] = (200, 166, 40)  # 12 levels greener from frame 92: hue 47°, the box's colour
    drifting = FakeVideo(frames, 30.0)
    height, width = mask.shape

    def tracks(frame):  # at the box's sides from frame 85 on
        t = min(frame, 85)
        up = [0.0, rise[frame]]
        return np.array([20 + 48 * t / 85, 70.0]) - up, np.array([150 - 49 * t / 85, 70.0]) - up

    hands = ScriptedHands(tracks, (height, width))
    selector = OfflineKeyframeSelector(mask, hands, object_rgb=colour / 255.0, tile_width=64)
    assert selector.select(drifting).video_frame == 105 and 111 < selector.motion_onset < 120
    sensitive = OfflineKeyframeSelector(mask, hands, object_rgb=colour / 255.0, tile_width=64, appeared_change=1)
    assert sensitive.select(drifting).video_frame == 90  # the drift counted: the onset runs back to frame 92
    with pytest.raises(InvalidInputError, match="appeared_change"):
        OfflineKeyframeSelector(mask, hands, object_rgb=colour / 255.0, appeared_change=0)


# -- contact early in the video (issue 14 item 2) ------------------------------------------------------------


def test_windows_ending_at_a_frame():
    sampling = KeyframeSampling()
    np.testing.assert_array_equal(sampling.frame_indices_ending_at(60, 150, 30.0), [0, 15, 30, 45, 60])
    np.testing.assert_array_equal(sampling.frame_indices_ending_at(120, 150, 30.0), [30, 45, 60, 75, 90, 105, 120])
    np.testing.assert_array_equal(sampling.frame_indices_ending_at(20, 150, 30.0), [0, 5, 20])  # reaches frame 0
    with pytest.raises(InvalidInputError, match="end_frame"):
        sampling.frame_indices_ending_at(150, 150, 30.0)
    with pytest.raises(InvalidInputError, match="early_contact"):
        KeyframeSampling(early_contact="sometimes")


class FirstTileAtContact(KeyframeSelector):
    """An oracle backend: the earliest tile at or after the true contact frame (as a perfect VLM would)."""

    def __init__(self, contact_frame: int, sampling: KeyframeSampling):
        super().__init__(sampling, tile_width=32)
        self.contact_frame = contact_frame
        self.windows: list[tuple[int, ...]] = []

    def choose_tile(self, composite: Composite, video) -> int:
        self.windows.append(tuple(int(f) for f in composite.video_frames))
        return int(np.flatnonzero(composite.video_frames >= self.contact_frame)[0])


@pytest.mark.parametrize("contact, expected", [(28, 30), (3, 15), (0, 0), (100, 105)])
def test_contact_before_the_last_window_is_found_in_earlier_windows(contact, expected):
    video = numbered_video()  # 5 s at 30 fps: the last 3 s window starts at frame 60
    selector = FirstTileAtContact(contact, KeyframeSampling())
    choice = selector.select(video)
    assert choice.video_frame == expected and choice.trajectory_frame == expected
    assert selector.last_composite is not None and expected in selector.last_composite.video_frames
    paper = FirstTileAtContact(contact, KeyframeSampling(early_contact=EarlyContact.LAST_WINDOW)).select(video)
    assert paper.video_frame == max(expected, 60)  # the paper's single window can only answer its first tile


def test_offline_selector_with_contact_after_one_second():
    """A floor pick-up: both hands reach the object at frame 25 (0.83 s) of a 5 s video and hold."""
    height, width = 120, 160
    video = numbered_video(height=height, width=width)
    mask = np.zeros((height, width), bool)
    mask[50:90, 70:100] = True

    def tracks(frame):
        t = min(frame, 25)
        return np.array([20 + 48 * t / 25, 70.0]), np.array([150 - 49 * t / 25, 70.0])

    hands = ScriptedHands(tracks, (height, width))
    assert OfflineKeyframeSelector(mask, hands, tile_width=64).select(video).video_frame == 30
    paper = KeyframeSampling(early_contact=EarlyContact.LAST_WINDOW)
    assert OfflineKeyframeSelector(mask, hands, sampling=paper, tile_width=64).select(video).video_frame == 60
