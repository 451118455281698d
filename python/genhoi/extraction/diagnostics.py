"""Diagnostics of an extraction: ``contacts.png`` and the files written beside ``constraints.json``."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

from ..camera import Camera
from ..io import write_png
from .extractor import Extraction
from .records import CONSTRAINTS_FILE, HANDS

_LEFT_COLOUR = (40, 120, 255)
_RIGHT_COLOUR = (255, 70, 40)


def contacts_image(extraction: Extraction, camera: Camera) -> np.ndarray:
    """The key frame with the hand masks tinted (left blue, right red), the hand keypoints (crosses), the
    coarse contacts (rings) and the refined contacts (filled dots), projected through ``camera``; a legend."""
    image = extraction.key_image.copy()
    overlay = image.copy()
    constraints = extraction.constraints
    for hand, colour in zip(extraction.detections, (_LEFT_COLOUR, _RIGHT_COLOUR)):
        overlay[hand.mask] = colour
    image = cv2.addWeighted(overlay, 0.45, image, 0.55, 0)
    size = max(6, image.shape[1] // 80)
    for index, (hand, colour) in enumerate(zip(constraints.hands, (_LEFT_COLOUR, _RIGHT_COLOUR))):
        key = tuple(int(round(c)) for c in extraction.keypoints[index])
        cv2.drawMarker(image, key, colour, cv2.MARKER_CROSS, size * 2, 2, cv2.LINE_AA)
        coarse, refined = camera.project(np.stack([hand.coarse, extraction.refined[index]]))
        if np.all(np.isfinite(coarse)):
            cv2.circle(image, tuple(int(round(c)) for c in coarse), size, colour, 2, cv2.LINE_AA)
        if np.all(np.isfinite(refined)):
            cv2.circle(image, tuple(int(round(c)) for c in refined), max(3, size // 2), colour, -1, cv2.LINE_AA)
            cv2.circle(image, tuple(int(round(c)) for c in refined), max(3, size // 2), (255, 255, 255), 1, cv2.LINE_AA)
    lines = [
        f"key frame {constraints.video_frame} (t = {constraints.key_time_s:.2f} s)",
        "x keypoint  o coarse  * refined",
        *(
            f"{name}: {'visible' if hand.visible else 'occluded'} ({hand.visibility_confidence:.2f}), {hand.rule}"
            for name, hand in zip(HANDS, constraints.hands)
        ),
    ]
    scale = max(0.4, image.shape[1] / 1400)
    for row, text in enumerate(lines):
        position = (8, int(22 * scale / 0.45) * (row + 1))
        cv2.putText(image, text, position, cv2.FONT_HERSHEY_SIMPLEX, scale, (0, 0, 0), 3, cv2.LINE_AA)
        cv2.putText(image, text, position, cv2.FONT_HERSHEY_SIMPLEX, scale, (255, 255, 255), 1, cv2.LINE_AA)
    return image


def write_outputs(extraction: Extraction, camera: Camera, out_dir: str | Path) -> dict[str, Path]:
    """Writes ``constraints.json``, ``keyframe_composite.png`` (chosen tile marked) and ``contacts.png`` into
    ``out_dir`` (atomically); returns their paths."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    return {
        "constraints": extraction.constraints.save(out_dir / CONSTRAINTS_FILE),
        "keyframe_composite": write_png(
            out_dir / "keyframe_composite.png", extraction.composite.marked(extraction.choice.tile_index)
        ),
        "contacts": write_png(out_dir / "contacts.png", contacts_image(extraction, camera)),
    }


__all__ = ["contacts_image", "write_outputs"]
