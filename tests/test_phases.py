"""One invariant per phase, so that removing or breaking a phase makes a test fail: merging
equal pieces, splitting pinched cycles, the vertex-graze rule, the nodes where edges end on a
silhouette (T's), the triangulation of faces whose islands cannot be bridged, the region
neighbours and the sheet rule of the classifier's first pass. Flags are still judged by the
independent oracle."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from robust_skeleton import Scene, Sun, compute_shadows
from robust_skeleton.classify import shadow_rays
from robust_skeleton.raycast import Tracer

from .oracle import check_partition, check_shadows, t_junctions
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
    of the plate. (Exact T's are also crossings at u = 0 or 1; the rule that adds the end points
    of edges within eps of a silhouette is what test_resplit_real_meshes_with_a_lamp needs.)"""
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


def _regions_of(sc, light, segs, eps):
    """The split phase alone: the regions of every face cut by the given segments."""
    from robust_skeleton.arrangement import Arrangement
    from robust_skeleton.regions import regions_of, segments_2d, split_faces

    arr = Arrangement(sc, eps)
    sf, q0, q1 = segments_2d(sc, segs, eps)
    graph, verts, cyc, isl = split_faces(arr, sf, q0, q1)
    return regions_of(sc, cyc, verts, arr, isl), verts


def _neighbours(V, F, light, seg_list):
    from robust_skeleton.classify import region_neighbours
    from robust_skeleton.skeleton import Segments, edge_sides

    sc = Scene.from_polygons(np.asarray(V, float), F)
    eps = 1e-5 * sc.diagonal
    f = np.array([s[0] for s in seg_list], dtype=np.int64)
    p0 = np.array([s[1] for s in seg_list], float).reshape(-1, 3)
    p1 = np.array([s[2] for s in seg_list], float).reshape(-1, 3)
    segs = Segments(f, p0, p1)
    regions, verts = _regions_of(sc, light, segs, eps)
    a, b = region_neighbours(sc, eps, edge_sides(sc, light, eps), segs, regions, verts)
    cen = np.array([_region_points(sc, regions, verts, r).mean(0) for r in range(len(regions.face))])
    return sorted((tuple(np.round(cen[i], 3)), tuple(np.round(cen[j], 3))) for i, j in zip(a, b, strict=True))


def _region_points(sc, regions, verts, r):
    from robust_skeleton.arrangement import Arrangement, pt_xy_of

    vid = regions.vids[regions.offsets[r]:regions.offsets[r + 1]]
    f = regions.face[r]
    xy = pt_xy_of(verts, sc, np.full(len(vid), f), vid, Arrangement(sc, 1.0).c2d)
    o, ax, ay = sc.face_frame
    return o[f] + ax[f] * xy[:, :1] + ay[f] * xy[:, 1:]


def test_region_neighbours_meet_across_smooth_edges_only():
    """The pairs the classifier cross-checks: regions sharing a stretch of an edge where the
    surface goes on as seen from the light. Two welded quads: one pair; a segment lying along
    their common edge, or a fold (the second quad turned back over the first, a silhouette):
    none; a segment across both quads: the two halves on each side pair up, never across."""
    sun = Sun((0.3, 0.2, -1.0))
    V = [[0, 0, 0], [1, 0, 0], [2, 0, 0], [0, 1, 0], [1, 1, 0], [2, 1, 0]]
    F = [[0, 1, 4, 3], [1, 2, 5, 4]]
    assert len(_neighbours(V, F, sun, [])) == 1
    assert _neighbours(V, F, sun, [(0, [1, 0, 0], [1, 1, 0])]) == []
    folded = [[0, 0, 0], [1, 0, 0], [0.2, 0, 0.1], [0, 1, 0], [1, 1, 0], [0.2, 1, 0.1]]
    assert _neighbours(folded, F, sun, []) == []
    cut = [(0, [0, 0.5, 0], [1, 0.5, 0]), (1, [1, 0.5, 0], [2, 0.5, 0])]
    pairs = _neighbours(V, F, sun, cut)
    assert len(pairs) == 2
    for p, q in pairs:
        assert (p[1] < 0.5) == (q[1] < 0.5), (p, q)


def test_a_ray_through_a_shared_edge_of_a_sheet_is_blocked():
    """Rays from the ground through the common edge of two triangles: blocked when the two lie
    on opposite sides of the edge seen along the ray (every nearby line meets one of them),
    without the blocker fan; not blocked at a fold seen edge-on-side (both on one side)."""
    V = np.array([[-1, 0, 1], [1, 0, 1], [0, 1, 1], [0, -1, 1],  # flat sheet, edge along x
                  [4, 0, 1], [6, 0, 1], [5, 1, 1], [5, 0.5, 1.5],  # fold: both above y = 0
                  [-10, -10, 0], [10, -10, 0], [10, 10, 0], [-10, 10, 0]], float)
    F = [[0, 1, 2], [1, 0, 3], [4, 5, 6], [5, 4, 7], [8, 9, 10, 11]]
    sc = Scene.from_polygons(V, F)
    eps = 1e-5 * sc.diagonal
    tracer = Tracer(sc, eps)
    P = np.array([[0.3, 0.0, 0.0], [5.3, 0.0, 0.0]])
    D = np.tile([0.0, 0.0, 1.0], (2, 1))
    ign = np.full(2, 4)
    tr = tracer.trace(P, D, eps, np.inf, ignore=ign)
    assert (tr.solid_face < 0).all()  # Embree's hits are grazes of the edge, not full stabs
    assert tracer.sheet_blocked(P, D, tr, eps, np.inf, ignore=ign).tolist() == [True, False]


def test_faces_with_islands_are_built_again_alone(monkeypatch):
    """The arrangement is built a second time for the faces holding islands only (with their
    bridges), keeping the splits that their neighbours put on their shared edges: the same
    split as building every face again, and no T-junction on the shared edge."""
    from robust_skeleton.arrangement import Arrangement
    from robust_skeleton.tolerances import Tolerances

    b = Builder().grid(0, 0, 8, 2, 4, 1)  # four welded quads; the first holds the island
    _plate(b, 0.5, 0.5, 1.5, 1.5, 1.0)  # its shadow: an island in the first quad
    _plate(b, 1.7, 0.2, 2.5, 0.4, 2.0)  # a shadow across the edge x = 2 to the second quad
    built = []
    real = Arrangement.build_graph

    def counting(self, seg_face, *a, **kw):
        built.append(np.unique(seg_face))
        return real(self, seg_face, *a, **kw)

    monkeypatch.setattr(Arrangement, "build_graph", counting)
    sc, res = _judge(b, DOWN)
    assert [f.tolist() for f in built] == [[0, 1], [0]]
    assert not t_junctions(sc.vertices, sc.face_offsets, sc.corner_verts, res)
    built.clear()
    monkeypatch.setattr(Tolerances, "rebuild_rounds", 0)  # every face built again
    _, full = _judge(b, DOWN)
    assert [f.tolist() for f in built] == [[0, 1], [0, 1]]
    lit = np.bincount(res.source_face, res.face_areas() * res.lit, minlength=sc.n_faces)
    lit_full = np.bincount(full.source_face, full.face_areas() * full.lit, minlength=sc.n_faces)
    assert np.allclose(lit, lit_full, rtol=0, atol=1e-12)
    assert np.isclose(lit[0], 4 - 1 - 0.3 * 0.2)
    assert res.n_faces == full.n_faces and len(res.vertices) == len(full.vertices)


def test_a_bridge_that_splits_a_shared_edge_builds_that_neighbour_alone(monkeypatch):
    """When a bridge ends on an edge shared with a neighbour, at a point where the first build
    put no split, the neighbour is built again alone with that split kept (not with the face
    of the island again): no T-junction on the edge, and the same lit areas as building every
    face again."""
    from robust_skeleton import regions as R
    from robust_skeleton.arrangement import Arrangement
    from robust_skeleton.tolerances import Tolerances

    b = Builder().grid(0, 0, 8, 2, 4, 1)
    _plate(b, 0.5, 0.5, 1.5, 1.5, 1.0)  # an island in the first quad
    _plate(b, 1.7, 0.2, 2.5, 0.4, 2.0)  # a shadow across the edge x = 2 to the second quad
    real_bridges = R._bridges

    def to_the_shared_edge(arr, cyc, verts, bad):
        bf, b0, b1 = real_bridges(arr, cyc, verts, bad)
        sc = arr.scene
        c = sc.face_offsets[0] + np.arange(sc.face_sizes[0])
        on_x2 = c[np.isclose(sc.vertices[sc.corner_verts[c], 0], 2.0)]
        b1 = b1.copy()
        b1[np.argmax(b0[:, 0])] = arr.c2d[on_x2].mean(0)  # the right bridge ends at (2, 1)
        return bf, b0, b1

    monkeypatch.setattr(R, "_bridges", to_the_shared_edge)
    built = []
    real = Arrangement.build_graph

    def counting(self, seg_face, *a, **kw):
        built.append(np.unique(seg_face).tolist())
        return real(self, seg_face, *a, **kw)

    monkeypatch.setattr(Arrangement, "build_graph", counting)
    sc, res = _judge(b, DOWN)
    assert built == [[0, 1], [0], [1]]
    assert not t_junctions(sc.vertices, sc.face_offsets, sc.corner_verts, res)
    on_edge = np.isclose(res.vertices[:, 0], 2.0) & np.isclose(res.vertices[:, 1], 1.0)
    assert on_edge.sum() == 1  # the bridge's end, one vertex of both quads
    used = np.unique(res.corner_verts[np.isin(res.source_face, [0, 1]).repeat(np.diff(res.face_offsets))])
    assert np.flatnonzero(on_edge)[0] in used
    built.clear()
    monkeypatch.setattr(Tolerances, "rebuild_rounds", 0)  # every face built again
    _, full = _judge(b, DOWN)
    lit = np.bincount(res.source_face, res.face_areas() * res.lit, minlength=sc.n_faces)
    lit_full = np.bincount(full.source_face, full.face_areas() * full.lit, minlength=sc.n_faces)
    assert np.allclose(lit, lit_full, rtol=0, atol=1e-12)


