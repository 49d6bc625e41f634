"""Lit or shadowed. In: Regions. Out: one flag per region, from shadow rays cast from sample
points inside it (grazing contacts decided by the seed's rules in raycast.Tracer)."""

from __future__ import annotations

import numpy as np

from . import _util as U
from . import grouping as G
from .raycast import Tracer
from .regions import Regions, region_xy
from .tolerances import Tolerances


def sample_points(scene, regions: Regions, verts, arr, ranks=(0, 3), fracs=(0.5,), only=None,
                  jitter=False, clearance=False):
    """Points strictly inside each region (or each region flagged in ``only``): from the
    midpoints of its edges of length rank ranks[0] .. ranks[1] - 1 (longest first), a fraction
    ``fracs`` of the way to the nearest boundary crossing along the inward normal. With
    ``jitter``, the start along the edge and the fraction are drawn (reproducibly) from 0.3-0.7,
    so that points of a regular grid of faces do not all line up with the scene's lattice.
    Returns (region, point), and with ``clearance`` also each point's distance to its region's
    outline."""
    if only is not None:
        idx = np.flatnonzero(only)
        out = sample_points(scene, _subset(regions, idx), verts, arr, ranks, fracs, None, jitter,
                            clearance)
        return (idx[out[0]],) + out[1:]
    rf, xy = region_xy(scene, regions, verts, arr)
    n = np.diff(regions.offsets)
    ridx = np.repeat(np.arange(len(n)), n)
    nxt = G.next_in_rows(regions.offsets)
    e = G.take_rows(xy, nxt) - xy
    L = U.norm(e)
    # region orientation (positive = CCW); unsplit faces are CCW in their frame by construction
    area = np.bincount(ridx, weights=U.cross2(xy, G.take_rows(xy, nxt)), minlength=len(n))
    sgn = np.where(area >= 0, 1.0, -1.0)
    if ranks[1] <= 4 and n.all() and np.isfinite(L).all():
        rank = G.top_ranks_in_rows(L, regions.offsets, ranks[1], ridx)  # the lexsort's ranks below
    else:
        o = np.lexsort((-L, ridx))
        rank = np.empty(len(o), dtype=np.int64)
        rank[o] = np.arange(len(o)) - np.repeat(regions.offsets[:-1], n)
    sel = (rank >= ranks[0]) & (rank < ranks[1])
    pick = np.tile(np.flatnonzero(sel), len(fracs))
    frac = np.repeat(np.asarray(fracs, dtype=np.float64), int(sel.sum()))
    sr = ridx[pick]
    along = np.full(len(pick), 0.5)
    if jitter:
        rng = np.random.default_rng(20261214)
        along = rng.uniform(0.3, 0.7, len(pick))
        frac = rng.uniform(0.3, 0.7, len(pick))
    m = G.take_rows(xy, pick) + along[:, None] * G.take_rows(e, pick)
    nin = np.stack([-e[pick, 1], e[pick, 0]], axis=1) / np.maximum(L[pick], 1e-300)[:, None]
    nin *= sgn[sr, None]
    # nearest crossing of the inward ray with the region's other edges, and the distance to the
    # outline (in chunks of picks: every pick meets every edge of its region)
    cnt = n[sr]
    tmin = np.full(len(pick), np.inf)
    dmin = np.full(len(pick), np.inf) if clearance else None
    for sl in G.weight_chunks(cnt):
        c = cnt[sl]
        s_rep = np.repeat(np.arange(sl.start, sl.stop), c)
        ed = regions.offsets[sr[sl]].repeat(c) + G.ragged_arange(c)
        a = G.take_rows(xy, ed)
        b = G.take_rows(xy, nxt[ed])
        mm = G.take_rows(m, s_rep)
        dd = G.take_rows(nin, s_rep)
        ab = b - a
        den = U.cross2(dd, ab)
        with np.errstate(divide="ignore", invalid="ignore"):
            t = U.cross2(a - mm, ab) / den
            u = U.cross2(a - mm, dd) / den
        hit = (ed != pick[s_rep]) & (np.abs(den) > 1e-300) & (t > 0) & (u >= 0) & (u <= 1)
        np.minimum.at(tmin, s_rep[hit], t[hit])
        tmin[sl] = np.where(np.isfinite(tmin[sl]), tmin[sl], L[pick[sl]])
        if clearance:  # the chunk's picks are complete: their points are known
            p_sl = m[sl] + nin[sl] * (frac[sl] * tmin[sl])[:, None]
            d, _ = G.point_segment_distance(G.take_rows(p_sl, s_rep - sl.start), a, b)
            np.minimum.at(dmin, s_rep, d)
    pts = m + nin * (frac * tmin)[:, None]
    f = regions.face[sr]
    o3, ax, ay = scene.face_frame
    P3 = G.take_rows(o3, f) + G.take_rows(ax, f) * pts[:, :1] + G.take_rows(ay, f) * pts[:, 1:]
    if not clearance:
        return sr, P3
    return sr, P3, dmin


