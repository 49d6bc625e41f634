"""compute_shadows, the orchestration: setup -> intersections -> silhouettes -> skeleton (nodes,
arcs) -> split -> classify -> merge -> self-check -> output. Each phase lives in its own module."""

from __future__ import annotations

import threading
import time
from contextlib import contextmanager
from dataclasses import dataclass

import numpy as np

from . import _util as U
from . import grouping as G
from .arrangement import Arrangement, points_near_segments
from .assemble import assemble
from .check import area_check, fallback, restore_missing
from .classify import (
    _subset,
    classify,
    edge_intervals,
    manifold_edges,
    neighbours_on_edges,
    region_neighbours,
    smooth_edges,
    whole_face_pairs,
)
from .intersections import compute_ielements
from .lights import LIGHTS, Light
from .planarize import planarize
from .raycast import Tracer
from .regions import (
    Regions,
    drop_repeats,
    merge_equal,
    region_areas,
    region_xy,
    regions_of,
    segments_2d,
    split_faces,
)
from .result import ShadowResult
from .scene import Scene
from .skeleton import Segments, build_skeleton, edge_sides, face_parts, join_collinear, node_blockers
from .tolerances import Tolerances

DEFAULT_EPS_RELATIVE = 1e-5


_PHASE_START = {
    "setup": 0.0, "intersections": 0.08, "silhouettes": 0.28, "nodes": 0.31, "arcs": 0.43,
    "split": 0.47, "classify": 0.68, "merge": 0.94, "check": 0.95, "output": 0.96,
}
_PER_LIGHT = ("silhouettes", "nodes", "arcs")


class _Timer:
    """Seconds per phase, summed over the lights of a study; calls ``progress(phase, fraction)``
    at the start of every phase (a study's per-light phases name the step, "nodes (sun 3/17)")."""

    def __init__(self, progress=None):
        self.t = {}
        self.progress = progress
        self.step = None  # (k, n): the light whose skeleton is being built
        self._lock = threading.Lock()  # progress is reported from the threads of a study's steps

    def _fraction(self, name, step):
        f = _PHASE_START.get(name, 0.0)
        if step is None or step[1] <= 1:
            return name, f
        k, n = step
        # per-light phases share their span of the bar among the lights
        lo, hi = (_PHASE_START["silhouettes"], _PHASE_START["split"]) if name in _PER_LIGHT \
            else (_PHASE_START["classify"], _PHASE_START["merge"])
        return f"{name} (sun {k + 1}/{n})", lo + (hi - lo) * (k + (f - lo) / (hi - lo)) / n

    def report(self, name, k, n):
        """Progress within a phase that runs once per light (classification)."""
        if self.progress is not None and n > 1:
            with self._lock:
                self.progress(*self._fraction(name, (k, n)))

    @contextmanager
    def __call__(self, name):
        if self.progress is not None:
            with self._lock:
                self.progress(*self._fraction(name, self.step))
        t0 = time.perf_counter()
        yield
        self.t[name] = self.t.get(name, 0.0) + time.perf_counter() - t0

    def for_step(self, step) -> _Timer:
        """A timer for one light's phases (its own seconds; progress through this one's)."""
        t = _Timer(self.progress)
        t.step, t._lock = step, self._lock
        return t

    def add(self, other: _Timer) -> None:
        """Add another timer's seconds (a light's phases, timed on their own) to these."""
        for k, v in other.t.items():
            self.t[k] = self.t.get(k, 0.0) + v


def _light_free(scene: Scene, eps: float, timer):
    """What does not depend on the light: the planarized scene, the ray tracer (Embree's BVH)
    and the intersection elements. Kept on the Scene for the next run with the same eps (another
    light, each step of a sun study); a Scene is not to be changed once made."""
    cache = scene.__dict__.get("_light_free")
    if cache is not None and cache[0] == eps:
        tracer = cache[1][2]
        tracer.n_queries = tracer.n_rays = 0
        return cache[1]
    with timer("setup"):
        inner, back_map = planarize(scene, eps)
        tracer = Tracer(inner, eps)
    with timer("intersections"):
        iel = compute_ielements(inner, eps, tracer.tri_ids)
    out = (inner, back_map, tracer, iel)
    scene.__dict__["_light_free"] = (eps, out)
    return out


