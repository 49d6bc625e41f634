"""compute_shadows: skeleton -> boundary segments -> split faces -> lit / shadowed pieces."""

from __future__ import annotations

import time
from contextlib import contextmanager
from dataclasses import dataclass, field

import numpy as np

from . import _util as U
from .arrangement import Arrangement, Cycles, Graph, Vertices, pt_xy_of
from .intersections import compute_ielements
from .lights import PointLight, Sun
from .raycast import Tracer
from .scene import Scene
from .skeleton import Skeleton, build_skeleton, edge_sides

DEFAULT_EPS_RELATIVE = 1e-5
# weight of a shadow ray that passes within eps of a surface, against 1 for a certain ray
GRAZE_VOTE = 1e-3


@dataclass
class CornerWeights:
    """For output corner i: source corners ``corners[offsets[i]:offsets[i+1]]`` (indices into the
    input's corner arrays) with ``weights`` summing to 1. Interpolate any per-corner attribute
    with :meth:`interpolate`; per-vertex attributes via ``values[corner_verts]`` first."""

    offsets: np.ndarray
    corners: np.ndarray
    weights: np.ndarray

    def interpolate(self, values: np.ndarray) -> np.ndarray:
        """Per-output-corner values from per-input-corner values (n_corners_in, ...)."""
        v = np.asarray(values, dtype=np.float64)
        w = self.weights.reshape((-1,) + (1,) * (v.ndim - 1))
        return np.add.reduceat(v[self.corners] * w, self.offsets[:-1], axis=0)


@dataclass
class ShadowResult:
    """Split polygons (Blender layout) with per-face lit / facing flags; see README."""

    vertices: np.ndarray
    face_offsets: np.ndarray
    corner_verts: np.ndarray
    lit: np.ndarray
    facing: np.ndarray
    source_face: np.ndarray
    corner_weights: CornerWeights
    boundary_edges: np.ndarray
    skeleton: Skeleton
    stats: dict = field(default_factory=dict)
    eps: float = 0.0

    @property
    def n_faces(self) -> int:
        return len(self.face_offsets) - 1

    def face_areas(self) -> np.ndarray:
        """Area of every output face (Newell)."""
        V = self.vertices
        cv = self.corner_verts
        nxt = np.arange(len(cv)) + 1
        nxt[self.face_offsets[1:] - 1] = self.face_offsets[:-1]
        c = V.mean(0)
        cr = np.cross(V[cv] - c, V[cv[nxt]] - c)
        return 0.5 * np.linalg.norm(np.add.reduceat(cr, self.face_offsets[:-1], axis=0), axis=1)


class Cancelled(Exception):
    """Raised by a progress callback to stop compute_shadows between two phases."""


# typical share of the total time at the start of each phase (measured on the bunny field)
_PHASE_START = {
    "setup": 0.0, "intersections": 0.08, "silhouettes": 0.28, "nodes": 0.31, "arcs": 0.43,
    "validation": 0.47, "split": 0.50, "classify": 0.68, "merge": 0.94, "check": 0.95, "output": 0.96,
}


class _Timer:
    def __init__(self, progress=None):
        self.t = {}
        self.progress = progress

    @contextmanager
    def __call__(self, name):
        if self.progress is not None:
            self.progress(name, _PHASE_START.get(name, 0.0))
        t0 = time.perf_counter()
        yield
        self.t[name] = self.t.get(name, 0.0) + time.perf_counter() - t0


def default_eps(scene: Scene) -> float:
    """The default eps: 1e-5 times the diagonal of the scene's bounding box."""
    return DEFAULT_EPS_RELATIVE * scene.diagonal


def compute_shadows(
    scene: Scene, light: Sun | PointLight, eps: float | None = None, progress=None
) -> ShadowResult:
    """Exact cast shadows of a sun or point lamp on every face of the scene (see README).

    ``progress(phase, fraction)``, if given, is called at the start of every phase; it may raise
    :class:`Cancelled` (or any exception) to stop the computation, which then returns nothing."""
    if not isinstance(scene, Scene):
        raise ValueError("scene must be a robust_skeleton.Scene")
    if not isinstance(light, (Sun, PointLight)):
        raise ValueError("light must be a Sun or a PointLight")
    if eps is None:
        eps = default_eps(scene)
    eps = float(eps)
    if not np.isfinite(eps) or eps <= 0:
        raise ValueError(f"eps must be a positive length, got {eps}")
    timer = _Timer(progress)
    t_all = time.perf_counter()
    with timer("setup"):
        user_scene = scene
        scene, back_map = _planarize(scene, eps)
        tracer = Tracer(scene, eps)
    with timer("intersections"):
        iel = compute_ielements(scene, eps, tracer.tri_ids)
    with timer("silhouettes"):
        sides = edge_sides(scene, light, eps)
    sk, segs = build_skeleton(scene, light, eps, tracer, iel, timer, sides)
    with timer("split"):
        arr = Arrangement(scene, eps)
        o, ax, ay = scene.face_frame
        keep = ~scene.degenerate_face[segs.face]
        sf, p0, p1 = segs.face[keep], segs.p0[keep], segs.p1[keep]

        def to2d(P, f):
            d = P - o[f]
            return np.stack([U.rowdot(d, ax[f]), U.rowdot(d, ay[f])], axis=1)

        q0, q1 = to2d(p0, sf), to2d(p1, sf)
        ok = np.linalg.norm(q1 - q0, axis=1) > 0.5 * eps
        sf, q0, q1 = sf[ok], q0[ok], q1[ok]
        graph, verts, cyc, island_faces = _split(arr, sf, q0, q1)
    with timer("classify"):
        regions = _regions(scene, cyc, verts, arr, island_faces)
        lit_r = _classify(scene, light, eps, tracer, regions, verts, arr)
    with timer("merge"):
        regions, lit_r = _merge(arr, graph, verts, cyc, regions, lit_r)
        regions, lit_r = _restore_missing(scene, light, eps, tracer, regions, lit_r, verts, arr)
    with timer("check"):
        # the invariant: the pieces of every face cover it; a face that fails is split again by a
        # fallback that cannot lose area (the lines of its segments, cut with manifold3d)
        bad = _area_check(scene, regions, verts, arr)
        if bad.size:
            regions, lit_r, verts = _fallback(scene, light, eps, tracer, arr, regions, lit_r, verts,
                                              bad, sf, q0, q1)
    with timer("output"):
        regions, lit_r = _drop_repeats(regions, lit_r, scene, verts, arr)
        res = _assemble(scene, light, regions, lit_r, verts, sk, eps)
        if back_map is not None:
            face_src, corner_src = back_map
            res.source_face = face_src[res.source_face]
            res.corner_weights.corners = corner_src[res.corner_weights.corners]
    res.eps = eps
    if progress is not None:
        progress("done", 1.0)
    st = res.stats
    st.update(
        faces_in=user_scene.n_faces,
        non_planar_faces=0 if back_map is None else int(np.sum(np.bincount(back_map[0]) > 1)),
        faces_out=res.n_faces,
        silhouette_edges=len(sk.silhouette_edges),
        candidate_nodes=sk.n_candidate_nodes,
        nodes=sk.n_nodes,
        valid_nodes=int(sk.node_valid.sum()),
        arcs=sk.n_arcs,
        crossing_pairs=int(sk.n_crossing_pairs),
        boundary_segments=int(len(sf)),
        i_edges=int(len(iel.edge_p0)),
        i_vertices=int(len(iel.vert_t)),
        split_faces=int(len(np.unique(sf))),
        triangulated_island_faces=int(len(island_faces)),
        fallback_faces=int(len(bad)),
        rays=int(tracer.n_rays),
        ray_batches=int(tracer.n_queries),
        seconds={k: round(v, 4) for k, v in timer.t.items()},
        total_seconds=round(time.perf_counter() - t_all, 4),
    )
    return res


