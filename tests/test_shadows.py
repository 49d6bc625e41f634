"""Exact sun shadows on degenerate scenes, checked against the independent oracle."""

from __future__ import annotations

import functools

import numpy as np
import pytest

from robust_skeleton import PointLight, Scene, Sun, compute_shadows

from .oracle import check_partition, check_shadows, t_junctions
from .scenes import Builder

DIAG_SUN = (1.0, 1.0, -1.0)  # along a diagonal: shadow edges run through grid vertices
OBLIQUE = (0.31, 0.17, -1.0)


def run(builder: Builder, direction, n_per_face=6, eps=None, min_checked=20, max_faces=None):
    V, F = builder.arrays()
    sc = Scene.from_polygons(V, F)
    res = compute_shadows(sc, Sun(direction), eps=eps)
    probs = check_partition(sc, res)
    assert not probs, f"partition problems: {probs[:5]}"
    assert res.stats["fallback_faces"] == 0  # the core's own area check never needed its net
    assert res.stats["weight_errors"] == 0  # every interior point's weights reproduce its position
    n, bad, where = check_shadows(
        sc.vertices, sc.face_offsets, sc.corner_verts, res, ("sun", direction),
        n_per_face=n_per_face, max_faces=max_faces,
    )
    assert n >= min_checked, f"only {n} oracle points were unambiguous"
    wrong = sorted(set(where.tolist()))[:10]
    assert bad == 0, f"{bad} of {n} oracle points disagree, in output faces {wrong}"
    # no T-junction: where two input faces share an edge, their pieces share its vertices
    tj = t_junctions(sc.vertices, sc.face_offsets, sc.corner_verts, res)
    assert not tj, f"T-junctions on {len(tj)} shared edges: {tj[:5]}"
    # every input face is in the output; output polygons have no repeated vertex
    assert set(res.source_face.tolist()) == set(range(sc.n_faces))
    for i in range(res.n_faces):
        c = res.corner_verts[res.face_offsets[i]:res.face_offsets[i + 1]]
        assert len(set(c.tolist())) == len(c) >= 3
    return sc, res


def test_box_on_ground_shadow_area():
    b = Builder().quad([-5, -5, 0], [5, -5, 0], [5, 5, 0], [-5, 5, 0]).box((-1, -1, 1), (1, 1, 2))
    sc, res = run(b, (0.3, 0.2, -1))
    A = res.face_areas()
    g = res.source_face == 0
    # shadow of a 2x2x1 box floating at z=1: the square swept by (0.3, 0.2) per unit height
    assert A[g & ~res.lit].sum() == pytest.approx(4 + 2 * 0.3 + 2 * 0.2, rel=1e-9)
    assert res.stats["arcs"] > 0 and res.stats["nodes"] > 0


def test_node_blockers_on_demand():
    """Node validation is optional and does not change the result. A box floating over the
    ground under an oblique sun: the light reaches every node of its silhouette (no start
    blocker), and the line of a node on the lit side ends on the ground."""
    from robust_skeleton.skeleton import node_blockers

    b = Builder().quad([-5, -5, 0], [5, -5, 0], [5, 5, 0], [-5, 5, 0]).box((-1, -1, 1), (1, 1, 2))
    V, F = b.arrays()
    sc = Scene.from_polygons(V, F)
    plain = compute_shadows(sc, Sun((0.3, 0.2, -1)))
    res = compute_shadows(sc, Sun((0.3, 0.2, -1)), validate_nodes=True)
    assert "valid_nodes" not in plain.stats
    assert res.stats["valid_nodes"] == res.stats["nodes"] > 0
    assert np.array_equal(plain.lit, res.lit) and np.array_equal(plain.corner_verts, res.corner_verts)
    import robust_skeleton.pipeline as PL
    from robust_skeleton.intersections import compute_ielements
    from robust_skeleton.raycast import Tracer
    from robust_skeleton.skeleton import build_skeleton, edge_sides

    eps = 1e-5 * sc.diagonal
    tr = Tracer(sc, eps)
    sun = Sun((0.3, 0.2, -1))
    sk, _ = build_skeleton(sc, sun, eps, tr, compute_ielements(sc, eps, tr.tri_ids), PL._Timer(),
                           edge_sides(sc, sun, eps))
    nb = node_blockers(sk, sc, sun, eps, tr)
    assert nb.valid.all() and (nb.start_face < 0).all()
    assert (nb.end_face == 0).any()  # lines past the box's lower silhouette end on the ground
    assert np.allclose(nb.end_point[nb.end_face == 0][:, 2], 0.0, atol=1e-6)


