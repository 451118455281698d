"""Accuracy of constraint extraction on ``genhoi demo`` videos (offline backends) against their ground truth.

Usage: ``python benches/eval_extract_demos.py DIR [DIR ...]`` where each ``DIR`` holds ``genhoi demo`` output
(``video.mp4``, ``ground_truth.json``) and ``DIR/scene`` from ``genhoi scene`` with the same object and azimuth.
Prints, per video: the key frame against the true contact frame (tolerance: one sampled tile, 0.5 s), and per
hand the visibility flag against the truth and the refined target's distance to the true contact point
(tolerances: 3 cm visible, 5 cm occluded).
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

import numpy as np

os.environ.setdefault("MUJOCO_GL", "egl")


def main(folders: list[str]) -> int:

    from genhoi.sim.depth import SimDepthEstimator
    from genhoi.extraction import ConstraintExtractor, DigitalTwin
    from genhoi.sim.hands import SimHandDetector
    from genhoi.perception.keyframe_offline import OfflineKeyframeSelector
    from genhoi.robot import Robot
    from genhoi.sim.truth import RenderedTruth
    from genhoi.sim.ground_truth import GroundTruth
    from genhoi.video import read_video

    robot = Robot.g1()
    passed = total = 0
    for folder in map(Path, folders):
        ground_truth = GroundTruth.load(folder)
        twin = DigitalTwin.from_scene_dir(folder / "scene")
        truth = RenderedTruth.from_scene_dir(folder / "scene", twin.camera, ground_truth)
        hands = SimHandDetector(truth, twin.camera, seed=1)
        extractor = ConstraintExtractor(
            twin, robot, OfflineKeyframeSelector.from_twin(twin, hands), SimDepthEstimator(truth, seed=2), hands
        )
        video = read_video(folder / "video.mp4")
        constraints = extractor.extract(video, ground_truth.trajectory).constraints
        key_ok = abs(constraints.video_frame - ground_truth.contact_frame) <= round(0.5 * video.fps)
        line = [
            f"{folder.name:14s} key {constraints.video_frame:3d} (true {ground_truth.contact_frame:3d}) "
            f"{'ok' if key_ok else 'MISS'}"
        ]
        case_ok = key_ok
        for index, hand in enumerate(constraints.hands):
            error = float(np.linalg.norm(hand.target - ground_truth.contact_points_world[index]))
            tolerance = 0.03 if hand.visible else 0.05
            flag_ok = hand.visible == ground_truth.hand_visible[index]
            ok = error < tolerance and flag_ok
            case_ok &= ok
            line.append(
                f"{('left', 'right')[index]} {'vis' if hand.visible else 'occ'}"
                f"{'' if flag_ok else '(truth ' + ('vis' if ground_truth.hand_visible[index] else 'occ') + ')'}"
                f" {error * 100:5.1f} cm {hand.rule:16s} {'ok' if ok else 'FAIL'}"
            )
        print(" | ".join(line), flush=True)
        passed += case_ok
        total += 1
        truth.close()
    print(f"{passed}/{total} videos within all tolerances")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