def _check_eps(scene: Scene, eps) -> float:
    if eps is None:
        eps = default_eps(scene)
    eps = float(eps)
    if not np.isfinite(eps) or eps <= 0:
        raise ValueError(f"eps must be a positive length, got {eps}")
    return eps


@dataclass
class _Pieces:
    """What the phases up to the self-check leave: the planarized scene and its map back, the
    pieces of every face with one lit flag per light (n, L), and each light's skeleton."""

    scene: Scene
    back_map: tuple | None
    tracer: Tracer
    iel: object
    arr: Arrangement
    regions: object
    lit: np.ndarray
    verts: object
    skeletons: list
    counts: dict


def _pieces(scene: Scene, lights: list, eps: float, timer, validate_nodes: bool = False) -> _Pieces:
    """setup -> intersections -> per light: silhouettes, skeleton -> one split of every light's
    segments -> per light: classify -> merge -> self-check. With several lights (the steps of a
    sun study) the split is the overlay of all their boundaries, so that every piece has one
    state under each light."""
    scene, back_map, tracer, iel = _light_free(scene, eps, timer)

    def skeleton_of(k):
        # each light's skeleton is its own: a study builds them side by side (U.parallel_map),
        # each with a timer of its own whose seconds are added to the run's
        t = timer.for_step((k, len(lights)))
        with t("silhouettes"):
            sides = edge_sides(scene, lights[k], eps)
        sk, segs = build_skeleton(scene, lights[k], eps, tracer, iel, t, sides)
        return sides, segs, sk, t

    built = U.parallel_map(skeleton_of, range(len(lights)))
    for *_, t in built:
        timer.add(t)
    sides_l, segs_l, sks = ([b[i] for b in built] for i in range(3))
    counts = {}
    if validate_nodes:
        with timer("validation"):
            counts["valid_nodes"] = int(node_blockers(sks[0], scene, lights[0], eps, tracer).valid.sum())
    with timer("split"):
        arr = Arrangement(scene, eps)
        # the split sees each light's collinear pieces end to end as one segment
        joined = U.parallel_map(lambda s: join_collinear(scene, s, eps), segs_l)
        if len(lights) == 1:
            sf, q0, q1 = segments_2d(scene, joined[0], eps)
            graph, verts, cyc, island_faces = split_faces(arr, sf, q0, q1)
        else:
            segs, member = _union(joined)
            sf, q0, q1, kept = segments_2d(scene, segs, eps, with_index=True)
            graph, verts, cyc, island_faces, src = split_faces(arr, sf, q0, q1, sources=True)
            # the union's segment of each sub-edge, then each light's sub-edges
            on_light = _sub_edges_per_light(src, kept, member, len(segs.face), scene.n_faces, verts)
    with timer("classify"):
        regions = regions_of(scene, cyc, verts, arr, island_faces)
        lit = np.zeros((len(regions.face), len(lights)), bool)
        n_fast = n_cell = 0
        if len(lights) > 1:
            areas = region_areas(scene, regions, verts, arr)
            shared = _shared_edges(scene, regions, verts, arr, areas)
        if len(lights) == 1:
            # the pairs are made while the regions seen edge-on are voted on beside them
            lit[:, 0], n_fast, n_cell = classify(
                scene, lights[0], eps, tracer, regions, verts, arr,
                lambda: region_neighbours(scene, eps, sides_l[0], segs_l[0], regions, verts))
        else:
            # each step's segments among the union's (as the split saw them), and every edge
            # end near one of the union's segments, once: a step's ends near its own segments
            # are those near one of its rows (the pairs are each a distance test of their own)
            at_kept = np.full(len(segs.face), -1)
            at_kept[kept] = np.arange(len(kept))
            rows = [r[r >= 0] for r in (at_kept[m] for m in member)]
            shared.near_end, shared.near_seg, _ = points_near_segments(
                shared.end_face, shared.end_xy, sf, q0, q1, 2 * Tolerances(eps).merge_points)
            shared.seg_face = sf

            def step(k):  # each step's flags are its own: the steps run side by side
                timer.report("classify", k, len(lights))
                return _classify_step(scene, lights[k], eps, tracer, regions, verts, arr,
                                      sides_l[k], segs_l[k], shared, on_light[k], rows[k])

            for k, (lit_k, nf, nc) in enumerate(U.parallel_map(step, range(len(lights)))):
                lit[:, k] = lit_k
                n_fast += nf
                n_cell += nc
    with timer("merge"):
        regions, lit = merge_equal(arr, graph, verts, cyc, regions, lit)
        regions, lit = restore_missing(scene, lights, eps, tracer, regions, lit, verts, arr)
    with timer("check"):
        # the invariant: the pieces of every face cover it; a face that fails is split again by a
        # fallback that cannot lose area (the lines of its segments, cut with manifold3d)
        areas = region_areas(scene, regions, verts, arr)
        bad = area_check(scene, regions, arr, areas)
        if bad.size:
            regions, lit, verts = fallback(scene, lights, eps, tracer, arr, regions, lit, verts,
                                           bad, sf, q0, q1)
            areas = None
    with timer("output"):
        regions, lit = drop_repeats(regions, lit, scene, verts, arr, areas)
    counts.update(
        boundary_segments=int(len(sf)),
        split_faces=int(len(np.unique(sf))),
        triangulated_island_faces=int(len(island_faces)),
        fallback_faces=int(len(bad)),
        single_ray_regions=n_fast,
        cell_regions=n_cell,
    )
    return _Pieces(scene, back_map, tracer, iel, arr, regions, lit, verts, sks, counts)