def test_light_free_work_is_reused_across_runs():
    """A second run on the same Scene (another light, a sun study's next step) reuses the
    planarized scene, the BVH and the intersections, and gives what a fresh Scene gives."""
    b = Builder().grid(-4, -4, 4, 4, 4, 4).box((-1, -1, -0.5), (1, 1, 1.5)).box((0.5, 0.5, 1.5), (2, 2, 2.5))
    V, F = b.arrays()
    sc = Scene.from_polygons(V, F)
    first = compute_shadows(sc, Sun((0.3, 0.2, -1)))
    lamp = compute_shadows(sc, PointLight((0.3, -2.0, 4.0)))
    again = compute_shadows(sc, Sun((0.3, 0.2, -1)))
    assert "intersections" in first.stats["seconds"] and "intersections" not in lamp.stats["seconds"]
    fresh = compute_shadows(Scene.from_polygons(V, F), PointLight((0.3, -2.0, 4.0)))
    for a, b_ in ((lamp, fresh), (again, first)):
        assert np.array_equal(a.corner_verts, b_.corner_verts) and np.array_equal(a.lit, b_.lit)
        assert np.array_equal(a.vertices, b_.vertices)
    assert lamp.stats["rays"] == fresh.stats["rays"]  # counters restart with each run


def test_aligned_city_on_grid_diagonal_sun():
    b = Builder().grid(-6, -6, 6, 6, 12, 12, tri=True)
    for i in range(-2, 2):
        for j in range(-2, 2):
            b.box((2 * i + 0.5, 2 * j + 0.5, 0), (2 * i + 1.5, 2 * j + 1.5, 1 + ((i + j) % 3)))
    run(b, DIAG_SUN, n_per_face=4)


def test_axis_aligned_sun_edges_along_light():
    b = Builder().grid(-4, -4, 4, 4, 8, 8)
    b.box((-1, -1, 0), (1, 1, 2)).box((1.5, -1, 0), (2.5, 1, 2))
    run(b, (1.0, 0.0, -1.0))


def test_coplanar_windows_on_wall():
    b = Builder().quad([0, -3, 0], [0, 3, 0], [0, 3, 3], [0, -3, 3])  # wall x=0
    for y in (-2, 0.5):
        b.quad([0, y, 1], [0, y + 1, 1], [0, y + 1, 2], [0, y, 2])  # window exactly on the wall
    b.quad([-5, -5, 0], [5, -5, 0], [5, 5, 0], [-5, 5, 0])
    b.box((2, -0.5, 0), (2.5, 0.5, 2.5))  # a post casting onto the wall and the windows
    run(b, (-1.0, 0.2, -0.6))


def test_vertical_sun_walls_parallel_to_light():
    b = Builder().grid(-4, -4, 4, 4, 4, 4)
    b.box((-1, -1, 0), (1, 1, 2))
    b.quad([2, -2, 0], [2, 2, 0], [2, 2, 2], [2, -2, 2])  # a free wall, parallel to the light
    b.box((-3, 1.5, 1), (-2, 2.5, 1.5))
    run(b, (0.0, 0.0, -1.0))


def test_stacked_boxes_and_contacts():
    b = Builder().grid(-5, -5, 5, 5, 5, 5)
    b.box((-1, -1, 0), (1, 1, 1)).box((-1, -1, 1), (1, 1, 2))  # coincident faces
    b.box((-0.5, -0.5, 2), (0.5, 0.5, 3))
    b.icosphere((3, 3, 1.0), 1.0, sub=1)  # rests on (approximately) one vertex region
    # slab leaning on one edge
    b.add([[-4, 2, 0], [-2, 2, 0], [-2, 3, 1.5], [-4, 3, 1.5]], [[0, 1, 2, 3]])
    run(b, OBLIQUE, n_per_face=4)


def test_table_legs_touch_floor_and_top():
    b = Builder().grid(-3, -3, 3, 3, 3, 3)
    b.box((-1.5, -1, 1), (1.5, 1, 1.1))
    for x in (-1.4, 1.3):
        for y in (-0.9, 0.8):
            b.box((x, y, 0), (x + 0.1, y + 0.1, 1))
    run(b, (0.4, -0.3, -1.0), n_per_face=4)


def test_sunk_and_interpenetrating():
    b = Builder().grid(-4, -4, 4, 4, 4, 4)
    b.box((-1, -1, -0.5), (1, 1, 1))  # sunk into the ground
    b.box((0.5, 0.5, 0.2), (2, 2, 1.5))  # interpenetrates the first box
    b.icosphere((-2.5, 2.0, 0.2), 0.8, sub=1)  # sunk sphere
    sc, res = run(b, OBLIQUE, n_per_face=4)
    assert res.stats["i_edges"] > 0


def test_polygon_soup_and_flipped_windings():
    b = Builder().grid(-4, -4, 4, 4, 4, 4)
    b.box((-1, -1, 0.5), (1, 1, 1.5), soup=True)
    b.box((1.5, 1.5, 0.2), (2.5, 2.5, 1.2), flip=(0, 2, 4))
    run(b, OBLIQUE)