def region_neighbours(
    scene, eps: float, sides, segs, regions: Regions, verts
) -> tuple[np.ndarray, np.ndarray]:
    """Pairs of regions (a, b) that should have one lit state: they share more than 2 eps of a
    welded edge where the surface goes on smoothly as seen from the light (exactly two faces,
    one on each side of the edge: neither a silhouette, nor a fold, nor a seam with a third
    face, nor a face seen edge-on) and along which no boundary segment runs. The lit state
    changes only across boundary segments (i-edges are segments too) and silhouettes, except
    within eps: pieces whose rays graze (near a smooth mesh's terminator) may still differ, so
    the classifier uses these pairs to cross-check clear rays, never to share a vote."""
    smooth = smooth_edges(scene, eps, sides, segs)
    # two faces that receive no segment and are one region each: their one interval on a
    # smooth edge between them is the whole edge, so they pair up when the edge is longer than
    # the two margins; the intervals are looked at only on the other smooth edges
    nf = scene.n_faces
    whole = np.bincount(regions.face, minlength=nf) == 1
    whole[segs.face] = False
    reg_of = np.full(nf, -1)
    reg_of[regions.face] = np.arange(len(regions.face))
    rest, (fa, fb), (ga, gb) = whole_face_pairs(scene, eps, smooth, whole)
    near = np.zeros(nf, bool)
    near[ga] = near[gb] = True
    idx = np.flatnonzero(near[regions.face])
    a, b = neighbours_on_edges(scene, eps, rest, edge_intervals(scene, _subset(regions, idx), verts, rest))
    ra, rb = reg_of[fa], reg_of[fb]
    return G.unique_pairs(np.r_[idx[a], np.minimum(ra, rb)], np.r_[idx[b], np.maximum(ra, rb)])


def whole_face_pairs(scene, eps: float, smooth: np.ndarray, whole: np.ndarray):
    """Two faces that are one region each (``whole``) on a smooth welded edge: their one interval
    on it is the whole edge, so they pair up when the edge is longer than the two margins.
    Returns ``smooth`` without those edges (where the intervals are still to be looked at), the
    face pairs (a, b) that join, and the two faces of each edge left (a, b)."""
    wid, f0, f1, e0, e1 = _two_faces(scene, smooth)
    L = np.maximum(scene.edge_lengths[e0], scene.edge_lengths[e1])
    direct = whole[f0] & whole[f1]
    fast = direct & (L > 2 * Tolerances(eps).merge_points)
    rest = smooth.copy()
    rest[wid[direct]] = False
    return rest, (f0[fast], f1[fast]), (f0[~direct], f1[~direct])


def _two_faces(scene, smooth: np.ndarray):
    """Per welded edge flagged in ``smooth`` (each of exactly two faces' corners): the edge, its
    two faces, and the scene edges of their corners on it."""
    cw_s, order = scene._corners_by_welded_edge  # the corners by welded edge (stable), once
    keep = cw_s >= 0
    keep[keep] = smooth[cw_s[keep]]
    o = order[keep]
    pair = scene.corner_face[o].reshape(-1, 2)
    return cw_s[keep][::2], pair[:, 0], pair[:, 1], scene.corner_edge[o[::2]], scene.corner_edge[o[1::2]]


