"""Splitting faces along boundary segments: a planar arrangement per face, built for all faces at
once with numpy (grid broad phase, eps snapping, half-edges, cycles by pointer jumping)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import _util as U
from . import grouping as G
from .scene import Scene
from .tolerances import Tolerances


@dataclass
class Vertices:
    """Output vertex table: original vertices, then edge splits, then interior points."""

    n_orig: int
    split_edge: np.ndarray  # (s,) scene edge of each split vertex
    split_t: np.ndarray  # (s,) parameter along edges[:,0] -> edges[:,1]
    inner_face: np.ndarray  # (i,) face holding each interior vertex
    inner_xy: np.ndarray  # (i,2) its coordinates in the face frame

    @property
    def n(self) -> int:
        return self.n_orig + len(self.split_t) + len(self.inner_face)


@dataclass
class Graph:
    """Undirected sub-edges of the arrangement, per face."""

    face: np.ndarray
    u: np.ndarray
    v: np.ndarray
    constraint: np.ndarray  # bool: not on the face's own boundary


@dataclass
class Cycles:
    """Face cycles of a graph: half-edges in cycle order, cycle of each, signed area per cycle."""

    he_face: np.ndarray
    he_u: np.ndarray
    he_v: np.ndarray
    he_edge: np.ndarray  # undirected edge index of each half-edge
    he_cycle: np.ndarray
    cyc_face: np.ndarray
    cyc_area: np.ndarray
    cyc_start: np.ndarray  # offsets into the ordered half-edges (he_* are sorted by cycle)


def _point_in_polygon(scene: Scene, face: np.ndarray, xy: np.ndarray, c2d: np.ndarray) -> np.ndarray:
    """Even-odd inside test of points in their faces' polygons."""
    inside = np.zeros(len(face), bool)
    chunks = list(G.weight_chunks(scene.face_sizes[face]))
    cx, cy = c2d[:, 0], c2d[:, 1]  # 1-D gathers (views)
    for sl, i in zip(chunks, U.parallel_map(
            lambda sl: _point_in_polygon_chunk(scene, face[sl], xy[sl], cx, cy), chunks), strict=True):
        inside[sl] = i
    return inside


def _point_in_polygon_chunk(scene: Scene, face: np.ndarray, xy: np.ndarray, cx: np.ndarray, cy: np.ndarray):
    k = scene.face_sizes[face]
    rep = np.repeat(np.arange(len(face)), k)
    c = scene.face_offsets[face][rep] + G.ragged_arange(k)
    cn = scene.corner_next[c]
    ax, ay, bx, by = cx[c], cy[c], cx[cn], cy[cn]
    px, py = xy[:, 0][rep], xy[:, 1][rep]
    cond = (ay > py) != (by > py)
    with np.errstate(divide="ignore", invalid="ignore"):
        xint = ax + (py - ay) * (bx - ax) / (by - ay)
    crossing = cond & (px < xint)
    return np.bincount(rep, weights=crossing, minlength=len(face)) % 2 == 1


def _merge_close(face: np.ndarray, xy: np.ndarray, g: float) -> np.ndarray:
    """Labels that merge points of one face closer than g/2 on both axes (four offset grids,
    so that no cell border separates two such points; chains merge transitively)."""
    n = len(face)
    lab = np.arange(n)
    if n == 0:
        return lab
    keys = []
    B = np.int64(1 << 21)
    for ox, oy in ((0.0, 0.0), (0.5, 0.0), (0.0, 0.5), (0.5, 0.5)):
        q = np.floor(xy / g + [ox, oy]).astype(np.int64)
        q -= G.col_min(q)
        if q.max() < B and face.max() < (1 << 20):
            k1 = (face * B + q[:, 0]) * B + q[:, 1]
            keys.append(np.unique(k1, return_inverse=True)[1].ravel())
        else:
            k = np.stack([face, q[:, 0], q[:, 1]], axis=1)
            keys.append(G.unique_rows(k)[1])
    for _ in range(Tolerances.merge_rounds):
        old = lab
        for inv in keys:
            m = np.full(int(inv.max()) + 1, n, dtype=np.int64)
            np.minimum.at(m, inv, lab)
            lab = m[inv]
        lab = lab[lab]  # pointer jumping: a chain of close points converges in log rounds
        if np.array_equal(lab, old):
            return lab
    raise RuntimeError(f"merging points within eps did not converge in {Tolerances.merge_rounds} rounds "
                       f"({n} points); please report this scene")


def _along_boundary(scene: Scene, face, A, B, c2d, eps):
    """Sub-edges AB that run along one edge of their face (both ends within eps of it)."""
    out = np.zeros(len(face), bool)
    chunks = list(G.weight_chunks(scene.face_sizes[face]))
    for sl, r in zip(chunks, U.parallel_map(
            lambda sl: _along_boundary_chunk(scene, face[sl], A[sl], B[sl], c2d, eps), chunks), strict=True):
        out[sl] = r
    return out


def _along_boundary_chunk(scene: Scene, face, A, B, c2d, eps):
    k = scene.face_sizes[face]
    rep = np.repeat(np.arange(len(face)), k)
    c = scene.face_offsets[face][rep] + G.ragged_arange(k)
    a = c2d[c]
    ab = c2d[scene.corner_next[c]] - a
    L2 = np.maximum(U.rowdot(ab, ab), 1e-300)

    def dist(P):
        t = np.clip(U.rowdot(P[rep] - a, ab) / L2, 0, 1)
        return U.norm(P[rep] - (a + ab * t[:, None]))

    both = np.maximum(dist(A), dist(B)) <= eps
    out = np.zeros(len(face), bool)
    np.logical_or.at(out, rep, both)
    return out


# a large split is built in bins of faces that share no edge with another bin's, of at least
# this many segments each (Arrangement._bins)
BIN_SEGMENTS = 50_000


def _join_bins(parts: list, sels: list) -> tuple[Graph, Vertices, tuple]:
    """One build from the builds of bins (graph, vertices, sources) of the segments ``sels``:
    edge splits numbered as one build numbers them (by edge, then along it: the bins' edges
    are disjoint), then the interior points bin by bin; the graph sorted by face, as one
    build's. Within each face, vertex ids keep their order."""
    n0 = parts[0][1].n_orig
    se = np.concatenate([p[1].split_edge for p in parts])
    st = np.concatenate([p[1].split_t for p in parts])
    o = G.lexsort2(st, se)
    rank = np.empty_like(o)
    rank[o] = np.arange(len(o))
    ns = np.array([len(p[1].split_t) for p in parts])
    ni = np.array([len(p[1].inner_face) for p in parts])
    s_off, i_off = np.cumsum(ns) - ns, np.cumsum(ni) - ni
    # each bin's new ids of its split and interior vertices (original vertices keep theirs)
    luts = [np.r_[n0 + rank[s_off[b]:s_off[b] + ns[b]], n0 + len(se) + i_off[b] + np.arange(ni[b])]
            for b in range(len(parts))]

    def lut(b, x):
        return np.where(x < n0, x, luts[b][np.maximum(x - n0, 0)]) if luts[b].size else x

    face = np.concatenate([p[0].face for p in parts])
    order = np.argsort(face, kind="stable")
    u = np.concatenate([lut(b, p[0].u) for b, p in enumerate(parts)])
    v = np.concatenate([lut(b, p[0].v) for b, p in enumerate(parts)])
    con = np.concatenate([p[0].constraint for p in parts])
    graph = Graph(face[order], u[order], v[order], con[order])
    verts = Vertices(n0, se[o], st[o], np.concatenate([p[1].inner_face for p in parts]),
                     np.concatenate([p[1].inner_xy for p in parts]))
    rows = [(p[2][0], lut(b, p[2][1]), lut(b, p[2][2]), sels[b][p[2][3]]) for b, p in enumerate(parts)]
    src = tuple(np.concatenate(c) for c in zip(*rows, strict=True))
    return graph, verts, src


