"""Pictures drawn with OpenCV only (no plotting library): trajectory comparisons as in the
paper's Fig. 3, and simple bar charts for the benchmark tables.

All functions return an RGB ``uint8`` image ``(H, W, 3)`` and can write it to a PNG.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np


GREY = (200, 200, 200)
DARK = (40, 40, 40)


@dataclass(frozen=True)
class Series:
    """One polyline: ``points (T, 2)`` in metres, an RGB colour, a legend label."""

    points: np.ndarray
    color: tuple[int, int, int]
    label: str
    thickness: int = 2
    marker_last: bool = True


class _Axes:
    """Maps metres to pixels for one panel, keeping the aspect ratio 1:1."""

    def __init__(self, origin: tuple[int, int], size: tuple[int, int], bounds: np.ndarray, margin: int = 40):
        self.origin = np.array(origin)
        self.size = np.array(size)
        self.margin = margin
        low, high = bounds
        span = np.maximum(high - low, 1e-6)
        self.scale = float(np.min((self.size - 2 * margin) / span))
        self.low = low - ((self.size - 2 * margin) / self.scale - span) / 2

    def pixels(self, points: np.ndarray) -> np.ndarray:
        points = np.atleast_2d(points)
        x = self.origin[0] + self.margin + (points[:, 0] - self.low[0]) * self.scale
        y = self.origin[1] + self.size[1] - self.margin - (points[:, 1] - self.low[1]) * self.scale
        return np.stack([x, y], axis=1).round().astype(np.int32)


def _panel(image, axes: _Axes, series: list[Series], polygons: list[np.ndarray], title: str, labels: tuple[str, str]):
    x0, y0 = axes.origin
    w, h = axes.size
    cv2.rectangle(image, (x0 + 4, y0 + 4), (x0 + w - 4, y0 + h - 4), GREY, 1)
    # 0.5 m grid
    low = axes.low
    high = low + (axes.size - 2 * axes.margin) / axes.scale
    for value in np.arange(np.ceil(low[0] * 2) / 2, high[0] + 1e-9, 0.5):
        p = axes.pixels(np.array([[value, low[1]], [value, high[1]]]))
        cv2.line(image, tuple(p[0]), tuple(p[1]), (235, 235, 235), 1)
        cv2.putText(image, f"{value + 0.0:.1f}", (p[0][0] - 10, p[0][1] + 14), cv2.FONT_HERSHEY_PLAIN, 0.8, DARK, 1)
    for value in np.arange(np.ceil(low[1] * 2) / 2, high[1] + 1e-9, 0.5):
        p = axes.pixels(np.array([[low[0], value], [high[0], value]]))
        cv2.line(image, tuple(p[0]), tuple(p[1]), (235, 235, 235), 1)
        cv2.putText(image, f"{value + 0.0:.1f}", (p[0][0] - 34, p[0][1] + 4), cv2.FONT_HERSHEY_PLAIN, 0.8, DARK, 1)
    for polygon in polygons:
        cv2.fillPoly(image, [axes.pixels(polygon)], (222, 184, 135))
        cv2.polylines(image, [axes.pixels(polygon)], True, (139, 90, 43), 1)
    for line in series:
        pixels = axes.pixels(line.points)
        cv2.polylines(image, [pixels], False, line.color, line.thickness, cv2.LINE_AA)
        if line.marker_last:
            cv2.circle(image, tuple(pixels[-1]), 4, line.color, -1, cv2.LINE_AA)
    cv2.putText(image, title, (x0 + 12, y0 + 22), cv2.FONT_HERSHEY_SIMPLEX, 0.55, DARK, 1, cv2.LINE_AA)
    cv2.putText(image, labels[0], (x0 + w - 60, y0 + h - 10), cv2.FONT_HERSHEY_PLAIN, 1.0, DARK, 1)
    cv2.putText(image, labels[1] + " [m]", (x0 + 12, y0 + 40), cv2.FONT_HERSHEY_PLAIN, 1.0, DARK, 1)


def trajectory_comparison(
    raw_root: np.ndarray,
    raw_hands: np.ndarray,
    optimized_root: np.ndarray,
    optimized_hands: np.ndarray,
    object_vertices: np.ndarray,
    contacts: np.ndarray | None = None,
    title: str = "raw vs optimized",
    size: tuple[int, int] = (1200, 560),
) -> np.ndarray:
    """Top view (x–y) and side view (x–z) of the root and hand paths, raw and optimized,
    with the object's outline (paper Fig. 3).

    Args:
        raw_root, optimized_root: ``(T, 3)`` root positions (m, world).
        raw_hands, optimized_hands: ``(T, 2, 3)`` hand contact-frame positions [left, right].
        object_vertices: ``(V, 3)`` object mesh vertices in the world (its convex outline is drawn).
        contacts: optional ``(2, 3)`` contact targets, drawn as crosses.
    """
    image = np.full((size[1], size[0], 3), 255, np.uint8)
    panel = (size[0] // 2, size[1] - 40)
    colors = {"raw": (220, 60, 60), "opt": (30, 120, 220)}
    for view, (a, b), origin, labels in (
        ("top view", (0, 1), (0, 40), ("x [m]", "y")),
        ("side view", (0, 2), (size[0] // 2, 40), ("x [m]", "z")),
    ):
        series = []
        for tag, root, hands in (("raw", raw_root, raw_hands), ("opt", optimized_root, optimized_hands)):
            series.append(Series(root[:, [a, b]], colors[tag], f"{tag} root", 2))
            for side in range(2):
                red, green, blue = (int(c * (0.6 + 0.4 * side)) for c in colors[tag])
                shade = (red, green, blue)
                series.append(Series(hands[:, side, [a, b]], shade, f"{tag} hand", 1))
        outline = _outline(object_vertices[:, [a, b]])
        everything = np.concatenate([s.points for s in series] + [outline], axis=0)
        bounds = np.stack([everything.min(axis=0) - 0.1, everything.max(axis=0) + 0.1])
        axes = _Axes(origin, panel, bounds)
        _panel(image, axes, series, [outline], view, labels)
        if contacts is not None:
            for point in axes.pixels(contacts[:, [a, b]]):
                cv2.drawMarker(image, tuple(point), (20, 160, 20), cv2.MARKER_CROSS, 14, 2)
    cv2.putText(image, title, (12, 26), cv2.FONT_HERSHEY_SIMPLEX, 0.7, DARK, 2, cv2.LINE_AA)
    x = size[0] - 560
    for text, color in (("raw root/hands", colors["raw"]), ("optimized root/hands", colors["opt"]),
                        ("contact targets", (20, 160, 20))):  # fmt: skip
        cv2.line(image, (x, 20), (x + 24, 20), color, 3)
        cv2.putText(image, text, (x + 30, 25), cv2.FONT_HERSHEY_PLAIN, 1.1, DARK, 1)
        x += 40 + cv2.getTextSize(text, cv2.FONT_HERSHEY_PLAIN, 1.1, 1)[0][0]
    return image


def bar_chart(groups: list[str], series: dict[str, list[float]], title: str, ylabel: str,
              size: tuple[int, int] = (1000, 480), ymax: float | None = None) -> np.ndarray:  # fmt: skip
    """Grouped bars: one group per entry of ``groups``, one bar per key of ``series``."""
    image = np.full((size[1], size[0], 3), 255, np.uint8)
    palette = [(220, 60, 60), (240, 160, 40), (150, 110, 200), (60, 170, 160), (30, 120, 220), (120, 120, 120)]
    left, bottom, top = 70, size[1] - 60, 50
    values = np.array([v for v in series.values()], dtype=float)
    high = ymax if ymax is not None else max(float(np.nanmax(values)) * 1.1, 1e-9)
    cv2.line(image, (left, top), (left, bottom), DARK, 1)
    cv2.line(image, (left, bottom), (size[0] - 20, bottom), DARK, 1)
    for tick in np.linspace(0, high, 6):
        y = int(bottom - (bottom - top) * tick / high)
        cv2.line(image, (left - 4, y), (size[0] - 20, y), (235, 235, 235), 1)
        cv2.putText(image, f"{tick:.2f}", (8, y + 4), cv2.FONT_HERSHEY_PLAIN, 0.9, DARK, 1)
    group_width = (size[0] - 20 - left) / max(len(groups), 1)
    bar = group_width * 0.8 / max(len(series), 1)
    for g, group in enumerate(groups):
        gx = left + g * group_width + group_width * 0.1
        for s, (name, data) in enumerate(series.items()):
            value = data[g]
            if not np.isfinite(value):
                continue
            x0 = int(gx + s * bar)
            y0 = int(bottom - (bottom - top) * min(value, high) / high)
            cv2.rectangle(image, (x0, y0), (int(x0 + bar - 2), bottom), palette[s % len(palette)], -1)
        cv2.putText(image, group, (int(gx), bottom + 20), cv2.FONT_HERSHEY_SIMPLEX, 0.5, DARK, 1, cv2.LINE_AA)
    x = left
    for s, name in enumerate(series):
        cv2.rectangle(image, (x, size[1] - 28), (x + 14, size[1] - 14), palette[s % len(palette)], -1)
        cv2.putText(image, name, (x + 18, size[1] - 15), cv2.FONT_HERSHEY_PLAIN, 1.0, DARK, 1)
        x += 30 + 9 * len(name)
    cv2.putText(image, title, (left, 30), cv2.FONT_HERSHEY_SIMPLEX, 0.7, DARK, 2, cv2.LINE_AA)
    cv2.putText(image, ylabel, (8, top - 10), cv2.FONT_HERSHEY_PLAIN, 1.0, DARK, 1)
    return image


def _outline(points: np.ndarray) -> np.ndarray:
    hull = cv2.convexHull(np.asarray(points, dtype=np.float32))
    return hull[:, 0, :].astype(float)