def test_splits_that_must_stay_are_never_merged():
    """A face built again keeps every split that its neighbours hold on their shared edge: two
    such splits 1.5 eps apart stay two vertices when a segment of the face ends between them
    (within eps of both: the chain would merge them); else the neighbour keeps a vertex that
    the face lost (a crack). A segment ending within eps of the edge's start joins the start."""
    from robust_skeleton.arrangement import Arrangement

    b = Builder().grid(0, 0, 4, 2, 2, 1)  # two welded quads, sharing the edge x = 2
    V, F = b.arrays()
    sc = Scene.from_polygons(V, F)
    eps = 1e-3
    E = sc.edges
    x = sc.vertices[:, 0]
    e = int(np.flatnonzero(np.isclose(x[E[:, 0]], 2) & np.isclose(x[E[:, 1]], 2))[0])
    P0, P1 = sc.vertices[E[e, 0]], sc.vertices[E[e, 1]]
    L = float(np.linalg.norm(P1 - P0))
    fixed = np.array([1.5 * eps / L, 0.5, 0.5 + 1.5 * eps / L])
    o, ax, ay = sc.face_frame

    def xy(P):
        return np.array([(P - o[0]) @ ax[0], (P - o[0]) @ ay[0]])

    inner = xy(np.array([1.0, 1.0, 0.0]))
    ends = [xy(P0 + (P1 - P0) * t) for t in (0.75 * eps / L, 0.5 + 0.75 * eps / L)]
    arr = Arrangement(sc, eps)
    _, verts = arr.build_graph(np.zeros(2, np.int64), np.array([inner, inner]), np.array(ends),
                               edge_splits=(np.full(3, e), fixed))
    on_e = np.sort(verts.split_t[verts.split_edge == e])
    assert on_e.tolist() == fixed.tolist()


def _crossing_pairs(A, B, u, v):
    """Pairs of 2-D edges (A[i], B[i]) that cross properly (no shared vertex id; brute force)."""
    def orient(a, b, c):
        return (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0])

    out = []
    for i in range(len(A)):
        for j in range(i + 1, len(A)):
            if len({u[i], v[i], u[j], v[j]}) == 4 and (
                    orient(A[i], B[i], A[j]) * orient(A[i], B[i], B[j]) < 0
                    and orient(A[j], B[j], A[i]) * orient(A[j], B[j], B[i]) < 0):
                out.append((i, j))
    return out


def test_sub_edges_bent_by_merging_are_split_where_they_cross():
    """Near-parallel lines 0.9 eps apart cross a line that ends just beside them: merging chains
    their five crossings into that end, 4.5 eps along the line, so the farthest one's sub-edge
    bends to it and passes across a nearer one's, between its vertices (the 20 x 20 city's day,
    14:30: a piece on both sides of the shadow line). No two sub-edges of the split cross."""
    from robust_skeleton.arrangement import Arrangement, pt_xy_of

    sc = Scene.from_polygons(np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]], float), [[0, 1, 2, 3]])
    eps = 1e-3
    o, ax, ay = sc.face_frame

    def xy(x, y):
        d = np.array([x, y, 0.0]) - o[0]
        return np.array([d @ ax[0], d @ ay[0]])

    segs = [((1, 0.5), (0.5, 0.5)), ((0.5, 0.5), (0.5, 0))]
    for k in (1, 2, 4):  # full height
        segs.append(((0.5 + 0.9 * eps * k, 0), (0.5 + 0.9 * eps * k, 1)))
    for k, y in ((3, 0.45), (5, 0.3)):  # two segments each, meeting at y
        x = 0.5 + 0.9 * eps * k
        segs += [((x, 0), (x, y)), ((x, y), (x, 1))]
    arr = Arrangement(sc, eps)
    graph, verts = arr.build_graph(np.zeros(len(segs), np.int64), np.array([xy(*a) for a, _ in segs]),
                                   np.array([xy(*b) for _, b in segs]))
    A = pt_xy_of(verts, sc, graph.face, graph.u, arr.c2d)
    B = pt_xy_of(verts, sc, graph.face, graph.v, arr.c2d)
    assert _crossing_pairs(A, B, graph.u, graph.v) == []
    cyc = arr.cycles(graph, verts)
    assert np.isclose(cyc.cyc_area[cyc.cyc_area > 0].sum(), 1.0)


def test_blocker_fan_grid_finds_every_nearby_triangle():
    """The grids of the blocker fan (one per triangle size class) return exactly the triangles
    whose boxes come within r of each query point, as a brute-force comparison of all boxes does,
    for tiny triangles on a huge one and triangles of every size between."""
    from robust_skeleton.raycast import _TriangleGrid

    rng = np.random.default_rng(7)
    size = np.r_[np.full(300, 1e-3), np.geomspace(1e-3, 5.0, 60), [40.0]]
    c = rng.uniform(-2, 2, (len(size), 3))
    tv = c[:, None, :] + rng.normal(size=(len(size), 3, 3)) * size[:, None, None]
    ids = np.arange(len(tv))
    grid = _TriangleGrid(tv, ids, 1e-4)
    assert len(grid.levels) >= 3
    P = np.r_[c[:50] + rng.normal(size=(50, 3)) * 2e-3, rng.uniform(-3, 3, (50, 3))]
    r = 1e-2
    q, t = grid.near(P, r)
    lo, hi = tv.min(1), tv.max(1)
    inside = np.all((P[:, None] >= lo[None] - r) & (P[:, None] <= hi[None] + r), axis=2)
    qq, tt = np.nonzero(inside)
    assert len(qq) > 100
    got = sorted(zip(q.tolist(), t.tolist(), strict=True))
    assert got == sorted(zip(qq.tolist(), tt.tolist(), strict=True))


def test_a_prefetched_triangle_grid_is_the_grid_built_on_first_use(monkeypatch):
    """Tracer.prefetch_grid builds the blocker fan's grid in a thread of its own; a query made
    meanwhile waits for it and gets that grid, equal to one built on first use, and built once
    (a second prefetch, or one after the grid exists, starts nothing)."""
    import threading

    from robust_skeleton.raycast import _TriangleGrid

    rng = np.random.default_rng(3)
    V = rng.uniform(-1, 1, (3000, 3))
    sc = Scene(V, np.arange(0, 3001, 3), np.arange(3000))
    eps = 1e-4
    tracer = Tracer(sc, eps)
    built = []
    orig = _TriangleGrid.__init__

    def counting_init(self, *a):
        built.append(threading.current_thread().name)
        orig(self, *a)

    monkeypatch.setattr(_TriangleGrid, "__init__", counting_init)
    tracer.prefetch_grid()
    tracer.prefetch_grid()
    g = tracer.grid
    tracer.prefetch_grid()
    assert tracer.grid is g
    monkeypatch.undo()
    assert len(built) == 1
    ref = _TriangleGrid(tracer.tri_v, tracer.tri_ids, eps)
    assert len(g.levels) == len(ref.levels)
    for a, b in zip(g.levels, ref.levels, strict=True):
        for x, y in zip(a, b, strict=True):
            assert np.array_equal(x, y)


def test_a_free_ray_near_its_regions_outline_is_probed():
    """A first-pass ray that Embree sees hit nothing but that passes within eps of a plate's edge
    (from a sliver under that edge) is not clear: its start lies within eps of its region's
    outline, seen along the ray, so it is probed and goes to the full vote. A ray from a wide
    face in the open stays clear and free; one under the plate, blocked."""
    from robust_skeleton.arrangement import Arrangement
    from robust_skeleton.classify import _clear_rays
    from robust_skeleton.skeleton import Segments

    eps = 1e-4
    w = 0.6 * eps
    V = np.array([[0, 0, 0], [w, 0, 0], [w, 1, 0], [0, 1, 0],  # sliver, under the plate's edge
                  [0.5, 0, 0], [1, 0, 0], [1, 1, 0], [0.5, 1, 0],  # in the open
                  [-1, 0, 0], [-0.5, 0, 0], [-0.5, 1, 0], [-1, 1, 0],  # under the plate
                  [-2, -1, 1], [-0.2 * eps, -1, 1], [-0.2 * eps, 2, 1], [-2, 2, 1]], float)
    F = [[0, 1, 2, 3], [4, 5, 6, 7], [8, 9, 10, 11], [12, 13, 14, 15]]
    sc = Scene.from_polygons(V, F)
    sun = Sun(DOWN)
    tracer = Tracer(sc, eps)
    z = np.zeros(0, dtype=np.int64)
    regions, verts = _regions_of(sc, sun, Segments(z, np.zeros((0, 3)), np.zeros((0, 3))), eps)
    only = regions.face < 3
    state = _clear_rays(sc, sun, eps, tracer, regions, verts, Arrangement(sc, eps), only, 0)
    by_face = dict(zip(regions.face.tolist(), state.tolist(), strict=True))
    assert by_face[0] == -1 and by_face[1] == 1 and by_face[2] == 0
    # Embree alone reports nothing along the sliver's ray
    P = np.array([[0.5 * w, 0.5, 0.0]])
    tr = tracer.trace(P, np.array([[0.0, 0.0, 1.0]]), eps, np.inf, ignore=np.array([0]))
    assert tr.solid_face[0] < 0 and len(tr.graze_ray) == 0


def _split_input(sc: Scene, sun: Sun):
    """The skeleton's boundary segments of a scene under a sun in their faces' frames, as the
    split takes them: (eps, face, start, end)."""
    from robust_skeleton.intersections import compute_ielements
    from robust_skeleton.pipeline import _Timer, default_eps
    from robust_skeleton.regions import segments_2d
    from robust_skeleton.skeleton import build_skeleton, edge_sides

    eps = default_eps(sc)
    tracer = Tracer(sc, eps)
    iel = compute_ielements(sc, eps, tracer.tri_ids)
    _, segs = build_skeleton(sc, sun, eps, tracer, iel, _Timer(), edge_sides(sc, sun, eps))
    return (eps, *segments_2d(sc, segs, eps))