def test_non_manifold_open_and_single_plane():
    b = Builder().quad([-4, -4, 0], [4, -4, 0], [4, 4, 0], [-4, 4, 0])
    # three fins sharing one edge (non-manifold)
    b.add([[0, 0, 1], [0, 0, 2], [1, 0, 1.5], [-0.5, 0.8, 1.5], [-0.5, -0.8, 1.5]],
          [[0, 1, 2], [0, 1, 3], [0, 1, 4]])
    # an open box (no top)
    b.add([[2, 2, 0.5], [3, 2, 0.5], [3, 3, 0.5], [2, 3, 0.5],
           [2, 2, 1.5], [3, 2, 1.5], [3, 3, 1.5], [2, 3, 1.5]],
          [[0, 3, 2, 1], [0, 1, 5, 4], [1, 2, 6, 5], [2, 3, 7, 6], [3, 0, 4, 7]])
    run(b, OBLIQUE)


def test_single_plane_alone():
    b = Builder().quad([0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0])
    sc, res = run(b, OBLIQUE, min_checked=3)
    assert res.n_faces == 1 and res.lit.all()


def test_tiny_sliver_zero_area_duplicates_tjunctions():
    b = Builder().grid(-3, -3, 3, 3, 3, 3)
    b.box((-1, -1, 1), (1, 1, 1.5))
    e = 1e-7
    b.add([[0.2, 0.2, 2], [0.2 + e, 0.2, 2], [0.2, 0.2 + e, 2]], [[0, 1, 2]])  # smaller than eps
    b.add([[-2, 2, 1], [2, 2, 1], [0, 2 + 1e-6, 1]], [[0, 1, 2]])  # sliver
    b.add([[1, -2, 1], [2, -2, 1], [3, -2, 1]], [[0, 1, 2]])  # zero area
    b.add([[2, 0, 1], [2.5, 0, 1], [2.5, 0, 1], [2.5, 0.5, 1]], [[0, 1, 2, 3]])  # duplicate vertex
    # T-junction: a quad whose edge carries an extra vertex, next to two quads
    b.add([[-2.5, -2.5, 0.5], [-1.5, -2.5, 0.5], [-0.5, -2.5, 0.5], [-0.5, -1.5, 0.5], [-2.5, -1.5, 0.5],
           [-1.5, -0.5, 0.5], [-2.5, -0.5, 0.5], [-0.5, -0.5, 0.5]],
          [[0, 1, 2, 3, 4], [4, 3, 7, 5, 6]])
    run(b, OBLIQUE, min_checked=20)


def test_concave_ngons():
    b = Builder()
    # concave receiver: an L-shaped ground n-gon
    b.add([[-4, -4, 0], [4, -4, 0], [4, 0, 0], [0, 0, 0], [0, 4, 0], [-4, 4, 0]], [[0, 1, 2, 3, 4, 5]])
    # concave occluder: a star
    ang = np.linspace(0, 2 * np.pi, 11)[:-1]
    r = np.where(np.arange(10) % 2 == 0, 1.5, 0.6)
    star = [[-1.5 + r[i] * np.cos(a), 1.5 + r[i] * np.sin(a), 1.5] for i, a in enumerate(ang)]
    b.add(star, [list(range(10))])
    run(b, OBLIQUE, n_per_face=20)


def test_oracle_catches_wrong_flags_and_missing_splits():
    """The oracle is not vacuous: it rejects a result with a flipped face and an unsplit face."""
    b = Builder().quad([-5, -5, 0], [5, -5, 0], [5, 5, 0], [-5, 5, 0]).box((-1, -1, 1), (1, 1, 2))
    V, F = b.arrays()
    sc = Scene.from_polygons(V, F)
    res = compute_shadows(sc, Sun(OBLIQUE))
    res.lit[np.flatnonzero(res.source_face == 0)[0]] ^= True
    n, bad, _ = check_shadows(sc.vertices, sc.face_offsets, sc.corner_verts, res, ("sun", OBLIQUE))
    assert bad > 0
    # a result that does not split the ground at all
    res2 = compute_shadows(Scene.from_polygons(V, F[:1]), Sun(OBLIQUE))
    res2.lit[:] = True
    n, bad, _ = check_shadows(
        sc.vertices, sc.face_offsets, sc.corner_verts, res2, ("sun", OBLIQUE), n_per_face=400
    )
    assert bad > 0


