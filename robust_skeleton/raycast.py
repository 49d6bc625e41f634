"""Batched ray queries: Embree (float32) proposes the next face along each ray; float64 stab
classification decides whether it blocks (FullStab) or is only grazed (continue past it)."""

from __future__ import annotations

import threading
from dataclasses import dataclass

import numpy as np
from embreex import rtcore_scene as rtcs
from embreex.mesh_construction import TriangleMesh

from . import _util as U
from . import grouping as G
from . import predicates as P
from .scene import Scene
from .tolerances import Tolerances


@dataclass
class Trace:
    """Result of tracing rays: first blocking face per ray, and every face grazed before it."""

    solid_face: np.ndarray  # (r,) face id of the first FullStab hit, -1 if none
    solid_t: np.ndarray  # (r,) its distance along the ray
    graze_ray: np.ndarray  # (g,) ray index of each grazing event before the solid hit
    graze_face: np.ndarray  # (g,) grazed face
    graze_tri: np.ndarray  # (g,) grazed triangle
    graze_class: np.ndarray  # (g,) EDGE, VERTEX or MULTI
    graze_elem: np.ndarray  # (g,) triangle edge or corner index
    graze_t: np.ndarray
    unresolved: np.ndarray  # (r,) bool: iteration budget exhausted

    def untouched(self) -> np.ndarray:
        """Rays that reached their end with no hit and no graze (Embree reports hits only: a
        near miss still needs :meth:`Tracer.probe`)."""
        out = (self.solid_face < 0) & ~self.unresolved
        out[self.graze_ray] = False
        return out


FACES_AT_PART = 10_000  # Tracer.faces_at: events per part, at least
TRACE_PART = 10_000  # Tracer.trace: rays per part, at least


class _TriangleGrid:
    """Triangles hashed into uniform 3-D grids, one per size class (a fine mesh on a coarse
    ground would otherwise set one cell size for all): which triangles lie near given points."""

    def __init__(self, tv: np.ndarray, ids: np.ndarray, eps: float):
        t3 = tv[ids]  # (n, 3 corners, 3): each triangle's box, corner by corner
        tlo = np.minimum(np.minimum(t3[:, 0], t3[:, 1]), t3[:, 2])
        thi = np.maximum(np.maximum(t3[:, 0], t3[:, 1]), t3[:, 2])
        # per grid: its occupied cells (sorted keys, start of each in the entries), and per
        # entry the triangle and its bounding box, in cell order
        self.levels = []
        for item, key, h, base in U.level_cells(tlo - eps, thi + eps):
            o = G.argsort_stable(key)
            cells, start = np.unique(key[o], return_index=True)
            it = item[o]
            # the boxes per axis, each a contiguous row (a 1-D take is several times faster)
            self.levels.append((cells, np.r_[start, len(o)], ids[it], np.ascontiguousarray(tlo[it].T),
                                np.ascontiguousarray(thi[it].T), h, base))

    def near(self, P: np.ndarray, r: float) -> tuple[np.ndarray, np.ndarray]:
        """(query index, triangle id) pairs, deduplicated, for triangles whose bounding boxes
        meet the boxes P +- r."""
        qs, ts = [np.zeros(0, dtype=np.int64)], [np.zeros(0, dtype=np.int64)]
        PT = np.ascontiguousarray(P.T)
        for cells, start, tri, elo, ehi, h, base in self.levels:
            q, key = U.cells_of(np.floor((P - r - base) / h).astype(np.int64),
                                np.floor((P + r - base) / h).astype(np.int64))
            j = np.minimum(np.searchsorted(cells, key), len(cells) - 1)
            ok = cells[j] == key
            q, j = q[ok], j[ok]
            c = start[j + 1] - start[j]

            def part(sl, q=q, j=j, c=c, start=start, elo=elo, ehi=ehi, tri=tri):
                qc = np.repeat(q[sl], c[sl])
                e = np.repeat(start[j[sl]], c[sl]) + G.ragged_arange(c[sl])
                # box test one axis at a time, keeping only the survivors
                for ax in range(3):
                    p = np.take(PT[ax], qc)
                    m = (p >= np.take(elo[ax], e) - r) & (p <= np.take(ehi[ax], e) + r)
                    qc, e = qc[m], e[m]
                return qc, tri[e]

            # chunks bound memory where cells are crowded; they run side by side
            for qc, te in U.parallel_map(part, U.thread_chunks(c, 2_000_000, 200_000)):
                qs.append(qc)
                ts.append(te)
        return G.unique_pairs(np.concatenate(qs), np.concatenate(ts))