def test_cycles_traced_in_chunks_equal_one_pass():
    """Faces' cycles are traced in chunks of faces to bound memory: the half-edges, cycles, areas
    and their order must be those of a single pass over all faces (later phases index them)."""
    from robust_skeleton.arrangement import Arrangement, Graph

    b = Builder()
    for i in range(4):  # a ground of 4 x 2 tiles
        for j in range(2):
            _plate(b, 4 * i, 4 * j, 4 * i + 4, 4 * j + 4, 0.0)
    for i in range(3):
        for j in range(2):
            x, y = 1 + 4.5 * i, 1 + 3.5 * j
            _plate(b, x, y, x + 2, y + 2, 1.0 + 0.1 * (i + 3 * j))
    V, F = b.arrays()
    sc = Scene.from_polygons(V, F)
    eps, *split_input = _split_input(sc, Sun((0.3, 0.2, -1.0)))
    arr = Arrangement(sc, eps)
    graph, verts = arr.build_graph(*split_input)
    # edges in any order (a spliced graph is not sorted by face)
    p = np.random.default_rng(3).permutation(len(graph.face))
    graph = Graph(graph.face[p], graph.u[p], graph.v[p], graph.constraint[p])
    one = arr.cycles(graph, verts, max_edges=10**9)
    assert len(np.unique(graph.face)) >= 6 and len(one.cyc_area) > 12
    # a single pass lists the cycles by their leading half-edge u -> v (u < v), in edge order
    lead = one.cyc_start
    assert np.all(one.he_u[lead] < one.he_v[lead]) and np.all(np.diff(one.he_edge[lead]) > 0)
    nxt = np.arange(len(one.he_u)) + 1
    nxt[np.r_[one.cyc_start[1:], len(one.he_u)] - 1] = one.cyc_start
    assert np.array_equal(one.he_v, one.he_u[nxt])  # each cycle closes, half-edge after half-edge
    for max_edges in (1, 5, 17):
        cut = arr.cycles(graph, verts, max_edges=max_edges)
        for k in one.__dataclass_fields__:
            assert np.array_equal(getattr(one, k), getattr(cut, k)), (max_edges, k)


def _bumpy_ground(b: Builder, n: int = 24):
    """A welded triangle grid over [-3, 3]^2 with gentle bumps (every face lit at more than
    the cells' angle, so that they join cells)."""
    i0 = len(b.V)
    b.grid(-3, -3, 3, 3, n, n, tri=True)
    for k in range(i0, len(b.V)):
        x, y, _ = b.V[k]
        b.V[k][2] = 0.15 * np.sin(1.3 * x) * np.cos(0.9 * y)


def test_cells_of_smooth_faces_are_decided_by_a_few_rays():
    """A bumpy welded ground under a box on posts: the pieces joined across smooth edges with no
    boundary form cells (the lit ground around the shadow, the shadow itself), each decided by
    a few of its pieces' rays. Every piece still agrees with the oracle, and most were decided
    by their cell."""
    b = Builder()
    _bumpy_ground(b)
    b.box((-1.0, -0.8, 0.9), (0.7, 0.9, 1.3))
    for x, y in ((-0.9, -0.7), (0.6, -0.7), (-0.9, 0.8), (0.6, 0.8)):
        b.box((x - 0.05, y - 0.05, -0.3), (x + 0.05, y + 0.05, 0.95))
    sc, res = _judge(b, (0.35, 0.25, -1.0))
    assert res.stats["cell_regions"] > 0.8 * 2 * 24 * 24, res.stats  # of the ground's 1,152 faces


def test_a_cell_whose_rays_disagree_is_not_flooded():
    """Cells are only a way to cast fewer rays: when a cell's rays disagree (a boundary missing
    inside it) every region keeps its own rays. A flat grid half under a plate, its faces
    chained into one cell on purpose: every face gets its true state and none is decided by
    the cell; the lit faces alone chained: all decided by their cell."""
    from robust_skeleton.arrangement import Arrangement
    from robust_skeleton.classify import classify
    from robust_skeleton.skeleton import Segments

    b = Builder()
    b.grid(-2, -2, 2, 2, 16, 16)
    _plate(b, -3, -3, 0, 3, 1.0)  # its edge lies on the grid line x = 0
    V, F = b.arrays()
    sc = Scene.from_polygons(V, F)
    eps = 1e-5 * sc.diagonal
    sun = Sun(DOWN)
    z = np.zeros(0, dtype=np.int64)
    regions, verts = _regions_of(sc, sun, Segments(z, np.zeros((0, 3)), np.zeros((0, 3))), eps)
    ground = np.flatnonzero(regions.face < 256)
    truth = sc.face_centroid[regions.face[ground], 0] > 0
    arr, tracer = Arrangement(sc, eps), Tracer(sc, eps)
    chain = (ground[:-1], ground[1:])
    lit, n_fast, n_cell = classify(sc, sun, eps, tracer, regions, verts, arr, chain)
    assert (lit[ground] == truth).all() and n_cell == 0
    lit_g = ground[truth]
    lit, n_fast, n_cell = classify(sc, sun, eps, tracer, regions, verts, arr, (lit_g[:-1], lit_g[1:]))
    assert (lit[ground] == truth).all() and n_cell == len(lit_g)


@pytest.mark.parametrize("collide", [False, True])
def test_equal_rows_group_like_numpy_unique(collide, monkeypatch):
    """grouping.first_of_equal_rows (the dedup of boundary segments) groups rows as np.unique
    with axis=0 does, groups in first-seen order; signed zeros are one value. ``collide``: every
    row gets one hash, so the collision fallback runs."""
    from robust_skeleton import grouping
    from robust_skeleton.grouping import first_of_equal_rows

    if collide:
        monkeypatch.setattr(grouping, "_row_hash", lambda X: np.zeros(len(X), np.uint64))
    rng = np.random.default_rng(7)
    for _ in range(50):
        X = rng.integers(-2, 3, (int(rng.integers(1, 200)), 7)).astype(float)
        X[X == 0] = np.where(rng.random(int((X == 0).sum())) < 0.5, 0.0, -0.0)
        first, inv = first_of_equal_rows(X)
        _, f2, inv2 = np.unique(X, axis=0, return_index=True, return_inverse=True)
        order = np.argsort(f2)
        rank = np.empty_like(order)
        rank[order] = np.arange(len(order))
        assert (first == f2[order]).all()
        assert (inv == rank[inv2.reshape(-1)]).all()
        assert (X[first][inv] == X).all()


def test_row_norm_is_numpy_norm_bit_for_bit():
    """grouping.row_norm (used by every phase) gives exactly np.linalg.norm's float64 values, so
    that swapping it in changes no decision: 2, 3 and 4 components, any magnitude, rows of a
    3-D array, strided views, keepdims, and the fallbacks (integers, long rows)."""
    from robust_skeleton.grouping import row_norm

    rng = np.random.default_rng(11)
    for k in (1, 2, 3, 4):
        X = rng.normal(size=(20_000, k)) * 10.0 ** rng.uniform(-12, 12, (20_000, 1))
        assert np.array_equal(row_norm(X), np.linalg.norm(X, axis=1))
        assert np.array_equal(row_norm(X[::3]), np.linalg.norm(X[::3], axis=1))
        assert np.array_equal(row_norm(X, keepdims=True), np.linalg.norm(X, axis=1, keepdims=True))
    Y = rng.normal(size=(500, 3, 3))
    assert np.array_equal(row_norm(Y), np.linalg.norm(Y, axis=2))
    ints = np.arange(12).reshape(4, 3)
    assert np.array_equal(row_norm(ints), np.linalg.norm(ints, axis=1))
    Z = rng.normal(size=(100, 9))
    assert np.array_equal(row_norm(Z), np.linalg.norm(Z, axis=1))
    assert row_norm(np.zeros((0, 3))).shape == (0,)


def test_short_axis_reductions_are_numpy_bit_for_bit():
    """grouping.row_max/row_min/row_all/row_any/row_count/col_min/col_max give numpy's reductions
    (they replace them in every phase's hot loops): floats with NaN, signed zeros and infinities,
    integers, 1 to 7 columns, strided views, and empty arrays (the same shape, or the same error)."""
    from robust_skeleton import grouping as G

    rng = np.random.default_rng(12)
    for k in (1, 2, 3, 7):
        X = rng.normal(size=(5_000, k)) * 10.0 ** rng.uniform(-12, 12, (5_000, 1))
        X[rng.random(X.shape) < 0.01] = np.nan
        X[rng.random(X.shape) < 0.01] = np.inf
        X[rng.random(X.shape) < 0.01] = -0.0
        for A in (X, X[::3], X.T.copy().T, np.floor(X[np.isfinite(X).all(1)] * 10).astype(np.int64)):
            assert np.array_equal(G.row_max(A), A.max(axis=1), equal_nan=True)
            assert np.array_equal(G.row_min(A), A.min(axis=1), equal_nan=True)
            assert np.array_equal(G.col_max(A), A.max(axis=0), equal_nan=True)
            assert np.array_equal(G.col_min(A), A.min(axis=0), equal_nan=True)
            assert G.col_min(A).dtype == A.min(axis=0).dtype
            m = A > 0
            assert np.array_equal(G.row_all(m), m.all(axis=1))
            assert np.array_equal(G.row_any(m), m.any(axis=1))
            assert np.array_equal(G.row_count(m), m.sum(axis=1)) and G.row_count(m).dtype == np.int64
    assert G.row_max(np.zeros((0, 2))).shape == (0,)
    assert G.row_all(np.zeros((0, 3), bool)).shape == (0,)
    assert G.row_all(np.zeros((4, 0), bool)).all() and not G.row_any(np.zeros((4, 0), bool)).any()
    with pytest.raises(ValueError):
        G.col_min(np.zeros((0, 2)))