def manifold_edges(scene) -> np.ndarray:
    """Welded edges of exactly two faces' corners (light-independent: the superset of
    :func:`smooth_edges` under any light)."""
    return scene.two_face_welded_edges.copy()


def smooth_edges(scene, eps: float, sides, segs) -> np.ndarray:
    """Per welded edge: the surface goes on smoothly across it as seen from the light (see
    :func:`region_neighbours`), and no boundary segment runs along it."""
    V = scene.vertices
    rep, pos, neg = sides
    cw_all = scene.corner_welded_edge
    okc = cw_all >= 0
    smooth = scene.two_face_welded_edges & (pos == 1) & (neg == 1)
    # a segment running along a face edge over more than a point: a boundary there, which no
    # region edge shows. The segment may lie inside the edge, hold the edge (a segment along two
    # collinear edges of a face, at a T-vertex), or overlap one end of it.
    m = Tolerances(eps).merge_points
    pad = m * (1 + 1e-9)
    # only the segments of faces with an edge still smooth, each against those edges of its face
    has = np.zeros(scene.n_faces, bool)
    has[scene.corner_face[okc][smooth[cw_all[okc]]]] = True
    seg = np.flatnonzero(has[segs.face])
    k = scene.face_sizes[segs.face[seg]]
    for sl in G.weight_chunks(k):  # every such segment against every edge of its face
        rs = seg[np.repeat(np.arange(sl.start, sl.stop), k[sl])]
        c = scene.face_offsets[segs.face[rs]] + G.ragged_arange(k[sl])
        w = cw_all[c]
        keep = np.flatnonzero((w >= 0) & smooth[np.maximum(w, 0)])
        rs, c = rs[keep], c[keep]
        a = G.take_rows(V, scene.corner_verts[c])
        b = G.take_rows(V, scene.corner_verts[scene.corner_next[c]])
        s0, s1 = segs.p0[rs], segs.p1[rs]
        # boxes farther apart than m on an axis (with a margin for rounding): no point of one
        # lies within m of the other
        near = G.row_all((np.minimum(s0, s1) <= np.maximum(a, b) + pad)
                         & (np.minimum(a, b) <= np.maximum(s0, s1) + pad))
        c, a, b, s0, s1 = c[near], a[near], b[near], s0[near], s1[near]
        pts = (s0, s1, a, b)
        on = (G.point_segment_distance(s0, a, b)[0] <= m, G.point_segment_distance(s1, a, b)[0] <= m,
              G.point_segment_distance(a, s0, s1)[0] <= m, G.point_segment_distance(b, s0, s1)[0] <= m)
        # points near both the segment and the edge; two of them apart cover what lies between
        along = on[0] & on[1]
        for i, j in ((2, 3), (0, 2), (0, 3), (1, 2), (1, 3)):
            along |= on[i] & on[j] & (U.norm(pts[i] - pts[j]) > m)
        smooth[cw_all[c[along]]] = False
    return smooth


def edge_intervals(scene, regions: Regions, verts, smooth: np.ndarray) -> tuple:
    """The edges of every region that lie on a face edge whose welded edge is flagged in
    ``smooth``: (welded edge, face, region, scene edge, t_u, t_v), by region then corner (in
    chunks of regions: every region edge is looked at, the few on such edges are kept)."""
    E = scene.edges
    # keys face * n_edges + edge, in int64 (below 2^62 for any mesh with int32 indices)
    fe_s = np.sort(scene.corner_face.astype(np.int64) * len(E) + scene.corner_edge)
    n = np.diff(regions.offsets)
    parts = [_on_smooth_edges(scene, regions, verts, smooth, fe_s, sl) for sl in G.weight_chunks(n)]
    if not parts:
        z = np.zeros(0, np.int64)
        return z, z, z, z, np.zeros(0), np.zeros(0)
    return tuple(np.concatenate(c) for c in zip(*parts, strict=True))