class Tracer:
    """Embree scene over the scene's triangles (centred, float32) plus float64 decisions."""

    def __init__(self, scene: Scene, eps: float):
        self.scene = scene
        self.eps = float(eps)
        _, tface, treal = scene.triangles
        tv = scene.tri_vertices
        # unnormalised triangle normals (two edges crossed), kept for the float64 decisions
        self.tri_n = U.cross(tv[:, 1] - tv[:, 0], tv[:, 2] - tv[:, 0])
        area2 = U.norm(self.tri_n)
        keep = (area2 > 0) & ~scene.degenerate_face[tface]
        self.tri_ids = np.flatnonzero(keep)
        self.tri_face = tface
        self.tri_real = treal
        self.tri_v = tv
        self.tri_v0 = np.ascontiguousarray(tv[:, 0])  # first corners (plane tests)
        self.center = scene.center
        self.empty = self.tri_ids.size == 0
        self.n_queries = 0
        self.n_rays = 0
        self._count_lock = threading.Lock()
        self._lazy_lock = threading.RLock()
        self._grid = None
        self._tri_unit = None
        self._across = None
        self._emb = None
        self._emb_lock = threading.Lock()  # its own: the grid's build holds the lazy lock long
        # Embree's scene and BVH are built beside the caller's next phase (the intersections
        # need the triangles only); the first cast waits for them
        self._emb_done = None if self.empty else U.parts_beside(self._build_embree, [None])

    def _build_embree(self, _=None):
        """Embree's scene over the triangles, its BVH built by a first query."""
        sc = self.scene
        tris = sc.triangles[0]
        emb = rtcs.EmbreeScene(robust=True)
        # indexed: each vertex is handed over once (the same float32 corners as the
        # triangles' own, and embreex copies a vertex list about twice as fast)
        used, idx = G.unique_small(sc.corner_verts[tris[self.tri_ids]], len(sc.vertices))
        verts = (sc.vertices[used] - self.center).astype(np.float32)
        TriangleMesh(emb, verts, idx.reshape(-1, 3).astype(np.int32))
        # the first query builds the BVH: here, before any batch is split across threads
        one = np.zeros((1, 3), np.float32)
        emb.run(one, np.array([[0, 0, 1]], np.float32), output=1)
        return emb

    @property
    def emb(self):
        """Embree's scene (waits for its build)."""
        if self._emb is None:
            with self._emb_lock:
                if self._emb is None:
                    self._emb = self._emb_done()[0]
        return self._emb

    @property
    def across(self) -> np.ndarray:
        """(t,3) the triangle across each face edge of each triangle when exactly two triangles
        (of two faces) share that welded edge, else -1."""
        with self._lazy_lock:
            return self._across_locked()

    def _across_locked(self) -> np.ndarray:
        if self._across is None:
            sc = self.scene
            tris, tface, treal = sc.triangles
            # a real triangle edge is a face edge: the corner edge of whichever of its two
            # corners the other follows, and that edge's welded id
            c0, c1 = tris.ravel(), np.roll(tris, -1, axis=1).ravel()
            corner = np.where(sc.corner_next[c0] == c1, c0, c1)
            w = sc.corner_welded_edge[corner]
            item = np.arange(w.size)
            ok = treal.ravel() & (w >= 0)
            ok[np.flatnonzero(ok)] &= np.isin(item[ok] // 3, self.tri_ids)
            item = item[ok]
            o = G.argsort_stable(w[item])
            key, item = w[item][o], item[o]
            st = G.group_starts(key)
            size = np.diff(np.r_[np.flatnonzero(st), len(key)])
            two = np.flatnonzero(st)[size == 2]
            i, j = item[two], item[two + 1]
            keep = tface[i // 3] != tface[j // 3]
            i, j = i[keep], j[keep]
            out = np.full(len(tris) * 3, -1, dtype=np.int64)
            out[i], out[j] = j // 3, i // 3
            self._across = out.reshape(-1, 3)
        return self._across

    def sheet_blocked(self, O, D, tr: Trace, tmin, tmax, ignore=None) -> np.ndarray:
        """Rays that cross a surface exactly at one of its edges: the ray grazes an edge shared by
        two triangles of two faces, passing farther than eps from their other edges, and the two
        lie on opposite sides of it as seen along the ray. Every line within eps then passes
        through one of them, so the ray is blocked, as the blocker fan would find, without it.
        Returns a bool per ray."""
        out = np.zeros(len(O), bool)
        ev = np.flatnonzero(tr.graze_class == P.EDGE)
        if ev.size == 0:
            return out
        r, t1, k = tr.graze_ray[ev], tr.graze_tri[ev], tr.graze_elem[ev].astype(np.int64)
        t2 = self.across[t1, k]
        ok = t2 >= 0
        tmin = np.broadcast_to(np.asarray(tmin, dtype=np.float64), (len(O),))
        tmax = np.broadcast_to(np.asarray(tmax, dtype=np.float64), (len(O),))
        ok &= (tr.graze_t[ev] > tmin[r] + self.eps) & (tr.graze_t[ev] < tmax[r] - self.eps)
        if ignore is not None:
            ok &= (self.tri_face[t1] != ignore[r]) & (self.tri_face[t2] != ignore[r])
            ok &= ~self.in_plane_of(t1, ignore[r]) & ~self.in_plane_of(np.maximum(t2, 0), ignore[r])
        r, t1, t2, k = r[ok], t1[ok], t2[ok], k[ok]
        cls, _ = P.classify_stab(O[r], D[r], self.tri_v[t2], self.tri_real[t2], self.eps)
        T1 = self.tri_v[t1]
        a = T1[np.arange(len(r)), k]
        b = T1[np.arange(len(r)), (k + 1) % 3]
        c1 = T1[np.arange(len(r)), (k + 2) % 3]
        # the far corner of t2: the one farthest from the shared edge's line
        T2 = self.tri_v[t2]
        m = U.cross(b - a, D[r])
        s1 = U.rowdot(m, c1 - a)
        s2 = np.einsum("mkj,mj->mk", T2 - a[:, None, :], m)
        s2 = s2[np.arange(len(r)), np.argmax(np.abs(s2), axis=1)]
        out[r[(cls == P.EDGE) & (s1 * s2 < 0)]] = True
        return out

    @property
    def grid(self) -> _TriangleGrid:
        """The triangles in a 3-D grid, built on first use (only rays that graze need it)."""
        with self._lazy_lock:  # built once, whichever thread asks first
            if self._grid is None:
                self._grid = _TriangleGrid(self.tri_v, self.tri_ids, self.eps)
            return self._grid

    def prefetch_grid(self) -> None:
        """Start building :attr:`grid` in a thread of its own, for a phase that leaves a core
        idle; whoever asks for the grid meanwhile waits for it (the same grid either way). Not
        with one thread (``EXACT_SHADOWS_THREADS=1``): the first query builds it."""
        if self.empty or self._grid is not None or U.n_threads() <= 1:
            return

        def build():
            try:
                self.grid  # noqa: B018 (built under the lock)
            except Exception:  # noqa: BLE001 (the first query builds it again, and raises)
                pass

        threading.Thread(target=build, name="exact-shadows-grid", daemon=True).start()

    @property
    def tri_unit(self) -> np.ndarray:
        """The triangles' unit normals (zero for degenerate ones), made on first use."""
        with self._lazy_lock:
            if self._tri_unit is None:
                self._tri_unit = U.normalize(self.tri_n)
            return self._tri_unit

    def in_plane_of(self, tri: np.ndarray, face: np.ndarray) -> np.ndarray:
        """Whether each triangle lies in the plane of the paired face (every corner within
        ``Tolerances.coplanar``). A ray leaving a face meets that plane only where it starts, so
        nothing in it can block the ray: a window's ray is not blocked by the wall it lies on,
        even when the light sees both edge-on and the ray runs along the wall."""
        n = G.take_rows(self.scene.face_normals, face)
        h = np.einsum("mkj,mj->mk", G.take_rows(self.tri_v, tri)
                      - G.take_rows(self.scene.face_centroid, face)[:, None, :], n)
        return G.row_max(np.abs(h)) <= Tolerances(self.eps).coplanar

    def _cast(self, O: np.ndarray, D: np.ndarray, tmax: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """One Embree INTERSECT batch: (triangle id or -1, t)."""
        if self.empty or len(O) == 0:
            return np.full(len(O), -1, dtype=np.int64), np.full(len(O), np.inf)
        with self._count_lock:  # casts may come from several threads (a study's steps)
            self.n_queries += 1
            self.n_rays += len(O)
        # a large batch is cast in parts side by side (each ray's answer is its own)
        parts = U.parallel_map(lambda sl: self._cast_part(O[sl], D[sl], tmax[sl]),
                               U.even_slices(len(O), U.n_threads(), 50_000))
        if len(parts) == 1:
            return parts[0]
        return np.concatenate([p[0] for p in parts]), np.concatenate([p[1] for p in parts])

    def _cast_part(self, O: np.ndarray, D: np.ndarray, tmax: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        o = (O - self.center).astype(np.float32)
        d = D.astype(np.float32)
        dist = np.minimum(tmax, 1e30).astype(np.float32)
        r = self.emb.run(o, d, dists=dist, output=1)
        prim = r["primID"].astype(np.int64)
        hit = prim >= 0
        tri = np.full(len(O), -1, dtype=np.int64)
        tri[hit] = self.tri_ids[prim[hit]]
        t = np.where(hit, r["tfar"].astype(np.float64), np.inf)
        return tri, t

    def trace(
        self,
        O: np.ndarray,
        D: np.ndarray,
        tmin: float | np.ndarray = 0.0,
        tmax: float | np.ndarray = np.inf,
        max_iter: int = 12,
        ignore: np.ndarray | None = None,
        group: np.ndarray | None = None,
    ) -> Trace:
        """Trace rays O + t D (D unit) for t in [tmin, tmax]; stop at the first FullStab face.
        ``ignore`` (per ray) names a face group (``group[face]``, default the face itself) that the
        ray passes through unseen: a face does not shadow itself. Many rays are traced in parts
        side by side (each ray's trace is its own; the grazes come in the order of one part's)."""
        r = len(O)
        parts = U.even_slices(r, U.n_threads(), TRACE_PART)
        if len(parts) == 1:
            return self._trace_part(O, D, tmin, tmax, max_iter, ignore, group)[0]
        tmin = np.broadcast_to(np.asarray(tmin, dtype=np.float64), (r,))
        tmax = np.broadcast_to(np.asarray(tmax, dtype=np.float64), (r,))
        out = U.parallel_map(lambda sl: self._trace_part(O[sl], D[sl], tmin[sl], tmax[sl], max_iter,
                                                         None if ignore is None else ignore[sl], group),
                             parts)
        # one part lists its grazes by step of the march, each step's in ray order (a ray grazes
        # once per step at most): the parts' grazes in that order
        ray = np.concatenate([tr.graze_ray + sl.start for (tr, _), sl in zip(out, parts, strict=True)])
        o = np.lexsort((ray, np.concatenate([it for _, it in out])))

        def cat(name, per_ray=False):
            x = np.concatenate([getattr(tr, name) for tr, _ in out])
            return x if per_ray else x[o]

        return Trace(cat("solid_face", True), cat("solid_t", True), ray[o], cat("graze_face"),
                     cat("graze_tri"), cat("graze_class"), cat("graze_elem"), cat("graze_t"),
                     cat("unresolved", True))

    def _trace_part(self, O, D, tmin, tmax, max_iter, ignore, group) -> tuple[Trace, np.ndarray]:
        """:meth:`trace` of one part, and the step of the march of each graze."""
        r = len(O)
        tmin = np.broadcast_to(np.asarray(tmin, dtype=np.float64), (r,)).copy()
        tmax = np.broadcast_to(np.asarray(tmax, dtype=np.float64), (r,)).copy()
        solid_face = np.full(r, -1, dtype=np.int64)
        solid_t = np.full(r, np.inf)
        gr, gf, gt, gc, ge, gtt, gi = [], [], [], [], [], [], []
        active = np.flatnonzero(tmax > tmin)
        tcur = tmin.copy()
        step = Tolerances(self.eps).march_step
        lift = self._lift(O, D, ignore) if ignore is not None and group is None else None
        it = 0
        while active.size and it < max_iter:
            it += 1
            Da = G.take_rows(D, active)
            o = G.take_rows(O, active) + Da * tcur[active, None]
            if lift is not None:
                o += G.take_rows(lift, active)
            tri, t = self._cast(o, Da, tmax[active] - tcur[active])
            hit = tri >= 0
            active_h = active[hit]
            tri = tri[hit]
            Oh, Dh, T = G.take_rows(O, active_h), G.take_rows(D, active_h), G.take_rows(self.tri_v, tri)
            cls, elem = P.classify_stab(Oh, Dh, T, self.tri_real[tri], self.eps)
            thit = tcur[active_h] + t[hit]
            # Embree's float32 distance is only a hint: where the line crosses the triangle's
            # plane, in float64, must lie on the traced part (a ray grazing a plane that holds
            # its end, such as a lamp lying on a face, is otherwise "hit" too early)
            nrm = G.take_rows(self.tri_n, tri)
            den = U.rowdot(nrm, Dh)
            with np.errstate(divide="ignore", invalid="ignore"):
                tp = U.rowdot(nrm, T[:, 0] - Oh) / den
            outside = (den != 0) & ((tp < tmin[active_h]) | (tp > tmax[active_h]))
            cls = np.where(outside & (cls == P.FULL), P.MISS, cls)
            if ignore is not None:
                hf = self.tri_face[tri]
                own = (group[hf] if group is not None else hf) == ignore[active_h]
                if group is None:
                    m = np.flatnonzero(~own & (cls != P.MISS))
                    own[m] = self.in_plane_of(tri[m], ignore[active_h[m]])
                cls = np.where(own, P.MISS, cls)
            full = cls == P.FULL
            solid_face[active_h[full]] = self.tri_face[tri[full]]
            solid_t[active_h[full]] = thit[full]
            gz = (cls == P.EDGE) | (cls == P.VERTEX) | (cls == P.MULTI)
            gr.append(active_h[gz])
            gf.append(self.tri_face[tri[gz]])
            gt.append(tri[gz])
            gc.append(cls[gz])
            ge.append(elem[gz])
            gtt.append(thit[gz])
            gi.append(np.full(int(gz.sum()), it, dtype=np.int64))
            cont = ~full
            nxt = active_h[cont]
            tcur[nxt] = thit[cont] + step
            active = nxt[tcur[nxt] < tmax[nxt]]
        unresolved = np.zeros(r, dtype=bool)
        unresolved[active] = True

        def cat(x, dt):
            return np.concatenate(x).astype(dt) if x else np.zeros(0, dtype=dt)

        return Trace(
            solid_face,
            solid_t,
            cat(gr, np.int64),
            cat(gf, np.int64),
            cat(gt, np.int64),
            cat(gc, np.int8),
            cat(ge, np.int8),
            cat(gtt, np.float64),
            unresolved,
        ), cat(gi, np.int64)

    def _lift(self, O: np.ndarray, D: np.ndarray, face: np.ndarray) -> np.ndarray:
        """Where Embree is asked from, rays leaving their own face's plane start a few float32
        steps off it, on the side they go to: a ray that leaves it at 1e-4 rad stays within
        float32 rounding of it for many eps, and Embree reports its own face (and the faces in
        its plane) there, hit after hit, until the trace runs out of steps. The move is far
        below eps, and the decisions stay in float64 on the unmoved ray."""
        n = self.scene.face_normals[face]
        side = np.sign(U.rowdot(n, D))
        guard = 8.0 * np.finfo(np.float32).eps * (G.row_max(np.abs(O - self.center)) + 1.0)
        return n * (side * guard)[:, None]

    def probe(self, O, D, rays, tmin, tmax, ignore=None, group=None) -> tuple[np.ndarray, np.ndarray]:
        """Where the given rays pass within eps of a surface that Embree need not report: a ray
        running exactly along an edge or inside a face's plane may get no hit at all. Four
        copies of each ray, moved eps sideways, are traced; every hit or graze of theirs is an
        event (ray, t) for :meth:`fan_blocked` to decide."""
        if len(rays) == 0:
            z = np.zeros(0, dtype=np.int64)
            return z, np.zeros(0)
        tmin = np.broadcast_to(np.asarray(tmin, dtype=np.float64), (len(O),))[rays]
        tmax = np.broadcast_to(np.asarray(tmax, dtype=np.float64), (len(O),))[rays]
        ax, ay = U.orthonormal_axes(D[rays])
        offs = [ax, -ax, ay, -ay]
        k = len(offs)
        Oo = np.concatenate([O[rays] + self.eps * o for o in offs])
        Dd = np.tile(D[rays], (k, 1))
        ign = None if ignore is None else np.tile(ignore[rays], k)
        tr = self.trace(Oo, Dd, np.tile(tmin, k), np.tile(tmax, k), ignore=ign, group=group)
        hit = np.flatnonzero(tr.solid_face >= 0)
        ev = np.concatenate([hit, tr.graze_ray]) % len(rays)
        et = np.concatenate([tr.solid_t[hit], tr.graze_t])
        return rays[ev], et

    def fan_blocked(self, O, D, gray, gt, tmin, tmax, ignore=None, group=None) -> np.ndarray:
        """Blocker fan (seed 5.5.7): rays that no face blocks outright but that graze edges,
        vertices or faces seen edge-on, at events (ray ``gray[i]``, parameter ``gt[i]``). Every
        triangle within eps of each event's point is gathered (whatever the topology: soups,
        T-junctions and contacts included); each one's slice, the directions in which moving the
        ray sideways would make it pass through that triangle, is taken seen along the ray, and
        the ray is blocked when the slices of all of its events together close the full circle,
        or when the fan's free arc leads into a slit (:meth:`slit_blocked`). Returns a bool per
        ray."""
        out, r, mid = self.fan(O, D, gray, gt, tmin, tmax, ignore, group)
        out[r[self.slit_blocked(O, D, r, mid, tmin, tmax, ignore, group)]] = True
        return out

    def fan(self, O, D, gray, gt, tmin, tmax, ignore=None, group=None):
        """The blocker fan of :meth:`fan_blocked` without its slit test: a bool per ray (its
        slices close the circle, or a face blocks it outright at an event), and the rays left
        open with the middle of the widest free arc of each (in the frame of
        ``U.orthonormal_axes`` of the ray's direction)."""
        r = len(O)
        out = np.zeros(r, bool)
        z = np.zeros(0, dtype=np.int64)
        if len(gray) == 0:
            return out, z, np.zeros(0)
        eps = self.eps
        tmin = np.broadcast_to(np.asarray(tmin, dtype=np.float64), (r,))
        tmax = np.broadcast_to(np.asarray(tmax, dtype=np.float64), (r,))
        X = G.take_rows(O, gray) + G.take_rows(D, gray) * gt[:, None]
        q, tri = self.grid.near(X, Tolerances(eps).near_surface)
        ray, tri = G.unique_pairs(gray[q], tri)
        if ignore is not None:
            f = self.tri_face[tri]
            keep = (group[f] if group is not None else f) != ignore[ray]
            if group is None:
                keep &= ~self.in_plane_of(tri, ignore[ray])
            ray, tri = ray[keep], tri[keep]
        T = G.take_rows(self.tri_v, tri)
        # the triangle must be met on the part of the ray that is traced: where the line crosses
        # its plane, or, for a triangle seen (almost) edge-on, somewhere along its extent
        n = G.take_rows(self.tri_n, tri)
        Or, Dr = G.take_rows(O, ray), G.take_rows(D, ray)
        den = U.rowdot(n, Dr)
        diam = G.row_max(U.norm(T - np.roll(T, 1, axis=1)))
        steep = np.abs(den) * diam > eps * U.norm(n)
        with np.errstate(divide="ignore", invalid="ignore"):
            tp = U.rowdot(n, T[:, 0] - Or) / den
        tt = np.einsum("mkj,mj->mk", T - Or[:, None, :], Dr)
        keep = np.where(steep, (tp >= tmin[ray]) & (tp <= tmax[ray]),
                        (G.row_max(tt) >= tmin[ray]) & (G.row_min(tt) <= tmax[ray]))
        ray, tri, T = ray[keep], tri[keep], T[keep]
        Or, Dr = Or[keep], Dr[keep]
        cls, elem = P.classify_stab(Or, Dr, T, self.tri_real[tri], eps)
        out[ray[cls == P.FULL]] = True
        g = (cls == P.EDGE) | (cls == P.VERTEX) | (cls == P.MULTI)
        ray, T, cls, elem = ray[g], T[g], cls[g], elem[g]
        start, width = P.stab_slices(Or[g], Dr[g], T, cls, elem, eps)
        ok = width > 0
        uniq, grp = G.unique_small(ray[ok], r)
        cov = P.slices_cover(grp, start[ok], width[ok], len(uniq), tol=Tolerances(self.eps).fan_gap)
        out[uniq[cov]] = True
        open_ = np.flatnonzero(~cov & ~out[uniq])
        mid = P.widest_gap(grp, start[ok], width[ok], len(uniq))[open_]
        return out, uniq[open_], mid

    def slit_blocked(self, O, D, r, mid, tmin, tmax, ignore=None, group=None) -> np.ndarray:
        """Of rays ``r`` that their fan leaves open (``mid``: the middle of its widest free arc),
        those whose free arc leads into a slit: moved 3 eps into the middle of that arc, the ray
        is blocked outright (by a face more than eps past its edge), so the edges on either side
        of the gap lie within eps and 2 eps of the ray (two blockers' edges seen side by side,
        such as a lid's and a wall's behind it), and the eps around them closes the gap. The
        moved ray starts 3 eps on, past what lies beside its moved start. A bool per ray of r."""
        if len(r) == 0:
            return np.zeros(0, bool)
        eps = self.eps
        tmin = np.broadcast_to(np.asarray(tmin, dtype=np.float64), (len(O),))[r]
        tmax = np.broadcast_to(np.asarray(tmax, dtype=np.float64), (len(O),))[r]
        ax, ay = U.orthonormal_axes(U.normalize(G.take_rows(D, r)))
        off = (3.0 * eps) * (np.cos(mid)[:, None] * ax + np.sin(mid)[:, None] * ay)
        Os, Ds = G.take_rows(O, r) + off, G.take_rows(D, r)
        ign = None if ignore is None else ignore[r]
        t0 = tmin + 3.0 * eps
        tr = self.trace(Os, Ds, t0, tmax, ignore=ign, group=group)
        slit = tr.solid_face >= 0
        if group is None:
            slit |= self.sheet_blocked(Os, Ds, tr, t0, tmax, ignore=ign)
        return slit

    def faces_at(self, O, D, rays: np.ndarray, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Every face that the line of ray ``rays[i]`` meets within eps of its point at ``t[i]``:
        (event index, face) pairs. Embree reports one triangle per hit; coincident faces (a box's
        top under a coplanar slab, overlapping windows) and the other faces at an edge or corner
        are met at the same point and must all be found."""
        z = np.zeros(0, dtype=np.int64)
        if len(rays) == 0 or self.empty:
            return z, z
        X = O[rays] + D[rays] * t[:, None]
        grid, unit = self.grid, self.tri_unit
        r = Tolerances(self.eps).near_surface

        def part(sl):  # the events are independent: parts side by side
            q, tri = grid.near(X[sl], r)
            # the plane test needs one corner: the triangles are gathered for those it keeps
            near = np.abs(U.rowdot(G.take_rows(X[sl], q) - G.take_rows(self.tri_v0, tri),
                                   G.take_rows(unit, tri))) <= r
            q, tri = q[near], tri[near]
            T = G.take_rows(self.tri_v, tri)
            ray = rays[sl][q]
            cls, _ = P.classify_stab(O[ray], D[ray], T, self.tri_real[tri], self.eps)
            ok = cls != P.MISS
            return q[ok] + sl.start, self.tri_face[tri[ok]]

        parts = U.parallel_map(part, U.even_slices(len(rays), U.n_threads(), FACES_AT_PART))
        return G.unique_pairs(np.concatenate([p[0] for p in parts]), np.concatenate([p[1] for p in parts]))