def test_oracle_lamp_within_eps_of_a_face_is_ambiguous_only_there():
    """A lamp within eps of a closed box's face: moving it by eps puts it on either side, so a
    ray that crosses that face, anywhere, is ambiguous for the oracle (its sideways nudge moves
    the ray's end through the face), while the same lamp 50 eps inside the box leaves every
    ray from the ground beside that face certainly blocked, and a flipped result is rejected."""
    from .oracle import Blockers

    b = Builder().quad([-5, -5, 0], [5, -5, 0], [5, 5, 0], [-5, 5, 0]).box((-1, -1, 0.5), (1, 1, 2.5))
    V, F = b.arrays()
    sc = Scene.from_polygons(V, F)
    eps = 1e-4
    B = Blockers(sc.vertices, sc.face_offsets, sc.corner_verts)
    # ground points beside the box's face y = 1, whose rays cross it obliquely (|D_y| 0.1 - 0.5)
    S = np.array([[x, y, 0.0] for x in (-0.6, 0.0, 0.6) for y in (1.2, 1.5, 2.0)])
    for depth, expect in ((0.5 * eps, -1), (50 * eps, 1)):
        L = np.array([0.0, 1.0 - depth, 2.0])
        D = L - S
        dist = np.linalg.norm(D, axis=1)
        D /= dist[:, None]
        sh = B.shadowed(S, D, dist - 3 * eps, 2 * eps, 3 * eps, tmax_alt=dist - 0.5 * eps, lamp=L)
        assert (sh == expect).all(), (depth, sh)
    # the lamp 0.5 eps inside: a result flipped everywhere is still caught on the far ground
    L = (0.0, 1.0 - 0.5 * eps, 2.0)
    res = compute_shadows(sc, PointLight(L), eps=eps)
    args = (sc.vertices, sc.face_offsets, sc.corner_verts)
    n, bad, _ = check_shadows(*args, res, ("point", L), n_per_face=8, per_area=1)
    res.lit = ~res.lit
    n2, bad2, _ = check_shadows(*args, res, ("point", L), n_per_face=8, per_area=1)
    assert bad == 0 and n2 > 50 and bad2 == n2


def test_oracle_sees_a_slit_between_two_blockers():
    """Two blockers' edges seen side by side from a ray, 0.44 and 0.65 eps off it, leave a slit
    that the ray moved sideways can pass through, though every one of the ring's 48 nudges is
    blocked: the oracle nudges into every cell of nudges too, so the sample is ambiguous. With
    the edges overlapping (seen from the ray) the sample stays certainly blocked, and with
    only the far blocker, certainly lit."""
    from .oracle import Blockers

    eps = 1e-4
    S = np.array([[0.0, 0.0, 0.0]])
    D = np.array([[0.0, 0.0, 1.0]])
    for a, b, expect in ((0.44, 0.65, -1), (0.44, 0.3, 1), (0.44, 0.44, 1)):
        near = [[-1.0, -1.0, 1.0], [a * eps, -1.0, 1.0], [a * eps, 1.0, 1.0], [-1.0, 1.0, 1.0]]
        far = [[b * eps, -1.0, 2.0], [1.0, -1.0, 2.0], [1.0, 1.0, 2.0], [b * eps, 1.0, 2.0]]
        V = np.array(near + far)
        off = np.array([0, 4, 8])
        B = Blockers(V, off, np.arange(len(V)))
        sh = B.shadowed(S, D, np.array([np.inf]), 2 * eps, 3 * eps)
        assert sh.tolist() == [expect], (a, b, sh)


def test_t_junctions_sees_a_crack_not_a_spike():
    """The seam check (oracle.t_junctions) is not vacuous: a piece with a vertex inside an edge
    it shares with the next face, where that face's pieces have none, is a crack; but a face
    whose outline comes back along that edge within eps (a spike thinner than eps, left by a
    first run: face 3's, 1.3 eps wide along its edge (0.5, 0) - (1, 0) with face 2) is no crack
    (seed 20261261's re-split: the check counted a vertex of that spike's returning edge, 12
    scenes of that run were judged open, the output was right)."""
    from pathlib import Path
    from types import SimpleNamespace

    from .fuzz_scenes import load_scene

    fs = load_scene(Path(__file__).parent / "data" / "fuzz_scene_20261261a.txt")
    sc = Scene.from_polygons(fs.V, fs.F)
    res = compute_shadows(sc, Sun(fs.light[1]))
    args = (sc.vertices, sc.face_offsets, sc.corner_verts)
    assert not t_junctions(*args, res)
    # face 2's piece along that edge gets a vertex in its middle, (0.75, 0, 0), which face 3 lacks
    (k,) = np.flatnonzero(res.source_face == 2)
    c = np.arange(res.face_offsets[k], res.face_offsets[k + 1])
    X = res.vertices[res.corner_verts[c]]
    (i,) = np.flatnonzero(np.all(np.abs(X - [1.0, 0.0, 0.0]) < 1e-12, axis=1))
    assert np.allclose(X[(i + 1) % len(c)], [0.5, 0.0, 0.0], atol=1e-12)
    V = np.r_[res.vertices, [[0.75, 0.0, 0.0]]]
    cv = np.insert(res.corner_verts, c[i] + 1, len(V) - 1)
    offs = res.face_offsets + (np.arange(len(res.face_offsets)) > k)
    cracked = SimpleNamespace(vertices=V, corner_verts=cv, face_offsets=offs, source_face=res.source_face,
                              eps=res.eps)
    assert t_junctions(*args, cracked)