# ----------------------------------------------------------------- non-planar faces
def _planarize(scene: Scene, eps: float):
    """Faces that are not planar within eps/2 are replaced by their triangles (as a renderer
    does), so that what blocks light and what receives it are the same surface. Returns the scene
    to work on and (internal face -> input face, internal corner -> input corner), or None."""
    cf = scene.corner_face
    rel = scene.vertices[scene.corner_verts] - scene.face_centroid[cf]
    dev = np.abs(U.rowdot(rel, scene.face_normals[cf]))
    dmax = np.maximum.reduceat(dev, scene.face_offsets[:-1])
    bad = (dmax > 0.5 * eps) & (scene.face_sizes > 3)
    if not bad.any():
        return scene, None
    tris, tface, _ = scene.triangles
    tsel = bad[tface]
    good = np.flatnonzero(~bad)
    k = scene.face_sizes[good]
    g_corners = scene.face_offsets[good].repeat(k) + U.ragged_arange(k)
    t_corners = tris[tsel]
    t_face = tface[tsel]
    # internal faces ordered by input face: good faces and the triangles of bad ones
    f_all = np.concatenate([good, t_face])
    sizes = np.concatenate([k, np.full(len(t_face), 3)])
    order = np.argsort(f_all, kind="stable")
    starts = np.concatenate([np.cumsum(k) - k, len(g_corners) + 3 * np.arange(len(t_face))])
    corner_pool = np.concatenate([g_corners, t_corners.ravel()])
    sz = sizes[order]
    idx = starts[order].repeat(sz) + U.ragged_arange(sz)
    corner_src = corner_pool[idx]
    off = np.zeros(len(order) + 1, dtype=np.int64)
    np.cumsum(sz, out=off[1:])
    inner = Scene(scene.vertices, off, scene.corner_verts[corner_src])
    return inner, (f_all[order], corner_src)


# ----------------------------------------------------------------- splitting
def _split(arr: Arrangement, sf, q0, q1):
    """Arrangement of all faces with segments; islands get two bridges to the face boundary."""
    sc = arr.scene
    if len(sf) == 0:
        z = np.zeros(0, dtype=np.int64)
        graph = Graph(z, z, z, np.zeros(0, bool))
        verts = Vertices(len(sc.vertices), z, np.zeros(0), z, np.zeros((0, 2)))
        cyc = Cycles(z, z, z, z, z, z, np.zeros(0), z)
        return graph, verts, cyc, z
    tiny = (1e-3 * arr.eps) ** 2  # numerically flat cycles are degenerate, not islands
    for it in range(2):  # one bridging pass; faces still holding islands get triangulated
        graph, verts = arr.build_graph(sf, q0, q1)
        cyc = arr.cycles(graph, verts)
        # per face: the outer cycle is the most negative; others with negative area are islands
        neg = cyc.cyc_area < -tiny
        nneg = np.bincount(cyc.cyc_face[neg], minlength=sc.n_faces)
        bad = np.flatnonzero(nneg > 1)
        if bad.size == 0 or it == 1:
            break
        outer = np.full(sc.n_faces, -1)
        ordr = np.argsort(cyc.cyc_area)[::-1]
        outer[cyc.cyc_face[ordr]] = ordr  # last write = most negative
        isl = np.flatnonzero(neg & (outer[cyc.cyc_face] != np.arange(len(cyc.cyc_area))))
        # island vertices in 2-D
        hc = cyc.he_cycle
        sel = np.isin(hc, isl)
        hf, hu, hcs = cyc.he_face[sel], cyc.he_u[sel], hc[sel]
        xy = pt_xy_of(verts, sc, hf, hu, arr.c2d)
        o = np.lexsort((xy[:, 0], hcs))
        first = o[np.r_[True, hcs[o][1:] != hcs[o][:-1]]]
        last = o[np.r_[hcs[o][1:] != hcs[o][:-1], True]]
        fI = hf[first]
        # corners of min and max x of each island's face
        c2 = arr.c2d
        k = sc.face_sizes[fI]
        rep = np.repeat(np.arange(len(fI)), k)
        cc = sc.face_offsets[fI][rep] + U.ragged_arange(k)
        cx = c2[cc, 0]
        om = np.lexsort((cx, rep))
        cmin = cc[om[np.r_[True, rep[om][1:] != rep[om][:-1]]]]
        cmax = cc[om[np.r_[rep[om][1:] != rep[om][:-1], True]]]
        bf = np.concatenate([fI, fI])
        b0 = np.concatenate([xy[first], xy[last]])
        b1 = np.concatenate([c2[cmin], c2[cmax]])
        sf = np.concatenate([sf, bf])
        q0 = np.concatenate([q0, b0])
        q1 = np.concatenate([q1, b1])
    return graph, verts, cyc, bad