class Arrangement:
    """Builds the split of every face that receives boundary segments."""

    def __init__(self, scene: Scene, eps: float):
        self.scene = scene
        self.eps = float(eps)
        self.c2d = scene.corner_2d()

    def clip_boxes(self, faces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(n_faces, 2) low and high corners of the boxes of the given faces (in their frames),
        grown by ``Tolerances.clip_margin``; empty (inf, -inf) for the other faces."""
        sc = self.scene
        k = sc.face_sizes[faces]
        c = sc.face_offsets[faces].repeat(k) + G.ragged_arange(k)
        lo, hi = G.group_box(sc.corner_face[c], self.c2d[c], sc.n_faces)
        m = Tolerances(self.eps).clip_margin
        return lo - m, hi + m

    # -------------------------------------------------------------- graph
    def build_graph(self, seg_face, q0, q1, edge_splits=None, sources: bool = False):
        """Sub-edges of face boundaries and constraint segments (2-D, in face frames): (graph,
        vertices). ``edge_splits`` = (scene edge, t): splits that the edges must also carry (those
        that neighbouring faces, built before, put on the edges these faces share with them).
        With ``sources``, also every constraint sub-edge with the segment it lies on, as
        (face, u, v, segment index), before edges of equal ends are made one. Faces that share
        no edge are independent: large builds go in bins of such groups (:meth:`_bins`), built
        side by side and joined (:func:`_join_bins`)."""
        seg_face = np.asarray(seg_face)
        seg_bin, n_bins, edge_bin = self._bins(seg_face)
        if n_bins < 2:
            return self._build_one(seg_face, q0, q1, edge_splits, sources)
        sc = self.scene
        by_bin = np.argsort(seg_bin, kind="stable")
        cut = np.searchsorted(seg_bin[by_bin], np.arange(n_bins + 1))
        sels = [by_bin[cut[b]:cut[b + 1]] for b in range(n_bins)]
        splits = [None] * n_bins
        if edge_splits is not None and len(edge_splits[0]):
            fe, ft = edge_splits  # an edge is the faces' of one bin: its splits go there
            fb = edge_bin[fe]
            splits = [(fe[fb == b], ft[fb == b]) for b in range(n_bins)]
        sc.corner_edge_forward, sc.corner_2d()  # noqa: B018 (built here, not in the threads)
        parts = U.parallel_map(lambda b: self._build_one(seg_face[sels[b]], q0[sels[b]], q1[sels[b]],
                                                         splits[b], True), range(n_bins))
        graph, verts, src = _join_bins(parts, sels)
        return (graph, verts, src) if sources else (graph, verts)

    def _bins(self, seg_face: np.ndarray) -> tuple[np.ndarray, int, np.ndarray | None]:
        """The bin of every segment, how many bins, and the bin of every scene edge of their
        faces (others: the first; None for one bin): the faces with segments joined through the
        edges they share form groups, taken in order of their first face and cut into bins of
        at least ``BIN_SEGMENTS`` segments (and at most eight bins' worth of a large build),
        a whole group in one bin. Depends on the segments only (not on the threads)."""
        total = len(seg_face)
        size = max(BIN_SEGMENTS, -(-total // 8))
        if total <= size:
            return np.zeros(total, np.int64), 1, None
        sc = self.scene
        faces, fpos = np.unique(seg_face, return_inverse=True)
        fpos = fpos.ravel()
        c, k = G.csr_gather(sc.face_offsets, faces)
        e = sc.corner_edge[c]
        f = np.repeat(np.arange(len(faces)), k)
        o = np.argsort(e, kind="stable")
        e, f = e[o], f[o]
        same = e[1:] == e[:-1]
        root = G.components(len(faces), f[:-1][same], f[1:][same])
        w = np.bincount(root[fpos], minlength=len(faces))
        g = np.flatnonzero(w)  # the groups' roots, in order of their first face
        gbin = np.zeros(len(faces), np.int64)
        gbin[g] = (np.cumsum(w[g]) - 1) // size
        # bins numbered without gaps (every face holds a segment, so its bin is one of them)
        used, face_bin = np.unique(gbin[root], return_inverse=True)
        face_bin = face_bin.ravel()
        edge_bin = np.zeros(len(sc.edges), np.int64)
        edge_bin[e] = face_bin[f]
        return face_bin[fpos], len(used), edge_bin

    def _build_one(self, seg_face, q0, q1, edge_splits=None, sources: bool = False):
        """:meth:`build_graph` of one bin."""
        sc, eps = self.scene, self.eps
        faces = np.unique(seg_face)
        k = sc.face_sizes[faces]
        bc = sc.face_offsets[np.repeat(faces, k)] + G.ragged_arange(k)  # boundary corners
        it_face, pt_face, pt_xy, corner_pid, rec_item, rec_t, rec_pid = self._records(
            seg_face, q0, q1, faces, k, bc)
        nb = len(bc)
        onb = rec_item < nb  # records on a boundary item
        cl_e, cl_vid, split_e, split_t, pid_final, shift_b = self._edge_vertices(
            bc, rec_item[onb], rec_t[onb], rec_pid[onb], len(pt_face), edge_splits, pt_xy)
        # corners are original vertices
        pid_final[corner_pid] = sc.corner_verts[bc]
        rest = np.flatnonzero(pid_final < 0)
        # points of one face closer than eps are one point: the split works at eps resolution
        # (T-junctions and crossings within eps are snapped), and two ends of segments that meet
        # at a node, left a fraction of eps apart, would leave a sliver edge that breaks the
        # planar embedding (a piece of a re-split n-gon then keeps no boundary at all)
        # (points beyond their face's clip box are outside it and stay apart: they join nothing)
        lo, hi = self.clip_boxes(faces)
        pf, pxy = pt_face[rest], pt_xy[rest]
        near = np.flatnonzero(G.row_all((pxy >= lo[pf]) & (pxy <= hi[pf])))
        lab = np.arange(len(rest))
        lab[near] = near[_merge_close(pf[near], pxy[near], Tolerances(eps).merge_points)]
        del pf, pxy, near
        _, first, inv = np.unique(lab, return_index=True, return_inverse=True)
        n0 = len(sc.vertices)
        pid_final[rest] = n0 + len(split_t) + inv.ravel()
        verts = Vertices(n0, split_e, split_t, pt_face[rest[first]], pt_xy[rest[first]])
        cr = ~onb
        on_constraints = (it_face[rec_item[cr]], rec_item[cr], rec_t[cr], pid_final[rec_pid[cr]])
        # the vertices that merging (or the boundary) moved some point of: only sub-edges with
        # such an end can cross another one without meeting it
        moved_v = np.zeros(verts.n, bool)
        shift = U.norm(pt_xy[rest] - pt_xy[rest[first]][inv.ravel()])
        moved_v[pid_final[rest[shift > 1e-6 * eps]]] = True
        moved_v[pid_final[shift_b > 1e-6 * eps]] = True  # points put on a face's boundary
        del shift, shift_b
        # memory: what is no longer needed goes before the sub-edges are made (the forest's peak)
        del pt_face, pt_xy, lab, inv, rest, rec_item, rec_t, rec_pid, onb, cr
        su, sv, sface, sitem = self._constraint_edges(verts, *on_constraints)
        # ---- sub-edges of face boundaries (with every split of their scene edge)
        e_b = sc.corner_edge[bc]
        cl_first = np.searchsorted(cl_e, e_b, side="left")
        cl_last = np.searchsorted(cl_e, e_b, side="right")
        cnt = cl_last - cl_first - 1
        rr = np.repeat(np.arange(len(bc)), cnt)
        j = cl_first[rr] + G.ragged_arange(cnt)
        bu, bv = cl_vid[j], cl_vid[j + 1]
        bface = sc.corner_face[bc][rr]
        # merging moved points: split the constraint sub-edges at the vertices now within eps
        sface, su, sv, sitem, bent = split_at_near_vertices(
            verts, sc, self.c2d, eps, sface, su, sv, sitem, (np.r_[bface, bface], np.r_[bu, bv]))
        # and where two still cross (a sub-edge bent to a vertex merged a few eps away)
        verts, sface, su, sv, sitem = split_at_crossings(verts, sc, self.c2d, eps, sface, su, sv, sitem,
                                                         bent | moved_v[su] | moved_v[sv])
        gface = np.concatenate([bface, sface])
        gu = np.concatenate([bu, su])
        gv = np.concatenate([bv, sv])
        gcon = np.r_[np.zeros(len(bu), bool), np.ones(len(su), bool)]
        # unique undirected edges per face (boundary copies win)
        lo_, hi_ = np.minimum(gu, gv), np.maximum(gu, gv)
        keyg = np.stack([gface, lo_, hi_], axis=1)
        order = np.lexsort((gcon, hi_, lo_, gface))
        keyg = keyg[order]
        firstg = np.r_[True, G.row_any(keyg[1:] != keyg[:-1])]
        sel = order[firstg]
        graph = Graph(gface[sel], lo_[sel], hi_[sel], gcon[sel])
        if sources:
            return graph, verts, (sface, su, sv, sitem - len(bc))
        return graph, verts

    def _records(self, seg_face, q0, q1, faces, k, bc):
        """The points of the arrangement (constraint ends, the faces' corners, crossings) and
        where they lie on the items (boundary items first, then constraints): (item face, point
        face, point xy, point id of each boundary item's start corner, record item, parameter
        along it, point id)."""
        sc, eps = self.scene, self.eps
        c2d = self.c2d
        nb, nc = len(bc), len(seg_face)
        it_face = np.concatenate([sc.corner_face[bc], seg_face])
        it_p0 = np.concatenate([c2d[bc], q0])
        it_p1 = np.concatenate([c2d[sc.corner_next[bc]], q1])
        is_b = np.r_[np.ones(nb, bool), np.zeros(nc, bool)]
        # ---- broad phase: a grid per face over its box grown by a margin (:meth:`clip_boxes`).
        # A constraint may run far past its face (a receiver seen at a grazing angle stretches
        # the shadows on it, and the split clips them): the grid sees its part in the box only,
        # the pair tests the whole item. Nothing beyond the margin joins a sub-edge.
        nitems = np.bincount(it_face, minlength=sc.n_faces)
        lo, hi = self.clip_boxes(faces)
        g0, g1, alive = U.clip_segments_2d(it_p0, it_p1, lo[it_face], hi[it_face])
        ext = G.row_max(hi - lo)
        ngrid = np.clip(np.ceil(np.sqrt(nitems / 2.0)), 1, 256)
        h = np.where(np.isfinite(ext), np.maximum(ext / ngrid, eps), 1.0)
        live = np.flatnonzero(alive)
        s, ix, iy = U.segment_cells_2d(
            g0[live], g1[live], lo[it_face[live]] - eps, h[it_face[live]], np.full(len(live), eps)
        )
        s = live[s]
        key = G.pack_keys(it_face[s], ix, iy, bounds=(sc.n_faces, 1 << 20, 1 << 20))
        del ix, iy, lo, hi, g0, g1, live
        # ---- points: constraint end points, face corners, crossings
        n_pts0 = 2 * nc
        pt_face = [seg_face, seg_face]
        pt_xy = [q0, q1]
        corner_pid = n_pts0 + np.arange(nb)  # point id of each boundary item's start corner
        pt_face.append(sc.corner_face[bc])
        pt_xy.append(c2d[bc])
        # boundary item end point ids: the next corner's point (same face)
        pos_in_face = G.ragged_arange(k)
        kk = np.repeat(k, k)
        nxt_local = np.where(pos_in_face + 1 == kk, -pos_in_face, 1)
        end_pid_b = corner_pid + nxt_local
        item_pid0 = np.concatenate([corner_pid, np.arange(nc)])
        item_pid1 = np.concatenate([end_pid_b, nc + np.arange(nc)])
        n_pts = n_pts0 + nb
        rec_item, rec_t, rec_pid = [], [], []

        # the items' boxes, grown by eps and a rounding margin: two items whose boxes do not
        # meet neither cross nor hold an end within eps of each other
        pad = eps * (1 + 1e-6) + 1e-13 * float(np.abs(it_p0).max(initial=0) + np.abs(it_p1).max(initial=0))
        box = [(np.minimum(it_p0[:, ax], it_p1[:, ax]) - pad, np.maximum(it_p0[:, ax], it_p1[:, ax]))
               for ax in (0, 1)]

        # the items' ends one axis at a time (views): the pair tests gather 1-D arrays (the same
        # float64 values as the row-wise products of 2-vectors)
        p0x, p0y, p1x, p1y = it_p0[:, 0], it_p0[:, 1], it_p1[:, 0], it_p1[:, 1]

        def pair_records(AB):
            # the pairs of a chunk of cells, each once (a pair met in several cells of one chunk)
            i, j = AB
            A, B = np.minimum(i, j), np.maximum(i, j)
            keep = ~(is_b[A] & is_b[B])
            A, B = A[keep], B[keep]
            for lo_, hi_ in box:
                keep = (lo_[A] <= hi_[B]) & (lo_[B] <= hi_[A])
                A, B = A[keep], B[keep]
            A, B = G.unique_pairs(A, B)
            ax, ay, bx, by = p0x[A], p0y[A], p0x[B], p0y[B]
            rax, ray = p1x[A] - ax, p1y[A] - ay
            rbx, rby = p1x[B] - bx, p1y[B] - by
            lA = np.sqrt(rax * rax + ray * ray)
            lB = np.sqrt(rbx * rbx + rby * rby)
            den = rax * rby - ray * rbx
            wx, wy = bx - ax, by - ay
            with np.errstate(divide="ignore", invalid="ignore"):
                t = (wx * rby - wy * rbx) / den
                u = (wx * ray - wy * rax) / den
            tolA = eps / np.maximum(lA, 1e-300)
            tolB = eps / np.maximum(lB, 1e-300)
            proper = (
                (np.abs(den) > 1e-12 * lA * lB)
                & (t > tolA) & (t < 1 - tolA) & (u > tolB) & (u < 1 - tolB)
            )
            ip = np.flatnonzero(proper)
            tp = t[ip]
            X = np.stack([ax[ip] + rax[ip] * tp, ay[ip] + ray[ip] * tp], axis=1)
            cross = (A[ip], B[ip], tp, u[ip], X)
            # end points within eps of the other segment (T-junctions, overlaps, touching ends)
            ends = []
            for (sx, sy, rx, ry, lS, items_S), (T_pid, tx, ty) in (
                ((ax, ay, rax, ray, lA, A), (item_pid0[B], bx, by)),
                ((ax, ay, rax, ray, lA, A), (item_pid1[B], p1x[B], p1y[B])),
                ((bx, by, rbx, rby, lB, B), (item_pid0[A], ax, ay)),
                ((bx, by, rbx, rby, lB, B), (item_pid1[A], p1x[A], p1y[A])),
            ):
                L2 = np.maximum(lS * lS, 1e-300)
                tt = ((tx - sx) * rx + (ty - sy) * ry) / L2
                ttc = np.clip(tt, 0, 1)
                ex, ey = sx + rx * ttc - tx, sy + ry * ttc - ty
                d = np.sqrt(ex * ex + ey * ey)
                tol = eps / np.maximum(lS, 1e-300)
                ok = (d <= eps) & (tt >= -tol) & (tt <= 1 + tol)
                ends.append((items_S[ok], ttc[ok], T_pid[ok]))
            return cross, ends

        # chunks of candidate pairs side by side (a pair met in cells of two chunks comes
        # twice); the crossings are numbered in the order of their pairs, each pair once, so
        # that the point ids depend neither on the grid nor on the chunks
        crossings = []
        for cross, ends in U.parallel_imap(
                pair_records, ((i, j) for i, j, _ in G.pairs_in_groups_keyed(key, s, max_pairs=1_000_000))):
            crossings.append(cross)
            for items, tt, pid in ends:
                rec_item.append(items)
                rec_t.append(tt)
                rec_pid.append(pid)
        del s, key
        if crossings:
            cA, cB, ct, cu, X = (np.concatenate(c) for c in zip(*crossings, strict=True))
            del crossings
            _, one = np.unique(cA * np.int64(nb + nc) + cB, return_index=True)
            cA, cB, ct, cu, X = cA[one], cB[one], ct[one], cu[one], X[one]
            xp = n_pts + np.arange(len(cA))
            n_pts += len(cA)
            pt_face.append(it_face[cA])
            pt_xy.append(X)
            rec_item += [cA, cB]
            rec_t += [ct, cu]
            rec_pid += [xp, xp]
        # own end points of constraints
        ci = nb + np.arange(nc)
        rec_item += [ci, ci]
        rec_t += [np.zeros(nc), np.ones(nc)]
        rec_pid += [np.arange(nc), nc + np.arange(nc)]
        pt_face = np.concatenate(pt_face)
        pt_xy = np.concatenate(pt_xy)
        # every point within eps of its face's boundary lies on it: crossings with constraints
        # that run along the boundary, and end points no boundary item met in the broad phase
        free = np.r_[np.arange(n_pts0), np.arange(n_pts0 + nb, n_pts)]
        bi, bt, bp = self._on_boundary(faces, k, free, pt_face[free], pt_xy[free], c2d[bc],
                                       c2d[sc.corner_next[bc]])
        rec_item = np.concatenate(rec_item + [bi])
        rec_t = np.concatenate(rec_t + [bt])
        rec_pid = np.concatenate(rec_pid + [bp])
        return it_face, pt_face, pt_xy, corner_pid, rec_item, rec_t, rec_pid

    def _edge_vertices(self, bc, r_item, r_t, r_pid, n_pts, edge_splits, pt_xy):
        """Boundary splits, global per scene edge and shared by every face using that edge, from
        the records on boundary items: the clusters of each edge (edge, output vertex id, sorted
        along the edges), the split vertices (edge, t), the output id of every point on a
        boundary (-1 for the others; ``pt_xy``: the points, in their faces' frames) and how far
        each point is from it (0 for the others)."""
        sc, eps = self.scene, self.eps
        bcorner = bc[r_item]
        eid = sc.corner_edge[bcorner]
        fwd = sc.corner_edge_forward[bcorner]
        te = np.where(fwd, r_t, 1 - r_t)
        used_e = np.unique(sc.corner_edge[bc])
        fix_e, fix_t = edge_splits if edge_splits is not None else (used_e[:0], np.zeros(0))
        all_e = np.concatenate([eid, used_e, used_e, fix_e])
        all_t = np.concatenate([te, np.zeros(len(used_e)), np.ones(len(used_e)), fix_t])
        Vv = sc.vertices
        elen = U.norm(Vv[sc.edges[:, 1]] - Vv[sc.edges[:, 0]])
        # a split within eps of an end of its edge is that end (the nearer one); the two ends of
        # an edge never merge, however short it is (an edge shorter than eps stays an edge)
        d0 = all_t * elen[all_e]
        d1 = (1.0 - all_t) * elen[all_e]
        all_t = np.where((d0 <= eps) & (d0 <= d1), 0.0, np.where(d1 <= eps, 1.0, all_t))
        o = G.lexsort2(all_t, all_e)
        all_e, all_t = all_e[o], all_t[o]
        brk = np.r_[True, (all_e[1:] != all_e[:-1]) | ((all_t[1:] - all_t[:-1]) * elen[all_e[1:]] > eps)
                    | ((all_t[1:] == 1.0) & (all_t[:-1] != 1.0))]
        if len(fix_t):
            # a split that must stay is never merged into another one (points within eps of
            # both, chained, would merge them): faces built before hold both, and their
            # boundaries must still match. It starts a cluster of its own when the chain it lies
            # in already holds one (the chain's later points join it)
            fixed = o >= len(o) - len(fix_t)
            before = np.cumsum(fixed) - fixed  # splits that must stay before each entry
            g = np.cumsum(brk) - 1
            brk |= fixed & (before > before[np.flatnonzero(brk)][g])
        cl = np.cumsum(brk) - 1
        inv_o = np.empty_like(o)
        inv_o[o] = np.arange(len(o))
        # cluster parameter: 0 or 1 when the cluster holds an end point, else its first value
        ncl = int(cl[-1]) + 1
        cl_e = all_e[brk]
        cl_t = all_t[brk].copy()
        has1 = np.zeros(ncl, bool)
        has1[cl[all_t == 1.0]] = True
        has0 = np.zeros(ncl, bool)
        has0[cl[all_t == 0.0]] = True
        if len(fix_t):  # a cluster holding a split that must stay takes its value
            fx = np.flatnonzero(o >= len(o) - len(fix_t))[::-1]
            fixv = np.full(ncl, np.nan)
            fixv[cl[fx]] = all_t[fx]  # last write = the first in order
            cl_t = np.where(np.isnan(fixv), cl_t, fixv)
        cl_t[has1] = 1.0
        cl_t[has0] = 0.0
        is_split = ~(has0 | has1)
        split_ids = np.cumsum(is_split) - 1
        n0 = len(Vv)
        cl_vid = np.where(
            has0, sc.edges[cl_e, 0], np.where(has1, sc.edges[cl_e, 1], n0 + split_ids)
        )
        # point final ids: a point on several boundary edges takes the nearest of their vertices
        # (the smallest id among equally near ones): a point at a corner that is also within eps
        # of the next edge, near that edge's other end (an edge shorter than 1.5 eps between
        # them), is that corner, not the other end
        pid_final = np.full(n_pts, -1, dtype=np.int64)
        rc = cl[inv_o[: len(eid)]]
        cand = cl_vid[rc]
        t_item = np.where(fwd, cl_t[rc], 1.0 - cl_t[rc])
        a2, b2 = G.take_rows(self.c2d, bcorner), G.take_rows(self.c2d, sc.corner_next[bcorner])
        dist = U.norm(a2 + (b2 - a2) * t_item[:, None] - G.take_rows(pt_xy, r_pid))
        o2 = np.lexsort((cand, dist, r_pid))
        first = o2[G.group_starts(r_pid[o2])]
        pid_final[r_pid[first]] = cand[first]
        shift = np.zeros(n_pts)
        shift[r_pid[first]] = dist[first]
        return cl_e, cl_vid, cl_e[is_split], cl_t[is_split], pid_final, shift

    def _constraint_edges(self, verts: Vertices, c_face, c_item, c_t, c_pid):
        """Sub-edges (u, v, face, item) of the constraints, from the records on them (face, item,
        parameter, output point id): consecutive points along each item, inside the face and not
        along its boundary."""
        sc = self.scene
        o2 = G.lexsort2(c_t, c_item)
        ci_, cp_, cf_ = c_item[o2], c_pid[o2], c_face[o2]
        same = ci_[1:] == ci_[:-1]
        su, sv = cp_[:-1][same], cp_[1:][same]
        sface = cf_[:-1][same]
        sitem = ci_[:-1][same]
        # each point once, in its record's face (a sub-edge's two ends are records of its item,
        # so of one face)
        X = pt_xy_of(verts, sc, cf_, cp_, self.c2d)
        xa, xb = X[:-1][same], X[1:][same]
        del o2, ci_, cp_, cf_, same, X
        good = su != sv
        inside = _point_in_polygon(sc, sface, 0.5 * (xa + xb), self.c2d)
        # keep pieces inside the face, except those running along its boundary (already there):
        # only pieces between two boundary vertices can (an interior point lies farther than
        # eps from its face's boundary, else it would have been put on it)
        nb = verts.n_orig + len(verts.split_t)
        ib = np.flatnonzero(good & inside & (su < nb) & (sv < nb))
        along = np.zeros(len(su), bool)
        along[ib] = _along_boundary(sc, sface[ib], xa[ib], xb[ib], self.c2d, self.eps)
        good &= inside & ~along
        return su[good], sv[good], sface[good], sitem[good]

    def _on_boundary(self, faces, k, pid, face, xy, a, b):
        """(boundary item, parameter, point id) for the points within eps of a boundary item of
        their face; boundary items are the corners of ``faces`` in order (k corners each)."""
        fpos = np.searchsorted(faces, face)
        start = np.cumsum(k) - k
        # per item, once: its start and direction, one axis at a time (1-D gathers), and its
        # squared length (the same float64 values as row-wise dot products of 2-vectors)
        ax, ay = a[:, 0], a[:, 1]
        abx, aby = b[:, 0] - ax, b[:, 1] - ay
        items = (ax, ay, abx, aby, np.maximum(abx * abx + aby * aby, 1e-300))
        out = U.parallel_map(lambda sl: self._on_boundary_chunk(k, start, pid[sl], fpos[sl], xy[sl], items),
                             G.weight_chunks(k[fpos]))
        if not out:
            return np.zeros(0, np.int64), np.zeros(0), np.zeros(0, np.int64)
        return tuple(np.concatenate(c) for c in zip(*out, strict=True))

    def _on_boundary_chunk(self, k, start, pid, fpos, xy, items):
        ax, ay, abx, aby, L2 = items
        kk = k[fpos]
        rep = np.repeat(np.arange(len(pid)), kk)
        item = start[fpos].repeat(kk) + G.ragged_arange(kk)
        px, py = xy[:, 0][rep], xy[:, 1][rep]
        ix, iy, jx, jy = ax[item], ay[item], abx[item], aby[item]
        t = np.clip(((px - ix) * jx + (py - iy) * jy) / L2[item], 0, 1)
        ex, ey = ix + jx * t - px, iy + jy * t - py
        ok = np.sqrt(ex * ex + ey * ey) <= self.eps
        return item[ok], t[ok], pid[rep[ok]]

    # -------------------------------------------------------------- cycles
    def cycles(self, graph: Graph, verts: Vertices, max_edges: int = 400_000) -> Cycles:
        """Remove dangling edges, then trace the face cycles of the graph. Faces are independent:
        they are traced in chunks of about ``max_edges`` edges, to bound memory, and the cycles
        come out in the order one pass over all of them gives (by leading half-edge)."""
        o = np.argsort(graph.face, kind="stable")
        counts = np.bincount(graph.face, minlength=self.scene.n_faces)
        counts = counts[counts > 0]
        starts = G.offsets_from_sizes(counts)
        parts = U.parallel_map(
            lambda sl: self._cycles_chunk(graph, verts, o[starts[sl.start]:starts[sl.stop]]),
            U.thread_chunks(counts, max_edges, 50_000))
        if not parts:
            return self._cycles_chunk(graph, verts, o)[0]
        # cycles in the order of their leaders (by edge index: every cycle holds a half-edge
        # u -> v with u < v), as a single pass over the edges in their order lists them
        lead = np.concatenate([p[1] for p in parts])
        if len(parts) == 1 and np.all(lead[1:] > lead[:-1]):
            return parts[0][0]
        n_he = np.array([len(p[0].he_u) for p in parts])
        cs = np.concatenate([p[0].cyc_start + off for p, off in zip(parts, np.r_[0, np.cumsum(n_he)[:-1]],
                                                                      strict=True)])
        cyc_len = np.diff(np.r_[cs, n_he.sum()])
        order = np.argsort(lead, kind="stable")
        L = cyc_len[order]
        he = cs[order].repeat(L) + G.ragged_arange(L)
        cat = [np.concatenate([getattr(p[0], k) for p in parts]) for k in
               ("he_face", "he_u", "he_v", "he_edge", "cyc_face", "cyc_area")]
        start = G.offsets_from_sizes(L)[:-1]
        return Cycles(cat[0][he], cat[1][he], cat[2][he], cat[3][he],
                      np.repeat(np.arange(len(L)), L), cat[4][order], cat[5][order], start)

    def _cycles_chunk(self, graph: Graph, verts: Vertices, sel: np.ndarray):
        """Cycles of the graph's edges ``sel`` (whole faces, in index order within each face),
        and the sort key of each cycle's leading half-edge: (direction, edge index)."""
        sc = self.scene
        f, u, v, con = graph.face[sel], graph.u[sel], graph.v[sel], graph.constraint[sel]
        eidx = sel
        NV = np.int64(verts.n + 1)
        # (face, vertex) ids once; each round peels the edges with an end of degree < 2
        _, inv = np.unique(np.concatenate([f * NV + u, f * NV + v]), return_inverse=True)
        iu, iv = inv.ravel()[: len(f)], inv.ravel()[len(f):]
        n_ids = int(inv.max()) + 1 if inv.size else 0
        alive = np.ones(len(f), bool)
        for _ in range(Tolerances.prune_rounds + 1):
            deg = np.bincount(iu[alive], minlength=n_ids) + np.bincount(iv[alive], minlength=n_ids)
            dead = alive & ((deg[iu] < 2) | (deg[iv] < 2))
            if not dead.any():
                break
            if _ == Tolerances.prune_rounds:
                raise RuntimeError("pruning dangling split edges did not converge; please report this scene")
            alive &= ~dead
        if not alive.all():
            f, u, v, con, eidx = f[alive], u[alive], v[alive], con[alive], eidx[alive]
        m = len(f)
        hf = np.concatenate([f, f])
        hu = np.concatenate([u, v])
        hv = np.concatenate([v, u])
        he = np.concatenate([eidx, eidx])
        xy_u = pt_xy_of(verts, sc, hf, hu, self.c2d)
        xy_v = np.concatenate([xy_u[m:], xy_u[:m]])  # the head of a half-edge is its twin's tail
        dvec = xy_v - xy_u
        ang = np.arctan2(dvec[:, 1], dvec[:, 0])
        korig = hf * NV + hu
        o = G.lexsort2(ang, korig)
        # position of each half-edge in the angular order around its origin
        ko = korig[o]
        start = np.r_[True, ko[1:] != ko[:-1]]
        gs = np.maximum.accumulate(np.where(start, np.arange(len(o)), 0))
        gsize = np.diff(np.r_[np.flatnonzero(start), len(o)])
        gsz = np.repeat(gsize, gsize)
        pos = np.arange(len(o)) - gs
        prev_in_ccw = o[gs + (pos - 1) % gsz]
        rank = np.empty(len(o), dtype=np.int64)
        rank[o] = np.arange(len(o))
        twin = np.r_[np.arange(m, 2 * m), np.arange(m)]
        # next(h) = the half-edge leaving h's head just before twin(h) in counter-clockwise order
        nxt = prev_in_ccw[rank[twin]]
        # cycle labels by pointer jumping (min index in the orbit). After round s, lab(h) is the
        # min over the 2^s half-edges from h on; a round that changes nothing means lab(h) <=
        # lab(h + 2^s) for every h, so lab is constant along each cycle: it is the cycle's min
        # (cycles are short: a few rounds, not log2 of all half-edges)
        lab = np.arange(2 * m)
        jump = nxt.copy()
        steps = 0
        while (1 << steps) < 2 * m + 2:
            new = np.minimum(lab, lab[jump])
            if np.array_equal(new, lab):
                break
            lab = new
            jump = jump[jump]
            steps += 1
        # rank along each cycle: steps from its leader, by list ranking over predecessors
        is_leader = lab == np.arange(2 * m)
        pr = np.empty(2 * m, dtype=np.int64)
        pr[nxt] = np.arange(2 * m)
        pr[is_leader] = np.flatnonzero(is_leader)
        d = np.where(is_leader, 0, 1).astype(np.int64)
        while not np.array_equal(pr, pr[pr]):
            d = d + d[pr]
            pr = pr[pr]
        # (cycle, step) pairs are unique: one quicksort of their packed keys is np.lexsort((d, lab))
        order = np.argsort(lab * np.int64(2 * m) + d)
        hf, hu, hv, he, lab = hf[order], hu[order], hv[order], he[order], lab[order]
        xy_u, xy_v = G.take_rows(xy_u, order), G.take_rows(xy_v, order)
        cstart = np.flatnonzero(np.r_[True, lab[1:] != lab[:-1]])
        cyc_id = np.cumsum(np.r_[True, lab[1:] != lab[:-1]]) - 1
        cr = U.cross2(xy_u, xy_v)
        area = 0.5 * np.bincount(cyc_id, weights=cr)
        lead = lab[cstart]
        lead_key = np.where(lead < m, 0, len(graph.face)) + he[cstart]
        return Cycles(hf, hu, hv, he, cyc_id, hf[cstart], area, cstart), lead_key


def pt_xy_of(verts: Vertices, sc: Scene, face: np.ndarray, vid: np.ndarray, c2d) -> np.ndarray:
    """2-D coordinates of output vertices in the frames of the given faces."""
    out = np.empty((len(vid), 2))
    n0 = verts.n_orig
    ns = len(verts.split_t)
    inn = vid >= n0 + ns
    ii = np.flatnonzero(inn)
    out[ii] = G.take_rows(verts.inner_xy, vid[ii] - n0 - ns)
    pn = np.flatnonzero(~inn)
    if pn.size:  # original vertices and splits of scene edges: their 3-D points in the face's frame
        v = vid[pn]
        P3 = np.empty((len(pn), 3))
        orig = v < n0
        P3[orig] = G.take_rows(sc.vertices, v[orig])
        si = v[~orig] - n0
        e = verts.split_edge[si]
        t = verts.split_t[si]
        P3[~orig] = (G.take_rows(sc.vertices, sc.edges[e, 0]) * (1 - t)[:, None]
                     + G.take_rows(sc.vertices, sc.edges[e, 1]) * t[:, None])
        out[pn] = sc.face_xy(face[pn], P3)[0]
    return out


def points_near_segments(face, xy, sf, q0, q1, tol,
                         clip: bool = True) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Pairs (point, segment, parameter along the segment) of the points (face, xy) and the
    segments (sf, q0, q1) of their face that lie within ``tol`` of each other (a grid per face,
    of about one segment per cell, as the broad phase), sorted by point then segment.
    ``clip=False``: the segments lie inside their face's points' box (their ends are points)."""
    z = np.zeros(0, dtype=np.int64)
    if not len(sf) or not len(face):
        return z, z, np.zeros(0)
    nf = int(max(face.max(), sf.max())) + 1
    # the grid of a face covers its points (grown by 2 tol), and sees the part of each segment
    # in that box only (a shadow may run far past its face): the part within tol of a point
    lo, hi = G.group_box(face, xy, nf)
    lo -= 2 * tol
    hi += 2 * tol
    g0, g1, fl, live = q0, q1, sf, None
    if clip:
        g0, g1, alive = U.clip_segments_2d(q0, q1, lo[sf], hi[sf])
        live = np.flatnonzero(alive)
        g0, g1, fl = g0[live], g1[live], sf[live]
    n_seg = np.bincount(fl, minlength=nf)
    ext = np.where(n_seg > 0, G.row_max(hi - lo), 1.0)
    h = np.maximum(ext / np.maximum(np.ceil(np.sqrt(n_seg)), 1), 4 * tol)
    lo -= tol  # the grid's origin: cells of the clipped parts grown by tol count from 0
    s, ix, iy = U.segment_cells_2d(g0, g1, lo[fl], h[fl], np.full(len(fl), tol))
    if live is not None:
        s = live[s]
    bounds = (nf, int(U.GRID_M), int(U.GRID_M))
    ks = G.pack_keys(sf[s], ix, iy, bounds=bounds)
    o = G.argsort_stable(ks)
    ks, s = ks[o], s[o]
    c = np.floor((xy - lo[face]) / h[face, None]).astype(np.int64)
    kp = G.pack_keys(face, c[:, 0], c[:, 1], bounds=bounds)
    first = np.searchsorted(ks, kp, side="left")
    cnt = np.searchsorted(ks, kp, side="right") - first
    # a point outside a segment's box grown by tol, on one axis, is farther than tol from it:
    # those pairs go before the distances (the margin keeps rounding out of the test)
    pad = tol * (1 + 1e-6) + 1e-13 * max(np.abs(xy).max(), np.abs(q0).max(), np.abs(q1).max())
    qlo, qhi = np.minimum(q0, q1), np.maximum(q0, q1)
    out_p, out_s, out_t = [z], [z], [np.zeros(0)]
    for sl in G.weight_chunks(cnt):
        k = cnt[sl]
        p = np.repeat(np.arange(sl.start, sl.stop), k)
        j = s[first[sl].repeat(k) + G.ragged_arange(k)]
        for ax in (0, 1):
            x = xy[p, ax]
            ok = (x >= qlo[j, ax] - pad) & (x <= qhi[j, ax] + pad)
            p, j = p[ok], j[ok]
        d, t = G.point_segment_distance(xy[p], q0[j], q1[j])
        ok = d <= tol
        out_p.append(p[ok])
        out_s.append(j[ok])
        out_t.append(t[ok])
    return np.concatenate(out_p), np.concatenate(out_s), np.concatenate(out_t)


def _split_chains(face, u, v, item, js, t, w):
    """Sub-edges (face, u, v, item) with sub-edge ``js[k]`` split at vertex ``w[k]``, parameter
    ``t[k]`` along it: each split sub-edge becomes the chain u, its vertices in order along it,
    v (the split ones last). Returns (face, u, v, item, whether each came from a split)."""
    sp = np.unique(js)
    rj = np.r_[sp, sp, js]
    rw = np.r_[u[sp], v[sp], w]
    o = np.lexsort((np.r_[np.zeros(len(sp)), np.ones(len(sp)), t], rj))
    rj, rw = rj[o], rw[o]
    nxt = np.flatnonzero(rj[1:] == rj[:-1])
    g, a_, b_ = rj[nxt], rw[nxt], rw[nxt + 1]
    rest = np.ones(len(u), bool)
    rest[sp] = False
    ok = a_ != b_
    face = np.concatenate([face[rest], face[g][ok]])
    item = np.concatenate([item[rest], item[g][ok]])
    u, v = np.concatenate([u[rest], a_[ok]]), np.concatenate([v[rest], b_[ok]])
    return face, u, v, item, np.r_[np.zeros(int(rest.sum()), bool), np.ones(int(ok.sum()), bool)]


def split_at_near_vertices(verts: Vertices, sc: Scene, c2d, eps: float, face, u, v, item, others,
                           rounds: int = 8):
    """Constraint sub-edges (face, u, v, item) split at every vertex of their face that lies
    within eps of them, farther than eps from their ends along them. Merging points within eps
    moves them, so a vertex can end up within eps of a sub-edge it is not on, or a fraction of
    eps beyond it (where a shadow line of one step meets near-vertical lines of other steps,
    the sub-edge to it crossed the line it should have ended on): unsplit, the faces' cycles
    cross each other and a shadow outline falls out of every piece. ``others``: (face, vertex
    id) of the faces' other vertices (boundary sub-edges' ends). Repeats, on the sub-edges a
    split made, while splits find more, up to ``rounds``. Also returns which sub-edges a split
    made (they no longer lie on their item)."""
    pf = np.concatenate([face, face, others[0]])
    pv = np.concatenate([u, v, others[1]])
    nv = np.int64(verts.n + 1)
    pk = np.unique(pf * nv + pv)
    pf, pv = pk // nv, pk % nv  # every vertex of the faces, once (splits add none)
    pxy = pt_xy_of(verts, sc, pf, pv, c2d)
    fresh = np.ones(len(u), bool)  # the sub-edges not checked yet: all, then those a split made
    bent = np.zeros(len(u), bool)
    for _ in range(rounds):
        js_all = np.flatnonzero(fresh)
        if not js_all.size:
            break
        on = np.zeros(sc.n_faces, bool)
        on[face[js_all]] = True
        pts = np.flatnonzero(on[pf])
        xa = pt_xy_of(verts, sc, face[js_all], u[js_all], c2d)
        xb = pt_xy_of(verts, sc, face[js_all], v[js_all], c2d)
        ip, jj, t = points_near_segments(pf[pts], pxy[pts], face[js_all], xa, xb, eps, clip=False)
        js, w = js_all[jj], pv[pts[ip]]
        # the split point farther than eps from both ends along the sub-edge (no sliver edges)
        L = U.norm(xb[jj] - xa[jj])
        keep = (w != u[js]) & (w != v[js]) & (t * L > eps) & ((1 - t) * L > eps)
        js, t, w = js[keep], t[keep], w[keep]
        if not js.size:
            break
        rest = np.ones(len(u), bool)
        rest[js] = False
        face, u, v, item, fresh = _split_chains(face, u, v, item, js, t, w)
        bent = np.r_[bent[rest], np.ones(int(fresh.sum()), bool)]
    return face, u, v, item, bent


def sub_edge_crossings(face, A0, A1, ends, cand, tol: float):
    """Pairs (i, j, t along i, u along j), i < j, one of them in ``cand``, of 2-D sub-edges
    (face, A0, A1) of one face, with no end vertex in common (``ends``: their (u, v) ids), that
    cross properly: each one's ends lie farther than ``tol`` from the other's line, on both
    sides (broad phase: a grid per face over its candidates' box, which sees the other
    sub-edges' parts in that box)."""
    z = np.zeros(0, dtype=np.int64)
    if not len(cand):
        return z, z, np.zeros(0), np.zeros(0)
    nf = int(face.max()) + 1
    fc = face[cand]
    lo, hi = G.group_box(np.r_[fc, fc], np.r_[A0[cand], A1[cand]], nf)
    # the other sub-edges of the candidates' faces, clipped to their box (tol-grown)
    on = np.zeros(nf, bool)
    on[fc] = True
    oth = np.flatnonzero(on[face])
    g0, g1, alive = U.clip_segments_2d(A0[oth], A1[oth], lo[face[oth]] - tol, hi[face[oth]] + tol)
    oth, g0, g1 = oth[alive], g0[alive], g1[alive]
    n_c = np.bincount(fc, minlength=nf)
    h = np.maximum(G.row_max(hi - lo) / np.maximum(np.ceil(np.sqrt(n_c)), 1), 4 * tol)
    org = lo - tol
    fo = face[oth]
    s, ix, iy = U.segment_cells_2d(g0, g1, org[fo], h[fo], np.full(len(oth), tol))
    bounds = (nf, int(U.GRID_M), int(U.GRID_M))
    ks = G.pack_keys(fo[s], ix, iy, bounds=bounds)
    o = np.argsort(ks, kind="stable")
    ks, s = ks[o], oth[s[o]]
    del o, ix, iy, g0, g1, fo
    cell, start = np.unique(ks, return_index=True)
    size = np.diff(np.r_[start, len(ks)])
    c, cx, cy = U.segment_cells_2d(A0[cand], A1[cand], org[fc], h[fc], np.full(len(cand), tol))
    kc = G.pack_keys(fc[c], cx, cy, bounds=bounds)
    at = np.minimum(np.searchsorted(cell, kc), len(cell) - 1)
    hit = cell[at] == kc
    c, at = c[hit], at[hit]
    first, cnt = start[at], size[at]
    # the pair tests gather 1-D arrays: ends' ids, boxes, coordinates
    u, v = ends
    xlo, xhi = np.minimum(A0[:, 0], A1[:, 0]), np.maximum(A0[:, 0], A1[:, 0])
    ylo, yhi = np.minimum(A0[:, 1], A1[:, 1]), np.maximum(A0[:, 1], A1[:, 1])
    p0x, p0y, p1x, p1y = A0[:, 0], A0[:, 1], A1[:, 0], A1[:, 1]
    out = [(z, z, np.zeros(0), np.zeros(0))]
    for sl in G.weight_chunks(cnt, 1_000_000):
        k = cnt[sl]
        i = cand[np.repeat(c[sl], k)]
        j = s[first[sl].repeat(k) + G.ragged_arange(k)]
        keep = (xlo[i] <= xhi[j]) & (xlo[j] <= xhi[i])
        i, j = i[keep], j[keep]
        keep = (ylo[i] <= yhi[j]) & (ylo[j] <= yhi[i])
        i, j = i[keep], j[keep]
        ui, vi, uj, vj = u[i], v[i], u[j], v[j]
        keep = (ui != uj) & (ui != vj) & (vi != uj) & (vi != vj)
        i, j = i[keep], j[keep]
        ax, ay, bx, by = p0x[i], p0y[i], p0x[j], p0y[j]
        dax, day, dbx, dby = p1x[i] - ax, p1y[i] - ay, p1x[j] - bx, p1y[j] - by
        ta, tb = tol * np.sqrt(dax * dax + day * day), tol * np.sqrt(dbx * dbx + dby * dby)
        o1 = dax * (by - ay) - day * (bx - ax)
        o2 = dax * (by + dby - ay) - day * (bx + dbx - ax)
        o3 = dbx * (ay - by) - dby * (ax - bx)
        o4 = dbx * (ay + day - by) - dby * (ax + dax - bx)
        ok = np.flatnonzero((np.minimum(o1, o2) < -ta) & (np.maximum(o1, o2) > ta)
                            & (np.minimum(o3, o4) < -tb) & (np.maximum(o3, o4) > tb))
        i, j, o1, o2, o3, o4 = i[ok], j[ok], o1[ok], o2[ok], o3[ok], o4[ok]
        out.append((i, j, o3 / (o3 - o4), o1 / (o1 - o2)))
    i, j, t, w = (np.concatenate(x) for x in zip(*out, strict=True))
    # each pair once, i < j (a pair meets in several cells, and twice when both are candidates)
    sw = i > j
    i, j, t, w = np.where(sw, j, i), np.where(sw, i, j), np.where(sw, w, t), np.where(sw, t, w)
    _, one = np.unique(i * np.int64(len(face)) + j, return_index=True)
    return i[one], j[one], t[one], w[one]


def split_at_crossings(verts: Vertices, sc: Scene, c2d, eps: float, face, u, v, item, moved):
    """Constraint sub-edges (face, u, v, item) split where two of them cross, one of them
    ``moved`` (an end moved by merging, or bent at a near vertex): a sub-edge bent to a merged
    vertex can pass across another one (where near-parallel lines of several steps cross one
    line, merging chains their crossings into one vertex a few eps along it), and the faces'
    cycles then leave a shadow outline in no piece. Each crossing becomes a vertex of both (an
    end within 1e-3 eps of it takes its place; crossings that close are one). Returns
    (vertices with the new interior points, face, u, v, item)."""
    cand = np.flatnonzero(moved)
    if not cand.size:
        return verts, face, u, v, item
    A0 = pt_xy_of(verts, sc, face, u, c2d)
    A1 = pt_xy_of(verts, sc, face, v, c2d)
    i, j, ti, tj = sub_edge_crossings(face, A0, A1, (u, v), cand, 1e-6 * eps)
    if not i.size:
        return verts, face, u, v, item
    X = A0[i] + (A1[i] - A0[i]) * ti[:, None]
    # an end within 1e-3 eps of the crossing is the crossing (no sliver edge)
    ends = np.stack([u[i], v[i], u[j], v[j]], axis=1)
    d = np.stack([U.norm(X - A0[i]), U.norm(X - A1[i]), U.norm(X - A0[j]), U.norm(X - A1[j])], axis=1)
    near = np.argmin(d, axis=1)
    snap = d[np.arange(len(i)), near] <= 1e-3 * eps
    # crossings within 1e-3 eps of each other are one vertex (three sub-edges through one
    # point cross pairwise at three copies of it: a flat triangle folds the cycles)
    new = np.flatnonzero(~snap)
    lab = _merge_close(face[i][new], X[new], 1e-3 * eps)
    _, first, inv = np.unique(lab, return_index=True, return_inverse=True)
    w = ends[np.arange(len(i)), near]
    w[new] = verts.n + inv.ravel()
    verts = Vertices(verts.n_orig, verts.split_edge, verts.split_t,
                     np.r_[verts.inner_face, face[i][new[first]]], np.r_[verts.inner_xy, X[new[first]]])
    js, t, ww = np.r_[i, j], np.r_[ti, tj], np.r_[w, w]
    keep = (ww != u[js]) & (ww != v[js])
    face, u, v, item, _ = _split_chains(face, u, v, item, js[keep], t[keep], ww[keep])
    return verts, face, u, v, item