@pytest.mark.parametrize("seed", [0, 1])
def test_large_random_scene(seed):
    rng = np.random.default_rng(seed)
    b = Builder().grid(-10, -10, 10, 10, 20, 20, tri=True).random_boxes(rng, 60)
    for _ in range(200):
        p = rng.uniform(-8, 8, 3) * [1, 1, 0.3] + [0, 0, 2.5]
        b.add([p, p + rng.normal(0, 0.6, 3), p + rng.normal(0, 0.6, 3)], [[0, 1, 2]])
    d = tuple(rng.normal(0, 0.4, 3) + [0, 0, -1])
    run(b, d, n_per_face=3, max_faces=1500, min_checked=1000)


def test_corner_weights_interpolate_linear_attributes_exactly():
    """Planar-projected UVs carried by the corner weights match the output positions."""
    b = Builder().grid(-4, -4, 4, 4, 3, 3).box((-1, -1, 0.5), (1, 1, 1.5))
    b.add([[-4, -4, 0.2], [4, -4, 0.2], [4, 0, 0.2], [0, 0, 0.2], [0, 4, 0.2], [-4, 4, 0.2]],
          [[0, 1, 2, 3, 4, 5]])  # a concave n-gon receiver
    V, F = b.arrays()
    sc = Scene.from_polygons(V, F)
    res = compute_shadows(sc, Sun(OBLIQUE))
    assert res.stats["split_faces"] > 3
    uv_in = sc.vertices[sc.corner_verts][:, :2] * [0.25, 0.5] + [0.1, -0.3]
    uv_out = res.corner_weights.interpolate(uv_in)
    want = res.vertices[res.corner_verts][:, :2] * [0.25, 0.5] + [0.1, -0.3]
    assert np.allclose(uv_out, want, atol=1e-9)
    w = res.corner_weights
    assert np.allclose(np.add.reduceat(w.weights, w.offsets[:-1]), 1.0)
    # the weights only use corners of the output face's own source face
    src_of_corner = np.repeat(np.arange(sc.n_faces), np.diff(sc.face_offsets))
    out_face = np.repeat(res.source_face, np.diff(res.face_offsets))
    assert (src_of_corner[w.corners] == np.repeat(out_face, np.diff(w.offsets))).all()
    # boundary edges separate lit from shadowed output faces
    assert len(res.boundary_edges) > 0


def test_extruded_text_from_blender_grazing_receivers():
    """Blender's extruded text (every face duplicated), with receivers seen at grazing angles:
    nodes merged within eps must not leave gaps in the boundaries."""
    import os

    z = np.load(os.path.join(os.path.dirname(__file__), "data", "text_scene.npz"))
    sc = Scene(z["V"], z["off"], z["cv"])
    res = compute_shadows(sc, Sun(tuple(z["sun"])))
    assert not check_partition(sc, res)
    n, bad, _ = check_shadows(sc.vertices, sc.face_offsets, sc.corner_verts, res, ("sun", z["sun"]),
                              n_per_face=4, margin=2e-3)
    assert n > 1000 and bad == 0


def test_non_planar_quads_act_as_their_fan_triangles():
    """A wavy ground of non-planar quads under a floating box: non-planar faces are treated as
    their triangles from the first corner (checked by an oracle whose blockers are those
    triangles, built here), and every output piece still reports its input quad."""
    rng = np.random.default_rng(4)
    n = 8
    xs = np.linspace(-4, 4, n + 1)
    Vg = np.array([[x, y, 0.15 * rng.standard_normal()] for y in xs for x in xs])
    quads = [[j * (n + 1) + i, j * (n + 1) + i + 1, (j + 1) * (n + 1) + i + 1, (j + 1) * (n + 1) + i]
             for j in range(n) for i in range(n)]
    b = Builder().add(Vg.tolist(), quads).box((-1, -1, 1.5), (1, 1, 2.2))
    V, F = b.arrays()
    sc = Scene.from_polygons(V, F)
    res = compute_shadows(sc, Sun(OBLIQUE))
    assert res.stats["non_planar_faces"] > 50
    tris = []
    for p in F:
        tris += [[p[0], p[k], p[k + 1]] for k in range(1, len(p) - 1)]
    tri = Scene.from_polygons(V, tris)
    tri_src = np.repeat(np.arange(len(F)), [len(p) - 2 for p in F])
    n_ok, bad, _ = check_shadows(tri.vertices, tri.face_offsets, tri.corner_verts, res, ("sun", OBLIQUE),
                                 n_per_face=6, blocker_source=tri_src)
    assert n_ok > 300 and bad == 0
    assert set(res.source_face.tolist()) == set(range(sc.n_faces))
    A = res.face_areas()
    tri_area = np.array([0.5 * np.linalg.norm(np.cross(V[b_] - V[a_], V[c_] - V[a_])) for a_, b_, c_ in tris])
    src_area = np.add.reduceat(tri_area, np.r_[0, np.cumsum([len(p) - 2 for p in F])[:-1]])
    assert np.allclose(np.bincount(res.source_face, weights=A, minlength=sc.n_faces), src_area, rtol=1e-9)