def test_row_cross_is_numpy_cross_bit_for_bit():
    """grouping.row_cross gives exactly np.cross's float64 values: rows, broadcast rows against one
    vector, 3-D arrays of rows, strided views."""
    from robust_skeleton.grouping import row_cross

    rng = np.random.default_rng(12)
    A = rng.normal(size=(20_000, 3)) * 10.0 ** rng.uniform(-12, 12, (20_000, 1))
    B = rng.normal(size=(20_000, 3)) * 10.0 ** rng.uniform(-12, 12, (20_000, 1))
    assert np.array_equal(row_cross(A, B), np.cross(A, B))
    assert np.array_equal(row_cross(A[::3], B[1::3]), np.cross(A[::3], B[1::3]))
    d = np.array([0.4, 0.3, -1.0])
    assert np.array_equal(row_cross(A, d), np.cross(A, d))
    assert np.array_equal(row_cross(d, B), np.cross(d, B))
    T, S = rng.normal(size=(300, 3, 3)), rng.normal(size=(300, 3, 3))
    assert np.array_equal(row_cross(T, S), np.cross(T, S))


def test_unique_rows_is_numpy_unique():
    """grouping.unique_rows (welding, merge_equal's rows of flags) gives np.unique(axis=0)'s
    rows and inverse exactly: integers with repeats, flags, one column, no rows."""
    from robust_skeleton.grouping import unique_rows

    rng = np.random.default_rng(5)
    cases = [rng.integers(-3, 3, (int(rng.integers(1, 300)), int(rng.integers(1, 5)))) for _ in range(40)]
    cases += [rng.random((200, 17)) < 0.3, np.zeros((0, 3), np.int64), np.ones((5, 1), bool)]
    for X in cases:
        u, inv = unique_rows(X)
        u2, inv2 = np.unique(X, axis=0, return_inverse=True)
        assert np.array_equal(u, u2) and np.array_equal(inv, inv2.reshape(-1))


def test_argsort_stable_is_numpys_stable_argsort():
    """grouping.argsort_stable (the hot integer sorts: corners by welded edge, grid cells, the
    output's edges) gives np.argsort(kind="stable")'s order exactly: random keys with many ties
    (the unique-key path), keys in order, nearly in order (the stable path), negative, unsigned
    and 32-bit keys, a range too wide to pack with the positions, one and two keys, floats."""
    from robust_skeleton.grouping import argsort_stable

    rng = np.random.default_rng(13)
    nearly = np.sort(rng.integers(0, 1000, 20_000))
    nearly[[5, 9_000]] = nearly[[9_000, 5]]
    cases = [rng.integers(0, 50, 20_000), rng.integers(-7, 7, 5_000), np.sort(rng.integers(0, 9, 5_000)),
             nearly, rng.integers(0, 2**40, 10_000).astype(np.uint64),
             rng.integers(0, 300, 4_000).astype(np.int32),
             rng.integers(-2**62, 2**62, 3_000), np.array([3, 1]), np.array([5]), np.zeros(0, np.int64),
             rng.random(1_000)]
    for k in cases:
        o = argsort_stable(k)
        assert np.array_equal(o, np.argsort(k, kind="stable")), k[:4]


def test_unique_pairs_are_numpy_uniques_rows():
    """grouping.unique_pairs (a sort of packed keys: none when in order, a stable one when
    nearly, the default one otherwise) gives np.unique's rows, for pairs in random order, in
    order with repeats (as the grids' candidates come), nearly in order (a few swapped), and one
    pair."""
    from robust_skeleton import grouping as G

    rng = np.random.default_rng(11)
    near = np.sort(rng.integers(0, 300, (2, 5000)), axis=1)
    sw = rng.choice(4000, 10, replace=False)  # 10 swaps 900 apart: 1-20 keys out of order
    near[:, sw], near[:, sw + 900] = near[:, sw + 900].copy(), near[:, sw].copy()
    cases = [rng.integers(0, 50, (2, 4000)), rng.integers(0, 5000, (2, 4000)),
             np.sort(rng.integers(0, 300, (2, 5000)), axis=1), near, np.array([[7], [3]])]
    for i, j in cases:
        a, b = G.unique_pairs(i, j)
        ref = np.unique(np.c_[i, j], axis=0)
        assert a.dtype == np.int64 and np.array_equal(np.c_[a, b], ref)


@settings(max_examples=300, deadline=None)
@given(st.data())
def test_lexsort2_is_numpys_lexsort(data):
    """grouping.lexsort2 (the float-keyed sorts of nodes, buckets, runs and cycles) gives
    np.lexsort((minor, major))'s order exactly: minor keys with ties, values a few ulps apart
    (which its one float key cannot tell apart), signed zeros, one value; major keys dense,
    sparse beyond 2**31 and 2**53, bools; non-finite minors (np.lexsort itself)."""
    from robust_skeleton.grouping import lexsort2

    n = data.draw(st.integers(0, 300))
    base = data.draw(st.sampled_from([0.0, 1.0, -3.5, 1e8, 1e-300]))
    kind = data.draw(st.sampled_from(["ties", "ulps", "spread", "zeros", "inf"]))
    rng = np.random.default_rng(data.draw(st.integers(0, 2**32 - 1)))
    if kind == "ties":
        minor = base + rng.integers(0, 4, n).astype(float)
    elif kind == "ulps":
        # spread values, half of them one or two ulps off another: distinct floats, one key
        minor = base + rng.normal(size=n) * 1e3
        k = rng.random(n) < 0.5
        minor[k] = np.nextafter(np.nextafter(minor[rng.integers(0, n, n)][k], np.inf), np.inf)
        j = k & (rng.random(n) < 0.5)
        minor[j] = np.nextafter(minor[j], -np.inf)
    elif kind == "spread":
        minor = base + rng.normal(size=n) * 10.0 ** rng.uniform(-12, 6)
    elif kind == "zeros":
        minor = np.where(rng.random(n) < 0.5, 0.0, -0.0)
    else:
        minor = rng.choice([0.0, 1.0, np.inf, -np.inf, np.nan], n)
    span = data.draw(st.sampled_from([0, 1, 3, 1000, 2**40, 2**62]))
    if span == 0:  # far apart and adjacent at once: one float cannot hold 2**60 + 1
        major = rng.choice(np.array([-5, 0, 2**60, 2**60 + 1, 2**60 + 2], np.int64), n)
    else:
        major = rng.integers(-span, span, n, dtype=np.int64) if span > 1 else rng.random(n) < 0.5
    assert np.array_equal(lexsort2(minor, major), np.lexsort((minor, major)))


def _concave_faces(n: int, seed: int):
    """n concave faces (L, U with collinear runs, keyhole, zero-width and 1e-5 slits, star), in
    both windings, turned, scaled from 1e-3 to 1e3 and moved, on planes of several heights."""
    shapes = [
        [(0, 0), (2, 0), (2, 1), (1, 1), (1, 2), (0, 2)],
        [(0, 0), (1, 0), (2, 0), (3, 0), (3, 2), (2, 2), (2, 1), (1, 1), (1, 2), (0, 2)],
        [(0, 0), (3, 0), (3, 3), (0, 3), (0, 1.5), (1, 1.5), (1, 2), (2, 2), (2, 1), (1, 1),
         (1, 1.5), (0, 1.5)],
        [(0, 0), (3, 0), (3, 3), (0, 3), (0, 1.5), (1.5, 1.5), (0, 1.5)],
        [(0, 0), (3, 0), (3, 3), (0, 3), (0, 1.5 + 1e-5), (1.5, 1.5), (0, 1.5)],
        [(np.cos(a) * r, np.sin(a) * r)
         for a, r in zip(np.linspace(0, 2 * np.pi, 16, endpoint=False), [1.0, 0.4] * 8, strict=True)],
    ]
    rng = np.random.default_rng(seed)
    V, F = [], []
    for i in range(n):
        pts = np.array(shapes[i % len(shapes)], float)
        if rng.random() < 0.5:
            pts = pts[::-1]
        th = rng.uniform(0, 2 * np.pi)
        R = np.array([[np.cos(th), -np.sin(th)], [np.sin(th), np.cos(th)]])
        pts = pts @ R.T * rng.uniform(1e-3, 1e3) + rng.uniform(-1e3, 1e3, 2)
        z = rng.uniform(-5, 5)
        F.append(list(range(len(V), len(V) + len(pts))))
        V += [(x, y, z) for x, y in pts]
    off = np.cumsum([0] + [len(f) for f in F])
    return Scene(np.array(V), off, np.concatenate(F))


def _check_triangles(sc):
    """Each face's triangles use its own corners, cover its area, turn as it does, and flag each
    of its edges exactly once, as a side of a triangle with area."""
    t, f, real = sc.triangles
    off = sc.face_offsets
    assert ((t >= off[f][:, None]) & (t < off[f + 1][:, None])).all()
    P = sc.corner_2d()
    a, b, c = P[t[:, 0]], P[t[:, 1]], P[t[:, 2]]
    ta = 0.5 * ((b - a)[:, 0] * (c - a)[:, 1] - (b - a)[:, 1] * (c - a)[:, 0])
    nxt = np.r_[np.arange(1, len(P)), 0]
    nxt[off[1:] - 1] = off[:-1]
    fa = 0.5 * np.bincount(sc.corner_face, weights=P[:, 0] * P[nxt, 1] - P[nxt, 0] * P[:, 1])
    assert np.allclose(np.bincount(f, weights=ta, minlength=sc.n_faces), fa, rtol=1e-12, atol=0)
    assert (ta * fa[f] >= 0).all()
    e = np.concatenate([t[:, [0, 1]][real[:, 0]], t[:, [1, 2]][real[:, 1]], t[:, [2, 0]][real[:, 2]]])
    assert np.array_equal(np.sort(e[:, 0]), np.arange(len(P)))  # each corner starts one face edge
    assert (nxt[e[:, 0]] == e[:, 1]).all()
    # and each edge with length is a side of a triangle with area (so are both sides of a slit)
    ar = np.concatenate([ta[real[:, 0]], ta[real[:, 1]], ta[real[:, 2]]])
    long_ = np.linalg.norm(P[e[:, 1]] - P[e[:, 0]], axis=1) > 0
    assert (np.abs(ar[long_]) > 0).all()


