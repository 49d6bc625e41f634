"""The part of the robust visibility skeleton attached to the light (seed 6.2, 6.3).

Nodes are lines through the light and a vertex of a silhouette edge (light + V), through the
apparent crossing of a silhouette edge with any edge or i-edge (light + E + E), or through an
i-vertex on a silhouette edge (light + iV). Arcs are the one-parameter line families along a
silhouette edge between consecutive nodes; each arc's blockers come from one ray in its middle.
An arc whose start blocker lies before the edge casts nothing; otherwise it is cut by its end
blocker (and by any face it grazes on the way), giving one shadow-boundary segment per face.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import _util as U
from . import grouping as G
from . import predicates as PR
from .intersections import IElements
from .raycast import Tracer
from .scene import Scene
from .tolerances import Tolerances

NODE_VERTEX, NODE_EE, NODE_IVERTEX = 0, 1, 2


@dataclass
class Skeleton:
    """Nodes and arcs of the light's skeleton (all arrays; see README "The skeleton").

    Nodes: ``node_edge`` (silhouette edge, an index into ``silhouette_edges``), ``node_t`` (its
    parameter along the edge), ``node_point`` (the point on the edge), ``node_kind`` (light+V,
    light+E+E, light+iV), ``node_other`` (the vertex, the other edge or i-edge, or the pierced
    face), ``node_n_generators`` (generators merged into the node within eps); :func:`node_blockers`
    gives each node's start and end blockers on demand. ``silhouette_free_side``: per silhouette
    edge, the side (+1/-1) that its faces leave free. Arcs: ``arc_edge``, ``arc_nodes`` (pair of
    node ids), ``arc_start_blocker``, ``arc_end_blocker`` (face ids or -1) and
    ``arc_end_points`` (the arc cut by its end blocker).
    """

    silhouette_edges: np.ndarray  # (s,2) vertex ids
    silhouette_edge_ids: np.ndarray  # (s,) scene edge ids
    node_edge: np.ndarray
    node_t: np.ndarray
    node_point: np.ndarray
    node_kind: np.ndarray
    node_other: np.ndarray
    node_n_generators: np.ndarray
    silhouette_free_side: np.ndarray
    arc_edge: np.ndarray
    arc_nodes: np.ndarray
    arc_start_blocker: np.ndarray
    arc_end_blocker: np.ndarray
    arc_end_points: np.ndarray
    n_candidate_nodes: int = 0
    n_crossing_pairs: int = 0

    @property
    def n_nodes(self) -> int:
        return len(self.node_t)

    @property
    def n_arcs(self) -> int:
        return len(self.arc_edge)

    def wire(self) -> tuple[np.ndarray, np.ndarray]:
        """The skeleton as a wire: vertices (nodes, then the ends of each arc's cut by its end
        blocker) and edge vertex pairs (the arcs along silhouettes, then the shadow boundaries)."""
        P = self.node_point
        ep = self.arc_end_points
        has = np.isfinite(ep).all(axis=(1, 2)) if len(ep) else np.zeros(0, bool)
        V = np.concatenate([P, ep[has].reshape(-1, 3)])
        E2 = len(P) + np.arange(2 * int(has.sum())).reshape(-1, 2)
        return V, np.concatenate([self.arc_nodes.reshape(-1, 2), E2]).astype(np.int64)


@dataclass
class Segments:
    """Shadow-boundary constraint segments, each lying in one face."""

    face: np.ndarray
    p0: np.ndarray
    p1: np.ndarray


FACE_PART = 25_000  # per-face and per-segment work (face_parts, the spill): items per part, at least


def face_parts(face: np.ndarray) -> list[np.ndarray]:
    """The items split into a part per thread by face (every face's items in one part, each
    part in item order), for work that is per face: one part when there are few items."""
    k = U.n_threads() if len(face) >= 2 * FACE_PART else 1
    if k <= 1:
        return [np.arange(len(face))]
    cuts = np.unique(np.quantile(face, np.linspace(0.0, 1.0, k + 1)[1:-1]).astype(np.int64))
    part = np.searchsorted(cuts, face, side="right")
    o = np.argsort(part, kind="stable")
    return np.split(o, np.searchsorted(part[o], np.arange(1, len(cuts) + 1)))


def join_collinear(scene: Scene, segs: Segments, eps: float) -> Segments:
    """The segments with those of one face that lie on one line (every end within
    ``Tolerances.collinear`` of the longest one's line) and touch or overlap joined into one,
    from the lowest end to the highest along it, for the split: an arc cut at its nodes casts
    its pieces end to end on one line (about half of all segments), and the split's cost grows
    with them. The classifier keeps the pieces (a piece a few eps long near a face's edge marks
    that edge as one a boundary runs along). A segment joined to none is returned as it was.
    Faces are independent: large inputs are joined in parts of faces side by side."""
    parts = face_parts(segs.face)
    if len(parts) == 1:
        return _join_collinear(scene, segs, eps)[1]
    out = U.parallel_map(lambda ix: _join_collinear(scene, Segments(segs.face[ix], segs.p0[ix], segs.p1[ix]),
                                                    eps), parts)
    # each part's joined segments in the order of their first segment, as one call gives them
    first = np.concatenate([ix[o[0]] for ix, o in zip(parts, out, strict=True)])
    o = np.argsort(first, kind="stable")
    return Segments(*(np.concatenate([getattr(x[1], k) for x in out])[o] for k in ("face", "p0", "p1")))


def _join_collinear(scene: Scene, segs: Segments, eps: float) -> tuple[np.ndarray, Segments]:
    """:func:`join_collinear` of one part, and each joined segment's first segment (its index)."""
    n = len(segs.face)
    if n < 2:
        return np.arange(n), segs
    tol = Tolerances(eps).collinear
    f = segs.face
    q0, q1 = scene.face_xy(f, segs.p0, segs.p1)
    d = q1 - q0
    L = U.norm(d)
    u = d / np.maximum(L, 1e-300)[:, None]
    u[(u[:, 0] < 0) | ((u[:, 0] == 0) & (u[:, 1] < 0))] *= -1.0
    # candidates: one face, one direction (rounded: axis-aligned lines stay in one bucket),
    # and offsets along a chain of gaps no wider than 1e3 x the tolerance (a line cut by a
    # bucket's border is joined on each side of it only: fewer joins, never a wrong one)
    ka = np.round(np.arctan2(u[:, 1], u[:, 0]) * 1e7).astype(np.int64)  # |ka| <= pi x 1e7 < 2**25
    c = q0[:, 0] * u[:, 1] - q0[:, 1] * u[:, 0]
    fk = f.astype(np.int64) << np.int64(26) | (ka + (1 << 25))  # (face, direction): one sort key
    oc = G.lexsort2(c, fk)
    fo, cs = fk[oc], c[oc]
    cut = np.r_[True, (fo[1:] != fo[:-1]) | (cs[1:] - cs[:-1] > 1e3 * tol)]
    kc = np.empty(n, np.int64)
    kc[oc] = np.cumsum(cut)
    # each bucket's longest segment gives the line; the segments of the bucket off that line
    # (another line less than the bucket apart) try again among themselves, for a few rounds
    gid = np.arange(n) + n  # a segment on no line found: a line of its own
    ref = np.arange(n)
    pending = L > 0
    # the buckets (kc numbers them in (face, direction) order), each longest first: sorted once,
    # each round keeps the order's pending part
    by_bucket = G.lexsort2(-L, kc)
    for _ in range(3):
        order = by_bucket[pending[by_bucket]]
        if not order.size:
            break
        kcs = kc[order]
        head = np.r_[True, kcs[1:] != kcs[:-1]]
        r = order[np.flatnonzero(head)][np.cumsum(head) - 1]
        rr0, rur = q0[r], u[r]
        on = (np.abs(U.cross2(q0[order] - rr0, rur)) <= tol) & (np.abs(U.cross2(q1[order] - rr0, rur)) <= tol)
        gid[order[on]], ref[order[on]] = r[on], r[on]
        pending[order[on]] = False
    r0, ur = q0[ref], u[ref]
    t0, t1 = U.rowdot(q0 - r0, ur), U.rowdot(q1 - r0, ur)
    a, b = np.minimum(t0, t1), np.maximum(t0, t1)
    chain, lo_seg, hi_seg = G.interval_runs(gid, a, b, tol)
    single = np.bincount(chain, minlength=len(lo_seg)) == 1
    P_lo = np.where((t0[lo_seg] <= t1[lo_seg])[:, None], segs.p0[lo_seg], segs.p1[lo_seg])
    P_hi = np.where((t1[hi_seg] >= t0[hi_seg])[:, None], segs.p1[hi_seg], segs.p0[hi_seg])
    p0 = np.where(single[:, None], segs.p0[lo_seg], P_lo)
    p1 = np.where(single[:, None], segs.p1[lo_seg], P_hi)
    keep = np.argsort(lo_seg, kind="stable")  # in the segments' order
    return lo_seg[keep], Segments(f[lo_seg][keep], p0[keep], p1[keep])


# ----------------------------------------------------------------- silhouettes
def edge_sides(scene: Scene, light, eps: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per welded edge: its representative scene edge, and how many of its faces lie on the +
    and on the - side of it, seen from the light (faces seen edge-on count on neither). Uses
    welded topology; face orientation plays no part (seed 6.2.1)."""
    rep = scene.welded_edge_rep
    n_we = len(rep)
    cw, f, sense = scene.welded_edge_corners
    # each face's side once (its faces seen edge-on on neither), then each corner's
    n, q = scene.face_normals, scene.face_centroid
    face_side = np.where(light.edge_on(n, q, scene.face_diameter, eps), 0, np.sign(light.plane_side(n, q)))
    side = sense * face_side[f]
    pos = np.bincount(cw, weights=side > 0, minlength=n_we)
    neg = np.bincount(cw, weights=side < 0, minlength=n_we)
    return rep, pos, neg


def silhouette_edges(scene: Scene, light, eps: float, sides=None) -> tuple[np.ndarray, np.ndarray]:
    """Representative scene edges that are silhouettes w.r.t. the light (their faces all lie on one
    side), and the side (+1/-1) that their faces occupy (the other side is free)."""
    E = scene.edges
    V = scene.vertices
    rep, pos, neg = sides if sides is not None else edge_sides(scene, light, eps)
    sil = (pos > 0) ^ (neg > 0)
    wsil = np.flatnonzero(sil & (rep >= 0))
    reps = rep[wsil]
    occ = np.where(pos[wsil] > 0, 1, -1)
    # drop edges whose line set with the light is not one-dimensional (edges along light rays)
    if reps.size:
        # only an edge within a small angle of the light's rays through it can be such an edge
        # (at 1e-3 rad the equations' rank is far from the test's 1e-9): the others keep their
        # dimension 1 without the SVD. The sine of that angle is the wedge normal's norm over the
        # edge's length, for a lamp also over its distance to the edge's farther end
        a, b = G.take_rows(V, E[reps, 0]), G.take_rows(V, E[reps, 1])
        far = np.maximum(light.distance(a), light.distance(b))
        with np.errstate(divide="ignore", invalid="ignore"):
            sin = U.norm(light.wedge_normals(a, b)) / (U.norm(b - a) * np.where(np.isinf(far), 1.0, far))
        ask = np.flatnonzero(~(sin >= 1e-3))
        if ask.size:
            Pn = (V - scene.center) / scene.diagonal
            a, b = Pn[E[reps[ask], 0]], Pn[E[reps[ask], 1]]
            lg = light.generator_equations_normalized(scene.center, scene.diagonal)
            eqs = np.concatenate(
                [np.broadcast_to(lg, (len(ask),) + lg.shape), PR.edge_equations(a, b)[:, None, :]],
                axis=1,
            )
            keep = np.ones(len(reps), bool)
            keep[ask] = PR.variety_dimension(eqs) == 1
            reps, occ = reps[keep], occ[keep]
    return reps, occ


# ----------------------------------------------------------------- apparent crossings
class _ChartGrid:
    """All edges and i-edges seen from the light, rasterised once into a 2-D grid in direction
    space (seed 6.2.1: the plane orthogonal to the sun; for a lamp, the six faces of a cube).
    With ``near`` (the segments that will ask, as two (m,3) arrays), only the edges whose box
    meets a cell that those segments touch are rasterised: the others share no cell with them."""

    M = np.int64(1 << 24)

    def __init__(self, light, gp0, gp1, eps, near=None):
        self.light, self.eps = light, eps
        cg, c0g, c1g, padg = light.chart_segments(gp0, gp1, eps)
        self.empty = cg.size == 0
        if self.empty:
            return
        lens = G.row_max(np.abs(c1g[1] - c0g[1]))
        med = float(np.median(lens[lens > 0])) if (lens > 0).any() else 1.0
        lo = np.minimum(G.col_min(c0g[1]), G.col_min(c1g[1]))
        ext = float(np.max(np.maximum(G.col_max(c0g[1]), G.col_max(c1g[1])) - lo))
        self.h = max(med, ext / 4096, 1e-12)
        self.origin = lo - 1.0 * self.h
        if near is not None:
            keep = self._near_boxes(light, cg, c0g, c1g, padg, near, eps)
            cg, padg = cg[keep], padg[keep]
            c0g, c1g = (c0g[0][keep], c0g[1][keep]), (c1g[0][keep], c1g[1][keep])
        eg, ixg, iyg = U.segment_cells_2d(
            c0g[1], c1g[1], np.broadcast_to(self.origin, (len(cg), 2)), np.full(len(cg), self.h), padg
        )
        kg = (c0g[0][eg] * self.M + ixg) * self.M + iyg
        o = G.argsort_stable(kg)
        self.kg, self.ig, self.ip = kg[o], cg[eg][o], eg[o]
        # each piece's box in its chart, grown by its pad, per axis (:meth:`_boxes_meet`)
        self.box = tuple((np.minimum(c0g[1][:, k], c1g[1][:, k]) - padg,
                          np.maximum(c0g[1][:, k], c1g[1][:, k]) + padg) for k in (0, 1))

    def _near_boxes(self, light, cg, c0g, c1g, padg, near, eps) -> np.ndarray:
        """Which chart pieces (cg, ...) have a box, grown by their pad, that meets a cell touched
        by the segments ``near``: a summed-area table of those cells over the charts they touch,
        on a grid k cells coarser (about 2048 x 2048 cells in all: a lamp's six charts share
        them), so that a box costs four look-ups. A coarser grid keeps more pieces, never
        fewer: the candidates, found on the fine grid, are the same."""
        cs, c0s, c1s, pads = light.chart_segments(near[0], near[1], eps)
        if cs.size == 0:
            return np.zeros(len(cg), bool)
        es, ixs, iys = U.segment_cells_2d(
            c0s[1], c1s[1], np.broadcast_to(self.origin, (len(cs), 2)), np.full(len(cs), self.h), pads
        )
        # the charts that the segments touch, numbered 0.. (-1: the others, where nothing is near)
        n_ch = int(max(c0g[0].max(), c0s[0].max())) + 1
        slot = np.full(n_ch, -1, np.int64)
        used = np.flatnonzero(np.bincount(c0s[0][es], minlength=n_ch))
        slot[used] = np.arange(len(used))
        keep = np.zeros(len(cg), bool)
        ok = np.flatnonzero(slot[c0g[0]] >= 0)
        c = slot[c0g[0][ok]]
        a, b, pad = c0g[1][ok], c1g[1][ok], padg[ok, None]
        lo = np.floor((np.minimum(a, b) - pad - self.origin) / self.h).astype(np.int64)
        hi = np.floor((np.maximum(a, b) + pad - self.origin) / self.h).astype(np.int64)
        top = int(max(hi.max(initial=0), ixs.max(), iys.max())) + 1
        k = max(1, -(-top // int(2048 / np.sqrt(len(used)))))
        w = top // k + 2
        mark = np.zeros((len(used), w, w), np.int32)
        mark[slot[c0s[0][es]], np.maximum(ixs, 0) // k + 1, np.maximum(iys, 0) // k + 1] = 1
        sat = mark.cumsum(axis=1, dtype=np.int32).cumsum(axis=2, dtype=np.int32)  # at most w^2 < 2^31
        lo = np.maximum(lo, 0) // k + 1
        hi = np.maximum(hi, 0) // k + 1
        cnt = sat[c, hi[:, 0], hi[:, 1]] - sat[c, lo[:, 0] - 1, hi[:, 1]] - sat[c, hi[:, 0], lo[:, 1] - 1] \
            + sat[c, lo[:, 0] - 1, lo[:, 1] - 1]
        keep[ok] = cnt > 0
        return keep

    def _boxes_meet(self, q0, q1, pad, piece, other) -> np.ndarray:
        """For pairs (query piece, grid piece) that share a cell (so a chart): whether their
        boxes, each grown by its pad (and a rounding margin), overlap. Where they do not, the
        fattened pieces share no point, so the pair has neither a crossing nor an end within eps
        along the light (the grid's own premise: a light line through both lies in both
        fattened pieces): the pairs that only share a cell (57-60% of the bunny field's and the
        city's under the sun) go before the dedup and the tests."""
        scale = max(float(np.abs(q0).max(initial=0.0)), float(np.abs(q1).max(initial=0.0)),
                    float(np.abs(self.origin).max()))
        margin = 1e-12 * (scale + 1.0)
        ok = np.ones(len(piece), bool)
        for k, (glo, ghi) in enumerate(self.box):
            slo = np.minimum(q0[:, k], q1[:, k]) - pad - margin
            shi = np.maximum(q0[:, k], q1[:, k]) + pad + margin
            ok &= (slo[piece] <= ghi[other]) & (glo[other] <= shi[piece])
        return ok

    def candidates(self, p0, p1):
        """Pairs (segment index, grid edge index) with pieces that share a cell and whose boxes
        meet (:meth:`_boxes_meet`)."""
        z = np.zeros(0, dtype=np.int64)
        if self.empty:
            return z, z
        cs, c0s, c1s, pads = self.light.chart_segments(p0, p1, self.eps)
        if cs.size == 0:
            return z, z
        es, ixs, iys = U.segment_cells_2d(
            c0s[1], c1s[1], np.broadcast_to(self.origin, (len(cs), 2)), np.full(len(cs), self.h), pads
        )
        ks = (c0s[0][es] * self.M + ixs) * self.M + iys
        lo = np.searchsorted(self.kg, ks, side="left")
        hi = np.searchsorted(self.kg, ks, side="right")
        cnt = hi - lo
        a = np.repeat(es, cnt)
        at = np.repeat(lo, cnt) + G.ragged_arange(cnt)
        keep = self._boxes_meet(c0s[1], c1s[1], pads, a, self.ip[at])
        return G.unique_pairs(cs[a[keep]], self.ig[at[keep]])


def _crossings(scene, light, sil, gp0, gp1, gid, eps, chunk=4000):
    """Parameters along silhouette edges where any edge or i-edge crosses them as seen from the
    light (light + E + E nodes), including edges running along them within eps. Works through the
    silhouette edges in chunks to bound memory."""
    V, E = scene.vertices, scene.edges
    grid = _ChartGrid(light, gp0, gp1, eps, near=(G.take_rows(V, E[sil, 0]), G.take_rows(V, E[sil, 1])))
    # per edge, once: each other edge's wedge normal, its norm and the edge's length
    ng = light.wedge_normals(gp0, gp1)
    g_edge = (ng, U.norm(ng), U.norm(gp1 - gp0))
    out = U.parallel_map(lambda i: _crossings_chunk(scene, light, grid, sil, gp0, gp1, gid, eps,
                                                    np.arange(i, min(i + chunk, len(sil))), g_edge),
                         range(0, max(len(sil), 1), chunk))
    return (np.concatenate([o[0] for o in out]), np.concatenate([o[1] for o in out]),
            np.concatenate([o[2] for o in out]), sum(o[3] for o in out))


def _crossings_chunk(scene, light, grid, sil_all, gp0, gp1, gid, eps, part, g_edge):
    V = scene.vertices
    E = scene.edges
    sil = sil_all[part]
    Ae, Be = G.take_rows(V, E[sil, 0]), G.take_rows(V, E[sil, 1])
    si, gi = grid.candidates(Ae, Be)
    keep = gid[gi] != sil[si]
    si, gi = si[keep], gi[keep]
    # the chunk's silhouette edges: wedge normal, its norm, length (each pair gathers its own)
    ee = Be - Ae
    ne_e = light.wedge_normals(Ae, Be)
    A, B = G.take_rows(Ae, si), G.take_rows(Be, si)
    G0, G1 = G.take_rows(gp0, gi), G.take_rows(gp1, gi)
    eAB = G.take_rows(ee, si)
    lenA = U.norm(ee)[si]
    ng = G.take_rows(g_edge[0], gi)
    ne = G.take_rows(ne_e, si)
    den_s = U.rowdot(ng, eAB)
    den_u = U.rowdot(ne, G1 - G0)
    ng_n = g_edge[1][gi]
    ne_n = U.norm(ne_e)[si]
    with np.errstate(divide="ignore", invalid="ignore"):
        s = U.rowdot(ng, G0 - A) / den_s
        u = U.rowdot(ne, A - G0) / den_u
    lenG = g_edge[2][gi]
    tol_s = eps / np.maximum(lenA, 1e-300)
    tol_u = eps / np.maximum(lenG, 1e-300)
    # non-degenerate crossing: the edge is not (almost) inside the wedge of g
    nondeg = (np.abs(den_s) > 1e-9 * ng_n * lenA) & (np.abs(den_u) > 1e-9 * ne_n * lenG)
    okc = nondeg & (s >= -tol_s) & (s <= 1 + tol_s) & (u >= -tol_u) & (u <= 1 + tol_u)
    s = np.where(np.isfinite(s), s, 0.0)
    u = np.where(np.isfinite(u), u, 0.0)
    P = A + eAB * s[:, None]
    Q = G0 + (G1 - G0) * u[:, None]
    okc &= light.same_ray(P, Q)
    out_s = [np.clip(s[okc], 0, 1)]
    out_e = [si[okc]]
    out_o = [gi[okc]]
    # g's end points that come within eps of the edge's line family (collinear overlaps, T's).
    # An exact T also crosses at u = 0 or 1 above, and where an exactly collinear g ends, the
    # next edge of its face crosses; within eps of those, on real meshes split once already,
    # that next edge may leave the wedge too slowly to cross within the tolerance (a re-split
    # Suzanne under a lamp loses a boundary without these nodes: tests/test_shadows.py)
    for Gk in (G0, G1):
        c = np.flatnonzero(light.near_edge_lines(Gk, A, B, ne, eps))
        t_, dist = light.project_to_edge(Gk[c], A[c], B[c])
        okp = (dist <= eps) & (t_ >= -tol_s[c]) & (t_ <= 1 + tol_s[c])
        c = c[okp]
        out_s.append(np.clip(t_[okp], 0, 1))
        out_e.append(si[c])
        out_o.append(gi[c])
    return part[np.concatenate(out_e)], np.concatenate(out_s), np.concatenate(out_o), len(si)


def build_skeleton(
    scene: Scene, light, eps: float, tracer: Tracer, iel: IElements, timer, sides=None
) -> tuple[Skeleton, Segments]:
    """Silhouettes, nodes, arcs, blockers and the resulting boundary segments."""
    E = scene.edges
    with timer("silhouettes"):
        sil, occ = silhouette_edges(scene, light, eps, sides)
    with timer("nodes"):
        # the arcs' receivers that graze need the triangle grid: built while the nodes, which
        # leave a core idle part of the time, are found
        tracer.prefetch_grid()
        nodes, (ce, ct, c_other), n_cand, n_pairs = _nodes(scene, light, eps, iel, sil)
    node_edge, node_t, node_point, node_kind, node_other, node_ngen = nodes
    with timer("arcs"):
        arc_edge, arc_nodes, t0, t1, back_face, end_b, ep, seg = _arcs(
            scene, light, eps, tracer, sil, occ, node_edge, node_t)
    # faces seen edge-on: their boundaries are the light rays through the points where
    # silhouette edges cross their planes (the light + E + E candidates with one of their edges)
    # (independent of the merged crossings below: made beside them)
    eo_done = U.parts_beside(lambda _: _edge_on_segments(scene, light, eps, iel, sil, ce, ct, c_other,
                                                         (arc_edge, t0, t1, back_face < 0)), [None])
    mg = _merged_crossings(scene, light, eps, tracer, iel, sil, occ, node_edge, node_t, node_point,
                           (ce, ct, c_other), arc_nodes, back_face < 0)
    eo = eo_done()[0]
    # i-edges always block: they are boundaries on both of their faces (seed 6.2.2)
    segs = Segments(
        np.concatenate([seg.face, mg.face, eo.face, iel.edge_faces[:, 0], iel.edge_faces[:, 1]]),
        np.concatenate([seg.p0, mg.p0, eo.p0, iel.edge_p0, iel.edge_p0]),
        np.concatenate([seg.p1, mg.p1, eo.p1, iel.edge_p1, iel.edge_p1]),
    )
    # one copy of each: a face met at an edge or corner receives an arc both as a coincident
    # receiver and from the spill across that edge, the same projection twice
    # (equal rows have one face: parts of faces side by side, each part's firsts in order)
    parts = face_parts(segs.face)
    first = np.sort(np.concatenate(U.parallel_map(
        lambda ix: ix[G.first_of_equal_rows(np.c_[segs.face[ix], segs.p0[ix], segs.p1[ix]])[0]], parts)))
    segs = Segments(segs.face[first], segs.p0[first], segs.p1[first])
    sk = Skeleton(
        E[sil], sil, node_edge, node_t, node_point, node_kind, node_other, node_ngen, occ,
        arc_edge, arc_nodes, back_face, end_b, ep,
        n_candidate_nodes=int(n_cand), n_crossing_pairs=int(n_pairs),
    )
    return sk, segs


def _nodes(scene: Scene, light, eps: float, iel: IElements, sil: np.ndarray):
    """Skeleton nodes along the silhouette edges (seed 5.3): their end points, crossings with
    every other edge and i-edge seen from the light, and i-vertices, merged within eps along
    their edge. Returns the node arrays (edge, t, point, kind, other, generators, sorted along
    the edges), the crossings (silhouette edge, t, other edge id) and the counts of candidates
    and crossing pairs."""
    V = scene.vertices
    E = scene.edges
    ns = len(sil)
    # every distinct geometric edge, plus the i-edges, may cross a silhouette edge
    we = scene.welded_edge
    reps_all = scene.welded_edge_rep[scene.welded_edge_rep >= 0]
    gp0 = np.concatenate([G.take_rows(V, E[reps_all, 0]), iel.edge_p0])
    gp1 = np.concatenate([G.take_rows(V, E[reps_all, 1]), iel.edge_p1])
    gid = np.concatenate([reps_all, -1 - np.arange(len(iel.edge_p0))])
    ce, ct, co, n_pairs = _crossings(scene, light, sil, gp0, gp1, gid, eps)
    # i-vertices on silhouette edges
    pos_of_edge = np.full(len(E), -1, dtype=np.int64)
    pos_of_edge[sil] = np.arange(ns)
    # an i-vertex on any copy of a welded edge counts for its representative
    rep_of = np.full(int(we.max()) + 2 if we.size else 1, -1, dtype=np.int64)
    rep_of[we[sil]] = sil
    iv_rep = np.where(we[iel.vert_edge] >= 0, rep_of[we[iel.vert_edge]], -1)
    iv_pos = np.where(iv_rep >= 0, pos_of_edge[np.maximum(iv_rep, 0)], -1)
    okv = iv_pos >= 0
    # parameters are along the original edge; flip when its copy runs the other way
    same = scene.weld[E[iel.vert_edge, 0]] == scene.weld[E[np.maximum(iv_rep, 0), 0]]
    iv_t = np.where(same, iel.vert_t, 1 - iel.vert_t)
    kinds = np.concatenate(
        [
            np.full(ns, NODE_VERTEX),
            np.full(ns, NODE_VERTEX),
            np.full(len(ce), NODE_EE),
            np.full(int(okv.sum()), NODE_IVERTEX),
        ]
    )
    n_edge = np.concatenate([np.arange(ns), np.arange(ns), ce, iv_pos[okv]])
    n_t = np.concatenate([np.zeros(ns), np.ones(ns), ct, np.clip(iv_t[okv], 0, 1)])
    n_other = np.concatenate(
        [E[sil, 0], E[sil, 1], gid[co], iel.vert_face[okv]]
    )
    n_cand = len(n_t)
    # merge nodes closer than eps along their edge (seed 5.3.4)
    lens = U.norm(G.take_rows(V, E[sil, 1]) - G.take_rows(V, E[sil, 0]))
    # the candidates come in kind order, which ties in (edge, t) keep: the order of
    # np.lexsort((kinds, n_t, n_edge))
    o = G.lexsort2(n_t, n_edge)
    n_edge, n_t, kinds, n_other = n_edge[o], n_t[o], kinds[o], n_other[o]
    brk = np.r_[True, (n_edge[1:] != n_edge[:-1]) | ((n_t[1:] - n_t[:-1]) * lens[n_edge[1:]] > eps)]
    brk = brk[: len(n_t)]  # no candidates at all (nothing is a silhouette): no nodes
    cl = np.cumsum(brk) - 1
    ncl = int(cl[-1]) + 1 if cl.size else 0
    # representative: highest-priority kind, its parameter: a vertex, then an i-vertex (where
    # the edge pierces a face: the arcs that end there must end on that face's i-edge, which a
    # crossing seen within eps beside it, projected onto a face the light meets at an angle,
    # misses by eps / cos), then a crossing
    rank = np.array([0, 2, 1])[kinds]
    pri = np.lexsort((rank, cl))
    firsts = pri[np.r_[True, cl[pri][1:] != cl[pri][:-1]][: len(pri)]]
    node_edge = n_edge[firsts]
    node_t = n_t[firsts]
    node_kind = kinds[firsts]
    node_other = n_other[firsts]
    node_ngen = np.bincount(cl, minlength=ncl) + 2
    ea, eb = G.take_rows(V, E[sil[node_edge], 0]), G.take_rows(V, E[sil[node_edge], 1])
    node_point = ea + (eb - ea) * node_t[:, None]
    nodes = (node_edge, node_t, node_point, node_kind, node_other, node_ngen)
    return nodes, (ce, ct, gid[co]), n_cand, n_pairs


def _arcs(scene: Scene, light, eps: float, tracer: Tracer, sil, occ, node_edge, node_t):
    """Arcs between consecutive nodes of each silhouette edge, traced from their middle line
    (moved eps/2 to the free side) back to the light and forward to their receivers; each lit
    arc's projection on every receiver is a boundary segment (spilling onto the faces across the
    receiver's edges). Returns (arc edge, arc nodes, t0, t1, blocker towards the light, end
    blocker, projected end points, segments)."""
    V = scene.vertices
    E = scene.edges
    # arcs: consecutive nodes along each silhouette edge
    same_e = node_edge[1:] == node_edge[:-1]
    a0 = np.flatnonzero(same_e)
    arc_nodes = np.stack([a0, a0 + 1], axis=1)
    arc_edge = node_edge[a0]
    t0, t1 = node_t[a0], node_t[a0 + 1]
    A = G.take_rows(V, E[sil[arc_edge], 0])
    B = G.take_rows(V, E[sil[arc_edge], 1])
    M = A + (B - A) * (0.5 * (t0 + t1))[:, None]
    # the arc's middle line, moved eps/2 to the free side of the silhouette edge
    O = _free_offset(light, M, B - A, occ[arc_edge], Tolerances(eps).free_offset)
    back = _towards_light(tracer, light, O, eps)
    lit = back.solid_face < 0
    fwd_idx = np.flatnonzero(lit)
    Of = O[fwd_idx]
    L = U.norm(B - A) * (t1 - t0)
    rec, rec_face, end_face = _receivers(tracer, light, Of, L[fwd_idx] <= Tolerances(eps).short_arc)
    end_b = np.full(len(a0), -1, dtype=np.int64)
    end_b[fwd_idx] = end_face
    rec_arc = fwd_idx[rec]
    nsol = int((end_face >= 0).sum())
    vf = _vertex_receivers(scene, sil, arc_edge, t0, t1, rec_arc, rec_face)
    ia, fa = _inherited_receivers(scene, sil, arc_edge, t0, t1, fwd_idx, vf, (rec_arc, rec_face))
    rec_arc, rec_face = np.r_[rec_arc, ia], np.r_[rec_face, fa]
    na, nf = _unmoved_receivers(tracer, light, M, fwd_idx[end_face < 0], eps)
    rec_arc, rec_face = np.r_[rec_arc, na], np.r_[rec_face, nf]
    short = np.flatnonzero(lit & (L <= Tolerances(eps).short_arc))
    sa, sf = _short_arc_receivers(arc_edge, short, rec_arc, rec_face)
    rec_arc, rec_face = np.r_[rec_arc, sa], np.r_[rec_face, sf]
    P0 = A[rec_arc] + (B - A)[rec_arc] * t0[rec_arc, None]
    P1 = A[rec_arc] + (B - A)[rec_arc] * t1[rec_arc, None]
    be, bf = _bare_edge_receivers(scene, sil, arc_edge, vf)
    P0, P1 = np.r_[P0, G.take_rows(V, E[sil[be], 0])], np.r_[P1, G.take_rows(V, E[sil[be], 1])]
    rec_face = np.r_[rec_face, bf]
    X0, ok0 = _project_to_face(scene, light, P0, rec_face)
    X1, ok1 = _project_to_face(scene, light, P1, rec_face)
    ok = ok0 & ok1 & (U.norm(X1 - X0) > Tolerances(eps).min_segment)
    # the lit arcs beside an arc whose shadow on a face ends near that face's outline
    oka = np.flatnonzero(ok[: len(rec_arc)])
    xa, xf = _beside_receivers(scene, light, eps, arc_edge, lit, rec_arc[oka], rec_face[oka],
                               X0[oka], X1[oka])
    if xa.size:
        Q0 = A[xa] + (B - A)[xa] * t0[xa, None]
        Q1 = A[xa] + (B - A)[xa] * t1[xa, None]
        Y0, okq0 = _project_to_face(scene, light, Q0, xf)
        Y1, okq1 = _project_to_face(scene, light, Q1, xf)
        P0, P1, rec_face = np.r_[P0, Q0], np.r_[P1, Q1], np.r_[rec_face, xf]
        X0, X1 = np.r_[X0, Y0], np.r_[X1, Y1]
        ok = np.r_[ok, okq0 & okq1 & (U.norm(Y1 - Y0) > Tolerances(eps).min_segment)]
    seg = Segments(rec_face[ok], X0[ok], X1[ok])
    seg = _spill_to_neighbours(scene, light, eps, seg, P0[ok], P1[ok])
    ep = np.full((len(a0), 2, 3), np.nan)
    okk = ok[:nsol]
    ep[rec_arc[:nsol][okk], 0] = X0[:nsol][okk]
    ep[rec_arc[:nsol][okk], 1] = X1[:nsol][okk]
    return arc_edge, arc_nodes, t0, t1, back.solid_face, end_b, ep, seg


def _vertex_receivers(scene: Scene, sil, arc_edge, t0, t1, rec_arc, rec_face):
    """(welded vertex, face) pairs, sorted, once each: the faces that the arcs ending at each
    mesh vertex (node at t 0 or 1 of their silhouette edge) land on."""
    ends = scene.edges[sil[arc_edge]]
    o = np.argsort(rec_arc, kind="stable")
    ra_s, rf_s = rec_arc[o], rec_face[o]
    arcs = np.unique(rec_arc)
    a = np.r_[arcs[t0[arcs] == 0.0], arcs[t1[arcs] == 1.0]]
    v = scene.weld[np.r_[ends[arcs[t0[arcs] == 0.0], 0], ends[arcs[t1[arcs] == 1.0], 1]]]
    i, f = _faces_at((ra_s, rf_s), a)
    return G.unique_pairs(v[i], f)


def _faces_at(vf, v: np.ndarray):
    """(index into v, face) for the faces that ``vf`` (keys sorted, faces; such as the pairs of
    :func:`_vertex_receivers`) gives each key in v."""
    vv, ff = vf
    lo = np.searchsorted(vv, v, "left")
    cnt = np.searchsorted(vv, v, "right") - lo
    return np.repeat(np.arange(len(v)), cnt), ff[np.repeat(lo, cnt) + G.ragged_arange(cnt)]


def _inherited_receivers(scene: Scene, sil, arc_edge, t0, t1, lit_arcs, vf, have):
    """Receivers for the lit arcs from the arcs at their ends: an arc whose line passes within
    eps beside a face's edge can miss that face (its line is moved eps/2 to the free side, which
    a face met at a grazing angle stretches by 1/cos, and Embree reports hits only), though the
    arc beside it, from the same mesh vertex, lands on the face and the shadow outline goes on
    there; the missed arc may meet another face beyond. Each lit arc gets the faces that the
    other arcs ending at its end vertices (welded) land on (``vf``, from
    :func:`_vertex_receivers`); its projection onto each of them is clipped by the split like
    any segment (a part outside the face is cut off, a dangling end is pruned). Returns the
    (arc, face) pairs not already in ``have`` (arcs, faces)."""
    ends = scene.edges[sil[arc_edge]]
    at0, at1 = lit_arcs[t0[lit_arcs] == 0.0], lit_arcs[t1[lit_arcs] == 1.0]
    oa = np.r_[at0, at1]
    i, f = _faces_at(vf, scene.weld[np.r_[ends[at0, 0], ends[at1, 1]]])
    a, f = G.unique_pairs(oa[i], f)
    n = scene.n_faces + 1
    new = ~np.isin(a * n + f, have[0] * n + have[1])
    return a[new], f[new]


def _unmoved_receivers(tracer: Tracer, light, M: np.ndarray, arcs: np.ndarray, eps: float):
    """Receivers for lit arcs whose line, moved eps/2 to the free side, meets no face: the faces
    that the arc's own middle line (through M, traced from eps on, past the silhouette's faces)
    meets or grazes. The moved line can pass just beyond the edge of a face that the arc's
    shadow reaches a few eps inside that edge (a face met at a grazing angle stretches the
    eps/2 move by 1/cos: a roof slope at |cos| 0.16, the shadow 1.6 eps inside its lower edge),
    and the outline there would stay open. Returns (arc, face) pairs."""
    if arcs.size == 0:
        z = np.zeros(0, dtype=np.int64)
        return z, z
    P = M[arcs]
    tr = tracer.trace(P, light.travel(P), Tolerances(eps).ray_start, np.inf)
    hit = np.flatnonzero(tr.solid_face >= 0)
    a, f = G.unique_pairs(np.r_[hit, tr.graze_ray], np.r_[tr.solid_face[hit], tr.graze_face])
    return arcs[a], f


def _short_arc_receivers(arc_edge, short, rec_arc, rec_face, rounds: int = 3):
    """Receivers for short lit arcs from the arcs beside them on their silhouette edge: the line
    of an arc between two nodes a few eps apart passes within a few eps of the edge that one of
    them was cut at, and can land on the face beyond it (or, moved eps/2 to the free side, on
    the face beside it) while the arc before it lands on the face that the edge bounds; there
    the outline on that face would stop a few eps short of its edge. Each short arc also gets
    the faces of its neighbours (chains of short arcs: ``rounds`` steps); a projection that
    lands inside a face it does not bound is a dangling end that the split prunes. Returns new
    (arc, face) pairs."""
    z = np.zeros(0, dtype=np.int64)
    if short.size == 0 or rec_arc.size == 0:
        return z, z
    pa, pf = G.unique_pairs(rec_arc, rec_face)  # sorted by arc, as _faces_at needs
    n0 = len(pa)
    for _ in range(rounds):
        na, nf = [pa], [pf]
        for nb in (short - 1, short + 1):
            ok = (nb >= 0) & (nb < len(arc_edge))
            ok[ok] = arc_edge[nb[ok]] == arc_edge[short[ok]]
            i, f = _faces_at((pa, pf), nb[ok])
            na.append(short[ok][i])
            nf.append(f)
        n = len(pa)
        pa, pf = G.unique_pairs(np.concatenate(na), np.concatenate(nf))
        if len(pa) == n:
            break
    if len(pa) == n0:
        return z, z
    n = int(max(pf.max(), rec_face.max())) + 1
    new = ~np.isin(pa * n + pf, rec_arc * n + rec_face)
    return pa[new], pf[new]


def _bare_edge_receivers(scene: Scene, sil, arc_edge, vf):
    """Silhouette edges with no arc (their two end nodes merged: the edge is shorter than the
    merge tolerance) and the faces that arcs at both of their end vertices land on: there the
    edge's shadow joins the two arcs' ends, which a receiver farther from the light than the
    edge sees farther apart than the split merges. Returns (silhouette edge index, face)."""
    bare = np.setdiff1d(np.arange(len(sil)), arc_edge)
    if bare.size == 0:
        z = np.zeros(0, dtype=np.int64)
        return z, z
    ends = scene.edges[sil[bare]]
    wa, wb = scene.weld[ends[:, 0]], scene.weld[ends[:, 1]]
    # a chain of such edges (a corner split into bits shorter than the merge tolerance): its
    # inner vertices take the faces of the chain's ends, a few bits away at most
    for _ in range(3):
        ia, fa = _faces_at(vf, wa)
        ib, fb = _faces_at(vf, wb)
        vf = G.unique_pairs(np.r_[vf[0], wb[ia], wa[ib]], np.r_[vf[1], fa, fb])
    ia, fa = _faces_at(vf, wa)
    ib, fb = _faces_at(vf, wb)
    n = scene.n_faces + 1
    both = np.intersect1d(ia * n + fa, ib * n + fb)
    return bare[both // n], both % n


def _receivers(tracer: Tracer, light, O: np.ndarray, short: np.ndarray | None = None):
    """Receivers of the lines from points O along the light: each line's end blocker and every
    face grazed before it, with every other face met at the same point (coincident and
    overlapping faces); for the lines of ``short`` arcs (all by default: merged-crossing bits
    are short) that meet no face outright, also the faces that their probes meet. Returns
    (line, face) pairs, one per pair, each line's end blocker first (those come first, in line
    order), and the end blocker per line (-1: none)."""
    D = light.travel(O)
    fw = tracer.trace(O, D, 0.0, np.inf)
    hit = np.flatnonzero(fw.solid_face >= 0)
    # the line of a short arc (between two crossings seen a few eps apart) passes within a few
    # eps of the edges it was cut at, which Embree need not report: when it meets no face
    # outright, the faces that its probes meet receive it too, or the outline it joins stays
    # open beside a face's edge. The probes start past the line's own silhouette edge. (Probing
    # every such line, long arcs' too, flagged a piece of the re-split Suzanne wrong.)
    miss = fw.solid_face < 0
    if short is not None:
        miss &= short
    pr, pt = tracer.probe(O, D, np.flatnonzero(miss), Tolerances(tracer.eps).near_surface, np.inf)
    ev_r = np.concatenate([hit, fw.graze_ray, pr])
    ev_t = np.concatenate([fw.solid_t[hit], fw.graze_t, pt])
    ei, ef = tracer.faces_at(O, D, ev_r, ev_t)
    line = np.concatenate([hit, fw.graze_ray, ev_r[ei]])
    face = np.concatenate([fw.solid_face[hit], fw.graze_face, ef])
    key = line * (tracer.scene.n_faces + 1) + face
    _, first = np.unique(key, return_index=True)
    first = np.sort(first)
    return line[first], face[first], fw.solid_face


def _lit_on_arcs(arcs, e, t, tol) -> np.ndarray:
    """Whether points (silhouette edge e, parameter t) lie on a lit arc of their edge (at a node
    within tol between two arcs, on either)."""
    arc_edge, t0, t1, lit = arcs
    if not len(arc_edge):
        return np.zeros(len(e), bool)
    o = G.lexsort2(t0, arc_edge)
    ae, a0, a1, al = arc_edge[o], t0[o], t1[o], lit[o]
    # arcs of one edge are consecutive in (edge, t0) order; find the last arc starting before t
    pos = np.searchsorted(ae * 4.0 + a0, e * 4.0 + t + tol, side="right") - 1
    out = np.zeros(len(e), bool)
    for shift in (0, -1):  # the arc holding t, and the one before it (t at a node)
        i = pos + shift
        ok = (i >= 0) & (i < len(ae))
        i = np.clip(i, 0, len(ae) - 1)
        ok &= (ae[i] == e) & (a0[i] <= t + tol) & (a1[i] >= t - tol)
        out |= ok & al[i]
    return out


def _edge_on_segments(scene: Scene, light, eps, iel: IElements, sil, ce, ct, other, arcs) -> Segments:
    """Boundaries on faces that the light sees edge-on. Such a face receives no arc (every arc's
    wedge meets its plane in one light ray); its lit state changes across the light rays through
    the points where silhouette edges cross its plane. Each of those points is a light + E + E
    candidate whose other edge is an edge of the face (or an i-edge in it): the ray from there on,
    away from the light, is a segment in the face's plane (the split clips it to the face)."""
    V = scene.vertices
    E = scene.edges
    z = np.zeros(0, dtype=np.int64)
    empty = Segments(z, np.zeros((0, 3)), np.zeros((0, 3)))
    eo = light.edge_on(scene.face_normals, scene.face_centroid, scene.face_diameter, eps, wide=True)
    eo &= ~scene.degenerate_face
    if not eo.any() or len(ce) == 0:
        return empty
    # faces, seen edge-on, on each welded edge
    cw = scene.corner_welded_edge
    cf = scene.corner_face
    m = (cw >= 0) & eo[cf]
    cw, cf = cw[m], cf[m]
    o = np.argsort(cw, kind="stable")
    cw, cf = cw[o], cf[o]
    isE = other >= 0
    cand = np.flatnonzero(isE)
    wq = scene.welded_edge[other[cand]]
    lo = np.searchsorted(cw, wq, side="left")
    hi = np.searchsorted(cw, wq, side="right")
    cnt = hi - lo
    ci = [np.repeat(cand, cnt)]
    fi = [cf[np.repeat(lo, cnt) + G.ragged_arange(cnt)]]
    # i-edges lying in an edge-on face
    ic = np.flatnonzero(~isE)
    if ic.size:
        k = -1 - other[ic]
        for j in (0, 1):
            fj = iel.edge_faces[k, j]
            ok = eo[fj]
            ci.append(ic[ok])
            fi.append(fj[ok])
    ci, fi = G.unique_pairs(np.concatenate(ci), np.concatenate(fi))
    # a silhouette point in shadow casts nothing (as an arc in shadow casts nothing)
    lens = U.norm(G.take_rows(V, E[sil[ce[ci]], 1]) - G.take_rows(V, E[sil[ce[ci]], 0]))
    lit = _lit_on_arcs(arcs, ce[ci], ct[ci], eps / np.maximum(lens, 1e-300))
    ci, fi = ci[lit], fi[lit]
    if ci.size == 0:
        return empty
    A, B = G.take_rows(V, E[sil[ce[ci]], 0]), G.take_rows(V, E[sil[ce[ci]], 1])
    P = A + (B - A) * ct[ci, None]
    Q = P + light.travel(P) * (2.0 * scene.diagonal)
    n = scene.face_normals[fi]
    q = scene.face_centroid[fi]
    P = P - n * U.rowdot(P - q, n)[:, None]
    Q = Q - n * U.rowdot(Q - q, n)[:, None]
    return Segments(fi, P, Q)


def _outline_distance(scene: Scene, f: np.ndarray, *qs: np.ndarray):
    """Distance of each 2-D point q[i] (in the frame of face f[i]) to every edge of its face, for
    one or more point arrays q over the same faces: (point index, corner of the edge, distance of
    each q's point), one row per point and edge (the edges gathered once for all of them)."""
    c2d = scene.corner_2d()
    c, k = G.csr_gather(scene.face_offsets, f)
    rep = np.repeat(np.arange(len(f)), k)
    a = c2d[c]
    ab = c2d[scene.corner_next[c]] - a
    ab2 = np.maximum(U.rowdot(ab, ab), 1e-300)
    out = []
    for q in qs:
        qr = G.take_rows(q, rep)
        t = np.clip(U.rowdot(qr - a, ab) / ab2, 0, 1)
        out.append(U.norm(qr - (a + ab * t[:, None])))
    return (rep, c, *out)


def _beside_receivers(scene: Scene, light, eps, arc_edge, lit, rec_arc, rec_face, X0, X1):
    """Receivers for lit arcs from the lit arc beside them on their silhouette edge: where an
    arc's shadow on a face ends, at their common node, within the receiver reach of that face's
    outline, the arc beside it also goes to that face. The node can be where the shadow leaves
    the face, or the arc beside can have missed it: its line, moved eps/2 to the free side,
    passes beyond the edge of a face met at a grazing angle (a box's top edge whose shadow runs
    along a roof slope's lower edge, 1.45 eps inside it, landed on a box top beyond). Its
    projection is clipped by the split like any segment. Returns new (arc, face) pairs."""
    z = np.zeros(0, dtype=np.int64)
    if rec_arc.size == 0:
        return z, z
    n = scene.n_faces + 1
    have = np.unique(rec_arc * n + rec_face)
    na, nf = [], []
    for end, X in enumerate((X0, X1)):
        # the lit arc beside this end (arcs are in node order along each edge), if it does not
        # land on the face already; then only those ends are measured
        nb = rec_arc + (1 if end else -1)
        i = np.flatnonzero((nb >= 0) & (nb < len(arc_edge)))
        i = i[(arc_edge[nb[i]] == arc_edge[rec_arc[i]]) & lit[nb[i]]]
        i = i[~G.in_sorted(nb[i] * n + rec_face[i], have)]
        f = rec_face[i]
        cos = np.abs(U.rowdot(scene.face_normals[f], light.travel(0.5 * (X0[i] + X1[i]))))
        R = Tolerances(eps).receiver_reach(cos)
        rep, _, dist = _outline_distance(scene, f, scene.face_xy(f, X[i])[0])
        near = np.zeros(len(i), bool)
        near[rep[dist < R[rep]]] = True
        na.append(nb[i[near]])
        nf.append(f[near])
    return G.unique_pairs(np.concatenate(na), np.concatenate(nf))


def _spill_to_neighbours(scene: Scene, light, eps, seg: Segments, P0, P1) -> Segments:
    """A boundary segment that ends near its receiver's edge also goes to the faces across that
    edge. Nodes merged within eps along a silhouette can hide a receiver change that, on a receiver
    seen at a grazing angle, lies several eps from the edge; the extra copies (clipped to their
    faces by the split) close such gaps. Extra splits are harmless: equal pieces merge again."""
    if len(seg.face) == 0:
        return seg
    f = seg.face
    cos = np.abs(U.rowdot(scene.face_normals[f], light.travel(0.5 * (P0 + P1))))
    R = Tolerances(eps).receiver_reach(cos)

    def part(sl):  # every segment against every edge of its face; the segments side by side
        fs = f[sl]
        rep, c, *dists = _outline_distance(scene, fs, *scene.face_xy(fs, seg.p0[sl], seg.p1[sl]))
        out = []
        for dist in dists:
            near = dist < R[sl][rep]
            rs, cs = rep[near], c[near]
            # faces on those welded edges
            i, g = scene.faces_on_welded_edges(scene.corner_welded_edge[cs])
            r2 = rs[i]
            keep = (g != fs[r2]) & ~scene.degenerate_face[g]
            out.append((g[keep], r2[keep] + sl.start))
        return out

    parts = U.parallel_map(part, U.even_slices(len(f), U.n_threads(), FACE_PART))
    # the spills of every segment's first end, then of its second, as one part gives them
    new = [p[end] for end in (0, 1) for p in parts]
    nf = np.concatenate([g for g, _ in new])
    if nf.size == 0:
        return seg
    src = np.concatenate([r for _, r in new])
    pa, pb = P0[src], P1[src]
    Y0, ok0 = _project_to_face(scene, light, pa, nf)
    Y1, ok1 = _project_to_face(scene, light, pb, nf)
    ok = ok0 & ok1 & (U.norm(Y1 - Y0) > Tolerances(eps).min_segment)
    return Segments(
        np.concatenate([seg.face, nf[ok]]),
        np.concatenate([seg.p0, Y0[ok]]),
        np.concatenate([seg.p1, Y1[ok]]),
    )


def _towards_light(tracer: Tracer, light, O: np.ndarray, eps: float):
    """Trace the lines from points O (moved off a silhouette edge) back to the light. A face met
    within ray_start of O does not block: it touches the edge (an edge that starts on a wall it
    leans on lies within eps of the wall for a few eps, and its moved line starts past the
    wall's plane); that face receives the arc instead."""
    return tracer.trace(O, -light.travel(O), Tolerances(eps).ray_start, light.distance(O) - eps)


def _free_offset(light, M, u, occ, delta):
    """Points moved by delta from M, perpendicular to the light ray and to the edge, towards the
    side that the silhouette edge's faces do not occupy."""
    t = light.travel(M)
    m = U.normalize(U.cross(t, u))
    return M - (occ[:, None] * delta) * m


def _merged_crossings(scene: Scene, light, eps: float, tracer: Tracer, iel: IElements, sil, occ,
                      node_edge, node_t, node_point, crossings, arc_nodes, arc_lit) -> Segments:
    """The shadows of the lit bits of arcs that the node merge hid. A silhouette edge crossing
    another edge e, seen from the light, at less than eps from a node, merges into that node,
    so the arc next to it starts at the node and its one receiver is the face beyond the
    crossing; the bit between node and crossing shadows the face on this side of e. That bit is
    shorter than eps along the silhouette, but a receiver seen at a grazing angle (or far from
    a lamp) stretches it to several eps, enough to leave the shadow's outline open there (the
    curve then cuts nothing, and the face keeps one state on both sides of it). e may be an
    i-edge (its faces: the two that cross there), where a crossing with an edge far behind,
    seen within eps, gave the node its parameter and the shadow stopped short of it. Each such bit
    is projected along the light onto the planes of e's faces lying beyond it (the split clips
    it to its face): the part of the outline that the merge dropped. When the bit's lines pass
    by e instead (e is a blocker's edge, not the receiver's), they go on to what lies behind
    it: the bit is also projected onto every face that its middle line meets, traced like an
    arc's, and it is lit when its arc is or when that line reaches the light (e's blocker can
    shadow the arc and not the bit)."""
    V, E = scene.vertices, scene.edges
    ce, ct, other = crossings
    z = np.zeros(0, dtype=np.int64)
    empty = Segments(z, np.zeros((0, 3)), np.zeros((0, 3)))
    if not len(ce) or not len(node_edge):
        return empty
    # the node each crossing merged into: the nearest along its edge (nodes sorted by edge, t)
    key = node_edge * 4.0 + node_t
    q = ce * 4.0 + ct
    j = np.clip(np.searchsorted(key, q), 1, len(key) - 1)
    j = np.where((node_edge[j - 1] == ce) & ((node_edge[j] != ce) | (q - key[j - 1] < key[j] - q)), j - 1, j)
    lens = U.norm(G.take_rows(V, E[sil[ce], 1]) - G.take_rows(V, E[sil[ce], 0]))
    gap = (ct - node_t[j]) * lens
    # the arc on the crossing's side of its node, lit
    start_arc = np.full(len(node_edge), -1)
    end_arc = np.full(len(node_edge), -1)
    start_arc[arc_nodes[:, 0]] = np.arange(len(arc_nodes))
    end_arc[arc_nodes[:, 1]] = np.arange(len(arc_nodes))
    arc = np.where(gap > 0, start_arc[j], end_arc[j])
    ok = (node_edge[j] == ce) & (np.abs(gap) > Tolerances(eps).min_segment / 4) & (arc >= 0)
    idx = np.flatnonzero(ok)
    if not idx.size:
        return empty
    # the bit's middle line, moved eps/2 to the free side: the bit is lit when its arc is, or
    # when that line reaches the light (a crossing with a blocker's edge can end the shadow
    # there: the bit is lit and its arc is not)
    A, B = G.take_rows(V, E[sil[ce[idx]], 0]), G.take_rows(V, E[sil[ce[idx]], 1])
    M = A + (B - A) * (0.5 * (ct[idx] + node_t[j[idx]]))[:, None]
    O = _free_offset(light, M, B - A, occ[ce[idx]], Tolerances(eps).free_offset)
    back = _towards_light(tracer, light, O, eps)
    lit = arc_lit[arc[idx]] | back.untouched()
    idx, O = idx[lit], O[lit]
    if not idx.size:
        return empty
    # the faces of each crossed edge (every copy of its welded edge) that the bit's middle line
    # reaches with nothing in between (on a face seen at a grazing angle that point lies far
    # along the light), and the faces that line meets
    i, f = _faces_of_crossed(scene, iel, other[idx])
    Xm, okm = _project_to_face(scene, light, O[i], f)
    reach = np.where(okm, U.rowdot(Xm - O[i], light.travel(O[i])), -1.0)
    reached = tracer.trace(O[i], light.travel(O[i]), 0.0, np.maximum(reach - eps, 0.0)).solid_face < 0
    i, f = i[reached], f[reached]
    bi, bf, _ = _receivers(tracer, light, O)
    i, f = G.unique_pairs(np.concatenate([i, bi]), np.concatenate([f, bf]))
    r = idx[i]
    keep = ~scene.degenerate_face[f]
    r, f = r[keep], f[keep]
    A, B = G.take_rows(V, E[sil[ce[r]], 0]), G.take_rows(V, E[sil[ce[r]], 1])
    P0 = node_point[j[r]]
    P1 = A + (B - A) * ct[r, None]
    X0, ok0 = _project_to_face(scene, light, P0, f)
    X1, ok1 = _project_to_face(scene, light, P1, f)
    # the face must lie beyond the bit, away from the light (an end may lie on it: a node at an
    # i-vertex, where the silhouette edge pierces the face)
    tol = Tolerances(eps).min_segment / 4
    d0, d1 = U.rowdot(X0 - P0, light.travel(P0)), U.rowdot(X1 - P1, light.travel(P1))
    ahead = (d0 >= -tol) & (d1 >= -tol) & (d0 + d1 > 2 * tol)
    good = ok0 & ok1 & ahead & (U.norm(X1 - X0) > Tolerances(eps).min_segment)
    return Segments(f[good], X0[good], X1[good])


def _faces_of_crossed(scene: Scene, iel: IElements, other: np.ndarray):
    """The faces of each crossed edge (ids as in the crossings: a scene edge, every copy of its
    welded edge; -1 - k: i-edge k, its two faces): (index into other, face)."""
    on = np.flatnonzero(other >= 0)
    i, f = scene.faces_on_welded_edges(scene.welded_edge[other[on]])
    oi = np.flatnonzero(other < 0)
    return (np.concatenate([on[i], np.repeat(oi, 2)]),
            np.concatenate([f, iel.edge_faces[-1 - other[oi]].ravel()]))


def _project_to_face(scene: Scene, light, P: np.ndarray, face: np.ndarray):
    """Where the light rays through P meet the planes of the given faces."""
    n = scene.face_normals[face]
    q = scene.face_centroid[face]
    t = light.travel(P)
    den = U.rowdot(n, t)
    ok = np.abs(den) > 1e-12
    with np.errstate(divide="ignore", invalid="ignore"):
        tau = U.rowdot(n, q - P) / den
    X = P + t * np.where(ok, tau, 0)[:, None]
    return X, ok


@dataclass
class NodeBlockers:
    """Per node: the faces blocking its line before and after the silhouette edge (-1 for none),
    where, and whether the light reaches the generators (no start blocker)."""

    start_face: np.ndarray
    end_face: np.ndarray
    start_point: np.ndarray
    end_point: np.ndarray
    valid: np.ndarray


def node_blockers(sk: Skeleton, scene: Scene, light, eps: float, tracer: Tracer) -> NodeBlockers:
    """Start and end blockers of every node's line (cast both ways from its generators, moved
    eps/2 to the silhouette's free side). Two ray batches per node; nothing in the pipeline
    needs them (``compute_shadows(..., validate_nodes=True)`` counts the valid ones)."""
    V = scene.vertices
    E = scene.edges
    sil, node_edge, P = sk.silhouette_edge_ids, sk.node_edge, sk.node_point
    u = G.take_rows(V, E[sil[node_edge], 1]) - G.take_rows(V, E[sil[node_edge], 0])
    O = _free_offset(light, P, u, sk.silhouette_free_side[node_edge], Tolerances(eps).free_offset)
    back = _towards_light(tracer, light, O, eps)
    fw = tracer.trace(O, light.travel(O), 0.0, np.inf)
    tb = np.where(np.isfinite(back.solid_t), back.solid_t, np.nan)
    tf = np.where(np.isfinite(fw.solid_t), fw.solid_t, np.nan)
    return NodeBlockers(back.solid_face, fw.solid_face, O - light.travel(O) * tb[:, None],
                        O + light.travel(O) * tf[:, None], back.solid_face < 0)
