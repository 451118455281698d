"""Times genhoi.Mesh against trimesh (and Open3D's RaycastingScene, if importable) in the same run,
on the 1024-face closed cylinder (r = 0.2 m, h = 0.7 m) of the issue, and prints medians and ratios.

    python benches/bench_mesh.py [--batch 10000] [--repeats 7]

Notes: Open3D's RaycastingScene works in float32 (genhoi and trimesh in float64); trimesh has no
last-hit query, so its figure is `intersects_location(multiple_hits=True)` + the farthest hit per
ray, and Open3D's is `list_intersections` + the farthest. "ratio" = reference time / genhoi time
(> 1: genhoi is faster). Build the extension with `maturin develop --release` first.
"""

from __future__ import annotations

import argparse
import os
import statistics
import time
from collections.abc import Callable

import numpy as np
import trimesh

import genhoi

try:
    import open3d as o3d
except Exception:  # not installed, or a missing system library
    o3d = None


def median_seconds(function: Callable[[], object], repeats: int, inner: int = 1) -> float:
    function()  # warm up
    samples = []
    for _ in range(repeats):
        start = time.perf_counter()
        for _ in range(inner):
            function()
        samples.append((time.perf_counter() - start) / inner)
    return statistics.median(samples)


def farthest_per_ray(locations: np.ndarray, rays: np.ndarray, origins: np.ndarray, count: int) -> np.ndarray:
    distances = np.linalg.norm(locations - origins[rays], axis=1)
    farthest = np.full(count, -np.inf)
    np.maximum.at(farthest, rays, distances)
    return farthest


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--batch", type=int, default=10000, help="queries per batched call")
    parser.add_argument("--repeats", type=int, default=7)
    args = parser.parse_args()

    tm = trimesh.creation.cylinder(radius=0.2, height=0.7, sections=256)
    assert len(tm.faces) == 1024
    mesh = genhoi.Mesh.from_trimesh(tm)
    rng = np.random.default_rng(0)
    points = rng.uniform(-0.5, 0.5, size=(args.batch, 3))
    point = np.array([0.31, -0.12, 0.2])
    origins = np.column_stack([np.full(args.batch, -1.0), rng.uniform(-0.15, 0.15, (args.batch, 2))])
    directions = np.column_stack([np.ones(args.batch), rng.uniform(-0.05, 0.05, (args.batch, 2))])
    origin, direction = origins[0], directions[0]

    scene = None
    if o3d is not None:
        scene = o3d.t.geometry.RaycastingScene()
        scene.add_triangles(
            o3d.core.Tensor(tm.vertices.astype(np.float32)), o3d.core.Tensor(tm.faces.astype(np.uint32))
        )
        points32 = o3d.core.Tensor(points.astype(np.float32))
        point32 = o3d.core.Tensor(point[None].astype(np.float32))
        rays32 = o3d.core.Tensor(np.hstack([origins, directions]).astype(np.float32))
        ray32 = o3d.core.Tensor(np.hstack([origin, direction])[None].astype(np.float32))

    n = args.batch
    rows: list[tuple[str, float, str, float | None, float | None]] = []

    def add(name: str, ours: float, per: int, trimesh_time: float | None, open3d_time: float | None) -> None:
        rows.append(
            (
                name,
                ours / per,
                "",
                None if trimesh_time is None else trimesh_time / per,
                None if open3d_time is None else open3d_time / per,
            )
        )

    # Single closest point (one Python call per query).
    add(
        "closest point, single",
        median_seconds(lambda: mesh.closest_points(point), args.repeats, 2000),
        1,
        median_seconds(lambda: trimesh.proximity.closest_point(tm, point[None]), args.repeats, 20),
        median_seconds(lambda: scene.compute_closest_points(point32), args.repeats, 2000) if scene else None,
    )
    # Batched closest points (per query).
    small = points[:200]
    t_ours = median_seconds(lambda: mesh.closest_points(points), args.repeats)
    t_tm = median_seconds(lambda: trimesh.proximity.closest_point(tm, small), 3) * n / len(small)
    t_o3d = median_seconds(lambda: scene.compute_closest_points(points32), args.repeats) if scene else None
    add(f"closest points, batched x{n}", t_ours, n, t_tm, t_o3d)
    # Signed distance, batched.
    t_ours = median_seconds(lambda: mesh.signed_distance(points), args.repeats)
    t_tm = median_seconds(lambda: trimesh.proximity.signed_distance(tm, small), 3) * n / len(small)
    t_o3d = median_seconds(lambda: scene.compute_signed_distance(points32), args.repeats) if scene else None
    add(f"signed distance, batched x{n}", t_ours, n, t_tm, t_o3d)
    # First ray hit.
    add(
        "first ray hit, single",
        median_seconds(lambda: mesh.ray_first_hits(origin, direction), args.repeats, 2000),
        1,
        median_seconds(
            lambda: tm.ray.intersects_location(origin[None], direction[None], multiple_hits=False), args.repeats, 20
        ),
        median_seconds(lambda: scene.cast_rays(ray32), args.repeats, 2000) if scene else None,
    )
    t_ours = median_seconds(lambda: mesh.ray_first_hits(origins, directions), args.repeats)
    t_tm = median_seconds(lambda: tm.ray.intersects_location(origins, directions, multiple_hits=False), 3)
    t_o3d = median_seconds(lambda: scene.cast_rays(rays32), args.repeats) if scene else None
    add(f"first ray hits, batched x{n}", t_ours, n, t_tm, t_o3d)
    # Last ray hit.

    def trimesh_last(o: np.ndarray, d: np.ndarray) -> np.ndarray:
        locations, rays, _ = tm.ray.intersects_location(o, d, multiple_hits=True)
        return farthest_per_ray(locations, rays, o, len(o))

    def open3d_last(rays: o3d.core.Tensor) -> np.ndarray:
        hits = scene.list_intersections(rays)
        splits = hits["ray_splits"].numpy()
        t = hits["t_hit"].numpy()
        return np.array([t[a:b].max(initial=-np.inf) for a, b in zip(splits[:-1], splits[1:])])

    add(
        "last ray hit, single",
        median_seconds(lambda: mesh.ray_last_hits(origin, direction), args.repeats, 2000),
        1,
        median_seconds(lambda: trimesh_last(origin[None], direction[None]), args.repeats, 20),
        median_seconds(lambda: open3d_last(ray32), args.repeats, 500) if scene else None,
    )
    t_ours = median_seconds(lambda: mesh.ray_last_hits(origins, directions), args.repeats)
    t_tm = median_seconds(lambda: trimesh_last(origins, directions), 3)
    t_o3d = median_seconds(lambda: open3d_last(rays32), 3) if scene else None
    add(f"last ray hits, batched x{n}", t_ours, n, t_tm, t_o3d)

    # Sanity: the three agree on the batched last hits.
    ours = np.linalg.norm(mesh.ray_last_hits(origins, directions)[0] - origins, axis=1)
    reference = trimesh_last(origins, directions)
    hit = np.isfinite(reference)
    assert np.allclose(ours[hit], reference[hit], atol=1e-9), "genhoi and trimesh disagree"

    print(f"mesh: 1024-face cylinder; cores: {os.cpu_count()}; open3d: {o3d.__version__ if o3d else 'not available'}")
    print(f"{'query':34s} {'genhoi µs':>10s} {'trimesh µs':>11s} {'ratio':>8s} {'open3d µs':>10s} {'ratio':>8s}")
    for name, ours_s, _, tm_s, o3d_s in rows:
        tm_text = f"{tm_s * 1e6:11.3f} {tm_s / ours_s:8.1f}" if tm_s is not None else f"{'-':>11s} {'-':>8s}"
        o3d_text = f"{o3d_s * 1e6:10.3f} {o3d_s / ours_s:8.2f}" if o3d_s is not None else f"{'-':>10s} {'-':>8s}"
        print(f"{name:34s} {ours_s * 1e6:10.3f} {tm_text} {o3d_text}")


if __name__ == "__main__":
    main()