def test_concave_faces_are_triangulated_in_batches(monkeypatch):
    """Scene.triangles ear-clips concave faces many to a manifold3d call (each outline in a cell of
    its own): 3,000 faces of six concave shapes (keyholes and slits among them), both windings,
    sizes 1e-3 to 1e3, in several batches, each slit's two sides on triangles with area; and
    when a batch returns a triangle that mixes two faces' corners, those faces are triangulated
    alone."""
    import manifold3d

    from robust_skeleton import scene as S

    sc = _concave_faces(3000, 3)
    assert not sc.face_convex.any()
    _check_triangles(sc)

    real = manifold3d.triangulate

    def mixing(polys, *a):
        t = np.asarray(real(polys, *a))
        if len(polys) > 1:  # a triangle across the first two outlines
            t = np.r_[t, [[0, 1, len(polys[0])]]]
        return t

    monkeypatch.setattr(manifold3d, "triangulate", mixing)
    monkeypatch.setattr(S, "TRIANGULATE_BATCH", 100)
    _check_triangles(_concave_faces(250, 4))


def test_top_ranks_in_rows_are_the_lexsorts_ranks():
    """grouping.top_ranks_in_rows (sample_points' longest edges) gives the ranks of
    np.lexsort((-values, row)) below k, k for the rest: ties (equal lengths of a box's edges) by
    position, rows shorter than k."""
    from robust_skeleton.grouping import offsets_from_sizes, top_ranks_in_rows

    rng = np.random.default_rng(7)
    for _ in range(200):
        n = rng.integers(1, 9, int(rng.integers(1, 60)))
        off = offsets_from_sizes(n)
        v = rng.integers(0, 4, int(off[-1])) * rng.choice([1.0, 0.25])
        row = np.repeat(np.arange(len(n)), n)
        o = np.lexsort((-v, row))
        rank = np.empty(len(o), np.int64)
        rank[o] = np.arange(len(o)) - np.repeat(off[:-1], n)
        for k in (1, 2, 3, 4):
            assert np.array_equal(top_ranks_in_rows(v, off, k), np.minimum(rank, k))


def test_edges_along_light_rays_are_found_without_asking_every_edge(monkeypatch):
    """silhouette_edges leaves an edge out when its line set with the light is not 1-D (it runs
    along a light ray, or ends on a lamp). Only edges within 1e-3 rad of the light's rays through
    them are asked (predicates.variety_dimension, an SVD per edge); asking every silhouette edge
    gives the same silhouettes: boxes under suns and lamps, among them a sun 5e-4 rad off the
    vertical (the boxes' vertical edges are asked, and kept) and lamps on an edge's line and on
    a vertex."""
    from robust_skeleton import PointLight
    from robust_skeleton import predicates as PR
    from robust_skeleton.pipeline import default_eps
    from robust_skeleton.skeleton import edge_sides, silhouette_edges

    b = Builder()
    b.box((0, 0, 0), (1, 1, 1))
    b.box((2, 0.2, 0), (2.5, 0.8, 0.7))
    sc = Scene.from_polygons(*b.arrays())
    eps = default_eps(sc)
    V, E = sc.vertices, sc.edges
    lights = [Sun((0.4, 0.3, -1.0)), Sun((5e-4, 0, -1.0)), Sun((1.0, 0.2, -0.1)), PointLight((0.3, 0.4, 3.0)),
              PointLight(tuple(V[E[0, 0]] + 2 * (V[E[0, 1]] - V[E[0, 0]]))), PointLight(tuple(V[E[0, 0]]))]
    real = PR.variety_dimension
    asked = []

    def counting(eqs, rtol=1e-9):
        asked.append(len(eqs))
        return real(eqs, rtol)

    monkeypatch.setattr(PR, "variety_dimension", counting)
    for light in lights:
        n0 = len(asked)
        fast = silhouette_edges(sc, light, eps)[0]
        rep, pos, neg = edge_sides(sc, light, eps)
        reps = rep[np.flatnonzero(((pos > 0) ^ (neg > 0)) & (rep >= 0))]
        Pn = (V - sc.center) / sc.diagonal
        lg = light.generator_equations_normalized(sc.center, sc.diagonal)
        eqs = np.concatenate([np.broadcast_to(lg, (len(reps),) + lg.shape),
                              PR.edge_equations(Pn[E[reps, 0]], Pn[E[reps, 1]])[:, None, :]], axis=1)
        assert np.array_equal(fast, reps[real(eqs) == 1]), light
        if light == lights[1]:
            assert sum(asked[n0:]) == 8 and len(fast) == len(reps)  # the 8 vertical edges, kept


def test_unique_small_is_numpy_unique():
    """grouping.unique_small (the tracer's vertex list, the blocker fan's rays) gives np.unique's
    values and inverse for small non-negative integers: repeats, gaps, one value, none."""
    from robust_skeleton.grouping import unique_small

    rng = np.random.default_rng(6)
    cases = [rng.integers(0, int(rng.integers(1, 60)), int(rng.integers(0, 300))) for _ in range(40)]
    cases += [np.zeros(0, np.int64), np.full(7, 4)]
    for x in cases:
        n = int(x.max()) + 1 + int(rng.integers(0, 5)) if x.size else 3
        u, inv = unique_small(x, n)
        u2, inv2 = np.unique(x, return_inverse=True)
        assert np.array_equal(u, u2) and np.array_equal(inv, inv2.reshape(-1))


def test_grid_pairs_are_every_overlapping_box_pair():
    """The intersections' broad phase (a sweep along x in each grid cell, pairs kept in their
    overlap's home cell) yields every pair of triangles whose eps-grown boxes overlap, once:
    brute force over all pairs, on triangles snapped to a coarse lattice so that boxes touch
    exactly, share bounds and start in the same cells; with the grid swept in one slab or in
    several along x (one per thread on large scenes)."""
    from robust_skeleton.intersections import _grid_pairs

    rng = np.random.default_rng(3)
    for trial in range(6):
        n = 400
        base = np.round(rng.uniform(0, 6, (n, 1, 3)) * 4) / 4
        tv = base + np.round(rng.uniform(0, 1.0, (n, 3, 3)) * 4) / 4 * (0.2 + trial * 0.3)
        ids = np.arange(n)
        eps = 0.0 if trial % 2 else 1e-3
        lo, hi = tv.min(1) - eps, tv.max(1) + eps
        ov = np.all((lo[:, None] <= hi[None]) & (lo[None] <= hi[:, None]), axis=2)
        i, j = np.nonzero(np.triu(ov, 1))
        for slabs in (1, 2, 3, 7):  # the grid cut into slabs along x, swept one by one
            a, b = _grid_pairs(tv, ids, eps, slabs=slabs)
            assert np.array_equal(a, i) and np.array_equal(b, j), (trial, slabs)


def test_chart_grid_near_the_silhouettes_finds_the_same_crossing_candidates():
    """The skeleton's chart grid rasterises only the edges whose box meets a cell that the
    silhouette edges touch (a summed-area table of those cells): the candidates the silhouette
    edges get are those of the grid of every edge, seen from a sun and from a lamp (six cube
    charts), with edges snapped to a lattice so that boxes end exactly on cell bounds, and with
    the coarser table of a wide scene."""
    from robust_skeleton import PointLight
    from robust_skeleton.skeleton import _ChartGrid

    rng = np.random.default_rng(5)
    for trial in range(6):
        n = 3000
        wide = 300.0 if trial >= 4 else 6.0
        p0 = np.round(rng.uniform(0, wide, (n, 3)) * 4) / 4
        p1 = p0 + np.round(rng.uniform(-1, 1, (n, 3)) * 4) / 4 * (0.05 + trial * 0.1)
        p0[:, 2] *= 0.2
        p1[:, 2] *= 0.2
        q = rng.choice(n, 60, replace=False)
        light = Sun((0.3, 0.2, -1.0)) if trial % 2 == 0 else PointLight((3.0, 2.5, 4.0))
        eps = 1e-3
        full = _ChartGrid(light, p0, p1, eps)
        near = _ChartGrid(light, p0, p1, eps, near=(p0[q], p1[q]))
        assert len(near.kg) < len(full.kg), trial  # it rasterises fewer edges ...
        a, b = full.candidates(p0[q], p1[q])
        c, d = near.candidates(p0[q], p1[q])
        assert np.array_equal(a, c) and np.array_equal(b, d), trial  # ... with the same answers


def test_near_edge_lines_keeps_every_point_project_to_edge_finds_within_eps():
    """The skeleton asks project_to_edge only of the points that the sun's cheap test keeps (G's
    distance to the wedge plane of AB): every point whose light line passes within eps of line
    AB is kept, including points placed at eps from it to within rounding, on edges in a wide
    scene far from the origin and on edges seen almost end-on."""
    rng = np.random.default_rng(11)
    sun = Sun((0.3, -0.2, -1.0))
    d = sun.d
    eps = 1e-3
    for off, scale in ((0.0, 1.0), (5e3, 40.0)):
        n = 20000
        A = off + rng.uniform(-1, 1, (n, 3)) * scale
        B = A + rng.normal(size=(n, 3)) * scale * 0.1
        B[:50] = A[:50] + d * 0.3 + rng.normal(size=(50, 3)) * 1e-7  # almost end-on
        wedge = sun.wedge_normals(A, B)
        nrm = wedge / np.linalg.norm(wedge, axis=1, keepdims=True)
        # G on a line at distance r from line AB: a point of AB, moved along the wedge normal and
        # along the light
        r = eps * rng.choice([0.5, 1 - 1e-9, 1.0, 1 + 1e-9, 3.0], n)
        G = A + (B - A) * rng.uniform(-0.2, 1.2, (n, 1)) + nrm * r[:, None]
        G += d * rng.uniform(-9, 9, (n, 1)) * scale
        keep = sun.near_edge_lines(G, A, B, wedge, eps)
        _, dist = sun.project_to_edge(G, A, B)
        assert keep[dist <= eps].all()
        far = r > 2 * eps
        far[:50] = False
        assert not keep[far].any()  # ... and it does drop the far ones


