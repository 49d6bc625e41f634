"""Exact point-lamp shadows on degenerate scenes, checked against the independent oracle."""

from __future__ import annotations

import numpy as np
import pytest

from robust_skeleton import PointLight, Scene, compute_shadows

from .oracle import check_partition, check_shadows
from .scenes import Builder


def run(builder: Builder, pos, n_per_face=6, min_checked=20):
    V, F = builder.arrays()
    sc = Scene.from_polygons(V, F)
    res = compute_shadows(sc, PointLight(pos))
    probs = check_partition(sc, res)
    assert not probs, f"partition problems: {probs[:5]}"
    assert res.stats["fallback_faces"] == 0  # the core's own area check never needed its net
    assert res.stats["weight_errors"] == 0  # every interior point's weights reproduce its position
    n, bad, where = check_shadows(
        sc.vertices, sc.face_offsets, sc.corner_verts, res, ("point", pos), n_per_face=n_per_face
    )
    assert n >= min_checked, f"only {n} oracle points were unambiguous"
    wrong = sorted(set(where.tolist()))[:10]
    assert bad == 0, f"{bad} of {n} oracle points disagree, in output faces {wrong}"
    assert set(res.source_face.tolist()) == set(range(sc.n_faces))
    return sc, res


def scene_basic():
    b = Builder().grid(-4, -4, 4, 4, 4, 4)
    return b.box((-1, -1, 0.5), (1, 1, 1.5)).icosphere((2.5, 2.5, 1), 0.7, 1)


def test_lamp_above_box_shadow_area():
    b = Builder().quad([-5, -5, 0], [5, -5, 0], [5, 5, 0], [-5, 5, 0]).box((-1, -1, 1), (1, 1, 2))
    sc, res = run(b, (0.0, 0.0, 4.0))
    A = res.face_areas()
    g = res.source_face == 0
    # the top square (z=2) seen from height 4 projects to a square twice as large: 4x4
    assert A[g & ~res.lit].sum() == pytest.approx(16.0, rel=1e-9)


@pytest.mark.parametrize(
    "pos",
    [
        (0.3, 0.2, 4.0),
        (0.5, 0.3, 0.0),  # in the ground's plane
        (0.0, 0.0, 1.5),  # on the box's top face
        (-1.0, -1.0, 1.0),  # on a vertical edge of the box
        (1.0, 1.0, 1.5),  # on a vertex of the box
        (3.0, 0.0, 1.5),  # in the plane of the box top, on the supporting line of its edge
        (1.0 + 1e-3, 0.0, 1.0),  # 1 mm (about 9 eps) from a wall: grazing rays, strong perspective
    ],
)
def test_lamp_degenerate_positions(pos):
    run(scene_basic(), pos, n_per_face=5)


def test_lamp_inside_closed_object():
    b = scene_basic()
    sc, res = run(b, (0.0, 0.1, 1.0))
    # everything outside the closed box is in shadow; the box is lit from inside
    box = (res.source_face >= 16) & (res.source_face < 22)
    assert not res.lit[~box].any()
    assert res.lit[box].all() and not res.facing[box].any()


def test_room_with_windows_aligned_with_lamp():
    b = Builder()
    # floor and ceiling, walls with two window openings whose edges line up with the lamp
    b.quad([-3, -3, 0], [3, -3, 0], [3, 3, 0], [-3, 3, 0])
    b.quad([-3, -3, 3], [-3, 3, 3], [3, 3, 3], [3, -3, 3])
    # wall x=3 with a window y in [-1, 1], z in [1, 2] (made of 4 quads around the opening)
    b.add([[3, -3, 0], [3, 3, 0], [3, 3, 1], [3, -3, 1]], [[0, 1, 2, 3]])
    b.add([[3, -3, 2], [3, 3, 2], [3, 3, 3], [3, -3, 3]], [[0, 1, 2, 3]])
    b.add([[3, -3, 1], [3, -1, 1], [3, -1, 2], [3, -3, 2]], [[0, 1, 2, 3]])
    b.add([[3, 1, 1], [3, 3, 1], [3, 3, 2], [3, 1, 2]], [[0, 1, 2, 3]])
    b.add([[-3, -3, 0], [-3, -3, 3], [-3, 3, 3], [-3, 3, 0]], [[0, 1, 2, 3]])
    b.add([[-3, 3, 0], [-3, 3, 3], [3, 3, 3], [3, 3, 0]], [[0, 1, 2, 3]])
    b.add([[-3, -3, 0], [3, -3, 0], [3, -3, 3], [-3, -3, 3]], [[0, 1, 2, 3]])
    # outside: a ground and a wall that receive light through the window
    b.quad([3, -8, 0], [12, -8, 0], [12, 8, 0], [3, 8, 0])
    b.quad([9, -8, 0], [9, 8, 0], [9, 8, 6], [9, -8, 6])
    # lamp at the window's height line z=2 and on the line y=1 of its edge
    run(b, (0.0, 1.0, 2.0), n_per_face=5)


def test_lamp_soups_contacts_intersections_ngons():
    b = Builder().grid(-4, -4, 4, 4, 4, 4)
    b.box((-1, -1, 0), (1, 1, 1), soup=True).box((-0.5, -0.5, 1), (0.5, 0.5, 2))
    b.box((1.5, 1.5, -0.5), (2.5, 2.5, 1.0), flip=(1, 3))
    b.icosphere((-2.5, 2.5, 0.3), 0.7, 1)
    b.quad([2, -3, 1], [3, -3, 1], [3, -2, 1], [2, -2, 1])
    b.quad([2, -3, 1], [3, -3, 1], [3, -2, 1], [2, -2, 1])  # duplicate coplanar face
    ang = np.linspace(0, 2 * np.pi, 11)[:-1]
    r = np.where(np.arange(10) % 2 == 0, 1.0, 0.4)
    b.add([[-2 + r[i] * np.cos(a), -2 + r[i] * np.sin(a), 1.2] for i, a in enumerate(ang)], [list(range(10))])
    run(b, (0.4, -0.3, 3.5), n_per_face=4)