@dataclass
class _Shared:
    """The edges that two pieces of one face share (light-independent: made once per study):
    the two pieces, the edge's key (face, lower vertex id, higher vertex id), its end points in
    the face's frame (p at the lower vertex id, q at the higher); and each piece's mean width
    (2 area / perimeter)."""

    ra: np.ndarray
    rb: np.ndarray
    key: np.ndarray
    p: np.ndarray
    q: np.ndarray
    width: np.ndarray
    on_pieces: tuple = ()  # classify.edge_intervals of the pieces on two-face welded edges
    on_faces: tuple = ()  # the same of the whole input faces
    by_area: np.ndarray = None  # the pieces by area, largest first (ties: lower index first)
    area_rank: np.ndarray = None  # each piece's place in by_area
    length: np.ndarray = None  # each shared edge's length
    folded: np.ndarray = None  # per piece: its outline folds back on itself (joins no cell)
    end_id: np.ndarray = None  # (2, n) each shared edge's two ends (p, q) in end_face/end_xy
    end_face: np.ndarray = None  # the ends, each (face, vertex) once: their face
    end_xy: np.ndarray = None  # and their point in its frame
    near_end: np.ndarray = None  # pairs (end, segment of the union) within 2 x the merge
    near_seg: np.ndarray = None  # tolerance of each other (the union's 2-D segments, as split)
    seg_face: np.ndarray = None  # the face of each of those segments