def test_lamp_near_edge_lines_keeps_every_point_project_to_edge_finds_within_eps():
    """The lamp's prefilter of the T-junction nodes (G within eps |G - lamp| / (r - eps) of the
    wedge plane of AB, r the lamp's distance to line AB) keeps every point whose line through
    the lamp passes within eps of line AB: points placed at eps from it to within rounding, on
    both sides of the lamp, in a scene far from the origin, on edges passing close to the lamp;
    and it drops most of the points whose line passes far from AB."""
    from robust_skeleton import PointLight

    rng = np.random.default_rng(12)
    eps = 1e-3
    for off, scale in ((0.0, 1.0), (5e3, 40.0)):
        lamp = PointLight(tuple(off + rng.uniform(-1, 1, 3) * scale))
        L = lamp.p
        n = 20000
        A = off + rng.uniform(-1, 1, (n, 3)) * scale
        B = A + rng.normal(size=(n, 3)) * scale * 0.1
        A[:50] = L + rng.normal(size=(50, 3)) * eps  # edges passing within a few eps of the lamp
        B[:50] = A[:50] + rng.normal(size=(50, 3)) * scale * 0.1
        wedge = lamp.wedge_normals(A, B)
        nrm = wedge / np.linalg.norm(wedge, axis=1, keepdims=True)
        # G on the lamp's line through a point of AB moved by r along the wedge normal
        r = eps * rng.choice([0.5, 1 - 1e-9, 1.0, 1 + 1e-9, 3.0, 30.0], n)
        P = A + (B - A) * rng.uniform(-0.2, 1.2, (n, 1)) + nrm * r[:, None]
        G = L + (P - L) * rng.choice([-3.0, -0.5, 0.3, 1.0, 4.0], (n, 1))
        keep = lamp.near_edge_lines(G, A, B, wedge, eps)
        _, dist = lamp.project_to_edge(G, A, B)
        assert (dist <= eps).sum() > 1000
        assert keep[dist <= eps].all()
        far = dist > 3 * eps
        assert keep[far].mean() < 0.5  # ... and it does drop most of the far ones


def test_threads_give_the_same_result(monkeypatch):
    """Work split across threads (a study's steps, the full vote's chunks, Embree batches) gives
    bit for bit the result of one thread: a 3-sun study of a small city, both ways."""
    import datetime as dt

    from robust_skeleton import study_times, sun_direction, sun_study

    from .scenes import city_block

    V, F = city_block(5, 5)
    times, hours = study_times(dt.date(2027, 3, 21), dt.time(9), dt.time(15), 180, 0.0)
    suns = [Sun(tuple(sun_direction(t, 51.5, -0.13))) for t in times]
    out = []
    for k in ("1", "2"):
        monkeypatch.setenv("EXACT_SHADOWS_THREADS", k)
        st = sun_study(Scene.from_polygons(V, F), suns, hours)
        out.append((st.vertices, st.face_offsets, st.corner_verts, st.lit, st.source_face))
    for x, y in zip(*out, strict=True):
        assert np.array_equal(x, y)


def test_work_split_in_parts_gives_the_same_result(monkeypatch):
    """Work split into parts of faces, segments, rays or events when it is large (joining
    collinear segments, dropping repeated ones, the spill across receivers' edges, the faces at
    graze points, traced rays) gives bit for bit the result of one part: a small city under a
    sun and a lamp, with parts of a few items, 3 threads."""
    from robust_skeleton import PointLight, raycast, skeleton

    from .scenes import city_block

    V, F = city_block(5, 5)
    for light in (Sun((0.4, 0.3, -1.0)), PointLight((2.0, 3.0, 6.0))):
        out = []
        for small in (False, True):
            if small:
                monkeypatch.setenv("EXACT_SHADOWS_THREADS", "3")
                monkeypatch.setattr(skeleton, "FACE_PART", 20)
                monkeypatch.setattr(raycast, "FACES_AT_PART", 20)
                monkeypatch.setattr(raycast, "TRACE_PART", 20)
            res = compute_shadows(Scene.from_polygons(V, F), light)
            out.append((res.vertices, res.face_offsets, res.corner_verts, res.lit, res.source_face))
        monkeypatch.undo()
        for x, y in zip(*out, strict=True):
            assert np.array_equal(x, y)


def test_importing_the_core_stops_numpys_huge_page_advice():
    """In a plain Python process on Linux, importing the core turns numpy's madvise of huge
    pages off (page faults in its arrays stalled on memory compaction), unless
    NUMPY_MADVISE_HUGEPAGE says otherwise: fresh processes, each way."""
    import os
    import subprocess
    import sys

    if not sys.platform.startswith("linux"):
        pytest.skip("Linux only")
    code = ("import robust_skeleton\n"
            "try:\n    from numpy._core import multiarray\n"
            "except ImportError:\n    from numpy.core import multiarray\n"
            "print(multiarray._set_madvise_hugepage(True))")
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    env = {k: v for k, v in os.environ.items() if k != "NUMPY_MADVISE_HUGEPAGE"}
    out = []
    for extra in ({}, {"NUMPY_MADVISE_HUGEPAGE": "1"}):
        r = subprocess.run([sys.executable, "-c", code], cwd=root, env={**env, **extra},
                           capture_output=True, text=True, check=True)
        out.append(r.stdout.strip())
    assert out == ["False", "True"]


def test_parallel_map_keeps_order_and_stops_on_error(monkeypatch):
    """_util.parallel_map returns the parts' results in order (also for nested calls, which run
    serially) and re-raises a part's error, such as a cancel, with the parts not yet started
    left unstarted."""
    import threading
    import time

    from robust_skeleton import _util as U

    monkeypatch.setenv("EXACT_SHADOWS_THREADS", "2")
    assert U.parallel_map(lambda i: U.parallel_map(lambda j: 10 * i + j, range(3)), range(4)) == \
        [[0, 1, 2], [10, 11, 12], [20, 21, 22], [30, 31, 32]]
    started = []
    lock = threading.Lock()

    def part(i):
        with lock:
            started.append(i)
        if i == 0:
            raise ValueError("part 0")
        time.sleep(0.05)
        return i

    with pytest.raises(ValueError, match="part 0"):
        U.parallel_map(part, range(40))
    time.sleep(0.2)
    assert len(started) < 40


def test_parts_beside_run_on_their_thread_and_the_callers(monkeypatch):
    """_util.parts_beside: the results in order, the parts shared between its thread and the
    caller that asks for them (each part once), a part's error re-raised, and with one thread
    every part run by the caller when it asks."""
    import threading
    import time

    from robust_skeleton import _util as U

    monkeypatch.setenv("EXACT_SHADOWS_THREADS", "2")
    ran = []
    begun = threading.Event()

    def part(i):
        ran.append((i, threading.current_thread().name))
        if threading.current_thread().name == "exact-shadows-beside":
            begun.set()
        time.sleep(0.02)
        return i * i

    finish = U.parts_beside(part, range(12))
    assert begun.wait(10)  # the caller's own work meanwhile
    assert finish() == [i * i for i in range(12)]
    assert sorted(i for i, _ in ran) == list(range(12))
    names = {n for _, n in ran}
    assert "exact-shadows-beside" in names and threading.current_thread().name in names

    def bad(i):
        if i == 3:
            raise ValueError("part 3")
        return i

    with pytest.raises(ValueError, match="part 3"):
        U.parts_beside(bad, range(8))()
    monkeypatch.setenv("EXACT_SHADOWS_THREADS", "1")
    ran.clear()
    finish = U.parts_beside(part, range(3))
    assert ran == []  # nothing runs before it is asked for
    assert finish() == [0, 1, 4]
    assert {n for _, n in ran} == {threading.current_thread().name}


def test_the_edge_on_regions_vote_beside_the_rest_with_the_same_flags(monkeypatch):
    """classify's full vote of the regions seen edge-on runs beside the neighbour pairs and the
    clear rays: a block of houses under a sun running along x (every wall facing y seen
    edge-on) gives bit for bit the result of one thread, and the vote did run beside."""
    import threading

    from robust_skeleton import classify as C

    from .scenes import city_block

    V, F = city_block(4, 4)
    light = Sun((1.0, 0.0, -0.8))
    seen = []
    orig = C.classify_regions

    def spy(*a, **k):
        seen.append(threading.current_thread().name)
        return orig(*a, **k)

    monkeypatch.setattr(C, "classify_regions", spy)
    out = []
    for k in ("1", "2"):
        monkeypatch.setenv("EXACT_SHADOWS_THREADS", k)
        res = compute_shadows(Scene.from_polygons(V, F), light)
        out.append((res.vertices, res.face_offsets, res.corner_verts, res.lit, res.source_face))
    for x, y in zip(*out, strict=True):
        assert np.array_equal(x, y)
    assert "exact-shadows-beside" in seen


@pytest.mark.parametrize("steps", [0, 1, 5, 64, 65, 130])
def test_boundary_edges_are_the_edges_whose_faces_differ(steps):
    """boundary_edges against a dictionary of every edge's faces: an edge is a boundary where
    two of its faces differ in a flag (one flag per face, or a row of flags per face; with many
    steps, rows drawn from a few patterns, some with one flag changed past the 64th step, where
    the flags' packed words meet)."""
    from robust_skeleton.assemble import boundary_edges

    rng = np.random.default_rng(7 + steps)
    n_verts = 40
    sizes = rng.integers(3, 7, 300)
    offs = np.r_[0, np.cumsum(sizes)]
    cv = np.concatenate([rng.choice(n_verts, k, replace=False) for k in sizes])
    lit = rng.random((300, steps) if steps else 300) < 0.5
    if steps > 5:
        lit = (rng.random((3, steps)) < 0.5)[rng.integers(0, 3, 300)]
        flip = rng.random(300) < 0.2
        col = rng.integers(min(63, steps - 1), steps, 300)
        lit[flip, col[flip]] ^= True
    faces = {}
    for f in range(300):
        ring = cv[offs[f]:offs[f + 1]]
        for a, b in zip(ring, np.roll(ring, -1), strict=True):
            faces.setdefault((min(a, b), max(a, b)), []).append(f)
    want = sorted(e for e, fs in faces.items()
                  if any(not np.array_equal(lit[fs[0]], lit[g]) for g in fs[1:]))
    got = boundary_edges(offs, cv, n_verts, lit)
    assert sorted(map(tuple, got.tolist())) == want
    assert len(want) > 10


