"""One invariant per phase, so that removing or breaking a phase makes a test fail: merging
equal pieces, splitting pinched cycles, the vertex-graze rule, the nodes where edges end on a
silhouette (T's), and the triangulation of faces whose islands cannot be bridged. Flags are
still judged by the independent oracle."""

from __future__ import annotations

import numpy as np

from robust_skeleton import Scene, Sun, compute_shadows
from robust_skeleton.classify import shadow_rays
from robust_skeleton.raycast import Tracer

from .oracle import check_partition, check_shadows
from .scenes import Builder

DOWN = (0.0, 0.0, -1.0)


def _judge(b: Builder, direction, **kw):
    V, F = b.arrays()
    sc = Scene.from_polygons(V, F)
    res = compute_shadows(sc, Sun(direction), **kw)
    assert not check_partition(sc, res)
    n, bad, _ = check_shadows(sc.vertices, sc.face_offsets, sc.corner_verts, res, ("sun", direction),
                              n_per_face=8, per_area=10)
    assert n > 50 and bad == 0, (n, bad)
    return sc, res


def _plate(b: Builder, x0, y0, x1, y1, z):
    b.quad([x0, y0, z], [x1, y0, z], [x1, y1, z], [x0, y1, z])


def test_merge_unites_pieces_of_equal_state():
    """A box standing on the ground's edge: the contact outline is an i-edge, a boundary on the
    ground whatever the states beside it, so the arrangement gives the footprint and the cast
    shadow as two shadowed pieces; merging leaves one shadowed and one lit piece."""
    b = Builder()
    _plate(b, 0, 0, 4, 4, 0.0)  # the ground: one quad
    b.box((-1, 1, 0), (1, 2, 1))  # crosses the ground's edge x = 0
    sc, res = _judge(b, (1.0, 0.0, -1.0))
    on_ground = res.source_face == 0
    assert sorted(res.lit[on_ground].tolist()) == [False, True]
    A = res.face_areas()
    assert abs(A[on_ground & ~res.lit].sum() - 2.0) < 1e-9  # footprint [0,1]x[1,2], shadow [1,2]x[1,2]


def test_pinched_cycles_become_simple_polygons():
    """A diamond-shaped plate whose shadow touches the ground's edge at one point: the lit
    cycle passes that point twice. Every output polygon must be simple (no vertex twice)."""
    b = Builder()
    _plate(b, 0, 0, 4, 4, 0.0)
    b.add([[2, 0, 1], [3, 1, 1], [2, 2, 1], [1, 1, 1]], [[0, 1, 2, 3]])
    sc, res = _judge(b, DOWN)
    for i in range(res.n_faces):
        c = res.corner_verts[res.face_offsets[i]:res.face_offsets[i + 1]]
        assert len(np.unique(c)) == len(c), f"output face {i} repeats a vertex: {c.tolist()}"


def test_vertex_graze_is_decided_by_the_faces_around_it():
    """A shadow ray through a vertex is blocked where the faces around the vertex close around
    the ray: a flat fan of triangles and a cone, each pierced at its centre (the seed's rule,
    5.5.4; no single triangle is crossed in its interior). A ray that only touches a vertex (a
    convex corner on the silhouette) is within eps of being blocked, so either answer is right
    there and nothing is asserted."""
    b = Builder()
    # a flat fan of 6 triangles around (0, 0, 1)
    ang = np.linspace(0, 2 * np.pi, 7)[:-1]
    ring = [[np.cos(a), np.sin(a), 1.0] for a in ang]
    b.add([[0, 0, 1.0]] + ring, [[0, 1 + k, 1 + (k + 1) % 6] for k in range(6)])
    # a cone of 5 triangles with its apex at (4, 0, 1)
    ang5 = np.linspace(0, 2 * np.pi, 6)[:-1]
    b.add([[4, 0, 1.0]] + [[4 + np.cos(a), np.sin(a), 1.5] for a in ang5],
          [[0, 1 + k, 1 + (k + 1) % 5] for k in range(5)])
    _plate(b, -10, -10, 10, 10, -1.0)  # the receiver
    V, F = b.arrays()
    sc = Scene.from_polygons(V, F)
    eps = 1e-5 * sc.diagonal
    tracer = Tracer(sc, eps)
    recv = sc.n_faces - 1
    # straight up through the fan's centre and the cone's apex; a free ray beside them
    P = np.array([[0.0, 0.0, -0.5], [4.0, 0.0, -0.5], [2.0, 0.0, -0.5]])
    blocked, _ = shadow_rays(Sun(DOWN), eps, tracer, P, np.full(3, recv))
    assert blocked.tolist() == [True, True, False]


def test_edges_ending_on_a_silhouette_split_its_arcs():
    """Under a vertical sun, an upper plate's edge runs along the middle of a lower slab's
    silhouette edge, and the plate's side edges end on it (T's, seen from the light). Nodes at
    those ends split the lower edge into arcs; with one arc only, its middle would start in the
    upper plate's shadow and cast nothing, and the ground would lose the boundary on both sides
    of the plate."""
    b = Builder()
    b.grid(-2, -3, 6, 4, 4, 4)
    _plate(b, 0, 0, 4, 2, 2.0)  # the lower slab: its edge y = 0 is a silhouette
    _plate(b, 1, -1, 3, 0, 3.0)  # the upper plate: its edge y = 0 lies along the slab's, x 1..3
    sc, res = _judge(b, DOWN)
    A = res.face_areas()
    ground = res.source_face < 16
    assert abs(A[ground & ~res.lit].sum() - (4 * 2 + 2 * 1)) < 1e-9


def test_faces_whose_islands_cannot_be_bridged_are_triangulated(monkeypatch):
    """Faces whose islands the bridges could not connect are triangulated by manifold3d (outline,
    islands as holes). Bridging rarely fails, so here every split face is declared unbridged:
    the triangulation must still partition each face, and the flags still hold."""
    import robust_skeleton.pipeline as PL

    real = PL.split_faces

    def unbridged(arr, sf, q0, q1):
        graph, verts, cyc, _ = real(arr, sf, q0, q1)
        return graph, verts, cyc, np.unique(cyc.cyc_face)

    monkeypatch.setattr(PL, "split_faces", unbridged)
    b = Builder()
    _plate(b, 0, 0, 8, 8, 0.0)
    for i in range(3):
        for j in range(3):
            x, y = 1 + 2.5 * i, 1 + 2.5 * j
            _plate(b, x, y, x + 1, y + 1, 1.0 + 0.1 * (i + 3 * j))
    sc, res = _judge(b, DOWN)
    assert res.stats["triangulated_island_faces"] >= 1
    assert np.all(np.diff(res.face_offsets)[res.source_face == 0] == 3)  # the ground: triangles
    A = res.face_areas()
    assert abs(A[(res.source_face == 0) & ~res.lit].sum() - 9.0) < 1e-9
