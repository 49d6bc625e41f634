"""Built-in demo scene (ground, boxes, a sphere, a table, a sun at 15:00), shadows, summary.

Run: ``python -m robust_skeleton.demo --out out`` (``make demo``). Writes ``out/demo.obj`` with
groups and materials ``lit`` and ``shadowed``, the plan ``out/demo_plan.svg``, and prints the summary.
"""

from __future__ import annotations

import argparse
import os

import numpy as np

from . import Scene, Sun, compute_shadows
from .export import write_obj, write_svg


def demo_sun(hour: float = 15.0) -> np.ndarray:
    """The demo's sun: Paris (48.85 N, 2.35 E), 21 June 2027, ``hour`` on the local clock
    (UTC+2); the direction the light travels (x east, y north, z up)."""
    import datetime as dt

    from .study import sun_direction

    tz = dt.timezone(dt.timedelta(hours=2))
    h, m = int(hour), int(round(60 * (hour - int(hour))))
    return sun_direction(dt.datetime(2027, 6, 21, h, m, tzinfo=tz), 48.85, 2.35)


def demo_scene() -> tuple[np.ndarray, list[list[int]]]:
    V: list = []
    F: list = []

    def add(verts, polys):
        b = len(V)
        V.extend(verts)
        F.extend([[b + i for i in p] for p in polys])

    def box(lo, hi):
        x0, y0, z0 = lo
        x1, y1, z1 = hi
        add([[x0, y0, z0], [x1, y0, z0], [x1, y1, z0], [x0, y1, z0], [x0, y0, z1], [x1, y0, z1],
             [x1, y1, z1], [x0, y1, z1]],
            [[0, 3, 2, 1], [4, 5, 6, 7], [0, 1, 5, 4], [1, 2, 6, 5], [2, 3, 7, 6], [3, 0, 4, 7]])

    n = 10
    xs = np.linspace(-6, 6, n + 1)
    add([[x, y, 0.0] for y in xs for x in xs],
        [[j * (n + 1) + i, j * (n + 1) + i + 1, (j + 1) * (n + 1) + i + 1, (j + 1) * (n + 1) + i]
         for j in range(n) for i in range(n)])
    box((-4, -3, 0), (-2.5, -1.5, 2.5))
    box((1, 2, 0), (2, 3, 1))
    # table: top and four legs touching floor and top
    box((-1.5, -1, 1.0), (1.5, 1, 1.1))
    for x in (-1.4, 1.3):
        for y in (-0.9, 0.8):
            box((x, y, 0), (x + 0.1, y + 0.1, 1.0))
    # a faceted sphere resting on the ground (sunk a little)
    t = (1 + 5**0.5) / 2
    ico = np.array([[-1, t, 0], [1, t, 0], [-1, -t, 0], [1, -t, 0], [0, -1, t], [0, 1, t], [0, -1, -t],
                    [0, 1, -t], [t, 0, -1], [t, 0, 1], [-t, 0, -1], [-t, 0, 1]], float)
    ico /= np.linalg.norm(ico, axis=1, keepdims=True)
    add((ico * 0.8 + [3.5, -2.5, 0.75]).tolist(),
        [[0, 11, 5], [0, 5, 1], [0, 1, 7], [0, 7, 10], [0, 10, 11], [1, 5, 9], [5, 11, 4], [11, 10, 2],
         [10, 7, 6], [7, 1, 8], [3, 9, 4], [3, 4, 2], [3, 2, 6], [3, 6, 8], [3, 8, 9], [4, 9, 5],
         [2, 4, 11], [6, 2, 10], [8, 6, 7], [9, 8, 1]])
    return np.array(V, float), F


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--out", default="out")
    ap.add_argument("--hour", type=float, default=15.0)
    a = ap.parse_args(argv)
    V, F = demo_scene()
    scene = Scene.from_polygons(V, F)
    d = demo_sun(a.hour)
    res = compute_shadows(scene, Sun(tuple(d)))
    os.makedirs(a.out, exist_ok=True)
    write_obj(os.path.join(a.out, "demo.obj"), res, title="Exact Shadows demo")
    plan_shadow = write_svg(os.path.join(a.out, "demo_plan.svg"), res)
    A = res.face_areas()
    ground = res.source_face < 100
    st = res.stats
    print(f"sun direction {np.round(d, 4).tolist()} (15:00, latitude 48.85, 21 June)")
    print(f"faces in {st['faces_in']}, faces out {st['faces_out']}, silhouette edges "
          f"{st['silhouette_edges']}, nodes {st['nodes']}, arcs {st['arcs']}")
    print(f"ground: {A[ground].sum():.3f} m2, in shadow {A[ground & ~res.lit].sum():.3f} m2 "
          f"({100 * A[ground & ~res.lit].sum() / A[ground].sum():.2f} %)")
    print(f"all faces lit {100 * A[res.lit].sum() / A.sum():.2f} %, {st['total_seconds']:.3f} s")
    print(f"plan: the shadowed faces projected on the ground cover {plan_shadow:.3f} m2")
    print(f"wrote {os.path.join(a.out, 'demo.obj')} and {os.path.join(a.out, 'demo_plan.svg')}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