@pytest.mark.parametrize("reach", [3.5, 1e3, 1e5])
def test_constraints_far_past_their_face_split_it_as_their_parts_near_it(reach):
    """A shadow on a receiver seen at a grazing angle runs far past its face (the split clips
    it): the split's grid sees only the part near the face. Lines extended ``reach`` times
    their length past both ends must split two faces (an L-shaped concave one and a square
    beside it) into the same sub-edges as the lines extended 3 times their length (out of
    the faces' boxes: every line crosses its face from side to side)."""
    from robust_skeleton.arrangement import Arrangement, pt_xy_of

    V = np.array([[0, 0, 0], [2, 0, 0], [2, 1, 0], [1, 1, 0], [1, 2, 0], [0, 2, 0],
                  [3, 0, 0], [3, 1, 0]], float)
    sc = Scene.from_polygons(V, [[0, 1, 2, 3, 4, 5], [1, 6, 7, 2]])
    eps = 1e-4
    arr = Arrangement(sc, eps)
    o, ax, ay = sc.face_frame

    def to2d(f, P):
        d = np.asarray(P, float) - o[f]
        return np.array([d @ ax[f], d @ ay[f]])

    lines = [(0, (0.1, 0.3), (1.9, 0.6)), (0, (0.2, 1.8), (0.7, 0.1)), (0, (0.05, 0.9), (1.5, 0.95)),
             (0, (0.3, 1.9), (0.9, 1.2)), (1, (2.2, 0.1), (2.9, 0.9)), (1, (2.1, 0.8), (2.8, 0.2))]

    def edges(k):
        sf, q0, q1 = [], [], []
        for f, a, b in lines:
            a, b = to2d(f, (*a, 0)), to2d(f, (*b, 0))
            d = b - a
            sf.append(f)
            q0.append(a - k * d)
            q1.append(b + k * d)
        graph, verts = arr.build_graph(np.array(sf), np.array(q0), np.array(q1))
        xu = pt_xy_of(verts, sc, graph.face, graph.u, arr.c2d)
        xv = pt_xy_of(verts, sc, graph.face, graph.v, arr.c2d)
        ends = np.sort(np.round(np.stack([xu, xv], axis=1), 8).view([("x", float), ("y", float)]), axis=1)
        return sorted(zip(graph.face.tolist(), graph.constraint.tolist(), ends.tolist(), strict=True))

    want, got = edges(3.0), edges(reach)
    assert got == want
    assert sum(c for _, c, _ in want) >= 14  # the lines cross each other inside the faces


def test_clip_segments_2d_keeps_the_part_in_the_box():
    """Liang-Barsky against dense samples of each segment: the clipped part lies on the segment
    and in its box, and holds every sample inside the box; empty boxes and segments parallel to
    an axis included."""
    from robust_skeleton._util import clip_segments_2d

    rng = np.random.default_rng(11)
    n = 400
    p0 = rng.uniform(-2, 2, (n, 2))
    p1 = rng.uniform(-2, 2, (n, 2))
    p1[:40, 0] = p0[:40, 0]  # vertical
    p1[40:80, 1] = p0[40:80, 1]  # horizontal
    lo = rng.uniform(-1, 0, (n, 2))
    hi = lo + rng.uniform(0, 1.5, (n, 2))
    hi[80:90] = lo[80:90] - 0.1  # empty boxes: reversed, and a face with no points (inf, -inf)
    lo[90:100], hi[90:100] = np.inf, -np.inf
    a, b, alive = clip_segments_2d(p0, p1, lo, hi)
    t = np.linspace(0, 1, 2001)
    S = p0[:, None, :] + (p1 - p0)[:, None, :] * t[None, :, None]
    inb = np.all((S >= lo[:, None, :]) & (S <= hi[:, None, :]), axis=2)
    assert np.array_equal(alive[inb.any(1)], np.ones(inb.any(1).sum(), bool))
    assert not alive[80:100].any() and alive.sum() > 60
    tol = 1e-9
    for P in (a[alive], b[alive]):
        assert np.all((P >= lo[alive] - tol) & (P <= hi[alive] + tol))
        d = p1[alive] - p0[alive]
        w = P - p0[alive]
        assert np.all(np.abs(w[:, 0] * d[:, 1] - w[:, 1] * d[:, 0]) <= tol * (1 + np.abs(d).sum(1)))
    # the samples inside lie between the clipped ends
    k = np.flatnonzero(alive)
    lo_t = np.einsum("ij,ij->i", a[k] - p0[k], p1[k] - p0[k])
    hi_t = np.einsum("ij,ij->i", b[k] - p0[k], p1[k] - p0[k])
    L2 = np.einsum("ij,ij->i", p1[k] - p0[k], p1[k] - p0[k])
    for r, i in enumerate(k):
        ts = t[inb[i]] * L2[r]
        if ts.size:
            assert ts.min() >= lo_t[r] - 1e-9 and ts.max() <= hi_t[r] + 1e-9


def test_collinear_pieces_are_joined_for_the_split():
    """skeleton.join_collinear: the pieces of one line on one face (an arc cut at its nodes),
    end to end or overlapping, in any order and sense, become one segment over the same points;
    a piece past a gap on that line, a line 1e-3 eps beside it, and the same line on another
    face stay apart. Checked point by point: every point of the output lies on an input segment
    and every input point on an output segment (within the tolerance)."""
    from robust_skeleton.grouping import point_segment_distance
    from robust_skeleton.skeleton import Segments, join_collinear

    b = Builder().quad([0, 0, 0], [4, 0, 0], [4, 4, 0], [0, 4, 0])
    b.quad([0, 0, 1], [4, 0, 1], [4, 4, 1], [0, 4, 1])
    V, F = b.arrays()
    sc = Scene.from_polygons(V, F)
    eps = 1e-4
    rng = np.random.default_rng(3)
    d = np.array([0.8, 0.6, 0.0])
    cuts = np.sort(rng.uniform(0.2, 3.0, 7))
    ts = np.r_[0.1, cuts, 3.2]
    pieces = [(ts[i], ts[i + 1] + (0.05 if i == 3 else 0.0)) for i in range(len(ts) - 1)]  # one overlap
    o = np.array([0.3, 0.5, 0.0])
    P0 = [o + a * d for a, _ in pieces]
    P1 = [o + c * d for _, c in pieces]
    nrm = np.array([-0.6, 0.8, 0.0])
    P0 += [o + 3.5 * d, o + 1e-3 * eps * nrm + 0.5 * d, o + [0, 0, 1] + 0.5 * d]
    P1 += [o + 3.7 * d, o + 1e-3 * eps * nrm + 1.5 * d, o + [0, 0, 1] + 1.5 * d]
    face = np.r_[np.zeros(len(pieces) + 2, np.int64), 1]
    flip = rng.random(len(face)) < 0.5
    P0, P1 = np.array(P0), np.array(P1)
    P0[flip], P1[flip] = P1[flip].copy(), P0[flip].copy()
    perm = rng.permutation(len(face))
    segs = Segments(face[perm], P0[perm], P1[perm])
    out = join_collinear(sc, segs, eps)
    assert len(out.face) == 4  # the line, the piece past its gap, the line beside it, the other face
    def key(a, c):
        return tuple(np.round(sorted([tuple(a), tuple(c)]), 9).ravel())

    assert key(o + 0.1 * d, o + 3.2 * d) in {key(a, c) for a, c in zip(out.p0, out.p1, strict=True)}
    tol = 1e-6 * eps
    for A, B, C, D, fa, fb in ((out.p0, out.p1, segs.p0, segs.p1, out.face, segs.face),
                               (segs.p0, segs.p1, out.p0, out.p1, segs.face, out.face)):
        for k in range(len(A)):
            pts = A[k] + np.linspace(0, 1, 101)[:, None] * (B[k] - A[k])
            on = fb == fa[k]
            dist = np.min([point_segment_distance(pts, np.broadcast_to(C[j], pts.shape),
                                                  np.broadcast_to(D[j], pts.shape))[0]
                           for j in np.flatnonzero(on)], axis=0)
            assert dist.max() <= tol