def test_progress_and_cancel():
    b = Builder().grid(-4, -4, 4, 4, 4, 4).box((-1, -1, 0.5), (1, 1, 1.5))
    V, F = b.arrays()
    sc = Scene.from_polygons(V, F)
    seen = []
    res = compute_shadows(sc, Sun(OBLIQUE), progress=lambda ph, f: seen.append((ph, f)))
    fr = [f for _, f in seen]
    assert fr == sorted(fr) and fr[-1] == 1.0
    assert {"nodes", "arcs", "split", "classify"} <= {p for p, _ in seen}
    assert res.n_faces > sc.n_faces

    from robust_skeleton import Cancelled

    def stop(ph, f):
        if ph == "split":
            raise Cancelled()

    with pytest.raises(Cancelled):
        compute_shadows(sc, Sun(OBLIQUE), progress=stop)


def _as_rendered(sc, eps):
    """The input as the core is documented to see it: faces planar within eps/2 as they are, the
    others as the fan triangles from their first corner (each a face of its own). Plain numpy."""
    polys = []
    for f in range(sc.n_faces):
        c = sc.corner_verts[sc.face_offsets[f]:sc.face_offsets[f + 1]]
        P = sc.vertices[c]
        n = np.sum(np.cross(P, np.roll(P, -1, axis=0)), axis=0)
        n /= np.linalg.norm(n)
        if np.abs((P - P.mean(0)) @ n).max() <= 0.5 * eps:
            polys.append(c)
        else:
            polys += [c[[0, k, k + 1]] for k in range(1, len(c) - 1)]
    off = np.cumsum([0] + [len(p) for p in polys])
    return off, np.concatenate(polys)


def test_demo_scene_with_subdivided_suzanne():
    """The demo's scene as Blender evaluates it (Suzanne subdivided: non-planar quads, faces lit at
    grazing angles): checked against the input as rendered, non-planar quads as their two
    triangles, which may shadow one another at grazing angles."""
    import os

    z = np.load(os.path.join(os.path.dirname(__file__), "data", "suzanne_scene.npz"))
    sc = Scene(z["V"], z["off"], z["cv"])
    res = compute_shadows(sc, Sun(tuple(z["sun"])))
    off, cv = _as_rendered(sc, res.eps)
    assert len(off) - 1 > sc.n_faces  # some quads are non-planar
    n, bad, where = check_shadows(sc.vertices, off, cv, res, ("sun", z["sun"]), n_per_face=3,
                                  skip_own_source=False)
    # one piece is known to be wrong whatever its flag: face 2062 (seen at 0.45 degrees, cos
    # 0.0079) holds a piece of 0.0034 where 43 of 200 oracle points are lit and 15 shadowed, so
    # a boundary is missing inside it (README, Known limits); every other sample must agree
    wrong = set(res.source_face[where].tolist())
    assert n > 8000 and wrong <= {2062} and bad <= 1, (n, bad, wrong)
    assert set(res.source_face.tolist()) == set(range(sc.n_faces))
    assert not check_partition(sc, res)
    tj = t_junctions(sc.vertices, sc.face_offsets, sc.corner_verts, res)
    assert not tj, f"T-junctions on {len(tj)} shared edges: {tj[:5]}"


def test_one_scene_two_suns_same_as_fresh_scenes():
    """Nothing computed for one light leaks into a later call with another light on the same Scene."""
    b = Builder().grid(-4, -4, 4, 4, 4, 4).box((-1, -1, 0.5), (1, 1, 1.5)).icosphere((2.5, 2.5, 1), 0.7, 1)
    V, F = b.arrays()
    sc = Scene.from_polygons(V, F)
    compute_shadows(sc, Sun(OBLIQUE))
    again = compute_shadows(sc, Sun(DIAG_SUN))
    fresh = compute_shadows(Scene.from_polygons(V, F), Sun(DIAG_SUN))
    assert np.array_equal(again.lit, fresh.lit) and np.array_equal(again.corner_verts, fresh.corner_verts)