def neighbours_on_edges(scene, eps: float, smooth: np.ndarray,
                        intervals: tuple) -> tuple[np.ndarray, np.ndarray]:
    """The pairs of :func:`region_neighbours` from the regions' edges on smooth welded edges
    (:func:`edge_intervals`): two regions of the two faces of such an edge whose intervals on it
    hold each other's middle, at least the merge tolerance inside."""
    E = scene.edges
    w, f, r, e, tu, tv = intervals
    if not len(w):
        z = np.zeros(0, np.int64)
        return z, z
    flip = scene.weld[E[e, 0]] > scene.weld[E[e, 1]]
    tu, tv = np.where(flip, 1 - tu, tu), np.where(flip, 1 - tv, tv)
    lo, hi = np.minimum(tu, tv), np.maximum(tu, tv)
    L = scene.edge_lengths[e]
    margin = Tolerances(eps).merge_points / np.maximum(L, 1e-300)
    # the other face of each smooth welded edge
    wid, f0, f1, _, _ = _two_faces(scene, smooth)
    other = np.full(len(smooth), -1)
    first = np.full(len(smooth), -1)
    first[wid], other[wid] = f0, f1
    g = np.where(f == first[w], other[w], first[w])
    # intervals sorted by (welded edge, face, start): look up the other face's interval holding
    # each interval's middle, at least margin inside it
    keys = G.pack_keys(np.r_[w, w], np.r_[f, np.maximum(g, 0)], bounds=(len(smooth), scene.n_faces))
    grp, qg = keys[: len(w)], keys[len(w):]
    ug, gi = np.unique(grp, return_inverse=True)
    key = 2.0 * gi.ravel() + lo
    o = np.argsort(key, kind="stable")
    key_s, hi_s, r_s = key[o], hi[o], r[o]
    pg = np.clip(np.searchsorted(ug, qg), 0, len(ug) - 1)
    has = (ug[pg] == qg) & (g >= 0) & (hi - lo > 2 * margin)
    mid = 0.5 * (lo + hi)
    qkey = 2.0 * pg + mid
    j = np.searchsorted(key_s, qkey, side="right") - 1
    jc = np.clip(j, 0, len(key_s) - 1)
    good = has & (j >= 0) & (np.floor(key_s[jc] / 2.0) == pg) & (key_s[jc] - 2.0 * pg < mid - margin) \
        & (hi_s[jc] > mid + margin)
    return G.unique_pairs(np.minimum(r[good], r_s[jc[good]]), np.maximum(r[good], r_s[jc[good]]))


def _on_smooth_edges(scene, regions: Regions, verts, smooth: np.ndarray, fe_s: np.ndarray, sl: slice):
    """The edges (u -> v) of regions ``sl`` that lie on one of their face's edges whose welded
    edge is ``smooth``: (welded edge, face, region, scene edge, t_u, t_v along the scene edge).
    ``fe_s``: the sorted keys face * n_edges + edge of the scene's corners."""
    E = scene.edges
    lo_c, hi_c = regions.offsets[sl.start], regions.offsets[sl.stop]
    n = np.diff(regions.offsets[sl.start:sl.stop + 1])
    rid = np.repeat(np.arange(sl.start, sl.stop), n)
    u = regions.vids[lo_c:hi_c]
    v = regions.vids[lo_c + G.next_in_rows(regions.offsets[sl.start:sl.stop + 1] - lo_c)]
    f = regions.face[rid]
    # each end: an original vertex, a split vertex on a scene edge (with its parameter), or an
    # interior point (never on a face edge)
    n0, ns = verts.n_orig, len(verts.split_t)
    orig_u, orig_v = u < n0, v < n0
    spl_u, spl_v = (u >= n0) & (u < n0 + ns), (v >= n0) & (v < n0 + ns)
    si_u, si_v = np.clip(u - n0, 0, max(ns - 1, 0)), np.clip(v - n0, 0, max(ns - 1, 0))
    eu = np.where(spl_u, verts.split_edge[si_u], -1) if ns else np.full(len(u), -1)
    ev = np.where(spl_v, verts.split_edge[si_v], -1) if ns else np.full(len(u), -1)
    # two original vertices: the scene edge between them, if there is one
    both_o = orig_u & orig_v
    e = np.where(both_o, scene.edge_between(np.where(both_o, u, 0), np.where(both_o, v, 0)),
                 np.where(spl_u, eu, ev))
    ok = (orig_u | spl_u) & (orig_v | spl_v) & (e >= 0) & (~(spl_u & spl_v) | (eu == ev))
    e = np.maximum(e, 0)

    def t_of(x, spl, si):
        # parameter of an end along edge e, -1 for an original vertex that is not one of its ends
        t_split = verts.split_t[si] if ns else np.zeros(len(x))
        return np.where(spl, t_split, np.where(x == E[e, 0], 0.0, np.where(x == E[e, 1], 1.0, -1.0)))

    tu, tv = t_of(u, spl_u, si_u), t_of(v, spl_v, si_v)
    ok &= (tu >= 0) & (tv >= 0)
    # the edge must be one of the face's own edges
    q = f.astype(np.int64) * len(E) + e
    jj = np.clip(np.searchsorted(fe_s, q), 0, max(len(fe_s) - 1, 0))
    ok &= fe_s[jj] == q
    w = scene.welded_edge[e]
    ok &= (w >= 0) & smooth[np.maximum(w, 0)]
    idx = np.flatnonzero(ok)
    return w[idx], f[idx], rid[idx], e[idx], tu[idx], tv[idx]


