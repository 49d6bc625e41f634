"""Exactness on real meshes (../shared/meshes): each mesh sunk a fifth of its height into a
ground grid, under a low sun (10 degrees), a high oblique sun and a lamp close above it, judged
by the tests' independent oracle (4 samples per output face plus 100 per unit area, on at most
8,000 output faces drawn at random). Prints one row per run (`make exactness`)."""

from __future__ import annotations

import os
import sys
import time

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))

from scenes import MESHES, _merge, ground, read_off  # noqa: E402  (bench/ is the script folder)

from robust_skeleton import PointLight, Scene, Sun, compute_shadows  # noqa: E402
from tests.oracle import check_partition, check_shadows  # noqa: E402

NAMES = ["fandisk", "knot1", "lion", "turbine", "blade", "dino", "cactus", "mannequin-devil", "bunny00"]


def scene(name):
    V, off, cv = read_off(os.path.join(MESHES, f"{name}.off"))
    lo, hi = V.min(0), V.max(0)
    s = 2.0 / (hi - lo).max()
    V = (V - (lo + hi) / 2) * s
    V[:, 2] -= V[:, 2].min() + 0.2 * (V[:, 2].max() - V[:, 2].min())
    return Scene(*_merge([ground(16, 2.5), (V, off, cv)]))


def lights(sc):
    el = np.radians(10.0)
    top = sc.vertices[:, 2].max()
    return [("sun 10 deg", Sun((np.cos(el) * 0.8, np.cos(el) * 0.6, -np.sin(el)))),
            ("sun oblique", Sun((0.4, 0.3, -1.0))),
            ("lamp 0.3 above", PointLight((0.2, -0.1, top + 0.3)))]


def main(names):
    print("| mesh | light | faces in | faces out | judged | wrong | wrong pieces area | partition | s |")
    print("|---|---|---|---|---|---|---|---|---|")
    for name in names:
        sc = scene(name)
        for label, light in lights(sc):
            t = time.perf_counter()
            res = compute_shadows(sc, light)
            dt = time.perf_counter() - t
            probs = check_partition(sc, res, n_pts=8)
            key = ("sun", light.direction) if isinstance(light, Sun) else ("point", light.position)
            n, bad, where = check_shadows(sc.vertices, sc.face_offsets, sc.corner_verts, res, key,
                                          n_per_face=4, per_area=100, max_faces=8000)
            A = res.face_areas()
            share = A[np.unique(where)].sum() / A.sum() if bad else 0.0
            print(f"| {name} | {label} | {sc.n_faces} | {res.n_faces} | {n} | {bad} | "
                  f"{100 * share:.4f} % | {'ok' if not probs else len(probs)} | {dt:.1f} |", flush=True)


if __name__ == "__main__":
    main(sys.argv[1:] or NAMES)
