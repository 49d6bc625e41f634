"""Batched ray queries: Embree (float32) proposes the next face along each ray; float64 stab
classification decides whether it blocks (FullStab) or is only grazed (continue past it)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from embreex import rtcore_scene as rtcs
from embreex.mesh_construction import TriangleMesh

from . import predicates as P
from .scene import Scene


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


class Tracer:
    """Embree scene over the scene's triangles (centred, float32) plus float64 decisions."""

    def __init__(self, scene: Scene, eps: float):
        self.scene = scene
        self.eps = float(eps)
        tris, tface, treal = scene.triangles
        tv = scene.tri_vertices
        area2 = np.linalg.norm(np.cross(tv[:, 1] - tv[:, 0], tv[:, 2] - tv[:, 0]), axis=1)
        keep = (area2 > 0) & ~scene.degenerate_face[tface]
        self.tri_ids = np.flatnonzero(keep)
        self.tri_face = tface
        self.tri_real = treal
        self.tri_v = tv
        self.center = scene.center
        self.empty = self.tri_ids.size == 0
        if not self.empty:
            self._emb = rtcs.EmbreeScene(robust=True)
            verts = (tv[self.tri_ids] - self.center).astype(np.float32)
            TriangleMesh(self._emb, verts)
        self.n_queries = 0
        self.n_rays = 0

    def _cast(self, O: np.ndarray, D: np.ndarray, tmax: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """One Embree INTERSECT batch: (triangle id or -1, t)."""
        if self.empty or len(O) == 0:
            return np.full(len(O), -1, dtype=np.int64), np.full(len(O), np.inf)
        self.n_queries += 1
        self.n_rays += len(O)
        o = (O - self.center).astype(np.float32)
        d = D.astype(np.float32)
        dist = np.minimum(tmax, 1e30).astype(np.float32)
        r = self._emb.run(o, d, dists=dist, output=1)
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
        ray passes through unseen: a face does not shadow itself."""
        r = len(O)
        tmin = np.broadcast_to(np.asarray(tmin, dtype=np.float64), (r,)).copy()
        tmax = np.broadcast_to(np.asarray(tmax, dtype=np.float64), (r,)).copy()
        solid_face = np.full(r, -1, dtype=np.int64)
        solid_t = np.full(r, np.inf)
        gr, gf, gt, gc, ge, gtt = [], [], [], [], [], []
        active = np.flatnonzero(tmax > tmin)
        tcur = tmin.copy()
        step = 0.25 * self.eps
        it = 0
        while active.size and it < max_iter:
            it += 1
            o = O[active] + D[active] * tcur[active, None]
            tri, t = self._cast(o, D[active], tmax[active] - tcur[active])
            hit = tri >= 0
            active_h = active[hit]
            tri = tri[hit]
            cls, elem = P.classify_stab(
                O[active_h], D[active_h], self.tri_v[tri], self.tri_real[tri], self.eps
            )
            thit = tcur[active_h] + t[hit]
            if ignore is not None:
                hf = self.tri_face[tri]
                own = (group[hf] if group is not None else hf) == ignore[active_h]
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
        )