def test_area_check_and_fallback_restore_lost_pieces(monkeypatch):
    """The core checks its own invariant before returning: when a phase loses pieces (here the
    merge is made to drop the first piece of every split face), the faces concerned are split
    again by the fallback, the partition is whole again and the flags still agree."""
    import robust_skeleton.pipeline as PL
    from robust_skeleton.regions import Regions

    real_merge = PL.merge_equal

    def lossy_merge(*a):
        regions, lit = real_merge(*a)
        n = np.diff(regions.offsets)
        first = np.unique(regions.face, return_index=True)[1]
        split = np.bincount(regions.face, minlength=regions.face.max() + 1)[regions.face[first]] > 1
        drop = np.zeros(len(n), bool)
        drop[first[split]] = True
        keep = np.flatnonzero(~drop)
        L = n[keep]
        vids = regions.vids[np.repeat(regions.offsets[keep], L) + np.concatenate([np.arange(k) for k in L])]
        offs = np.r_[0, np.cumsum(L)]
        return Regions(regions.face[keep], offs, vids, regions.cycle[keep]), lit[keep]

    monkeypatch.setattr(PL, "merge_equal", lossy_merge)
    b = Builder().grid(-4, -4, 4, 4, 4, 4).box((-1, -1, 0), (1, 1, 2)).box((1.5, -1, 0.5), (2.5, 1, 1.5))
    V, F = b.arrays()
    sc = Scene.from_polygons(V, F)
    res = compute_shadows(sc, Sun(OBLIQUE))
    assert res.stats["fallback_faces"] > 0
    assert not check_partition(sc, res)
    n, bad, _ = check_shadows(sc.vertices, sc.face_offsets, sc.corner_verts, res, ("sun", OBLIQUE),
                              n_per_face=20)
    assert n > 200 and bad == 0, (n, bad)


# The one wrong face known on the re-split Suzanne (README, Known limits): a whole triangle seen
# at |cos| 0.006 by the lamp, flagged lit, which its neighbours shadow in part; its shadow outline
# is missing, so no vote makes it right. Found by its corners, whatever the face numbering.
SUZANNE_OPEN_FACE = np.array([[-2.04734, 0.43675, 1.1236], [-2.0247, 0.41328, 1.13973],
                              [-2.07067, 0.40658, 1.16075]])


@functools.cache
def _resplit(name):
    """A real mesh split by its sun, then the result split again by a lamp above it."""
    import os

    z = np.load(os.path.join(os.path.dirname(__file__), "data", f"{name}.npz"))
    sc = Scene(z["V"], z["off"], z["cv"])
    r1 = compute_shadows(sc, Sun(tuple(z["sun"])))
    sc1 = Scene(r1.vertices, r1.face_offsets, r1.corner_verts)
    lamp = sc.bbox.mean(0) + [0.3, -0.2, 0.6] * (sc.bbox[1] - sc.bbox[0])
    return r1, sc1, lamp, compute_shadows(sc1, PointLight(tuple(lamp)))


def _faces_with_corners(res, corners, tol=2e-5) -> np.ndarray:
    """Output faces whose corners are the given points (within tol), in any order."""
    n = np.diff(res.face_offsets)
    out = []
    for k in np.flatnonzero(n == len(corners)):
        P = res.vertices[res.corner_verts[res.face_offsets[k]:res.face_offsets[k + 1]]]
        if all(np.linalg.norm(P - c, axis=1).min() <= tol for c in corners):
            out.append(k)
    return np.array(out, dtype=np.int64)


@pytest.mark.parametrize("name", ["suzanne_scene", "text_scene"])
def test_resplit_real_meshes_with_a_lamp(name):
    """The result of a sun, split again by a lamp (what the operator does for a second light):
    every piece of the first run is partitioned again, no area is lost, flags agree (on every
    face but the known open one, which ``test_resplit_suzanne_open_face`` holds)."""
    r1, sc1, lamp, r2 = _resplit(name)
    assert r2.stats["fallback_faces"] == 0
    assert not check_partition(sc1, r2)
    assert np.isclose(r2.face_areas().sum(), r1.face_areas().sum(), rtol=1e-9)
    off, cv = (sc1.face_offsets, sc1.corner_verts) if name == "text_scene" else _as_rendered(sc1, r2.eps)
    n, bad, where = check_shadows(sc1.vertices, off, cv, r2, ("point", lamp), n_per_face=2,
                                  skip_own_source=name == "text_scene")
    if name == "suzanne_scene":
        bad -= int(np.isin(where, _faces_with_corners(r2, SUZANNE_OPEN_FACE)).sum())
    assert n > 1000 and bad == 0, (n, bad)