def test_region_points_of_whole_faces_are_their_corner_points():
    """regions.region_xy: a region that is its whole face (its corners in order) takes the face's
    corner points; every region's points equal the projection of its vertices (pt_xy_of) bit
    for bit: split pieces, whole faces, a whole face listed from another corner, a non-convex
    face, and a triangle of a face's corners that is not the face."""
    from robust_skeleton.arrangement import Arrangement, pt_xy_of
    from robust_skeleton.regions import Regions, region_xy
    from robust_skeleton.skeleton import Segments

    b = Builder().quad([0, 0, 0], [4, 0, 0], [4, 4, 0], [0, 4, 0])
    b.quad([4, 0, 0], [8, 0, 0.5], [8, 4, 0.5], [4, 4, 0])
    b.add([[0, 5, 0], [6, 5, 0], [6, 8, 0], [3, 6, 0], [0, 8, 0]], [[0, 1, 2, 3, 4]])  # non-convex
    V, F = b.arrays()
    sc = Scene.from_polygons(V, F)
    eps = 1e-5 * sc.diagonal
    segs = Segments(np.array([0]), np.array([[1.0, -1.0, 0.0]]), np.array([[2.0, 5.0, 0.0]]))
    regions, verts = _regions_of(sc, Sun((0.3, 0.2, -1.0)), segs, eps)
    arr = Arrangement(sc, eps)
    fo, cv = sc.face_offsets, sc.corner_verts
    whole = cv[fo[2]:fo[3]]
    extra = Regions(np.array([2, 2, 1]), np.array([0, 5, 10, 13]),
                    np.r_[whole, np.roll(whole, 2), cv[fo[1]:fo[1] + 3]], np.full(3, -1))
    reg = Regions(np.r_[regions.face, extra.face],
                  np.r_[regions.offsets, regions.offsets[-1] + extra.offsets[1:]],
                  np.r_[regions.vids, extra.vids], np.r_[regions.cycle, extra.cycle])
    assert np.sum(reg.face == 0) >= 2  # the segment split face 0
    rf, xy = region_xy(sc, reg, verts, arr)
    assert np.array_equal(rf, np.repeat(reg.face, np.diff(reg.offsets)))
    assert np.array_equal(xy, pt_xy_of(verts, sc, rf, reg.vids, arr.c2d))
    # the whole faces' points are their corners' own (the quads, the n-gon as listed)
    n = len(regions.vids)
    assert np.array_equal(xy[n:n + 5], arr.c2d[fo[2]:fo[3]])


def test_a_split_built_in_bins_is_one_build(monkeypatch):
    """A large split is built in bins of faces that share no edge across bins, side by side: the
    joined graph must be the one build's, up to the numbering of interior points (edge splits
    numbered alike, each face's vertices in the same order), and the shadows the same polygons
    with the same flags, still exact by the oracle."""
    from robust_skeleton import arrangement
    from robust_skeleton.arrangement import Arrangement

    b = Builder()
    b.grid(-4, -4, 4, 4, 10, 10, tri=True)  # a welded ground: one group of many faces
    for i, (x, y) in enumerate([(-3, -3), (0.5, -2.5), (-2, 1), (1.5, 1.5)]):
        b.box([x, y, -0.2], [x + 1.2, y + 0.9, 0.8 + 0.3 * i])
    b.icosphere([0.0, 0.0, 1.8], 0.6, sub=2)
    V, F = b.arrays()
    sc = Scene.from_polygons(V, F)
    sun = Sun((0.35, 0.2, -1.0))
    eps, sf, q0, q1 = _split_input(sc, sun)
    arr = Arrangement(sc, eps)
    g1, v1, s1 = arr.build_graph(sf, q0, q1, sources=True)
    monkeypatch.setattr(arrangement, "BIN_SEGMENTS", 1)
    assert arr._bins(sf)[1] >= 4
    g2, v2, s2 = arr.build_graph(sf, q0, q1, sources=True)
    assert np.array_equal(v1.split_edge, v2.split_edge) and np.array_equal(v1.split_t, v2.split_t)
    n_in = v1.n_orig + len(v1.split_t)

    def key(v, ids):  # a vertex by what it is: its id below n_in, else (face, point)
        inner = ids >= n_in
        j = np.where(inner, ids - n_in, 0)
        return np.stack([np.where(inner, -1, ids), np.where(inner, v.inner_face[j], -1),
                         np.where(inner, v.inner_xy[j, 0], 0), np.where(inner, v.inner_xy[j, 1], 0)], 1)

    def edges(g, v):
        rows = np.concatenate([g.face[:, None], key(v, g.u), key(v, g.v), g.constraint[:, None]], axis=1)
        return rows[np.lexsort(rows.T[::-1])]

    assert len(g1.face) == len(g2.face) > 100
    assert np.array_equal(g1.face, g2.face)  # sorted by face, as one build
    assert np.array_equal(edges(g1, v1), edges(g2, v2))
    # the same interior points, face by face, in the same order within each face
    o1, o2 = np.argsort(v1.inner_face, kind="stable"), np.argsort(v2.inner_face, kind="stable")
    assert np.array_equal(v1.inner_face[o1], v2.inner_face[o2])
    assert np.array_equal(v1.inner_xy[o1], v2.inner_xy[o2])
    src = [np.stack([s[0], *(key(v, s[i])[:, j] for i in (1, 2) for j in range(4)), s[3]], 1)
           for s, v in ((s1, v1), (s2, v2))]
    assert np.array_equal(*(r[np.lexsort(r.T[::-1])] for r in src))
    # the shadows: the same polygons and flags, and exact
    res = compute_shadows(sc, sun)
    monkeypatch.setattr(arrangement, "BIN_SEGMENTS", 10**9)
    one = compute_shadows(sc, sun)

    def polygons(r):
        P = r.vertices[r.corner_verts]
        out = []
        for f in range(r.n_faces):
            c = [tuple(p) for p in P[r.face_offsets[f]:r.face_offsets[f + 1]]]
            i = c.index(min(c))
            out.append((int(r.source_face[f]), bool(r.lit[f]), tuple(c[i:] + c[:i])))
        return sorted(out)

    assert polygons(res) == polygons(one)
    assert not check_partition(sc, res)
    n, bad, _ = check_shadows(sc.vertices, sc.face_offsets, sc.corner_verts, res, ("sun", sun.d),
                              n_per_face=4, per_area=10)
    assert n > 200 and bad == 0, (n, bad)


def test_a_crossing_through_sliver_triangles_is_cut_from_edge_to_edge():
    """Two walls cross along x = 1, y = 2 from z = 0 to 1; the first is an 8-gon whose fan has
    sliver triangles at its foot (its lower corners re-split 1e-4 up), so that the crossing runs
    through pieces shorter than eps there. The i-edges of the pair still cover the whole crossing
    (dropped one by one, the short pieces left the cut 1.3 eps short of the bottom edge, and it
    closed no piece: tests/data/fuzz_scene_20261950a.txt)."""
    from robust_skeleton.intersections import compute_ielements
    from robust_skeleton.pipeline import default_eps

    def walls(h):
        V = np.array([[1.5, 2, 0], [1, 2, 0], [0.5, 2, 0], [0.5, 2, h], [0.5, 2, 2 * h], [0.5, 2, 2],
                      [1.5, 2, 2], [1.5, 2, 2 * h], [1, 0, 0], [1, 3, 0], [1, 3, 1], [1, 0, 1]], float)
        return Scene.from_polygons(V, [[0, 1, 2, 3, 4, 5, 6, 7], [8, 1, 9, 10, 11]])

    eps = default_eps(walls(0.0))
    sc = walls(1.6 * eps)  # pieces of 0.8 eps at x = 1 (two slivers), the foot's gap 1.6 eps
    assert default_eps(sc) == eps
    iel = compute_ielements(sc, eps, Tracer(sc, eps).tri_ids)
    assert len(iel.edge_p0) >= 1 and np.all(np.sort(iel.edge_faces, axis=1) == [0, 1])
    P = np.concatenate([iel.edge_p0, iel.edge_p1])
    assert np.abs(P[:, :2] - [1.0, 2.0]).max() < 1e-9  # on the crossing line
    # the union of the pieces along z is [0, 1]
    z = np.sort(np.stack([iel.edge_p0[:, 2], iel.edge_p1[:, 2]], axis=1), axis=1)
    z = z[np.argsort(z[:, 0])]
    assert abs(z[0, 0]) < 1e-9 and abs(np.max(z[:, 1]) - 1.0) < 1e-9
    assert np.all(z[1:, 0] <= np.maximum.accumulate(z[:, 1])[:-1] + 1e-9)  # no gap


@settings(max_examples=60, deadline=None)
@given(st.data())
def test_joined_pieces_are_the_union_of_each_pairs_collinear_pieces(data):
    """Pieces cut at random from a few disjoint intervals on one line per face pair (many of them
    shorter than eps), shuffled and turned at random: an interval cut in pieces of which one is
    no longer than eps comes out as one i-edge when longer than eps; the pieces of the others
    come out as they went in."""
    from robust_skeleton.intersections import _join_pieces

    eps = 1e-3
    rng = np.random.default_rng(data.draw(st.integers(0, 2**32 - 1)))
    p0, p1, ef, want = [], [], [], []
    for pair in range(data.draw(st.integers(1, 4))):
        o, u = rng.normal(size=3), rng.normal(size=3)
        u /= np.linalg.norm(u)
        ends = np.sort(rng.uniform(-1, 1, size=2 * data.draw(st.integers(1, 3))))
        short = rng.random(len(ends) // 2) < 0.3  # some intervals about eps long
        ends[1::2] = np.where(short, np.minimum(ends[1::2], ends[::2] + rng.uniform(0, 2 * eps)), ends[1::2])
        faces = [2 * pair + 1, 2 * pair + 10]
        for a, b in zip(ends[::2], ends[1::2], strict=True):
            cuts = np.r_[a, np.sort(rng.uniform(a, b, size=rng.integers(0, 6))), b]
            if np.diff(cuts).min() <= eps:
                if b - a > eps:
                    want.append((faces[0], faces[1], o + a * u, o + b * u))
            else:
                want += [(faces[0], faces[1], o + s * u, o + t * u)
                         for s, t in zip(cuts[:-1], cuts[1:], strict=True)]
            for s, t in zip(cuts[:-1], cuts[1:], strict=True):
                q = [o + s * u, o + t * u][::rng.choice([-1, 1])]
                p0.append(q[0])
                p1.append(q[1])
                ef.append(faces[::rng.choice([-1, 1])])
    perm = rng.permutation(len(p0))
    P0, P1, EF = _join_pieces(np.array(p0)[perm], np.array(p1)[perm], np.array(ef)[perm], 50, eps)
    assert len(P0) == len(want)
    for f0, f1, a, b in want:
        same = (EF[:, 0] == f0) & (EF[:, 1] == f1) & (
            (np.linalg.norm(P0 - a, axis=1) + np.linalg.norm(P1 - b, axis=1) < 1e-9)
            | (np.linalg.norm(P0 - b, axis=1) + np.linalg.norm(P1 - a, axis=1) < 1e-9))
        assert same.sum() == 1, (f0, f1, a, b)