def _shared_edges(scene, regions, verts, arr, areas) -> _Shared:
    n = np.diff(regions.offsets)
    rid = np.repeat(np.arange(len(n)), n)
    nxt = G.next_in_rows(regions.offsets)
    u, v = regions.vids, regions.vids[nxt]
    nv = verts.n + 1
    key = G.pack_keys(regions.face[rid], np.minimum(u, v), np.maximum(u, v), bounds=(scene.n_faces, nv, nv))
    _, xy = region_xy(scene, regions, verts, arr)
    perim = np.bincount(rid, weights=U.norm(xy[nxt] - xy), minlength=len(n))
    o = np.argsort(key, kind="stable")
    ks = key[o]
    same = np.flatnonzero(ks[1:] == ks[:-1])  # an edge of two pieces (more only when degenerate)
    i, j = o[same], o[same + 1]
    keep = rid[i] != rid[j]
    i, j = i[keep], j[keep]
    # the pieces' and faces' edges on welded edges of two faces, for every step's neighbour
    # pairs (each step keeps those on its smooth edges: the same pairs as region_neighbours)
    man = manifold_edges(scene)
    faces = Regions(np.arange(scene.n_faces), scene.face_offsets, scene.corner_verts,
                    np.full(scene.n_faces, -1))
    # pieces whose outline folds back on itself (a spike: two consecutive edges at more than
    # about 179 degrees): where near-parallel segments of several steps meet, the overlay's
    # cycles can fold, and such a piece may lie on both sides of a step's segment
    prv = G.prev_in_rows(regions.offsets)
    e_in, e_out = xy - xy[prv], xy[nxt] - xy
    spike = (U.rowdot(e_in, e_out) < 0) & (np.abs(U.cross2(e_in, e_out))
                                            <= 0.02 * U.norm(e_in) * U.norm(e_out))
    folded = np.bincount(rid[spike], minlength=len(n)) > 0
    by_area = np.argsort(-areas, kind="stable")
    area_rank = np.empty(len(by_area), np.int64)
    area_rank[by_area] = np.arange(len(by_area))
    # the ends in the key's order: p at the lower vertex id, q at the higher (each step looks up
    # the ends by (face, vertex), taken from the key)
    up = (u[i] < v[i])[:, None]
    p, q = np.where(up, xy[i], xy[nxt[i]]), np.where(up, xy[nxt[i]], xy[i])
    # the edges' ends, each (face, vertex) once, for every step's test of ends near its segments
    ki = key[i]
    ue, first, inv = np.unique(np.r_[ki // nv, ki // (nv * nv) * nv + ki % nv], return_index=True,
                               return_inverse=True)
    return _Shared(rid[i], rid[j], ki, p, q, 2 * areas / np.maximum(perim, 1e-300),
                   edge_intervals(scene, regions, verts, man), edge_intervals(scene, faces, verts, man),
                   by_area, area_rank, U.norm(q - p), folded, inv.reshape(2, -1), ue // nv,
                   np.r_[p, q][first])


def _sub_edges_per_light(src, kept, member, n_union, n_faces, verts) -> list:
    """For each light, the sorted keys of the arrangement's constraint sub-edges that lie on one
    of its segments. ``src``: sub-edges (face, u, v, index into the kept segments); ``kept``:
    the union's index of each kept segment; ``member``: per light, its segments' union indices."""
    face, u, v, seg = src
    useg = kept[seg]
    # sub-edges grouped by union segment
    o = np.argsort(useg, kind="stable")
    starts = np.searchsorted(useg[o], np.arange(n_union + 1))
    nv = verts.n + 1
    keys = G.pack_keys(face[o], np.minimum(u, v)[o], np.maximum(u, v)[o], bounds=(n_faces, nv, nv))
    out = []
    for m in member:
        m = np.unique(m)
        c, _ = G.csr_gather(starts, m)
        out.append(np.unique(keys[c]))
    return out


def _classify_step(scene, light, eps, tracer, regions, verts, arr, sides, segs, shared: _Shared,
                   on_keys, rows):
    """Lit flags of the overlay's pieces under one light of several, classifying each of the
    light's own cells once. The state changes only across the light's segments, so:
    - a face that receives none of them is classified once, as a whole;
    - in the faces it splits, pieces joined by a shared edge form one cell when the edge is a
      sub-edge of none of the light's segments (``on_keys``: those that are) and both its ends
      lie farther than 2 x the merge tolerance from each of them (an edge that lies on such a
      segment, or was snapped beside it, joins nothing: more cells, never fewer); each cell is
      classified by its largest piece;
    - a cell of pieces thinner than that tolerance (slivers between the segment and another
      light's segment a few eps away: any state is right within eps, and their rays all graze;
      or between two other lights' lines) takes the state of the cell across its longest edge
      that is not on the segment, through a chain of slivers if need be; across an edge on the
      segment only when all its edges are.
    Neighbour pairs for the classifier's cross-checks are the pieces' pairs, mapped to cells."""
    # the faces with segments and the ends near them: from the light's segments as the split
    # joined them (the same points, fewer segments), its ``rows`` of the union's 2-D segments;
    # the smooth edges from the pieces themselves
    has = np.zeros(scene.n_faces, bool)
    has[shared.seg_face[rows]] = True
    own_mask = has[regions.face]
    tol = 2 * Tolerances(eps).merge_points
    on = G.in_sorted(shared.key, on_keys)  # on_keys: sorted (np.unique)
    # a folded piece may straddle a segment: it joins no cell, and is classified on its own
    cand = np.flatnonzero(own_mask[shared.ra] & ~on & ~shared.folded[shared.ra] & ~shared.folded[shared.rb])
    # the ends of those edges near one of the light's segments (2 x the merge tolerance)
    ea, eb = shared.end_id[0, cand], shared.end_id[1, cand]
    mine = np.zeros(len(shared.seg_face), bool)
    mine[rows] = True
    near_v = np.zeros(len(shared.end_face), bool)
    near_v[shared.near_end[mine[shared.near_seg]]] = True
    near = near_v[ea] | near_v[eb]
    link = cand[~near]
    lab = G.components(len(regions.face), shared.ra[link], shared.rb[link])
    own = np.flatnonzero(own_mask)
    _, cell = np.unique(lab[own], return_inverse=True)
    cell = cell.reshape(-1)
    n_cells = int(cell.max()) + 1 if len(cell) else 0
    cell_of = np.full(len(regions.face), -1)
    cell_of[own] = cell
    # sliver cells and their donors: the cell across their longest edge that is not on a
    # segment of this light (any edge, when all are), if that cell is no sliver; a sliver with
    # only slivers around it takes a neighbour sliver that has a donor (rounds, as many as the
    # longest chain of slivers needs, up to the cap), then follows the chain to its end
    thin = np.bincount(cell, weights=shared.width[own] > tol, minlength=n_cells) == 0
    e_in = np.flatnonzero(own_mask[shared.ra])
    ca, cb = cell_of[shared.ra[e_in]], cell_of[shared.rb[e_in]]
    L = shared.length[e_in]
    src_all, dst_all, w_all = np.r_[ca, cb], np.r_[cb, ca], np.r_[L, L]
    on_all = np.r_[on[e_in], on[e_in]]
    ok = (src_all != dst_all) & thin[src_all]
    # a sliver with an edge off the light's segments takes its state through such edges only,
    # in whichever round a neighbour across one has a state (an edge on a segment, even to a
    # cell with a state, crosses the boundary: between two other steps' lines 0.5 mm apart, a
    # sliver took the shadow below a roof's shadow line for the lit wedge above it)
    has_off = np.bincount(src_all[ok & ~on_all], minlength=n_cells) > 0
    ok &= ~on_all | ~has_off[src_all]
    src_all, dst_all, w_all = src_all[ok], dst_all[ok], w_all[ok]
    donor = np.full(n_cells, -1)
    has_state = ~thin  # cells whose state is known once the solo cells are classified
    for _ in range(Tolerances(eps).sliver_rounds):
        ok = (donor[src_all] < 0) & has_state[dst_all]
        if not ok.any():
            break
        src_c, dst_c, w = src_all[ok], dst_all[ok], w_all[ok]
        o = np.lexsort((-w, src_c))
        first = o[G.group_starts(src_c[o])]
        donor[src_c[first]] = dst_c[first]
        has_state[src_c[first]] = True
    stand = np.where(donor >= 0, donor, np.arange(n_cells))
    for _ in range(Tolerances(eps).merge_rounds):  # pointer jumping to the chain's end
        nxt = stand[stand]
        if np.array_equal(nxt, stand):
            break
        stand = nxt
    solo = np.flatnonzero(donor < 0)  # the cells classified by rays
    # the largest piece of each cell (the first in the study's order by area, largest first)
    first_rank = np.full(n_cells, len(shared.by_area))
    np.minimum.at(first_rank, cell, shared.area_rank[own])
    rep = shared.by_area[first_rank]
    whole = np.unique(regions.face[~own_mask])
    corners, k = G.csr_gather(scene.face_offsets, whole)
    whole_vids = scene.corner_verts[corners]

    def with_whole(r):
        return Regions(np.r_[r.face, whole], np.r_[r.offsets, r.offsets[-1] + np.cumsum(k)],
                       np.r_[r.vids, whole_vids], np.r_[r.cycle, np.full(len(whole), -1)])

    # neighbour pairs: of every piece (own pieces, and whole faces), mapped to the classified
    # cells; a sliver cell has none (its donor lies across the segment: a pair would cross-check
    # the donor against what lies beyond the sliver)
    # (region_neighbours of with_whole(_subset(regions, own)), from the study's edge intervals)
    smooth = smooth_edges(scene, eps, sides, segs)
    at = np.full(len(regions.face), -1)
    at[own] = np.arange(len(own))
    at_face = np.full(scene.n_faces, -1)
    at_face[whole] = len(own) + np.arange(len(whole))
    # two whole faces on a smooth edge pair up directly (as in region_neighbours); the intervals
    # are looked at on the other smooth edges
    rest, (fa, fb), _ = whole_face_pairs(scene, eps, smooth, at_face >= 0)
    kp = own_mask[shared.on_pieces[2]] & rest[shared.on_pieces[0]]
    kf = (at_face[shared.on_faces[2]] >= 0) & rest[shared.on_faces[0]]
    iv = [np.r_[x[kp], y[kf]] for x, y in zip(shared.on_pieces, shared.on_faces, strict=True)]
    iv[2] = np.r_[at[shared.on_pieces[2][kp]], at_face[shared.on_faces[2][kf]]]
    a, b = neighbours_on_edges(scene, eps, rest, tuple(iv))
    a, b = np.r_[a, at_face[fa]], np.r_[b, at_face[fb]]
    idx = np.full(n_cells, -1)
    idx[solo] = np.arange(len(solo))
    to_sub = np.r_[idx[cell], len(solo) + np.arange(len(whole))]
    sa, sb = to_sub[a], to_sub[b]
    keep = (sa != sb) & (sa >= 0) & (sb >= 0)
    nbrs = G.unique_pairs(np.minimum(sa, sb)[keep], np.maximum(sa, sb)[keep])
    lit_sub, n_fast, n_cell = classify(scene, light, eps, tracer,
                                       with_whole(_subset(regions, rep[solo])), verts, arr, nbrs)
    face_lit = np.zeros(scene.n_faces, bool)
    face_lit[whole] = lit_sub[len(solo):]
    lit = face_lit[regions.face]
    cell_lit = np.zeros(n_cells, bool)
    cell_lit[solo] = lit_sub[:len(solo)]
    cell_lit = cell_lit[stand]
    lit[own] = cell_lit[cell]
    return lit, n_fast, n_cell


def _union(segs_l: list):
    """The segments of several lights, one copy of each (i-edges are every light's segments),
    and for each light the union's indices of its segments."""
    face = np.concatenate([s.face for s in segs_l])
    p0 = np.concatenate([s.p0 for s in segs_l])
    p1 = np.concatenate([s.p1 for s in segs_l])
    # the union in first-seen order: equal rows have one face, so each part of the faces (side
    # by side) finds its own; the firsts of all parts in order, each row's group among them
    parts = face_parts(face)
    found = U.parallel_map(lambda ix: G.first_of_equal_rows(np.c_[face[ix], p0[ix], p1[ix]]), parts)
    f = np.sort(np.concatenate([ix[fi] for ix, (fi, _) in zip(parts, found, strict=True)]))
    idx = np.empty(len(face), np.int64)
    for ix, (fi, inv) in zip(parts, found, strict=True):  # one pass per part (a thread's)
        idx[ix] = np.searchsorted(f, ix[fi])[inv]
    bounds = np.cumsum([0] + [len(s.face) for s in segs_l])
    member = [idx[a:b] for a, b in zip(bounds[:-1], bounds[1:], strict=True)]
    return Segments(face[f], p0[f], p1[f]), member


def _to_user(res, back_map) -> None:
    """Source faces and corners of a result made on the planarized scene, in the user's scene."""
    if back_map is not None:
        face_src, corner_src = back_map
        res.source_face = face_src[res.source_face]
        res.corner_weights.corners = corner_src[res.corner_weights.corners]


def default_eps(scene: Scene) -> float:
    """The default eps: 1e-5 times the diagonal of the scene's bounding box."""
    return DEFAULT_EPS_RELATIVE * scene.diagonal


def compute_shadows(
    scene: Scene, light: Light, eps: float | None = None, progress=None, validate_nodes: bool = False
) -> ShadowResult:
    """Exact cast shadows of a sun or point lamp on every face of the scene (see README).

    ``progress(phase, fraction)``, if given, is called at the start of every phase; it may raise
    :class:`Cancelled` (or any exception) to stop the computation, which then returns nothing.
    ``validate_nodes`` also traces every skeleton node's line (its blockers, counted in
    ``stats["valid_nodes"]``); the result does not depend on it."""
    if not isinstance(scene, Scene):
        raise ValueError("scene must be a robust_skeleton.Scene")
    if not isinstance(light, tuple(LIGHTS.values())):
        names = " or ".join(c.__name__ for c in LIGHTS.values())
        raise ValueError(f"light must be a {names}")
    eps = _check_eps(scene, eps)
    timer = _Timer(progress)
    t_all = time.perf_counter()
    p = _pieces(scene, [light], eps, timer, validate_nodes)
    sk = p.skeletons[0]
    with timer("output"):
        res = assemble(p.scene, light, p.regions, p.lit[:, 0], p.verts, sk, eps)
        _to_user(res, p.back_map)
    res.eps = eps
    if progress is not None:
        progress("done", 1.0)
    st = res.stats
    st.update(
        faces_in=scene.n_faces,
        non_planar_faces=_non_planar(p.back_map),
        faces_out=res.n_faces,
        silhouette_edges=len(sk.silhouette_edges),
        candidate_nodes=sk.n_candidate_nodes,
        nodes=sk.n_nodes,
        arcs=sk.n_arcs,
        crossing_pairs=int(sk.n_crossing_pairs),
        i_edges=int(len(p.iel.edge_p0)),
        i_vertices=int(len(p.iel.vert_t)),
        **p.counts,
        rays=int(p.tracer.n_rays),
        ray_batches=int(p.tracer.n_queries),
        seconds={k: round(v, 4) for k, v in timer.t.items()},
        total_seconds=round(time.perf_counter() - t_all, 4),
    )
    return res


def _non_planar(back_map) -> int:
    return 0 if back_map is None else int(np.sum(np.bincount(back_map[0]) > 1))