@dataclass
class Regions:
    """Simple polygons, each inside one source face: vertex ids in CCW order (CSR)."""

    face: np.ndarray
    offsets: np.ndarray
    vids: np.ndarray
    cycle: np.ndarray  # cycle id in the arrangement (-1 for unsplit faces)


def _regions(scene: Scene, cyc: Cycles, verts: Vertices, arr, island_faces=None) -> Regions:
    """Unsplit faces as they are, plus the positive cycles of split faces. Faces whose islands
    could not be bridged are triangulated (outline, islands as holes) by manifold3d."""
    split = np.zeros(scene.n_faces, bool)
    split[cyc.cyc_face] = True
    uf = np.flatnonzero(~split)
    k = scene.face_sizes[uf]
    cc = scene.face_offsets[uf].repeat(k) + U.ragged_arange(k)
    isl = np.zeros(scene.n_faces, bool)
    if island_faces is not None and len(island_faces):
        isl[island_faces] = True
    pos = np.flatnonzero((cyc.cyc_area > 0) & ~isl[cyc.cyc_face])
    lens = np.diff(np.r_[cyc.cyc_start, len(cyc.he_u)])
    L = lens[pos]
    hi = cyc.cyc_start[pos].repeat(L) + U.ragged_arange(L)
    face = np.concatenate([uf, cyc.cyc_face[pos]])
    sizes = np.concatenate([k, L])
    offs = np.zeros(len(face) + 1, dtype=np.int64)
    np.cumsum(sizes, out=offs[1:])
    vids = np.concatenate([scene.corner_verts[cc], cyc.he_u[hi]])
    cycle = np.concatenate([np.full(len(uf), -1), pos])
    if isl.any():
        tf, tv = _triangulate_faces(scene, cyc, verts, arr, np.flatnonzero(isl))
        face = np.concatenate([face, tf])
        offs = np.concatenate([offs, offs[-1] + 3 * np.arange(1, len(tf) + 1)])
        vids = np.concatenate([vids, tv.ravel()])
        cycle = np.concatenate([cycle, np.full(len(tf), -1)])
    return _split_pinched(Regions(face, offs, vids, cycle), scene, verts, arr)


def _triangulate_faces(scene, cyc: Cycles, verts, arr, faces):
    """Triangles of the arrangement's regions of a few faces: every cycle but the outer one,
    nested as outlines and holes."""
    import manifold3d

    lens = np.diff(np.r_[cyc.cyc_start, len(cyc.he_u)])
    tf, tv = [], []
    for f in faces:
        cs = np.flatnonzero(cyc.cyc_face == f)
        outer = cs[np.argmin(cyc.cyc_area[cs])]
        loops, ids = [], []
        for c in cs:
            if c == outer or abs(cyc.cyc_area[c]) <= (1e-3 * arr.eps) ** 2:
                continue
            h = cyc.cyc_start[c] + np.arange(lens[c])
            v = cyc.he_u[h]
            loops.append(pt_xy_of(verts, scene, np.full(len(v), f), v, arr.c2d))
            ids.append(v)
        if not loops:
            continue
        t = np.asarray(manifold3d.triangulate(loops), dtype=np.int64)
        allv = np.concatenate(ids)
        tf.append(np.full(len(t), f))
        tv.append(allv[t])
    if not tf:
        return np.zeros(0, np.int64), np.zeros((0, 3), np.int64)
    return np.concatenate(tf), np.concatenate(tv)