@pytest.mark.xfail(strict=True, reason="open: README, Known limits (a re-split Suzanne under a lamp)")
def test_resplit_suzanne_open_face():
    """The known wrong face of the re-split Suzanne, judged densely: fails until it is right."""
    from types import SimpleNamespace

    _, sc1, lamp, r2 = _resplit("suzanne_scene")
    k = _faces_with_corners(r2, SUZANNE_OPEN_FACE)
    assert len(k) == 1
    c = r2.corner_verts[r2.face_offsets[k[0]]:r2.face_offsets[k[0] + 1]]
    one = SimpleNamespace(vertices=r2.vertices, face_offsets=np.array([0, len(c)]), corner_verts=c,
                          lit=r2.lit[k], source_face=r2.source_face[k], eps=r2.eps)
    off, cv = _as_rendered(sc1, r2.eps)
    n, bad, _ = check_shadows(sc1.vertices, off, cv, one, ("point", lamp), n_per_face=200,
                              skip_own_source=False)
    assert n > 10 and bad == 0, (n, bad)


def test_shadow_end_near_a_grazed_wall_edge_closes():
    """A city block at 12:30 in London (21 March): the east roof edge of one building shadows the
    west wall of another, seen at a grazing angle (cos 0.097), and its shadow ends 4 eps short
    of the wall's edge, because the arc that ran on to that edge (0.55 eps along the next roof
    edge) merged into the corner's node. Left open, the line cut nothing and the whole wall was
    lit; the open end is closed to the edge, and the part below the line is shadowed."""
    b = Builder().grid(-12, -10, -6, -4, 6, 6)
    for x0, y0, h in [(-11.75, -9.75, 4), (-11.75, -7.75, 3), (-11.75, -5.75, 2),
                      (-9.75, -9.75, 4), (-9.75, -7.75, 5), (-9.75, -5.75, 4)]:
        b.box((x0, y0, 0), (x0 + 1.5, y0 + 1.5, h))
    V, F = b.arrays()
    sc = Scene.from_polygons(V, F)
    sun = (0.0970279952249751, 0.7758089693562652, -0.6234629188724793)
    res = compute_shadows(sc, Sun(sun), eps=3.4e-4)
    wall = np.flatnonzero(np.all(np.isclose(sc.face_normals, [-1, 0, 0]), axis=1)
                          & np.isclose(sc.face_centroid[:, 0], -9.75)
                          & np.isclose(sc.face_centroid[:, 1], -5.0))
    assert len(wall) == 1
    on_wall = res.source_face == wall[0]
    A = res.face_areas()
    assert A[on_wall & ~res.lit].sum() > 0.5  # the strip under the roof edge's shadow
    n, bad, where = check_shadows(sc.vertices, sc.face_offsets, sc.corner_verts, res, ("sun", sun),
                                  n_per_face=10, per_area=20)
    assert n > 4000 and bad == 0, (n, bad, sorted(set(res.source_face[where].tolist())))
    assert not check_partition(sc, res)


@pytest.mark.parametrize("gap", [0.0, 0.3, 3.0])
def test_pinched_faces_go_in_as_their_triangles(gap):
    """A ground face whose outline comes back within eps of itself: a keyhole (a hole joined to
    the outline by a bridge of zero width, its two sides on the same points) and a slit from the
    edge to the centre 0.3 eps wide (3 eps: no pinch); a plate over it and a post on it cast
    shadows across the bridge or the slit. The split works at eps resolution, where such an
    outline touches itself: the face goes in as its triangles, exactly shadowed."""
    from robust_skeleton.pipeline import default_eps

    def scene(w):
        b = Builder()
        if gap == 0.0:  # the keyhole: outline, bridge in at y = 2, the hole (clockwise), out
            ring = [[0, 0], [4, 0], [4, 4], [0, 4], [0, 2], [1, 2], [1, 3], [3, 3], [3, 1], [1, 1],
                    [1, 2 - w], [0, 2 - w]]
        else:  # the slit: from the left edge at y = 2 to the centre, w wide at its mouth
            ring = [[0, 0], [4, 0], [4, 4], [0, 4], [0, 2 + w], [2, 2], [0, 2]]
        b.add([[x, y, 0.0] for x, y in ring], [list(range(len(ring)))])
        b.quad([0.5, 1.0, 1.0], [2.5, 1.0, 1.0], [2.5, 2.5, 1.0], [0.5, 2.5, 1.0])
        b.box((0.2, 2.6, 0.0), (0.4, 2.8, 0.7))
        return b

    eps = default_eps(Scene.from_polygons(*scene(0.0).arrays()))
    sc, res = run(scene(gap * eps), (0.35, -0.45, -1.0), n_per_face=12)
    assert res.stats["non_planar_faces"] == (1 if gap < 1 else 0)  # the pinched face's triangles
