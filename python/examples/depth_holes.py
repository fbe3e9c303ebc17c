"""A simple, honest estimator written in NumPy, plugged into the benchmark's perception slot.

Glass defeats the depth sensor: on a transparent object the ``l515`` depth mostly drops out or
reads the table behind it, while the opaque table around it reads clean. This estimator uses
only the observation (raw depth, intrinsics, the believed camera pose):

1. the table is the most common height among the depth's points (1 cm histogram);
2. on the table's part of the image, pixels without depth or above the table are candidate
   object pixels; a box filter keeps the dense patches (the glass), and connected
   components split them into objects;
3. each object stands upright on the table: the ray through its lowest pixel meets the
   table at its front edge, its pixel width at that depth gives its diameter, and the ray
   through its highest pixel gives its height; wider than tall is a bowl, a slender one a
   wine glass, the rest water cups.

    python python/examples/depth_holes.py --episodes 100 --jobs 2

runs pick-and-place with it and prints the rates next to TransNet's (same episodes).
"""

from __future__ import annotations

import argparse
from collections import deque

import numpy as np

import clearbench

CELL = 4  # px: the components are found on a 4× coarser grid


def box_mean(a: np.ndarray, r: int) -> np.ndarray:
    """Mean of ``a`` over (2r+1)² windows (edges padded)."""
    p = np.pad(a.astype(np.float64), r + 1, mode="edge")
    s = p.cumsum(0).cumsum(1)
    k = 2 * r + 1
    total = s[k:, k:] - s[:-k, k:] - s[k:, :-k] + s[:-k, :-k]
    return total[: a.shape[0], : a.shape[1]] / (k * k)


def components(grid: np.ndarray) -> list[list[tuple[int, int]]]:
    """4-connected components of the true cells of ``grid``."""
    seen = np.zeros_like(grid, dtype=bool)
    found = []
    for start in zip(*np.nonzero(grid)):
        if seen[start]:
            continue
        seen[start] = True
        queue, cells = deque([start]), []
        while queue:
            r, c = queue.popleft()
            cells.append((r, c))
            for dr, dc in ((1, 0), (-1, 0), (0, 1), (0, -1)):
                n = (r + dr, c + dc)
                if 0 <= n[0] < grid.shape[0] and 0 <= n[1] < grid.shape[1]:
                    if grid[n] and not seen[n]:
                        seen[n] = True
                        queue.append(n)
        found.append(cells)
    return found


def estimate(obs: dict) -> list[dict]:
    depth, k, world_from_camera = obs["depth"], obs["intrinsics"], obs["world_from_camera"]
    h, w = depth.shape
    fx, fy, cx, cy = k[0, 0], k[1, 1], k[0, 2], k[1, 2]
    v, u = np.mgrid[0:h, 0:w]
    rays = np.stack([(u - cx) / fx, (v - cy) / fy, np.ones_like(depth)], axis=-1)
    rotation, origin = world_from_camera[:3, :3], world_from_camera[:3, 3]
    world_rays = rays @ rotation.T  # [h, w, 3], camera z scaled to 1
    points = origin + world_rays * depth[..., None]
    valid = depth > 0
    z = points[..., 2][valid]
    if z.size < 100:
        return []
    hist, edges = np.histogram(z, bins=np.arange(z.min(), z.max() + 0.02, 0.01))
    peak = edges[np.argmax(hist)]
    near = np.abs(z - (peak + 0.005)) < 0.015
    table_z = float(np.median(z[near]))
    table = valid & (np.abs(points[..., 2] - table_z) < 0.012)
    # The table's extent in the image, row by row.
    rows = np.nonzero(table.any(axis=1))[0]
    on_table = np.zeros_like(table)
    for r in rows:
        cols = np.nonzero(table[r])[0]
        on_table[r, cols.min() : cols.max() + 1] = True
    above = valid & (points[..., 2] > table_z + 0.01) & (points[..., 2] < table_z + 0.4)
    candidate = on_table & (~valid | above)
    dense = box_mean(candidate, 4) > 0.45
    grid = dense[: h // CELL * CELL, : w // CELL * CELL].reshape(h // CELL, CELL, w // CELL, CELL)
    grid = grid.mean(axis=(1, 3)) > 0.5
    detections = []
    for cells in components(grid):
        if len(cells) < 12:
            continue
        mask = np.zeros((h, w), dtype=bool)
        for r, c in cells:
            mask[r * CELL : (r + 1) * CELL, c * CELL : (c + 1) * CELL] = True
        mask &= dense
        vs, us = np.nonzero(mask)
        if vs.size == 0:
            continue
        bottom, top = vs.max(), vs.min()
        u_mid = 0.5 * (us.min() + us.max())
        # The front of the base: the ray through the lowest pixel meets the table.
        ray = rotation @ np.array([(u_mid - cx) / fx, (bottom - cy) / fy, 1.0])
        if ray[2] >= -1e-6:
            continue
        front = origin + ray * (table_z - origin[2]) / ray[2]
        distance = np.linalg.norm(front - origin)
        diameter = (us.max() - us.min() + 1) * distance / fx
        # The axis stands a radius behind the front edge, away from the camera.
        away = front[:2] - origin[:2]
        away /= np.linalg.norm(away)
        axis_xy = front[:2] + away * diameter / 2
        # The top: where the ray through the highest pixel passes the axis.
        ray_top = rotation @ np.array([(u_mid - cx) / fx, (top - cy) / fy, 1.0])
        reach = np.linalg.norm(axis_xy - origin[:2]) / max(np.linalg.norm(ray_top[:2]), 1e-9)
        height = float(np.clip(origin[2] + ray_top[2] * reach - table_z, 0.03, 0.3))
        if diameter > 1.3 * height:
            category = "bowl"
        elif height > 1.6 * diameter:
            category = "wine_cup"
        else:
            category = "water_cup"
        detections.append(
            {
                "category": category,
                "score": 0.5,
                "mask": mask,
                "position": [float(axis_xy[0]), float(axis_xy[1]), table_z + height / 2],
                "quaternion": [0.0, 0.0, 0.0, 1.0],
                "size": [float(diameter), float(diameter), height],
            }
        )
    return detections


def rates(results: dict) -> str:
    rows = []
    for name, s in results["summary"].items():
        stage = s.get("place") or s.get("pour")
        pick = s["pick"]
        rows.append(
            f"{name}: pick {pick['successes']}/{pick['attempts']} ({100 * pick['rate']:.1f} %), "
            f"place {stage['successes']}/{stage['attempts']} ({100 * stage['rate']:.1f} %)"
        )
    return "; ".join(rows)


def main() -> None:
    parser = argparse.ArgumentParser(description="depth-holes estimator vs TransNet")
    parser.add_argument("--episodes", type=int, default=20)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--out", default="out/depth-holes")
    args = parser.parse_args()
    common = dict(episodes=args.episodes, seed=args.seed, jobs=args.jobs)
    mine = clearbench.bench("pick-place", estimate, out=f"{args.out}/depth-holes", **common)
    print("depth holes (NumPy):", rates(mine))
    transnet = clearbench.bench("pick-place", "transnet", out=f"{args.out}/transnet", **common)
    print("TransNet:", rates(transnet))


if __name__ == "__main__":
    main()