def classify(scene, light, eps, tracer: Tracer, regions: Regions, verts, arr,
             neighbours=None) -> tuple[np.ndarray, int, int]:
    """Lit flag per region, how many regions clear rays decided without the full vote, and how
    many of those their cell decided.

    With ``neighbours`` (pairs from :func:`region_neighbours`), regions joined by them form
    cells (:func:`cells`), and a cell of many regions is decided by a few of its regions' rays
    (:func:`_cell_states`); a decided cell counts as confirmed for each of its regions. Every
    other region not seen edge-on first casts one ray from a jittered inner point (off its
    longest edge). A clear ray (blocked by a face outright or through one of its edges, or
    passing farther than eps from every surface) decides its region when a neighbour's clear
    ray agrees; a region that no neighbour confirms casts a second ray (off its second longest
    edge), and two clear rays that agree decide it. A decided region that a decided neighbour
    contradicts is not decided (a boundary missing between them, or a ray Embree let through a
    crack). Grazing rays, such contradictions and all other regions go to the full vote of
    :func:`classify_regions`, so that no graze, and no single ray, decides a region on its own.
    Regions seen edge-on go to the full vote whatever their neighbours say: their vote starts
    first, beside the rest (``neighbours`` may be a function that makes the pairs meanwhile)."""
    n_reg = len(regions.face)
    lit = np.zeros(n_reg, bool)
    todo = np.ones(n_reg, bool)
    n_fast = n_cell = 0
    edge_on = np.zeros(0, np.int64)
    if neighbours is not None and n_reg:
        f = regions.face
        cand = ~light.edge_on(scene.face_normals[f], scene.face_centroid[f], scene.face_diameter[f], eps,
                              wide=True)
        # they take no clear ray and join no cell (below)
        edge_on = np.flatnonzero(~cand)
        todo[edge_on] = False
        w = np.diff(regions.offsets)[edge_on]
        # about 8 parts, not one per thread (U.thread_chunks): the caller takes those not yet
        # started when its own work is done, so the two threads end close together
        parts = list(G.weight_chunks(w, min(200_000, max(8_000, -(-int(w.sum()) // 8)))))
        early = U.parts_beside(
            lambda sl: classify_regions(scene, light, eps, tracer, _subset(regions, edge_on[sl]), verts, arr),
            parts)
        a, b = neighbours() if callable(neighbours) else neighbours
        # cells: a few rays decide a whole cell of pieces; the others cast their own
        flood = _cell_states(scene, light, eps, tracer, regions, verts, arr, a, b, cand)
        first = np.where(flood >= 0, flood, -1)
        own = cand & (flood < 0)
        first[own] = _clear_rays(scene, light, eps, tracer, regions, verts, arr, own, 0)[own]
        # confirmed: a neighbour's first ray agrees
        agree = (first[a] >= 0) & (first[a] == first[b])
        confirmed = flood >= 0
        confirmed[a[agree]] = confirmed[b[agree]] = True
        state = np.where(confirmed, first, -1)
        second = (first >= 0) & ~confirmed
        if second.any():
            s2 = _clear_rays(scene, light, eps, tracer, regions, verts, arr, second, 1)
            state = np.where(second & (s2 == first), first, state)
        clash = (state[a] >= 0) & (state[b] >= 0) & (state[a] != state[b])
        state[a[clash]] = -1
        state[b[clash]] = -1
        take = state >= 0
        lit[take] = state[take] == 1
        todo &= ~take
        n_fast = int(take.sum())
        n_cell = int((take & (flood >= 0)).sum())
    # the full vote, in chunks of regions (its memory grows with the rays of a chunk; every
    # region's vote is its own)
    sub = np.flatnonzero(todo)
    chunks = U.thread_chunks(np.diff(regions.offsets)[sub], 200_000, 8_000)
    votes = U.parallel_map(
        lambda sl: classify_regions(scene, light, eps, tracer, _subset(regions, sub[sl]), verts, arr), chunks)
    for sl, v in zip(chunks, votes, strict=True):
        lit[sub[sl]] = v
    if edge_on.size:
        for sl, v in zip(parts, early(), strict=True):
            lit[edge_on[sl]] = v
    return lit, n_fast, n_cell


def cells(scene, light, eps: float, regions: Regions, a: np.ndarray, b: np.ndarray,
          cand: np.ndarray) -> np.ndarray:
    """Cell label per region (-1: none): components of the neighbour pairs (a, b) whose two
    regions are candidates and lie on faces the light meets at more than
    ``Tolerances.cell_cos``. Across a smooth edge with no boundary on it the state cannot
    change, except within eps where rays graze; such faces are left out."""
    n_reg = len(regions.face)
    f = regions.face
    cos = np.abs(U.rowdot(scene.face_normals[f], light.travel(scene.face_centroid[f])))
    ok = cand & (cos > Tolerances(eps).cell_cos)
    link = ok[a] & ok[b]
    lab = G.components(n_reg, a[link], b[link])
    return np.where(ok, lab, -1)


def _cell_states(scene, light, eps, tracer: Tracer, regions: Regions, verts, arr, a, b, cand):
    """State per region decided by its cell (-1: not decided so): a cell of at least
    ``Tolerances.cell_min`` regions casts the clear rays of max(cell_votes, size / cell_stride)
    of its regions, drawn at random (reproducibly); when at least cell_votes are clear and all
    clear ones agree, the cell takes that state (a ray that grazes says nothing). A cell where
    two clear rays disagree (a boundary missing inside it) leaves every region its own rays."""
    tol = Tolerances(eps)
    n_reg = len(regions.face)
    out = np.full(n_reg, -1, dtype=np.int64)
    lab = cells(scene, light, eps, regions, a, b, cand)
    mem = np.flatnonzero(lab >= 0)
    if not mem.size:
        return out
    _, cid, size = np.unique(lab[mem], return_inverse=True, return_counts=True)
    cid = cid.reshape(-1)
    big = size >= tol.cell_min
    votes = np.maximum(tol.cell_votes, -(-size // tol.cell_stride))
    rng = np.random.default_rng(20261217)
    o = G.lexsort2(rng.random(len(mem)), cid)
    rank = np.arange(len(o)) - G.offsets_from_sizes(size)[:-1][cid[o]]
    sel = o[(rank < votes[cid[o]]) & big[cid[o]]]
    rep, c = mem[sel], cid[sel]
    if not rep.size:
        return out
    pick = np.zeros(n_reg, bool)
    pick[rep] = True
    st = _clear_rays(scene, light, eps, tracer, regions, verts, arr, pick, 0)[rep]
    n_c = len(size)
    clear = np.bincount(c, weights=st >= 0, minlength=n_c)
    n_lit = np.bincount(c, weights=st == 1, minlength=n_c)
    n_rep = np.bincount(c, minlength=n_c)
    decided = big & (clear >= np.minimum(tol.cell_votes, n_rep)) & ((n_lit == 0) | (n_lit == clear))
    state = np.where(n_lit > 0, 1, 0)
    take = decided[cid]
    out[mem[take]] = state[cid[take]]
    return out


def _clear_rays(scene, light, eps, tracer: Tracer, regions: Regions, verts, arr, only, rank):
    """One shadow ray per region flagged in ``only``, from a jittered inner point off its edge of
    length rank ``rank``: 0 blocked, 1 free, -1 not clear (grazing, unresolved, or no such
    region). Blocked counts as clear when a face blocks it outright or through one of its edges;
    free, when nothing comes within eps of it. Embree reports hits only, so a free ray that
    starts close to its region's outline, as seen along the ray, is probed for near misses."""
    f = regions.face
    sr, P, dist = sample_points(scene, regions, verts, arr, ranks=(rank, rank + 1), only=only,
                                jitter=True, clearance=True)
    D, tmax, tr, blocked = _trace_shadow(light, eps, tracer, P, f[sr])
    # a block through an edge (sheet_blocked) is a graze too; a start within ray_start of the
    # outline may have skipped a blocker standing on it
    free = tr.untouched() & (dist > Tolerances(eps).ray_start)
    # a blocker's silhouette passing within eps of the ray casts a boundary within that distance
    # of its start, seen along the ray
    seen = dist * np.abs(U.rowdot(scene.face_normals[f[sr]], D))
    close = np.flatnonzero(free & (seen < Tolerances(eps).clear_ray))
    if close.size:
        pr, _ = tracer.probe(P, D, close, eps, tmax, ignore=f[sr])
        free[pr] = False
    out = np.full(len(f), -1, dtype=np.int64)
    out[sr[blocked]] = 0
    out[sr[free]] = 1
    return out


def _subset(regions: Regions, idx: np.ndarray) -> Regions:
    n = np.diff(regions.offsets)[idx]
    c = regions.offsets[idx].repeat(n) + G.ragged_arange(n)
    return Regions(regions.face[idx], G.offsets_from_sizes(n), regions.vids[c], regions.cycle[idx])


def classify_regions(scene, light, eps, tracer: Tracer, regions: Regions, verts, arr) -> np.ndarray:
    """Lit flag per region, by a vote of shadow rays from points inside it. A ray is certain when
    it passes farther than eps from every surface it does not cross and starts farther than
    ``Tolerances.ray_start`` from its region's outline; the others are decided by the blocker
    fan and count far less. A region where no ray was certain gets a second, denser set of
    points, so that it is not flagged by a few rays that graze a boundary, unless all its rays
    are blocked (a fan that closes its circle blocks every line within eps of the ray)."""
    tol = Tolerances(eps)
    n_reg = len(regions.face)
    sr, P, dist = sample_points(scene, regions, verts, arr, clearance=True)
    blocked, certain = _vote_rays(light, eps, tracer, sr, P, regions.face[sr], dist, n_reg)
    sure = np.bincount(sr, weights=certain, minlength=n_reg) > 0
    n_ray = np.bincount(sr, minlength=n_reg)
    n_blk = np.bincount(sr, weights=blocked, minlength=n_reg)
    split = ~sure & (n_blk < n_ray)
    if split.any():
        sr2, P2, d2 = sample_points(scene, regions, verts, arr, ranks=(0, 8), fracs=(0.2, 0.8),
                                    only=split, clearance=True)
        b2, c2 = _vote_rays(light, eps, tracer, sr2, P2, regions.face[sr2], d2, n_reg,
                            _weights(sr, blocked, certain, n_reg, tol))
        sr, blocked, certain = np.r_[sr, sr2], np.r_[blocked, b2], np.r_[certain, c2]
    return _weights(sr, blocked, certain, n_reg, tol) <= 0


def _weights(sr, blocked, certain, n_reg, tol) -> np.ndarray:
    """Vote per region: certain rays count 1, the others graze_vote; blocked +, free -."""
    w = np.where(certain, 1.0, tol.graze_vote)
    return np.bincount(sr, weights=np.where(blocked, w, -w), minlength=n_reg)


def _vote_rays(light, eps, tracer: Tracer, sr, P, face, dist, n_reg, prior=None):
    """Blocked and certain flags of the vote rays from points P of regions sr. The blocker fan
    decides the rays that graze, which count graze_vote each: only where the certain rays'
    votes (with the region's ``prior`` votes) cancel, or there are none, can they change a
    region's answer, so only there is it asked."""
    tol = Tolerances(eps)
    D, tmax, blocked, certain, er, et = _shadow_events(light, eps, tracer, P, face)
    certain &= dist > tol.ray_start
    n_ray = np.bincount(sr, minlength=n_reg)
    sure_vote = np.bincount(sr, weights=np.where(certain, np.where(blocked, 1.0, -1.0), 0.0),
                            minlength=n_reg)
    if prior is not None:
        sure_vote = sure_vote + prior
    open_ = np.abs(sure_vote) <= n_ray * tol.graze_vote
    ev = open_[sr[er]]
    if not ev.any():
        return blocked, certain
    fb, r_open, mid = tracer.fan(P, D, er[ev], et[ev], eps, tmax, ignore=face)
    blocked |= fb
    # slits (Tracer.slit_blocked) can only add blocks: only regions that would be lit need them
    keep = ~blocked[r_open]
    r_open, mid = r_open[keep], mid[keep]
    w = _weights(sr, blocked, certain, n_reg, tol)
    if prior is not None:
        w = w + prior
    ask = w[sr[r_open]] <= 0
    r_open, mid = r_open[ask], mid[ask]
    blocked[r_open[tracer.slit_blocked(P, D, r_open, mid, eps, tmax, ignore=face)]] = True
    return blocked, certain


def _shadow_events(light, eps, tracer: Tracer, P, face):
    """Shadow rays from points P on the given faces, up to the blocker fan: directions, lengths,
    blocked outright (or through an edge), certain, and the grazing events (ray, t) that the
    fan is to decide (:func:`shadow_rays`)."""
    D, tmax, tr, blocked = _trace_shadow(light, eps, tracer, P, face)
    certain = ~tr.unresolved
    free = np.flatnonzero(~blocked)
    pr, pt = tracer.probe(P, D, free, eps, tmax, ignore=face)
    gsel = ~blocked[tr.graze_ray]
    er = np.concatenate([tr.graze_ray[gsel], pr])
    et = np.concatenate([tr.graze_t[gsel], pt])
    certain[er] = False
    return D, tmax, blocked, certain, er, et


def shadow_rays(light, eps, tracer: Tracer, P, face):
    """Blocked and certain flags of the shadow rays from points P on the given faces. A face
    does not shadow itself (each triangle of a non-planar input face is a face of its own: it
    may shadow its neighbours, as in a render of the triangulated mesh); surfaces within eps
    of a lamp do not block it. Rays that nothing blocks outright may still pass within eps of
    surfaces (grazes, or no hit at all along an edge or in a face's plane): the blocker fan of
    what they meet decides (seed 5.5.4-5.5.7), and they are not certain."""
    D, tmax, blocked, certain, er, et = _shadow_events(light, eps, tracer, P, face)
    if er.size:
        blocked |= tracer.fan_blocked(P, D, er, et, eps, tmax, ignore=face)
    return blocked, certain


def _trace_shadow(light, eps, tracer: Tracer, P, face):
    """Shadow rays from points P on the given faces (a face does not shadow itself): their
    directions and lengths, Embree's trace, and whether a face blocks each one outright or
    through one of its edges (:meth:`Tracer.sheet_blocked`)."""
    D = -light.travel(P)
    tmax = light.distance(P) - eps
    tr = tracer.trace(P, D, eps, tmax, ignore=face)
    blocked = (tr.solid_face >= 0) | tracer.sheet_blocked(P, D, tr, eps, tmax, ignore=face)
    return D, tmax, tr, blocked
