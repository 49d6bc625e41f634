"""Scene: validated polygons in Blender's layout, with cached derived data (edges, frames, triangles)."""

from __future__ import annotations

from functools import cached_property

import numpy as np

from . import _util as U
from . import grouping as G


class Scene:
    """Polygons in Blender's mesh layout: vertices (n,3), face offsets (f+1,), corner vertices (c,).

    Face ``i`` is ``corner_verts[face_offsets[i]:face_offsets[i+1]]``. Faces may be concave
    n-gons; vertices may be shared or not (polygon soups). Coordinates are kept as float64.
    """

    def __init__(self, vertices, face_offsets, corner_verts):
        V = np.asarray(vertices)
        if V.ndim != 2 or V.shape[1] != 3:
            raise ValueError(f"vertices must have shape (n, 3), got {V.shape}")
        if not np.issubdtype(V.dtype, np.number):
            raise ValueError("vertices must be numeric")
        V = V.astype(np.float64)
        bad = ~np.isfinite(V).all(axis=1)
        if bad.any():
            i = int(np.flatnonzero(bad)[0])
            raise ValueError(f"vertex {i} has a NaN or infinite coordinate: {V[i].tolist()}")
        off = np.asarray(face_offsets)
        cv = np.asarray(corner_verts)
        if off.ndim != 1 or cv.ndim != 1:
            raise ValueError("face_offsets and corner_verts must be 1-D integer arrays")
        if off.size < 2 or cv.size == 0:
            raise ValueError("the scene is empty: it has no faces")
        if not (np.issubdtype(off.dtype, np.integer) and np.issubdtype(cv.dtype, np.integer)):
            raise ValueError("face_offsets and corner_verts must be integer arrays")
        off = off.astype(np.int64)
        cv = cv.astype(np.int64)
        if off[0] != 0 or off[-1] != cv.size:
            raise ValueError(
                f"face_offsets must start at 0 and end at len(corner_verts)={cv.size}, "
                f"got {int(off[0])} .. {int(off[-1])}"
            )
        sizes = np.diff(off)
        if (sizes < 3).any():
            i = int(np.flatnonzero(sizes < 3)[0])
            raise ValueError(f"face {i} has {int(sizes[i])} corners; a face needs at least 3")
        oob = (cv < 0) | (cv >= len(V))
        if oob.any():
            c = int(np.flatnonzero(oob)[0])
            f = int(np.searchsorted(off, c, side="right") - 1)
            raise ValueError(
                f"face {f}, corner {c}: vertex index {int(cv[c])} is out of range (0..{len(V) - 1})"
            )
        self.vertices = V
        self.face_offsets = off
        self.corner_verts = cv

    @classmethod
    def from_polygons(cls, vertices, polygons) -> Scene:
        """Build a scene from a vertex array and a list of vertex-index lists."""
        polys = [list(p) for p in polygons]
        if not polys:
            raise ValueError("the scene is empty: it has no faces")
        sizes = np.array([len(p) for p in polys], dtype=np.int64)
        off = G.offsets_from_sizes(sizes)
        cv = np.fromiter((i for p in polys for i in p), dtype=np.int64, count=int(off[-1]))
        return cls(vertices, off, cv)

    # ----------------------------------------------------------------- basic sizes
    @property
    def n_faces(self) -> int:
        return len(self.face_offsets) - 1

    @cached_property
    def face_sizes(self) -> np.ndarray:
        return np.diff(self.face_offsets)

    @cached_property
    def corner_face(self) -> np.ndarray:
        """Face index of every corner."""
        return np.repeat(np.arange(self.n_faces), self.face_sizes)

    @cached_property
    def corner_next(self) -> np.ndarray:
        """Index of the next corner around the same face."""
        c = np.arange(len(self.corner_verts)) + 1
        last = self.face_offsets[1:] - 1
        c[last] = self.face_offsets[:-1]
        return c

    @cached_property
    def corner_prev(self) -> np.ndarray:
        p = np.empty_like(self.corner_next)
        p[self.corner_next] = np.arange(len(p))
        return p

    @cached_property
    def bbox(self) -> np.ndarray:
        seen = np.zeros(len(self.vertices), bool)
        seen[self.corner_verts] = True
        used = self.vertices[seen]
        return np.stack([G.col_min(used), G.col_max(used)])

    @cached_property
    def diagonal(self) -> float:
        d = float(np.linalg.norm(self.bbox[1] - self.bbox[0]))
        return d if d > 0 else 1.0

    @cached_property
    def center(self) -> np.ndarray:
        return self.bbox.mean(0)

    # ----------------------------------------------------------------- faces
    @cached_property
    def face_normals_raw(self) -> np.ndarray:
        """Newell normals (length = 2 x area for planar faces)."""
        V = self.vertices - self.center
        a = V[self.corner_verts]
        b = V[self.corner_verts[self.corner_next]]
        cr = U.cross(a, b)
        return np.add.reduceat(cr, self.face_offsets[:-1], axis=0)

    @cached_property
    def face_area(self) -> np.ndarray:
        return 0.5 * U.norm(self.face_normals_raw)

    @cached_property
    def face_normals(self) -> np.ndarray:
        return U.normalize(self.face_normals_raw)

    @cached_property
    def face_centroid(self) -> np.ndarray:
        s = np.add.reduceat(self.vertices[self.corner_verts], self.face_offsets[:-1], axis=0)
        return s / self.face_sizes[:, None]

    @cached_property
    def face_frame(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Origin (first corner) and two orthonormal in-plane axes per face."""
        n = self.face_normals
        ax, ay = U.orthonormal_axes(n)
        o = self.vertices[self.corner_verts[self.face_offsets[:-1]]]
        return o, ax, ay

    def face_xy(self, faces: np.ndarray, *points: np.ndarray) -> list[np.ndarray]:
        """Points (each array (n,3), point i on face ``faces[i]``) in their faces' 2-D frames
        (:attr:`face_frame`), the frames gathered once for all the arrays."""
        o, ax, ay = self.face_frame
        of, xf, yf = G.take_rows(o, faces), G.take_rows(ax, faces), G.take_rows(ay, faces)
        out = []
        for P in points:
            d = P - of
            out.append(np.stack([U.rowdot(d, xf), U.rowdot(d, yf)], axis=1))
        return out

    @cached_property
    def face_diameter(self) -> np.ndarray:
        P = self.vertices[self.corner_verts]
        lo = np.minimum.reduceat(P, self.face_offsets[:-1], axis=0)
        hi = np.maximum.reduceat(P, self.face_offsets[:-1], axis=0)
        return U.norm(hi - lo)

    def corner_2d(self) -> np.ndarray:
        """2-D coordinates of every corner in its face's frame."""
        return self._corner_2d

    @cached_property
    def _corner_2d(self) -> np.ndarray:
        return self.face_xy(self.corner_face, self.vertices[self.corner_verts])[0]

    # ----------------------------------------------------------------- welding and edges
    @cached_property
    def weld(self) -> np.ndarray:
        """Welded vertex id per vertex: exact duplicates and points in the same fine cell merge."""
        g = self.diagonal * 1e-9
        q = np.round((self.vertices - self.bbox[0]) / g).astype(np.int64)
        return G.unique_rows(q)[1]

    @cached_property
    def edges(self) -> np.ndarray:
        """Unique undirected edges (e,2) by original vertex ids, sorted pair (min, max)."""
        return self._edge_data[0]

    @cached_property
    def corner_edge(self) -> np.ndarray:
        """Edge id of the boundary edge from each corner to the next corner."""
        return self._edge_data[1]

    @cached_property
    def edge_lengths(self) -> np.ndarray:
        """Length of each edge of :attr:`edges`."""
        E = self.edges
        return U.norm(G.take_rows(self.vertices, E[:, 1]) - G.take_rows(self.vertices, E[:, 0]))

    @cached_property
    def _edge_data(self):
        a = self.corner_verts
        b = self.corner_verts[self.corner_next]
        lo, hi = np.minimum(a, b), np.maximum(a, b)
        key = lo * (len(self.vertices) + 1) + hi
        uk, inv = np.unique(key, return_inverse=True)
        E = np.stack([uk // (len(self.vertices) + 1), uk % (len(self.vertices) + 1)], axis=1)
        return E, inv.ravel(), uk

    @cached_property
    def _corners_by_welded_edge(self) -> tuple[np.ndarray, np.ndarray]:
        cw = self.corner_welded_edge
        order = G.argsort_stable(cw)
        return cw[order], order

    @cached_property
    def _welded_edge_starts(self) -> np.ndarray:
        """Where each welded edge's corners start in :attr:`_corners_by_welded_edge` (one more
        entry at the end: the total)."""
        sw, _ = self._corners_by_welded_edge
        n_w = int(self.welded_edge.max()) + 1 if len(self.welded_edge) else 0
        return np.searchsorted(sw, np.arange(n_w + 1), side="left")

    def faces_on_welded_edges(self, we: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Every face using each of the welded edges ``we`` (-1: none): (index into we, face),
        grouped by that index."""
        _, order = self._corners_by_welded_edge
        start = self._welded_edge_starts
        we = np.asarray(we, dtype=np.int64)
        w = np.maximum(we, 0)
        lo = start[w]
        cnt = np.where(we >= 0, start[w + 1] - lo, 0)
        corners = order[np.repeat(lo, cnt) + G.ragged_arange(cnt)]
        return np.repeat(np.arange(len(we)), cnt), self.corner_face[corners]

    def edge_between(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """Edge id joining vertices a and b (row by row), -1 where no face has that edge."""
        nv = len(self.vertices) + 1
        uk = self._edge_data[2]
        q = np.minimum(a, b) * nv + np.maximum(a, b)
        j = np.clip(np.searchsorted(uk, q), 0, len(uk) - 1)
        return np.where(uk[j] == q, j, -1)

    @cached_property
    def corner_edge_forward(self) -> np.ndarray:
        """True where the corner's edge runs from edges[:,0] to edges[:,1]."""
        return self.corner_verts == self.edges[self.corner_edge, 0]

    @cached_property
    def welded_edge(self) -> np.ndarray:
        """Welded edge id per edge (-1 for edges that collapse when welded)."""
        w = self.weld
        a, b = w[self.edges[:, 0]], w[self.edges[:, 1]]
        lo, hi = np.minimum(a, b), np.maximum(a, b)
        key = lo * (int(w.max()) + 2) + hi
        _, inv = np.unique(key, return_inverse=True)
        inv = inv.ravel()
        inv[lo == hi] = -1
        return inv

    @cached_property
    def corner_welded_edge(self) -> np.ndarray:
        """Welded edge id of each corner's edge (-1 where it collapses when welded)."""
        return self.welded_edge[self.corner_edge]

    @cached_property
    def two_face_welded_edges(self) -> np.ndarray:
        """Per welded edge: exactly two corners (faces) lie on it."""
        cw = self.corner_welded_edge
        n_w = int(self.welded_edge.max()) + 1 if len(self.welded_edge) else 0
        return np.bincount(cw[cw >= 0], minlength=n_w) == 2

    @cached_property
    def welded_edge_rep(self) -> np.ndarray:
        """Per welded edge, its representative: the first scene edge welded to it."""
        we = self.welded_edge
        rep = np.full(int(we.max()) + 1 if we.size else 0, -1, dtype=np.int64)
        ids = np.flatnonzero(we >= 0)
        rep[we[ids][::-1]] = ids[::-1]
        return rep

    @cached_property
    def welded_edge_corners(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The corners on welded edges of faces that are not degenerate: their welded edge,
        their face, and +1 where the corner starts at its welded edge's representative's first
        vertex (welded), -1 where it starts at the other."""
        E = self.edges
        c = np.arange(len(self.corner_verts))
        cw = self.corner_welded_edge
        f = self.corner_face
        ok = (cw >= 0) & ~self.degenerate_face[f]
        c, cw, f = c[ok], cw[ok], f[ok]
        same = self.weld[self.corner_verts[c]] == self.weld[E[self.welded_edge_rep[cw], 0]]
        return cw, f, np.where(same, 1, -1)

    @cached_property
    def degenerate_face(self) -> np.ndarray:
        """Faces with (almost) no area: they receive no boundaries and block nothing."""
        return self.face_area <= (self.diagonal * 1e-12) ** 2 + 1e-300

    # ----------------------------------------------------------------- triangles
    @cached_property
    def face_convex(self) -> np.ndarray:
        """Per face: no corner turns the other way, nor back on itself (the tip of a slit of
        zero width); triangles always, only the corners of larger faces are looked at."""
        big = self.face_sizes > 3
        c = np.flatnonzero(big[self.corner_face])
        P = self.corner_2d()
        e1 = P[c] - P[self.corner_prev[c]]
        e2 = P[self.corner_next[c]] - P[c]
        cr = e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0]
        scale = U.norm(e1) * U.norm(e2)
        concave = (cr < -1e-12 * scale) | ((cr <= 1e-12 * scale) & (U.rowdot(e1, e2) < 0))
        return np.bincount(self.corner_face[c[concave]], minlength=self.n_faces) == 0

    @cached_property
    def triangles(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(t,3) corner indices, source face per triangle, (t,3) flags: triangle edge is a face edge."""
        k = self.face_sizes
        conv = self.face_convex | (k == 3)
        # fans for convex faces
        fc = np.flatnonzero(conv)
        nt = k[fc] - 2
        tf = np.repeat(fc, nt)
        j = np.arange(nt.sum()) - np.repeat(np.cumsum(nt) - nt, nt) + 1
        base = self.face_offsets[tf]
        tris = np.stack([base, base + j, base + j + 1], axis=1)
        kk = k[tf]
        real = np.stack([j == 1, np.ones_like(j, dtype=bool), j + 1 == kk - 1], axis=1)
        out_t, out_f, out_r = [tris], [tf], [real]
        # concave n-gons: ear clipping by manifold3d, many faces a call
        cc = np.flatnonzero(~conv)
        if cc.size:
            t, f_of, real_t = _triangulate_concave(self.corner_2d(), self.face_offsets, cc)
            out_t.append(t)
            out_f.append(f_of)
            out_r.append(real_t)
        return np.concatenate(out_t), np.concatenate(out_f), np.concatenate(out_r)

    @cached_property
    def tri_vertices(self) -> np.ndarray:
        """(t,3,3) float64 corner positions of each triangle."""
        return self.vertices[self.corner_verts[self.triangles[0]]]


TRIANGULATE_BATCH = 4096  # concave faces per manifold3d.triangulate call


def _triangulate_concave(P: np.ndarray, face_offsets: np.ndarray, faces: np.ndarray):
    """Triangles of the given (concave) faces from their corners' 2-D points P: (t,3) corner
    indices, counter-clockwise as the face's outline, each triangle's face, and which of its
    edges are face edges. Each outline is turned counter-clockwise, its corners moved inwards
    by 1e-6 of its extent (so that an outline that runs back on itself, a zero-width slit or a
    keyhole's bridge, has its two sides apart: each is then an edge of a triangle with area),
    scaled to a unit box and set in a cell of its own on a grid, and a batch of such disjoint
    outlines is ear-clipped by one manifold3d.triangulate call. A face whose triangles come
    back mixed with another's (never seen) is triangulated alone."""
    import manifold3d

    corners, k = G.csr_gather(face_offsets, faces)
    off = G.offsets_from_sizes(k)
    pid = np.repeat(np.arange(len(faces)), k)
    local = G.ragged_arange(k)
    Q = P[corners]
    nxt = G.next_in_rows(off)
    flip = np.bincount(pid, weights=U.cross2(Q, Q[nxt]), minlength=len(faces)) < 0
    # each outline counter-clockwise: a flipped face's corner j is its corner n-1-j
    src = np.where(flip[pid], k[pid] - 1 - local, local)
    Q = Q[off[pid] + src]
    lo = np.minimum.reduceat(Q, off[:-1], axis=0)
    ext = G.row_max(np.maximum(np.maximum.reduceat(Q, off[:-1], axis=0) - lo, 0.0))
    ext = np.where(ext > 0, ext, 1.0)
    Q = _inset_rows(Q, off, 1e-6 * ext[pid])
    w = int(np.ceil(np.sqrt(min(len(faces), TRIANGULATE_BATCH))))
    cell = np.arange(len(faces)) % TRIANGULATE_BATCH
    Q = (Q - lo[pid]) / ext[pid, None] + 2.0 * np.stack([cell % w, cell // w], axis=1)[pid]
    tris, owner = [], []
    for b in range(0, len(faces), TRIANGULATE_BATCH):
        e = min(b + TRIANGULATE_BATCH, len(faces))
        polys = np.split(Q[off[b]:off[e]], off[b + 1:e] - off[b])
        t = np.asarray(manifold3d.triangulate(polys), dtype=np.int64).reshape(-1, 3) + off[b]
        tp = pid[t]
        mixed = np.zeros(len(faces), bool)
        mixed[tp[(tp[:, 0] != tp[:, 1]) | (tp[:, 0] != tp[:, 2])].ravel()] = True
        ok = ~G.row_any(mixed[tp])
        tris.append(t[ok])
        owner.append(tp[ok, 0])
        for i in np.flatnonzero(mixed):
            ti = np.asarray(manifold3d.triangulate([Q[off[i]:off[i + 1]]]), dtype=np.int64).reshape(-1, 3)
            tris.append(ti + off[i])
            owner.append(np.full(len(ti), i))
    t, own = np.concatenate(tris), np.concatenate(owner)
    o = np.argsort(own, kind="stable")  # by face, as the faces come
    t, own = t[o], own[o]
    n = k[own][:, None]
    j = t - off[own][:, None]  # corner within its (counter-clockwise) outline
    fl = flip[own]
    j = np.where(fl[:, None], n - 1 - j, j)
    j[fl] = j[fl][:, ::-1]  # back to the face's own corner order, still counter-clockwise
    d = (np.roll(j, -1, axis=1) - j) % n
    return face_offsets[faces][own][:, None] + j, faces[own], (d == 1) | (d == n - 1)


def _inset_rows(P: np.ndarray, off: np.ndarray, d: np.ndarray) -> np.ndarray:
    """The corners of counter-clockwise outlines (rows ``off`` of P) moved along their inward
    bisectors, corner c by d[c] (corners where the outline turns back on itself, whose bisector
    vanishes, stay)."""
    nxt, prv = G.next_in_rows(off), G.prev_in_rows(off)

    def left(e):
        e = e / np.maximum(U.norm(e), 1e-300)[:, None]
        return np.stack([-e[:, 1], e[:, 0]], axis=1)

    b = left(P - P[prv]) + left(P[nxt] - P)
    L = U.norm(b)
    return P + np.where(L > 1e-9, d / np.maximum(L, 1e-300), 0.0)[:, None] * b