def _split_pinched(regions: Regions, scene, verts, arr) -> Regions:
    """Cycles that touch themselves at a vertex (two shadows meeting at a point) become separate
    simple loops. Such cycles are rare, so the loop below runs over them only."""
    n = np.diff(regions.offsets)
    rid = np.repeat(np.arange(len(n)), n)
    key = rid * np.int64(verts.n + 1) + regions.vids
    ks = np.sort(key)
    dup_r = np.unique(ks[1:][ks[1:] == ks[:-1]] // np.int64(verts.n + 1))
    if dup_r.size == 0:
        return regions
    faces, loops, cycles = [], [], []
    for r in dup_r:
        seq = regions.vids[regions.offsets[r] : regions.offsets[r + 1]].tolist()
        stack, pos = [], {}
        out = []
        for v in seq:
            if v in pos:
                k = pos[v]
                out.append(stack[k:])
                for w in stack[k + 1 :]:
                    pos.pop(w, None)
                stack = stack[: k + 1]
            else:
                pos[v] = len(stack)
                stack.append(v)
        out.append(stack)
        f = int(regions.face[r])
        good, areas, xys = [], [], []
        for lp in out:
            if len(lp) < 3:
                continue
            xy = pt_xy_of(verts, scene, np.full(len(lp), f), np.asarray(lp), arr.c2d)
            a = 0.5 * np.sum(U.cross2(xy, np.roll(xy, -1, axis=0)))
            if abs(a) <= arr.eps**2:
                continue
            good.append(lp)
            areas.append(a)
            xys.append(xy)
        if not good:  # no loop with area (a degenerate face): it stays as it was
            good, areas = [seq], [0.0]
        if any(a < 0 for a in areas):
            # a hole touching the outline at a vertex: triangulate outline and holes together
            import manifold3d

            tris = np.asarray(manifold3d.triangulate(xys), dtype=np.int64)
            allv = np.concatenate([np.asarray(lp, dtype=np.int64) for lp in good])
            for t in tris:
                faces.append(f)
                loops.append(allv[t].tolist())
                cycles.append(int(regions.cycle[r]))
            continue
        for lp in good:
            faces.append(f)
            loops.append(lp)
            cycles.append(int(regions.cycle[r]))
    keep = np.setdiff1d(np.arange(len(n)), dup_r)
    L = n[keep]
    v_keep = regions.vids[regions.offsets[keep].repeat(L) + U.ragged_arange(L)]
    face = np.concatenate([regions.face[keep], np.asarray(faces, dtype=np.int64)])
    sizes = np.concatenate([L, np.array([len(x) for x in loops], dtype=np.int64)])
    offs = np.zeros(len(face) + 1, dtype=np.int64)
    np.cumsum(sizes, out=offs[1:])
    vids = np.concatenate([v_keep] + [np.asarray(x, dtype=np.int64) for x in loops])
    cycle = np.concatenate([regions.cycle[keep], np.asarray(cycles, dtype=np.int64)])
    return Regions(face, offs, vids, cycle)


def _region_xy(scene, regions: Regions, verts, arr):
    rf = np.repeat(regions.face, np.diff(regions.offsets))
    return rf, pt_xy_of(verts, scene, rf, regions.vids, arr.c2d)


def _sample_points(scene, regions: Regions, verts, arr, ranks=(0, 3), fracs=(0.5,), only=None):
    """Points strictly inside each region (or each region flagged in ``only``): from the
    midpoints of its edges of length rank ranks[0] .. ranks[1] - 1 (longest first), a fraction
    ``fracs`` of the way to the nearest boundary crossing along the inward normal."""
    rf, xy = _region_xy(scene, regions, verts, arr)
    n = np.diff(regions.offsets)
    ridx = np.repeat(np.arange(len(n)), n)
    nxt = np.arange(len(xy)) + 1
    nxt[regions.offsets[1:] - 1] = regions.offsets[:-1]
    e = xy[nxt] - xy
    L = np.linalg.norm(e, axis=1)
    # region orientation (positive = CCW); unsplit faces are CCW in their frame by construction
    area = np.bincount(ridx, weights=U.cross2(xy, xy[nxt]), minlength=len(n))
    sgn = np.where(area >= 0, 1.0, -1.0)
    o = np.lexsort((-L, ridx))
    pos = np.arange(len(o)) - np.repeat(regions.offsets[:-1], n)
    rank = np.empty(len(o), dtype=np.int64)
    rank[o] = pos
    sel = (rank >= ranks[0]) & (rank < ranks[1])
    if only is not None:
        sel &= only[ridx]
    pick = np.tile(np.flatnonzero(sel), len(fracs))
    frac = np.repeat(np.asarray(fracs, dtype=np.float64), int(sel.sum()))
    sr = ridx[pick]
    m = xy[pick] + 0.5 * e[pick]
    nin = np.stack([-e[pick, 1], e[pick, 0]], axis=1) / np.maximum(L[pick], 1e-300)[:, None]
    nin *= sgn[sr, None]
    # nearest crossing of the inward ray with the region's other edges
    cnt = n[sr]
    s_rep = np.repeat(np.arange(len(pick)), cnt)
    ed = regions.offsets[sr].repeat(cnt) + U.ragged_arange(cnt)
    a = xy[ed]
    b = xy[nxt[ed]]
    mm = m[s_rep]
    dd = nin[s_rep]
    ab = b - a
    den = U.cross2(dd, ab)
    with np.errstate(divide="ignore", invalid="ignore"):
        t = U.cross2(a - mm, ab) / den
        u = U.cross2(a - mm, dd) / den
    hit = (ed != pick[s_rep]) & (np.abs(den) > 1e-300) & (t > 0) & (u >= 0) & (u <= 1)
    tmin = np.full(len(pick), np.inf)
    np.minimum.at(tmin, s_rep[hit], t[hit])
    tmin = np.where(np.isfinite(tmin), tmin, L[pick])
    pts = m + nin * (frac * tmin)[:, None]
    f = regions.face[sr]
    o3, ax, ay = scene.face_frame
    P3 = o3[f] + ax[f] * pts[:, :1] + ay[f] * pts[:, 1:]
    return sr, P3


def _classify(scene, light, eps, tracer: Tracer, regions: Regions, verts, arr) -> np.ndarray:
    """Lit flag per region, by a vote of shadow rays from points inside it. A ray is certain when
    it passes farther than eps from every surface it does not cross; the others are decided by
    the blocker fan and count far less. Regions where no ray was certain get a second, denser
    set of points, so that a region is not flagged by rays that all graze a boundary."""
    sr, P = _sample_points(scene, regions, verts, arr)
    blocked, certain = _shadow_rays(light, eps, tracer, P, regions.face[sr])
    n_reg = len(regions.face)
    sure = np.bincount(sr, weights=certain, minlength=n_reg) > 0
    if not sure.all():
        sr2, P2 = _sample_points(scene, regions, verts, arr, ranks=(0, 8), fracs=(0.2, 0.8), only=~sure)
        b2, c2 = _shadow_rays(light, eps, tracer, P2, regions.face[sr2])
        sr, blocked, certain = np.r_[sr, sr2], np.r_[blocked, b2], np.r_[certain, c2]
    w = np.where(certain, 1.0, GRAZE_VOTE)
    vote = np.bincount(sr, weights=np.where(blocked, w, -w), minlength=n_reg)
    return vote <= 0


def _shadow_rays(light, eps, tracer: Tracer, P, face):
    """Blocked and certain flags of the shadow rays from points P on the given faces. A face
    does not shadow itself (each triangle of a non-planar input face is a face of its own: it
    may shadow its neighbours, as in a render of the triangulated mesh); surfaces within eps
    of a lamp do not block it. Rays that nothing blocks outright may still pass within eps of
    surfaces (grazes, or no hit at all along an edge or in a face's plane): the blocker fan of
    what they meet decides (seed 5.5.4-5.5.7), and they are not certain."""
    D = -light.travel(P)
    tmax = light.distance(P) - eps
    tr = tracer.trace(P, D, eps, tmax, ignore=face)
    blocked = tr.solid_face >= 0
    certain = ~tr.unresolved
    free = np.flatnonzero(~blocked)
    pr, pt = tracer.probe(P, D, free, eps, tmax, ignore=face)
    gsel = ~blocked[tr.graze_ray]
    er = np.concatenate([tr.graze_ray[gsel], pr])
    et = np.concatenate([tr.graze_t[gsel], pt])
    if er.size:
        blocked |= tracer.fan_blocked(P, D, er, et, eps, tmax, ignore=face)
        certain[er] = False
    return blocked, certain


# ----------------------------------------------------------------- merging
def _merge(arr: Arrangement, graph: Graph, verts, cyc: Cycles, regions: Regions, lit_r):
    """Drop constraint edges between pieces of equal state, re-trace, keep faces that stay simple."""
    sc = arr.scene
    split_reg = regions.cycle >= 0
    if not split_reg.any():
        return regions, lit_r
    state = np.full(len(cyc.cyc_area), -1)
    state[regions.cycle[split_reg]] = lit_r[split_reg].astype(int)
    he_state = state[cyc.he_cycle]
    ne = len(graph.face)
    s_a = np.full(ne, -2)
    s_b = np.full(ne, -2)
    # the two half-edges of each edge: assign first and second sides
    o = np.argsort(cyc.he_edge, kind="stable")
    he_e = cyc.he_edge[o]
    first = np.r_[True, he_e[1:] != he_e[:-1]]
    s_a[he_e[first]] = he_state[o][first]
    s_b[he_e[~first]] = he_state[o][~first]
    drop = graph.constraint & (s_a == s_b) & (s_a >= 0)
    g2 = Graph(graph.face[~drop], graph.u[~drop], graph.v[~drop], graph.constraint[~drop])
    cyc2 = arr.cycles(g2, verts)
    # faces that stay simple: one outer cycle, no repeated vertex in a positive cycle
    neg = cyc2.cyc_area < -((1e-3 * arr.eps) ** 2)
    nneg = np.bincount(cyc2.cyc_face[neg], minlength=sc.n_faces)
    posc = cyc2.cyc_area > 0
    he_pos = posc[cyc2.he_cycle]
    key = np.stack([cyc2.he_cycle[he_pos], cyc2.he_u[he_pos]], axis=1)
    dup = np.zeros(sc.n_faces, bool)
    if len(key):
        ks = key[np.lexsort((key[:, 1], key[:, 0]))]
        d = np.all(ks[1:] == ks[:-1], axis=1)
        dup[cyc2.cyc_face[ks[1:][d, 0]]] = True
    ok_face = (nneg <= 1) & ~dup
    # states of merged cycles: any of their half-edges' original left state
    st2 = np.full(len(cyc2.cyc_area), -1)
    # map new half-edges to old ones through (face, u, v) keys
    NV = np.int64(verts.n + 1)
    k_old = (cyc.he_face * NV + cyc.he_u) * NV + cyc.he_v
    k_new = (cyc2.he_face * NV + cyc2.he_u) * NV + cyc2.he_v
    so = np.argsort(k_old)
    idx = so[np.clip(np.searchsorted(k_old[so], k_new), 0, len(so) - 1)]
    st_he = np.where(k_old[idx] == k_new, he_state[idx], -1)
    np.maximum.at(st2, cyc2.he_cycle, st_he)
    good_cyc = posc & ok_face[cyc2.cyc_face] & (st2 >= 0)
    # faces where every positive cycle got a state
    badc = posc & (st2 < 0)
    ok_face[cyc2.cyc_face[badc]] = False
    good_cyc = posc & ok_face[cyc2.cyc_face]
    keep_old = ~(split_reg & ok_face[regions.face])
    # rebuild regions: old ones that stay, plus merged cycles of good faces
    lens_old = np.diff(regions.offsets)
    ko = np.flatnonzero(keep_old)
    L1 = lens_old[ko]
    vid1 = regions.vids[regions.offsets[ko].repeat(L1) + U.ragged_arange(L1)]
    gc = np.flatnonzero(good_cyc)
    lens2 = np.diff(np.r_[cyc2.cyc_start, len(cyc2.he_u)])
    L2 = lens2[gc]
    vid2 = cyc2.he_u[cyc2.cyc_start[gc].repeat(L2) + U.ragged_arange(L2)]
    face = np.concatenate([regions.face[ko], cyc2.cyc_face[gc]])
    sizes = np.concatenate([L1, L2])
    offs = np.zeros(len(face) + 1, dtype=np.int64)
    np.cumsum(sizes, out=offs[1:])
    lit = np.concatenate([lit_r[ko], st2[gc] == 1])
    return Regions(face, offs, np.concatenate([vid1, vid2]), np.full(len(face), -1)), lit


# ----------------------------------------------------------------- the area invariant
def _area_check(scene: Scene, regions: Regions, verts, arr) -> np.ndarray:
    """Faces whose pieces do not add up to the face's area within what moving points by eps can
    change (eps x perimeter): the split lost or doubled some of them."""
    rf, xy = _region_xy(scene, regions, verts, arr)
    n = np.diff(regions.offsets)
    nxt = np.arange(len(xy)) + 1
    nxt[regions.offsets[1:] - 1] = regions.offsets[:-1]
    ridx = np.repeat(np.arange(len(n)), n)
    a_reg = 0.5 * np.abs(np.bincount(ridx, weights=U.cross2(xy, xy[nxt]), minlength=len(n)))
    got = np.bincount(regions.face, weights=a_reg, minlength=scene.n_faces)
    c2 = arr.c2d
    cn = scene.corner_next
    cf, nf = scene.corner_face, scene.n_faces
    want = 0.5 * np.abs(np.bincount(cf, weights=U.cross2(c2, c2[cn]), minlength=nf))
    perim = np.bincount(cf, weights=np.linalg.norm(c2[cn] - c2, axis=1), minlength=nf)
    tol = arr.eps * perim + (1e-12 * scene.diagonal) ** 2
    return np.flatnonzero(np.abs(got - want) > tol)


def _fallback(scene, light, eps, tracer, arr, regions: Regions, lit_r, verts: Vertices, faces, sf, q0, q1):
    """Split the given faces again, by a method that cannot lose area: the face polygon is cut
    by the full lines of its boundary segments (manifold3d CrossSection booleans), so that every
    piece lies on one side of every segment and has one state; the pieces are classified anew.
    Their new vertices are interior points of the face (corners stay shared)."""
    from manifold3d import CrossSection, FillRule

    c2 = arr.c2d
    n0, ns = verts.n_orig, len(verts.split_t)
    # new vertices, as (kind, value): on a face edge (scene edge, parameter) or inside (face, xy)
    sp_e, sp_t, in_f, in_xy = [], [], [], []
    f_out, loops = [], []
    for f in faces:
        lo_c, hi_c = scene.face_offsets[f], scene.face_offsets[f + 1]
        outline = c2[lo_c:hi_c]
        cs = [CrossSection([outline], fillrule=FillRule.NonZero)]
        big = 4.0 * (np.ptp(outline, axis=0).max() + 1.0)
        lines = np.unique(np.round(_line_keys(q0[sf == f], q1[sf == f]), 12), axis=0)
        for a, d in zip(lines[:, :2], lines[:, 2:], strict=True):
            nrm = np.array([-d[1], d[0]])
            box = [a - big * d, a + big * d, a + big * (d + nrm), a + big * (nrm - d)]
            half = CrossSection([box], fillrule=FillRule.NonZero)
            nxt = []
            for p in cs:
                for q in (p ^ half, p - half):
                    if not q.is_empty() and q.area() > eps * eps:
                        nxt.append(q)
            cs = nxt
        ea = outline
        eb = np.roll(outline, -1, axis=0)
        for p in cs:
            for part in p.decompose():
                for loop in part.to_polygons():
                    loop = np.asarray(loop, dtype=np.float64)
                    if len(loop) < 3:
                        continue
                    if 0.5 * np.sum(U.cross2(loop, np.roll(loop, -1, axis=0))) < 0:
                        loop = loop[::-1]
                    vid = np.full(len(loop), -1, dtype=np.int64)
                    # a corner of the face is that corner; a point on one of its edges, a split
                    # of that edge (mean value weights do not hold on the boundary); else new
                    tol = 1e-9 * big
                    dc = np.linalg.norm(loop[:, None, :] - outline[None], axis=2)
                    at = dc.min(1) <= tol
                    vid[at] = scene.corner_verts[lo_c + dc.argmin(1)[at]]
                    ab = eb - ea
                    t = ((loop[:, None, :] - ea[None]) * ab[None]).sum(2) / (ab * ab).sum(1)[None]
                    t = np.clip(t, 0, 1)
                    de = np.linalg.norm(loop[:, None, :] - (ea[None] + ab[None] * t[..., None]), axis=2)
                    on = ~at & (de.min(1) <= tol)
                    for i in np.flatnonzero(on):
                        k = int(de[i].argmin())
                        c = lo_c + k
                        e = scene.corner_edge[c]
                        sp_e.append(e)
                        sp_t.append(t[i, k] if scene.corner_edge_forward[c] else 1 - t[i, k])
                        vid[i] = -2 - (len(sp_e) - 1)  # placeholder: split number
                    for i in np.flatnonzero(vid == -1):
                        in_f.append(f)
                        in_xy.append(loop[i])
                        vid[i] = -(1 << 40) - (len(in_f) - 1)  # placeholder: inner number
                    f_out.append(f)
                    loops.append(vid)
    # final ids: new splits after the old ones, so that old inner points shift by their count
    n_sp, n_in_old = len(sp_e), len(verts.inner_face)
    verts2 = Vertices(n0, np.concatenate([verts.split_edge, np.asarray(sp_e, dtype=np.int64)]),
                      np.concatenate([verts.split_t, np.asarray(sp_t, dtype=np.float64)]),
                      np.concatenate([verts.inner_face, np.asarray(in_f, dtype=np.int64)]),
                      np.concatenate([verts.inner_xy, np.asarray(in_xy, dtype=np.float64).reshape(-1, 2)]))

    def final(v):
        v = v.copy()
        inner_new = v <= -(1 << 40)
        split_new = (v <= -2) & ~inner_new
        old_inner = v >= n0 + ns
        v[old_inner] += n_sp
        v[split_new] = n0 + ns + (-2 - v[split_new])
        v[inner_new] = n0 + ns + n_sp + n_in_old + (-(1 << 40) - v[inner_new])
        return v

    loops = [final(v) for v in loops]
    regions = Regions(regions.face, regions.offsets, final(regions.vids), regions.cycle)
    sizes = np.array([len(x) for x in loops], dtype=np.int64)
    offs = np.zeros(len(loops) + 1, dtype=np.int64)
    np.cumsum(sizes, out=offs[1:])
    fb = Regions(np.asarray(f_out, dtype=np.int64), offs,
                 np.concatenate(loops) if loops else np.zeros(0, np.int64), np.full(len(loops), -1))
    lit_fb = _classify(scene, light, eps, tracer, fb, verts2, arr)
    keep = ~np.isin(regions.face, faces)
    kr = np.flatnonzero(keep)
    L = np.diff(regions.offsets)[kr]
    vk = regions.vids[regions.offsets[kr].repeat(L) + U.ragged_arange(L)]
    allL = np.concatenate([L, sizes])
    offs2 = np.zeros(len(allL) + 1, dtype=np.int64)
    np.cumsum(allL, out=offs2[1:])
    out = Regions(np.concatenate([regions.face[kr], fb.face]), offs2, np.concatenate([vk, fb.vids]),
                  np.full(len(allL), -1))
    return out, np.concatenate([lit_r[kr], lit_fb]), verts2


def _line_keys(q0, q1):
    """(point, unit direction) of the supporting line of each segment, the direction made unique."""
    d = q1 - q0
    d = d / np.maximum(np.linalg.norm(d, axis=1, keepdims=True), 1e-300)
    flip = (d[:, 0] < 0) | ((d[:, 0] == 0) & (d[:, 1] < 0))
    d[flip] *= -1
    # the point of the line closest to the origin, so that one line has one key
    a = q0 - d * U.rowdot(q0, d)[:, None]
    return np.concatenate([a, d], axis=1)


# ----------------------------------------------------------------- output
def _restore_missing(scene, light, eps, tracer, regions: Regions, lit_r, verts, arr):
    """Every input face keeps at least one piece: a face the split left with none (a sliver
    whose cycles measure zero area) comes back as its own polygon, classified like any piece."""
    miss = np.flatnonzero(np.bincount(regions.face, minlength=scene.n_faces) == 0)
    if miss.size == 0:
        return regions, lit_r
    k = scene.face_sizes[miss]
    add = Regions(miss, np.r_[0, np.cumsum(k)],
                  scene.corner_verts[scene.face_offsets[miss].repeat(k) + U.ragged_arange(k)],
                  np.full(len(miss), -1))
    lit_add = _classify(scene, light, eps, tracer, add, verts, arr)
    face = np.concatenate([regions.face, add.face])
    offs = np.concatenate([regions.offsets, regions.offsets[-1] + add.offsets[1:]])
    return (Regions(face, offs, np.concatenate([regions.vids, add.vids]),
                    np.concatenate([regions.cycle, add.cycle])), np.concatenate([lit_r, lit_add]))


def _drop_repeats(regions: Regions, lit_r, scene, verts, arr):
    """Output polygons never repeat a vertex in a row (triangulating a loop that touches itself
    can make a zero-area triangle (v, v, w)); pieces left with fewer than 3 corners or with no
    area (a triangle of three points in line) are dropped, unless they are all their face has (a
    degenerate input face passes through unchanged)."""
    n = np.diff(regions.offsets)
    rid = np.repeat(np.arange(len(n)), n)
    nxt = np.arange(len(rid)) + 1
    nxt[regions.offsets[1:] - 1] = regions.offsets[:-1]
    rep = regions.vids == regions.vids[nxt]
    _, xy = _region_xy(scene, regions, verts, arr)
    area = 0.5 * np.abs(np.bincount(rid, weights=U.cross2(xy, xy[nxt]), minlength=len(n)))
    flat = area <= (1e-3 * arr.eps) ** 2
    if not (rep.any() or flat.any()):
        return regions, lit_r
    n2 = n - np.bincount(rid[rep], minlength=len(n))
    whole = (n2 < 3) | flat  # nothing left: keep the piece only if it is its face's only one
    per_face = np.bincount(regions.face[~whole], minlength=scene.n_faces)
    keep_r = ~whole | ((per_face[regions.face] == 0) & _first_of_face(regions.face))
    keep_c = keep_r[rid] & (~rep | (n2 < 3)[rid])
    sizes = np.bincount(rid[keep_c], minlength=len(n))[keep_r]
    offs = np.zeros(len(sizes) + 1, dtype=np.int64)
    np.cumsum(sizes, out=offs[1:])
    return Regions(regions.face[keep_r], offs, regions.vids[keep_c], regions.cycle[keep_r]), lit_r[keep_r]


def _first_of_face(face):
    """True for the first region of each face (in region order)."""
    o = np.argsort(face, kind="stable")
    first = np.zeros(len(face), bool)
    fs = face[o]
    first[o[np.r_[True, fs[1:] != fs[:-1]]]] = True
    return first


def _assemble(scene: Scene, light, regions: Regions, lit_r, verts: Vertices, sk, eps) -> ShadowResult:
    V = scene.vertices
    E = scene.edges
    n0 = verts.n_orig
    ns = len(verts.split_t)
    # sort output faces by source face for locality
    order = np.argsort(regions.face, kind="stable")
    sizes = np.diff(regions.offsets)[order]
    offs = np.zeros(len(order) + 1, dtype=np.int64)
    np.cumsum(sizes, out=offs[1:])
    src = regions.offsets[order].repeat(sizes) + U.ragged_arange(sizes)
    vids = regions.vids[src]
    face = regions.face[order]
    lit = lit_r[order].astype(bool)
    cf = np.repeat(face, sizes)  # source face per output corner
    # ---- corner weights
    # original vertex: the source face's corner of that vertex
    NVk = np.int64(len(V) + 1)
    ckey = scene.corner_face * NVk + scene.corner_verts
    so = np.argsort(ckey)
    sk_sorted = ckey[so]

    def corner_of(f, v):
        k = f * NVk + v
        i = np.clip(np.searchsorted(sk_sorted, k), 0, len(so) - 1)
        return so[i]

    is_o = vids < n0
    is_s = (vids >= n0) & (vids < n0 + ns)
    is_i = vids >= n0 + ns
    nw = np.where(is_o, 1, np.where(is_s, 2, scene.face_sizes[cf]))
    woff = np.zeros(len(vids) + 1, dtype=np.int64)
    np.cumsum(nw, out=woff[1:])
    wc = np.zeros(int(woff[-1]), dtype=np.int64)
    ww = np.zeros(int(woff[-1]))
    io = np.flatnonzero(is_o)
    wc[woff[io]] = corner_of(cf[io], vids[io])
    ww[woff[io]] = 1.0
    isx = np.flatnonzero(is_s)
    e = verts.split_edge[vids[isx] - n0]
    t = verts.split_t[vids[isx] - n0]
    wc[woff[isx]] = corner_of(cf[isx], E[e, 0])
    ww[woff[isx]] = 1 - t
    wc[woff[isx] + 1] = corner_of(cf[isx], E[e, 1])
    ww[woff[isx] + 1] = t
    ii = np.flatnonzero(is_i)
    if ii.size:
        fi = cf[ii]
        xy = verts.inner_xy[vids[ii] - n0 - ns]
        k = scene.face_sizes[fi]
        rep = np.repeat(np.arange(len(ii)), k)
        cc = scene.face_offsets[fi].repeat(k) + U.ragged_arange(k)
        w = _mean_value_weights(scene, rep, cc, xy, len(ii))
        dst = woff[ii].repeat(k) + U.ragged_arange(k)
        wc[dst] = cc
        ww[dst] = w
    cw = CornerWeights(woff, wc, ww)
    # ---- vertex positions: original, edge splits, interior points (by their weights)
    used_inner = np.unique(vids[is_i]) if ii.size else np.zeros(0, dtype=np.int64)
    out_V = np.empty((verts.n, 3))
    out_V[:n0] = V
    if ns:
        out_V[n0 : n0 + ns] = (
            V[E[verts.split_edge, 0]] * (1 - verts.split_t)[:, None]
            + V[E[verts.split_edge, 1]] * verts.split_t[:, None]
        )
    n_weight_errors = 0
    if ii.size:
        pos3 = np.add.reduceat(
            V[scene.corner_verts[wc]] * ww[:, None], woff[:-1], axis=0
        )[ii]
        # self-check: the weights must put each interior point where the split found it (its
        # 2-D point on the face's plane); where they do not, the point keeps its plane position
        o, ax, ay = scene.face_frame
        on_plane = o[fi] + ax[fi] * xy[:, :1] + ay[fi] * xy[:, 1:]
        off = np.linalg.norm(pos3 - on_plane, axis=1) > eps
        n_weight_errors = int(len(np.unique(vids[ii][off])))
        pos3[off] = on_plane[off]
        out_V[vids[ii]] = pos3
    # ---- compact: drop unused split / interior vertices
    keep = np.zeros(verts.n, bool)
    keep[:n0] = True
    keep[vids] = True
    remap = np.cumsum(keep) - 1
    out_V = out_V[keep]
    cv = remap[vids]
    del used_inner
    # ---- facing
    n = scene.face_normals[face]
    q = scene.face_centroid[face]
    facing = light.plane_side(n, q) < 0
    # ---- boundary edges: output edges whose incident faces differ in lit state
    nxt = np.arange(len(cv)) + 1
    nxt[offs[1:] - 1] = offs[:-1]
    a, b = cv, cv[nxt]
    lo, hi = np.minimum(a, b), np.maximum(a, b)
    litc = np.repeat(lit, sizes)
    key = lo.astype(np.int64) * (len(out_V) + 1) + hi
    o2 = np.argsort(key, kind="stable")
    ks = key[o2]
    ls = litc[o2]
    grp = np.r_[True, ks[1:] != ks[:-1]]
    gid = np.cumsum(grp) - 1
    ng = int(gid[-1]) + 1 if gid.size else 0
    anyl = np.zeros(ng, bool)
    anys = np.zeros(ng, bool)
    np.logical_or.at(anyl, gid, ls)
    np.logical_or.at(anys, gid, ~ls)
    mixed = anyl & anys
    ku = ks[grp][mixed]
    bedges = np.stack([ku // (len(out_V) + 1), ku % (len(out_V) + 1)], axis=1)
    res = ShadowResult(out_V, offs, cv, lit, facing, face, cw, bedges, sk)
    res.stats["weight_errors"] = n_weight_errors
    return res


def _mean_value_weights(scene, rep, cc, xy, m):
    """Mean value coordinates of 2-D points inside their faces (exact for linear functions)."""
    c2d = scene.corner_2d()
    d = c2d[cc] - xy[rep]
    r = np.linalg.norm(d, axis=1)
    nx = scene.corner_next[cc]
    dn = c2d[nx] - xy[rep]
    rn = np.linalg.norm(dn, axis=1)
    cr = U.cross2(d, dn)
    dt = U.rowdot(d, dn)
    # tan(alpha/2) = cross / (r rn + d.dn): stable where the point is in line with a corner pair
    # (alpha = 0, where the form (r rn - d.dn) / cross divides rounding noise by rounding noise)
    den = r * rn + dt
    on_edge = den <= 1e-12 * r * rn  # alpha = pi: the point lies on this edge
    with np.errstate(divide="ignore", invalid="ignore"):
        tanh = np.where(on_edge, 0.0, cr / np.where(on_edge, 1.0, den))
    # previous corner's tan within each group
    k = np.bincount(rep, minlength=m)
    start = np.repeat(np.cumsum(k) - k, k)
    pos = np.arange(len(rep)) - start
    prev = start + (pos - 1) % np.repeat(k, k)
    nxt = start + (pos + 1) % np.repeat(k, k)
    w = (tanh[prev] + tanh) / np.maximum(r, 1e-300)
    s = np.bincount(rep, weights=w, minlength=m)
    w = w / np.where(np.abs(s[rep]) > 0, s[rep], 1.0)
    # a point on an edge takes the linear weights of its two corners, one on a corner that corner
    near = r <= 1e-14 * (1 + np.abs(c2d[cc]).max(1))
    on_edge &= ~near & ~near[nxt]
    if on_edge.any():
        g = np.zeros(m, bool)
        g[rep[on_edge]] = True
        first = np.flatnonzero(on_edge)
        first = first[np.r_[True, rep[first[1:]] != rep[first[:-1]]]]
        w = np.where(g[rep], 0.0, w)
        tot = r[first] + rn[first]
        w[first] = rn[first] / tot
        w[nxt[first]] = r[first] / tot
    if near.any():
        g = np.zeros(m, bool)
        g[rep[near]] = True
        w = np.where(g[rep], near.astype(float), w)
    return w
