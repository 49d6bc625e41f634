"""Intersection elements (seed 5.6): i-edges where faces cross or touch, i-vertices where face
edges pierce faces. Broad phase on a 3-D grid, exact float64 triangle-triangle with eps."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import _util as U
from . import grouping as G
from .scene import Scene
from .tolerances import Tolerances


@dataclass
class IElements:
    edge_p0: np.ndarray  # (k,3) i-edge end points
    edge_p1: np.ndarray
    edge_faces: np.ndarray  # (k,2) the two faces whose planes hold the i-edge
    vert_edge: np.ndarray  # (v,) scene edge id of each i-vertex
    vert_t: np.ndarray  # (v,) parameter along the edge (edges[:,0] -> edges[:,1])
    vert_face: np.ndarray  # (v,) the face pierced


def _grid_pairs(tv: np.ndarray, ids: np.ndarray, eps: float,
                slabs: int | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Pairs of triangles whose boxes (grown by eps) overlap, each once (a < b, sorted). A pair
    is kept in one cell of the grid only, the one holding the lower corner of the two boxes'
    overlap, so that no pass over all pairs is needed to deduplicate them. The grid is cut into
    ``slabs`` slabs of cells along x (default: 8 per thread for large scenes), swept side by
    side: every cell, and so every pair, is one slab's."""
    T = tv[ids]
    lo = np.minimum(np.minimum(T[:, 0], T[:, 1]), T[:, 2]) - eps
    hi = np.maximum(np.maximum(T[:, 0], T[:, 1]), T[:, 2]) + eps
    first, last, _, _ = U.box_grid(lo, hi)  # each box's lowest and highest cell
    lo_ax, hi_ax = np.ascontiguousarray(lo.T), np.ascontiguousarray(hi.T)
    first_ax = np.ascontiguousarray(first.T)
    # the rank of every bound among all lo values on x (shared by the slabs' sweeps)
    s_lo = np.sort(lo_ax[0])
    lo_rank = np.searchsorted(s_lo, lo_ax[0], side="left")
    hi_rank = np.searchsorted(s_lo, hi_ax[0], side="right") - 1  # the last rank with lo <= hi
    # 8 slabs a thread, not 1: each slab's sweep works on a smaller set of cells (the bunny field's
    # 2.88M pairs, two threads: 1.05-1.20 s with 2 slabs, 0.89-1.00 s with 16; the forest and the
    # room the same), and the threads share the work more evenly
    k = slabs if slabs is not None else (8 * U.n_threads() if len(ids) > 50_000 else 1)
    cuts = np.unique(np.quantile(first_ax[0], np.linspace(0.0, 1.0, k + 1)[1:-1]).astype(np.int64))
    bounds = np.r_[np.iinfo(np.int64).min, cuts, np.iinfo(np.int64).max]

    def slab(j):
        xa, xb = bounds[j], bounds[j + 1]  # the cells xa <= x < xb
        sel = np.flatnonzero((first_ax[0] < xb) & (last[:, 0] >= xa))
        il, ih = first[sel], last[sel]
        il[:, 0] = np.maximum(il[:, 0], xa)
        ih[:, 0] = np.minimum(ih[:, 0], xb - 1)
        it, key = U.cells_of(il, ih)
        out = []
        for a, b, c in _x_overlaps_in_cells(key, sel[it], lo_rank, hi_rank, first_ax[0]):
            for ax in (1, 2):  # the boxes overlap on y and z too (1-D gathers, survivors only)
                ok = (lo_ax[ax][a] <= hi_ax[ax][b]) & (lo_ax[ax][b] <= hi_ax[ax][a])
                a, b, c = a[ok], b[ok], c[ok]
            home = np.maximum(first_ax[0][a], first_ax[0][b]) * U.GRID_M
            home = (home + np.maximum(first_ax[1][a], first_ax[1][b])) * U.GRID_M
            home += np.maximum(first_ax[2][a], first_ax[2][b])
            keep = home == c
            a, b = a[keep], b[keep]
            out.append(np.minimum(a, b) * len(ids) + np.maximum(a, b))
        return np.concatenate(out) if out else np.zeros(0, np.int64)

    pk = np.concatenate(U.parallel_map(slab, range(len(bounds) - 1)))
    if not pk.size:
        return ids[:0], ids[:0]
    pk = np.sort(pk)
    return ids[pk // len(ids)], ids[pk % len(ids)]


def _x_overlaps_in_cells(key: np.ndarray, item: np.ndarray, lo_rank: np.ndarray, hi_rank: np.ndarray,
                         first: np.ndarray, max_pairs: int = 4_000_000):
    """Pairs (a, b, cell key) of the items listed in one cell (once each) whose intervals
    [lo, hi] overlap, in chunks of about ``max_pairs``: a sweep in each cell, its items sorted
    by lo, so that only pairs overlapping on this axis are ever made. Bounds are compared
    through their ranks among all lo values (``lo_rank``, and ``hi_rank``: the last rank whose
    lo is at most the item's hi; integers: exact, whatever the coordinates). Two items that both
    begin in an earlier cell on this axis (``first``: each item's first cell index on it) are
    not paired there: that cell is not their overlap's home."""
    if key.size == 0:
        return
    cells, gid = np.unique(key, return_inverse=True)
    gid = gid.ravel()
    m = np.int64(len(lo_rank) + 1)
    comp = gid.astype(np.int64) * m + lo_rank[item]
    o = G.argsort_stable(comp)
    comp, it = comp[o], item[o]
    g = gid[o]
    # for each entry, the entries after it in its cell whose lo is at most its hi; entries that
    # begin before the cell come first in it (their lo is below the cell's) and skip each other
    end = np.searchsorted(comp, g.astype(np.int64) * m + hi_rank[it], side="right")
    pos = np.arange(len(comp))
    before = first[it] < cells[g] // (U.GRID_M * U.GRID_M)
    gstart = np.searchsorted(g, g, side="left")
    here = gstart + np.bincount(g, weights=before, minlength=len(cells)).astype(np.int64)[g]
    qlo = np.where(before, np.maximum(pos + 1, here), pos + 1)
    for pa, pb in G.range_pairs(qlo, np.maximum(end - qlo, 0), max_pairs):
        yield it[pa], it[pb], cells[g[pa]]


def _plane_dist(T: np.ndarray, n: np.ndarray, q: np.ndarray, eps, on_plane=None) -> np.ndarray:
    """Signed distances (m,3) of the corners of triangles T to the planes (n unit, through q);
    0 for corners within ``eps`` (per pair) of the plane, or flagged in ``on_plane`` (m,3)."""
    d = np.einsum("mkj,mj->mk", T - q[:, None, :], n)
    d = np.where(np.abs(d) <= np.reshape(eps, (-1, 1)), 0.0, d)
    if on_plane is not None:
        d = np.where(on_plane, 0.0, d)
    return d


def _meets_plane(d: np.ndarray) -> np.ndarray:
    """Whether a triangle with corner distances d (:func:`_plane_dist`) meets the plane along a
    segment: not lying in it, and neither all its corners strictly on one side nor one corner on
    it with the others on one side (it then meets it in one point at most)."""
    z = G.row_count(d == 0)
    apart = G.row_all(d > 0) | G.row_all(d < 0) | ((z == 1) & (G.row_all(d >= 0) | G.row_all(d <= 0)))
    return (z < 3) & ~apart


def _cross_points(T: np.ndarray, d: np.ndarray):
    """Points where triangles T cross the planes their corner distances d (:func:`_plane_dist`)
    are taken to: 6 candidates (3 edge crossings, 3 vertices on the plane) with validity, plus
    per-edge parameters."""
    dj = np.roll(d, -1, axis=1)
    Tj = np.roll(T, -1, axis=1)
    cross = d * dj < 0
    with np.errstate(divide="ignore", invalid="ignore"):
        alpha = np.where(cross, d / (d - dj), 0.0)
    pe = T + (Tj - T) * alpha[..., None]
    pts = np.concatenate([pe, T], axis=1)
    valid = np.concatenate([cross, d == 0], axis=1)
    return pts, valid, alpha, cross


def _edge_of_corners(two: np.ndarray) -> np.ndarray:
    """Triangle edge index k (corner k to k+1) of the edge whose two corners are flagged (m,3)."""
    return np.where(two[:, 0] & two[:, 1], 0, np.where(two[:, 1] & two[:, 2], 1, 2))


def compute_ielements(scene: Scene, eps: float, tri_ids: np.ndarray) -> IElements:
    """All i-edges and i-vertices between non-adjacent, non-coplanar triangles."""
    tv = scene.tri_vertices
    a, b = _grid_pairs(tv, tri_ids, eps)
    # unit normals once per triangle
    tn = np.zeros((len(tv), 3))
    tn[tri_ids] = U.normalize(U.cross(tv[tri_ids, 1] - tv[tri_ids, 0], tv[tri_ids, 2] - tv[tri_ids, 0]))
    # welded corner vertices of every triangle, and its plane's offset along the normal
    tris, _, _ = scene.triangles
    w = scene.weld[scene.corner_verts[tris]]
    off = U.rowdot(tn, tv[:, 0])
    step = 400_000  # pairs per chunk: bounds the memory of the per-pair arrays
    scene.corner_edge, scene.corner_next  # noqa: B018 (built here, not in the threads)
    parts = U.parallel_map(lambda i: _pair_elements(scene, eps, tn, off, w, a[i:i + step], b[i:i + step]),
                           range(0, len(a), step))
    if not parts:
        z = np.zeros(0, np.int64)
        return IElements(np.zeros((0, 3)), np.zeros((0, 3)), np.zeros((0, 2), np.int64), z, np.zeros(0), z)
    p0, p1, ef, *iv = (np.concatenate(c) for c in zip(*parts, strict=True))
    return IElements(*_join_pieces(p0, p1, ef, scene.n_faces, eps), *iv)


def _join_pieces(p0: np.ndarray, p1: np.ndarray, ef: np.ndarray, n_faces: int, eps: float):
    """The i-edges of a face pair from its triangle pairs' pieces, pieces no longer than eps
    dropped, but not one by one: a crossing through sliver triangles (the fan of a re-split
    n-gon) comes in pieces shorter than eps that, dropped, would leave its end more than eps
    short of the face's edge, and the cut would close no piece. So the pieces on one line (the
    pair's longest piece's, to ``Tolerances.collinear``) that touch or overlap form runs; a run
    with a piece no longer than eps becomes one i-edge, from its lowest end to its highest
    along the line, kept if longer than eps; the pieces of the other runs stay as they are
    (joining those too moved the forest's nodes and made more of its samples wrong: 61 -> 109
    on the changed faces, against 47 -> 41 this way). Off-line pieces (contacts of nearly
    coplanar faces) are kept when longer than eps. Returns (p0, p1, face pairs, lower face
    first)."""
    ef = np.sort(ef, axis=1)
    d = p1 - p0
    L = U.norm(d)
    if len(L) == 0:
        return p0, p1, ef
    tol = Tolerances(eps).collinear
    key = G.pack_keys(ef[:, 0], ef[:, 1], bounds=(n_faces, n_faces))
    o = G.lexsort2(-L, key)  # by face pair, its longest piece first
    first = G.group_starts(key[o])
    gid = np.empty(len(o), np.int64)
    gid[o] = np.cumsum(first) - 1
    lead = o[first][gid]  # each piece's pair's longest piece
    u = d[lead] / np.maximum(L[lead], 1e-300)[:, None]
    a0, a1 = p0 - p0[lead], p1 - p0[lead]
    s0, s1 = U.rowdot(a0, u), U.rowdot(a1, u)
    on = ((U.norm(a0 - s0[:, None] * u) <= tol) & (U.norm(a1 - s1[:, None] * u) <= tol)
          & (L[lead] > tol))
    off = np.flatnonzero(~on & (L > eps))
    ln = np.flatnonzero(on)
    if ln.size == 0:
        return p0[off], p1[off], ef[off]
    lo, hi = np.minimum(s0[ln], s1[ln]), np.maximum(s0[ln], s1[ln])
    run, r0, r1 = G.interval_runs(gid[ln], lo, hi, tol)
    # only the runs that hold a piece no longer than eps are joined; the pieces of the others
    # stay as they are (where a crossing changes triangle, its pieces meet at a point that the
    # skeleton's nodes may rest on). A joined run kept is more than one piece: from the lowest
    # end of its first piece to the highest of the piece that reaches farthest
    short = np.bincount(run, weights=L[ln] <= eps, minlength=len(r0)) > 0
    fwd = s0 <= s1
    i0, i1 = ln[r0], ln[r1]
    q0 = np.where(fwd[i0][:, None], p0[i0], p1[i0])
    q1 = np.where(fwd[i1][:, None], p1[i1], p0[i1])
    # each run in the place of its first piece in the input
    first_in = np.full(len(r0), len(L))
    np.minimum.at(first_in, run, ln)
    keep = short & (U.norm(q1 - q0) > eps)
    kept = np.r_[off, ln[~short[run]]]
    at = np.r_[kept, first_in[keep]]
    order = np.argsort(at, kind="stable")
    P0 = np.concatenate([p0[kept], q0[keep]])[order]
    P1 = np.concatenate([p1[kept], q1[keep]])[order]
    EF = np.concatenate([ef[kept], ef[i0[keep]]])[order]
    return P0, P1, EF


def _pair_elements(scene: Scene, eps: float, tn: np.ndarray, off: np.ndarray, w: np.ndarray,
                   a: np.ndarray, b: np.ndarray):
    """The i-edges (p0, p1, faces) and i-vertices (edge, t, face) of candidate triangle pairs
    (triangle unit normals ``tn``, plane offsets ``off``, welded corner vertices ``w``)."""
    tris, tface, treal = scene.triangles
    tv = scene.tri_vertices
    # drop pairs in one face, and pairs that share an edge of both faces (their common boundary);
    # an edge that is a diagonal inside one face is a contact line across that face (a fin), and
    # triangles sharing a vertex may still cross beyond it: those stay
    keep = tface[a] != tface[b]
    # corner i of a is corner j of b: nine 1-D comparisons (numpy reduces short axes slowly);
    # the corners of a (of b) that are corners of the other, and how many corner pairs match
    wa, wb = G.take_rows(w, a).T, G.take_rows(w, b).T
    eq = [[wa[i] == wb[j] for j in range(3)] for i in range(3)]
    on_a = np.stack([eq[i][0] | eq[i][1] | eq[i][2] for i in range(3)], axis=1)
    on_b = np.stack([eq[0][j] | eq[1][j] | eq[2][j] for j in range(3)], axis=1)
    nshare = sum(e.astype(np.int8) for row in eq for e in row)
    two = np.flatnonzero(keep & (nshare == 2))
    if two.size:
        ka = _edge_of_corners(on_a[two])  # the shared edge in each
        kb = _edge_of_corners(on_b[two])
        common = treal[a[two], ka] & treal[b[two], kb]
        keep[two[common]] = False
    keep &= nshare < 3
    # two input triangles that share a vertex: on a surface that does not cut itself they meet
    # there only, and with eps planes nearly coplanar neighbours would seem to touch around it
    # (not boundaries). They may still cross or touch beyond it (a roof's edge lying in a wall,
    # a triangle piercing another from their common corner), so they are tested with the shared
    # corner on both planes and the other corners on a plane only when they lie in it up to
    # rounding. Faces with more corners keep eps planes (their triangles meet along diagonals).
    fs = scene.face_sizes
    vpair = (nshare == 1) & (fs[tface[a]] == 3) & (fs[tface[b]] == 3)
    a, b, on_a, on_b, vpair = a[keep], b[keep], on_a[keep], on_b[keep], vpair[keep]
    # cheap reject of vertex-sharing pairs: the other two corners of one both strictly on one
    # side of the other's plane
    rnd = 1e-6 * eps
    vi = np.flatnonzero(vpair)
    keep = np.ones(len(a), bool)
    for T_, n_, on in ((a, b, on_a), (b, a, on_b)):  # the second side only for the pairs the first kept
        sh = on[vi]
        dd = np.einsum("mkj,mj->mk", G.take_rows(tv, T_[vi]), G.take_rows(tn, n_[vi])) - off[n_[vi], None]
        up, dn = (dd > rnd) | sh, (dd < -rnd) | sh
        out = (up[:, 0] & up[:, 1] & up[:, 2]) | (dn[:, 0] & dn[:, 1] & dn[:, 2])
        keep[vi[out]] = False
        vi = vi[~out]
    a, b, vp = a[keep], b[keep], vpair[keep]
    A, B, nA, nB = G.take_rows(tv, a), G.take_rows(tv, b), G.take_rows(tn, a), G.take_rows(tn, b)
    thr = np.where(vp, rnd, eps)
    onA = vp[:, None] & on_a[keep]
    onB = vp[:, None] & on_b[keep]
    # each triangle against the other's plane: coplanar pairs, and pairs that one plane leaves
    # on one side (meeting in a point at most), go first; the crossings of the others follow
    dA = _plane_dist(A, nB, B[:, 0], thr, onA)
    k = np.flatnonzero(_meets_plane(dA))
    a, b, A, B, nA, nB, thr, onB, dA = (x[k] for x in (a, b, A, B, nA, nB, thr, onB, dA))
    dB = _plane_dist(B, nA, A[:, 0], thr, onB)
    k = np.flatnonzero(_meets_plane(dB))
    a, b, A, B, nA, nB, dA, dB = (x[k] for x in (a, b, A, B, nA, nB, dA, dB))
    pA, vA, alA, crA = _cross_points(A, dA)
    pB, vB, alB, crB = _cross_points(B, dB)
    L = U.normalize(U.cross(nA, nB))
    sA = np.einsum("mkj,mj->mk", pA, L)
    sB = np.einsum("mkj,mj->mk", pB, L)
    big = 1e300
    aminv = G.row_min(np.where(vA, sA, big))
    amaxv = G.row_max(np.where(vA, sA, -big))
    bminv = G.row_min(np.where(vB, sB, big))
    bmaxv = G.row_max(np.where(vB, sB, -big))
    lo = np.maximum(aminv, bminv)
    hi = np.minimum(amaxv, bmaxv)
    ok = hi >= lo - eps
    idx = np.flatnonzero(ok)
    L, sA, sB, lo, hi = L[ok], sA[ok], sB[ok], lo[ok], hi[ok]
    # end points: the candidate points whose parameter attains lo / hi
    allp = np.concatenate([pA[idx], pB[idx]], axis=1)
    alls = np.concatenate(
        [np.where(vA[idx], sA, np.nan), np.where(vB[idx], sB, np.nan)], axis=1
    )
    i_lo = np.nanargmin(np.abs(alls - lo[:, None]), axis=1)
    i_hi = np.nanargmin(np.abs(alls - hi[:, None]), axis=1)
    r = np.arange(len(idx))
    p0 = allp[r, i_lo]
    p1 = allp[r, i_hi]
    ef = np.stack([tface[a[idx]], tface[b[idx]]], axis=1)
    # i-vertices: edge crossings of one triangle that lie inside the other (within the overlap)
    vE, vT, vF = [], [], []
    for tri_ids_side, other, s_side, cr, al in (
        (a[idx], b[idx], sA, crA[idx], alA[idx]),
        (b[idx], a[idx], sB, crB[idx], alB[idx]),
    ):
        inside = cr & (s_side[:, :3] >= lo[:, None] - eps) & (s_side[:, :3] <= hi[:, None] + eps)
        rr, kk = np.nonzero(inside & treal[tri_ids_side])
        t_ = tri_ids_side[rr]
        c0 = tris[t_, kk]
        c1 = tris[t_, (kk + 1) % 3]
        fwd = scene.corner_next[c0] == c1
        corner = np.where(fwd, c0, c1)
        eid = scene.corner_edge[corner]
        alpha = al[rr, kk]
        # alpha runs from corner c0 to c1; express it along edges[:,0] -> edges[:,1]
        v0 = scene.corner_verts[c0]
        t_edge = np.where(v0 == scene.edges[eid, 0], alpha, 1 - alpha)
        vE.append(eid)
        vT.append(t_edge)
        vF.append(tface[other[rr]])
    # every piece, however short: :func:`_join_pieces` joins those of one crossing first
    return p0, p1, ef, np.concatenate(vE), np.concatenate(vT), np.concatenate(vF)
