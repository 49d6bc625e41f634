"""Independent oracle: shadow rays and area partition, written with plain numpy only.

Shares no code with robust_skeleton: it reads the input polygons and the output polygons and
checks them against each other by brute force.
"""

from __future__ import annotations

import numpy as np


def polygons(V, offsets, corners):
    return [V[corners[offsets[i] : offsets[i + 1]]] for i in range(len(offsets) - 1)]


def _frame(P):
    n = np.zeros(3)
    for i in range(len(P)):
        a, b = P[i], P[(i + 1) % len(P)]
        n += np.cross(a, b)
    area = 0.5 * np.linalg.norm(n)
    if area == 0:
        return None
    n = n / np.linalg.norm(n)
    t = np.array([1.0, 0, 0]) if abs(n[0]) < 0.6 else np.array([0, 1.0, 0])
    x = np.cross(t, n)
    x /= np.linalg.norm(x)
    y = np.cross(n, x)
    return n, x, y, area


def _inside_2d(p, Q):
    """Even-odd inside test of points p (m,2) in polygon Q (k,2); and distance to its edges."""
    a = Q
    b = np.roll(Q, -1, axis=0)
    px = p[:, None, 0]
    py = p[:, None, 1]
    cond = (a[None, :, 1] > py) != (b[None, :, 1] > py)
    with np.errstate(divide="ignore", invalid="ignore"):
        xi = a[None, :, 0] + (py - a[None, :, 1]) * (b[None, :, 0] - a[None, :, 0]) / (
            b[None, :, 1] - a[None, :, 1]
        )
    inside = (cond & (px < xi)).sum(1) % 2 == 1
    ab = b - a
    L2 = np.maximum((ab**2).sum(1), 1e-300)
    t = np.clip(((p[:, None, :] - a[None]) * ab[None]).sum(2) / L2[None], 0, 1)
    c = a[None] + ab[None] * t[..., None]
    d = np.linalg.norm(p[:, None, :] - c, axis=2).min(1)
    return inside, d


def sample_in_polygon(P, n_pts, margin, rng):
    """Random points inside a 3-D polygon, at least margin from its edges."""
    fr = _frame(P)
    if fr is None:
        return np.zeros((0, 3))
    n, x, y, area = fr
    o = P[0]
    Q = np.stack([(P - o) @ x, (P - o) @ y], axis=1)
    lo, hi = Q.min(0), Q.max(0)
    out = []
    for _ in range(20):
        c = lo + (hi - lo) * rng.random((max(4 * n_pts, 16), 2))
        ins, d = _inside_2d(c, Q)
        c = c[ins & (d > margin)]
        out.append(c)
        if sum(len(k) for k in out) >= n_pts:
            break
    c = np.concatenate(out)[:n_pts]
    # project onto the polygon's mean plane
    z = ((P - o) @ n).mean()
    return o + np.outer(c[:, 0], x) + np.outer(c[:, 1], y) + z * n


class Blockers:
    """All input polygons, for brute-force shadow rays."""

    def __init__(self, V, offsets, corners, source=None):
        self.polys = []
        self.source = []
        for i, P in enumerate(polygons(np.asarray(V, float), offsets, corners)):
            fr = _frame(P)
            if fr is None:
                continue
            n, x, y, _ = fr
            o = c = P.mean(0)  # the mean plane (faces may be non-planar within eps)
            Q = np.stack([(P - o) @ x, (P - o) @ y], axis=1)
            self.polys.append((o, n, x, y, Q, P, c, float(np.linalg.norm(P - c, axis=1).max())))
            self.source.append(i if source is None else int(source[i]))

    def near_point(self, X, r) -> Blockers:
        """The polygons within r of point X (its plane within r, and X seen on the plane inside
        the polygon or within r of its outline), as Blockers of their own."""
        sub = Blockers.__new__(Blockers)
        sub.polys, sub.source = [], []
        for poly, src in zip(self.polys, self.source, strict=True):
            o, n, x, y, Q = poly[:5]
            if abs((X - o) @ n) > r:
                continue
            ins, d = _inside_2d(np.array([[(X - o) @ x, (X - o) @ y]]), Q)
            if ins[0] or d[0] <= r:
                sub.polys.append(poly)
                sub.source.append(src)
        return sub

    def _skip(self, m, n, o, src, planes, own_source):
        """Polygons that never block these rays: their own source face, and polygons lying in the
        plane of the face the ray starts from (``planes``: normals and offsets)."""
        skip = own_source == src if own_source is not None else np.zeros(m, bool)
        if planes is not None:
            pn, pd = planes
            same = np.abs(pn @ n) > 1 - 1e-9
            skip = skip | (same & (np.abs(pd - np.sign(pn @ n) * (o @ n)) < 1e-9 * (1 + np.abs(pd))))
        return skip

    def candidates(self, S, D, pad):
        """Per polygon, the rays that may pass within pad of it (all rays, unless they are
        parallel: then a 2-D grid of the ray origins seen along the rays)."""
        m = len(S)
        if m == 0 or not np.allclose(D, D[0], rtol=0, atol=1e-15):
            return [None] * len(self.polys)
        d = D[0]
        ax = np.cross(d, [1.0, 0, 0] if abs(d[0]) < 0.6 else [0, 1.0, 0])
        ax /= np.linalg.norm(ax)
        ay = np.cross(d, ax)
        B = np.stack([ax, ay], axis=1)
        p = S @ B
        ext = [np.ptp(P @ B, axis=0).max() for (_, _, _, _, _, P, _, _) in self.polys]
        h = max(float(np.median(ext)), 1e-9, float(np.ptp(p, axis=0).max()) / 2048)
        lo = p.min(0)
        pad = max(pad, 1e-9 * h)
        cell = np.floor((p - lo) / h).astype(np.int64)
        W = int(cell[:, 1].max()) + 1
        key = cell[:, 0] * W + cell[:, 1]
        order = np.argsort(key, kind="stable")
        ks = key[order]
        out = []
        for (_, _, _, _, _, P, _, _) in self.polys:
            q = P @ B
            c0 = np.floor((q.min(0) - pad - lo) / h).astype(np.int64)
            c1 = np.floor((q.max(0) + pad - lo) / h).astype(np.int64)
            c0 = np.maximum(c0, 0)
            c1 = np.minimum(c1, [int(cell[:, 0].max()), W - 1])
            if (c1 < c0).any():
                out.append(np.zeros(0, dtype=np.int64))
                continue
            rows = []
            for ix in range(c0[0], c1[0] + 1):
                a = np.searchsorted(ks, ix * W + c0[1], side="left")
                b = np.searchsorted(ks, ix * W + c1[1], side="right")
                rows.append(order[a:b])
            out.append(np.concatenate(rows))
        return out

    def _each(self, S, D, pad, done, planes, own_source):
        """(polygon, its candidate rays not yet done, which of them it must skip) per polygon."""
        m = len(S)
        for poly, src, rays in zip(self.polys, self.source, self.candidates(S, D, pad), strict=True):
            r = np.arange(m) if rays is None else rays
            r = r[~done[r]]
            if r.size == 0:
                continue
            pl = None if planes is None else (planes[0][r], planes[1][r])
            own = None if own_source is None else own_source[r]
            skip = self._skip(len(r), poly[1], poly[0], src, pl, own)
            yield poly, r, skip

    def hits(self, S, D, tmax, tmin, planes=None, own_source=None):
        """Exact test: does the ray S + t D, tmin < t < tmax, pass through the inside of a polygon?
        A polygon seen exactly edge-on has no inside to pass through."""
        m = len(S)
        blocked = np.zeros(m, bool)
        tmax = np.broadcast_to(np.asarray(tmax, float), (m,))
        for (o, n, x, y, Q, _, _, _), r, skip in self._each(S, D, 0.0, blocked, planes, own_source):
            den = D[r] @ n
            with np.errstate(divide="ignore", invalid="ignore"):
                t = ((o - S[r]) @ n) / den
            cand = r[(den != 0) & (t > tmin) & (t < tmax[r]) & ~skip]
            if cand.size:
                X = S[cand] + D[cand] * (((o - S[cand]) @ n) / (D[cand] @ n))[:, None]
                ins, _ = _inside_2d(np.stack([(X - o) @ x, (X - o) @ y], axis=1), Q)
                blocked[cand[ins]] = True
        return blocked

    def near_edges(self, S, D, tmax, tmin, r, planes=None, own_source=None):
        """Rays whose segment (tmin - r .. tmax + r) passes within r of an edge of a polygon that
        may block them: only those can change their answer when moved sideways by r or less."""
        m = len(S)
        near = np.zeros(m, bool)
        t0 = tmin - r
        t1 = np.minimum(tmax + r, 1e30)
        for (_, _, _, _, _, P, c, R), rr, skip in self._each(S, D, r, near, planes, own_source):
            w = c - S[rr]
            tc = np.einsum("ij,ij->i", w, D[rr])
            dc = np.linalg.norm(w - D[rr] * tc[:, None], axis=1)
            t0r = np.broadcast_to(t0, (m,))[rr]
            t1r = np.broadcast_to(t1, (m,))[rr]
            cand = rr[~skip & (dc <= R + r) & (tc >= t0r - R) & (tc <= t1r + R)]
            if cand.size == 0:
                continue
            Sc, Dc = S[cand], D[cand]
            lo = np.broadcast_to(t0, (m,))[cand]
            hi = np.broadcast_to(t1, (m,))[cand]
            A = P
            E = np.roll(P, -1, axis=0) - P
            # closest points between the ray segments and every edge (clamped on both)
            w0 = Sc[:, None, :] - A[None]
            b = np.einsum("mj,kj->mk", Dc, E)
            cc = (E * E).sum(1)[None]
            d_ = np.einsum("mj,mkj->mk", Dc, w0)
            e = np.einsum("kj,mkj->mk", E, w0)
            den = cc - b * b
            with np.errstate(divide="ignore", invalid="ignore"):
                tt = np.where(den > 1e-14 * cc, (b * e - cc * d_) / den, 0.0)
            tt = np.clip(tt, lo[:, None], hi[:, None])
            u = np.clip((e + b * tt) / np.maximum(cc, 1e-300), 0, 1)
            tt = np.clip(b * u - d_, lo[:, None], hi[:, None])
            u = np.clip((e + b * tt) / np.maximum(cc, 1e-300), 0, 1)
            X = Sc[:, None, :] + Dc[:, None, :] * tt[..., None]
            Y = A[None] + E[None] * u[..., None]
            near[cand] = (np.linalg.norm(X - Y, axis=2) <= r).any(1)
        return near

    def shadowed(self, S, D, tmax, tmin, shift, planes=None, own_source=None, n_dirs=24, tmax_alt=None,
                 lamp=None):
        """For points S and unit directions D toward the light: 1 blocked, 0 free, -1 ambiguous.
        Ambiguous means that moving the ray sideways (origin and end alike) by up to ``shift``
        changes the answer, or starting it at tmin / 2 instead of tmin does (a surface met that
        close to the point: the other slope of a sharp ridge, seen from a point beside it), or
        ending it at ``tmax_alt`` instead of tmax does (a surface met that close to a lamp). Only
        rays passing within ``shift`` of a polygon's edge can change sideways, and, with a
        ``lamp`` (the point the rays end near), rays that meet or pass near a polygon lying
        within 2 x shift of it (moved sideways, the ray's end can pass to the polygon's other
        side); those are moved in n_dirs directions, by shift and by shift / 2."""
        ref = self.hits(S, D, tmax, tmin, planes, own_source)
        out = ref.astype(int)
        out[self.hits(S, D, tmax, 0.5 * tmin, planes, own_source) != ref] = -1
        if tmax_alt is not None:
            out[self.hits(S, D, tmax_alt, tmin, planes, own_source) != ref] = -1
        tmax = np.broadcast_to(np.asarray(tmax, float), (len(S),))
        near = self.near_edges(S, D, tmax, tmin, shift, planes, own_source)
        if lamp is not None:
            sub = self.near_point(np.asarray(lamp, float), 2 * shift)
            if sub.polys:
                near |= sub.hits(S, D, tmax + 2 * shift, 0.5 * tmin, planes, own_source)
                near |= sub.near_edges(S, D, tmax, tmin, shift, planes, own_source)
        idx = np.flatnonzero(near)
        if idx.size == 0:
            return out
        Si, Di = S[idx], D[idx]
        ax = np.cross(Di, np.where(np.abs(Di[:, :1]) < 0.6, [[1.0, 0, 0]], [[0, 1.0, 0]]))
        ax /= np.linalg.norm(ax, axis=1, keepdims=True)
        ay = np.cross(Di, ax)
        offs = [rad * (np.cos(a) * ax + np.sin(a) * ay)
                for a in 2 * np.pi * np.arange(n_dirs) / n_dirs for rad in (shift, 0.5 * shift)]
        k = len(offs)
        pl = None if planes is None else (np.tile(planes[0][idx], (k, 1)), np.tile(planes[1][idx], k))
        own = None if own_source is None else np.tile(own_source[idx], k)
        h = self.hits(np.concatenate([Si + o for o in offs]), np.tile(Di, (k, 1)), np.tile(tmax[idx], k),
                      tmin, pl, own).reshape(k, len(idx))
        changed = (h != ref[idx]).any(0)
        out[idx[changed]] = -1
        # a ring of directions misses cells of nudges narrower than its spacing (a slit between
        # two blockers' edges seen side by side): where the ring changed nothing, one nudge into
        # every cell as well
        keep = np.flatnonzero(~changed)
        idx, Si, Di, ax, ay = idx[keep], Si[keep], Di[keep], ax[keep], ay[keep]
        pl_i = None if planes is None else (planes[0][idx], planes[1][idx])
        own_i = None if own_source is None else own_source[idx]
        cr, cx, cy = self.cell_nudges(Si, Di, ax, ay, tmax[idx], tmin, shift, pl_i, own_i)
        if cr.size:
            pl = None if pl_i is None else (pl_i[0][cr], pl_i[1][cr])
            own = None if own_i is None else own_i[cr]
            hc = self.hits(Si[cr] + cx[:, None] * ax[cr] + cy[:, None] * ay[cr], Di[cr], tmax[idx][cr],
                           tmin, pl, own)
            out[idx[np.unique(cr[hc != ref[idx][cr]])]] = -1
        return out

    def cell_nudges(self, S, D, ax, ay, tmax, tmin, shift, planes=None, own_source=None):
        """Nudges into every cell of the disk of nudges of each ray (radius ``shift``, in the frame
        ax, ay across the ray). Moved by v, the ray meets a polygon exactly where v lies in the
        polygon's shadow along the ray, so the answer is constant on each cell that the polygons'
        edges, seen along the ray, and the disk's circle cut the disk into. Every cell has a
        corner (two edges crossing, a polygon's corner, an edge meeting the circle): from each
        corner, a nudge a hair along each bisector of the two curves. Returns (ray, x, y)."""
        m = len(S)
        rows_r, rows_a, rows_b = [], [], []
        tmax = np.broadcast_to(np.asarray(tmax, float), (m,))
        none_done = np.zeros(m, bool)
        for (_, _, _, _, _, P, _, _), r, skip in self._each(S, D, shift, none_done, planes, own_source):
            r = r[~skip]
            if r.size == 0:
                continue
            W = P[None] - S[r][:, None, :]                       # (rays, corners, 3)
            x = np.einsum("mkj,mj->mk", W, ax[r])
            y = np.einsum("mkj,mj->mk", W, ay[r])
            t = np.einsum("mkj,mj->mk", W, D[r])
            a = np.stack([x, y], axis=2)
            b = np.roll(a, -1, axis=1)
            tb = np.roll(t, -1, axis=1)
            ab = b - a
            u = np.clip(-(a * ab).sum(2) / np.maximum((ab * ab).sum(2), 1e-300), 0, 1)
            dist = np.linalg.norm(a + ab * u[..., None], axis=2)
            tr = (np.maximum(t, tb) >= tmin - shift) & (np.minimum(t, tb) <= tmax[r][:, None] + shift)
            i, k = np.nonzero((dist <= shift) & tr)
            rows_r.append(r[i])
            rows_a.append(a[i, k])
            rows_b.append(b[i, k])
        z = np.zeros(0)
        if not rows_r:
            return np.zeros(0, dtype=np.int64), z, z
        ray = np.concatenate(rows_r)
        A = np.concatenate(rows_a)
        B = np.concatenate(rows_b)
        # an edge shared by two polygons is one curve: once per ray, its ends in a fixed order
        swap = (A[:, 0] > B[:, 0]) | ((A[:, 0] == B[:, 0]) & (A[:, 1] > B[:, 1]))
        A, B = np.where(swap[:, None], B, A), np.where(swap[:, None], A, B)
        _, first = np.unique(np.column_stack([ray, A, B]), axis=0, return_index=True)
        first = np.sort(first)
        ray, A, B = ray[first], A[first], B[first]
        o = np.argsort(ray, kind="stable")
        ray, A, B = ray[o], A[o], B[o]
        Dl = B - A
        L = np.maximum(np.linalg.norm(Dl, axis=1), 1e-300)
        U1 = Dl / L[:, None]
        pts, d1, d2, owner = [], [], [], []
        # pairs of edges of one ray: where they cross (corners of polygons included)
        end = np.searchsorted(ray, ray, side="right")
        cnt = end - np.arange(len(ray)) - 1
        i = np.repeat(np.arange(len(ray)), cnt)
        j = i + 1 + (np.arange(cnt.sum()) - np.repeat(np.cumsum(cnt) - cnt, cnt))
        den = Dl[i, 0] * Dl[j, 1] - Dl[i, 1] * Dl[j, 0]
        ok = np.abs(den) > 1e-12 * L[i] * L[j]
        i, j, den = i[ok], j[ok], den[ok]
        w = A[j] - A[i]
        s = (w[:, 0] * Dl[j, 1] - w[:, 1] * Dl[j, 0]) / den
        v = (w[:, 0] * Dl[i, 1] - w[:, 1] * Dl[i, 0]) / den
        X = A[i] + Dl[i] * s[:, None]
        ok = (s >= -1e-9) & (s <= 1 + 1e-9) & (v >= -1e-9) & (v <= 1 + 1e-9)
        ok &= np.linalg.norm(X, axis=1) <= shift
        pts.append(X[ok]), d1.append(U1[i[ok]]), d2.append(U1[j[ok]]), owner.append(ray[i[ok]])
        # edges meeting the circle
        qa = (Dl * Dl).sum(1)
        qb = (A * Dl).sum(1)
        qc = (A * A).sum(1) - shift * shift
        disc = qb * qb - qa * qc
        for sg in (-1.0, 1.0):
            with np.errstate(invalid="ignore"):
                s = (-qb + sg * np.sqrt(np.maximum(disc, 0))) / np.maximum(qa, 1e-300)
            ok = (disc > 0) & (s >= 0) & (s <= 1)
            X = A[ok] + Dl[ok] * s[ok, None]
            tang = np.stack([-X[:, 1], X[:, 0]], axis=1) / shift
            pts.append(X), d1.append(U1[ok]), d2.append(tang), owner.append(ray[ok])
        X = np.concatenate(pts)
        d1 = np.concatenate(d1)
        d2 = np.concatenate(d2)
        owner = np.concatenate(owner)
        hair = 1e-6 * shift
        nx, ny, nr = [], [], []
        for s1, s2 in ((1, 1), (1, -1), (-1, 1), (-1, -1)):
            b = s1 * d1 + s2 * d2
            b = b / np.maximum(np.linalg.norm(b, axis=1), 1e-300)[:, None]
            nx.append(X[:, 0] + hair * b[:, 0])
            ny.append(X[:, 1] + hair * b[:, 1])
            nr.append(owner)
        return np.concatenate(nr), np.concatenate(nx), np.concatenate(ny)


def check_shadows(scene_V, offsets, corners, res, light, n_per_face=6, margin=None, seed=0,
                  max_faces=None, allow_bad=0, blocker_source=None, shift=None, per_area=0,
                  skip_own_source=True):
    """Compare every output face's lit flag with brute-force shadow rays from random interior
    points. Returns (checked points, disagreements, output face of each disagreement).

    Points are at least ``margin`` (default ``shift``) inside their output face; ``n_per_face``
    each, plus ``per_area`` per unit of area. A point counts only where nudging its ray sideways
    by ``shift`` (default 3 eps) leaves the answer unchanged. A point's own source face (all of
    it, unless ``skip_own_source`` is False) and polygons in its plane never block it."""
    rng = np.random.default_rng(seed)
    eps = res.eps
    if shift is None:
        shift = 3 * eps
    if margin is None:
        margin = shift
    B = Blockers(scene_V, offsets, corners, blocker_source)
    outp = polygons(res.vertices, res.face_offsets, res.corner_verts)
    faces = np.arange(len(outp))
    if max_faces is not None and len(faces) > max_faces:
        faces = rng.choice(faces, max_faces, replace=False)
    S, F = [], []
    for f in faces:
        fr = _frame(outp[f])
        extra = 0 if fr is None or not per_area else int(per_area * fr[3])
        pts = sample_in_polygon(outp[f], n_per_face + extra, margin, rng)
        S.append(pts)
        F.append(np.full(len(pts), f))
    S = np.concatenate(S)
    F = np.concatenate(F)
    if light[0] == "sun":
        d = np.asarray(light[1], float)
        d = d / np.linalg.norm(d)
        D = np.broadcast_to(-d, S.shape).copy()
        tmax = np.full(len(S), np.inf)
        tmax_alt = lamp = None
    else:
        L = np.asarray(light[1], float)
        D = L - S
        dist = np.linalg.norm(D, axis=1)
        D = D / np.maximum(dist, 1e-300)[:, None]
        # surfaces within a few eps of the lamp itself do not block it (documented convention:
        # the core says within eps along the ray); one met between eps / 2 and 3 eps from the lamp
        # makes the sample ambiguous, as one met that close to the sample's point does (a lamp
        # within eps of a face: moving it by eps can put it on either side)
        tmax = dist - 3 * eps
        tmax_alt = dist - 0.5 * eps
        lamp = L
    # the plane of each sample's output face
    pl_n = np.zeros((len(outp), 3))
    pl_d = np.zeros(len(outp))
    for i, P in enumerate(outp):
        fr = _frame(P)
        if fr is not None:
            pl_n[i] = fr[0]
            pl_d[i] = P.mean(0) @ fr[0]
    src = getattr(res, "source_face", None)
    own = None if src is None or not skip_own_source else np.asarray(src)[F]
    sh = B.shadowed(S, D, tmax, 2 * eps, shift, planes=(pl_n[F], pl_d[F]), own_source=own,
                    tmax_alt=tmax_alt, lamp=lamp)
    ok = sh >= 0
    expect_lit = sh == 0
    got = res.lit[F]
    bad = ok & (expect_lit != got)
    return int(ok.sum()), int(bad.sum()), F[bad]


def check_partition(scene, res, n_pts=40, seed=1, rel=1e-7):
    """Output faces of each input face: same total area, and random points of the input face are
    covered exactly once (no overlap, no gap). A face that is not planar within eps/2 is
    measured as its fan triangles from the first corner (how it is documented to be split)."""
    rng = np.random.default_rng(seed)
    inp = polygons(scene.vertices, scene.face_offsets, scene.corner_verts)
    outp = polygons(res.vertices, res.face_offsets, res.corner_verts)
    by_src = {}
    for i, s in enumerate(res.source_face):
        by_src.setdefault(int(s), []).append(i)
    problems = []
    for f, P in enumerate(inp):
        fr = _frame(P)
        pieces = by_src.get(f, [])
        if not pieces:
            problems.append((f, "missing"))
            continue
        if fr is None:
            continue
        n, x, y, area = fr
        if np.abs((P - P.mean(0)) @ n).max() > 0.5 * res.eps:
            # a non-planar face is documented to be split along the fan from its first corner
            area = sum(0.5 * np.linalg.norm(np.cross(P[k] - P[0], P[k + 1] - P[0]))
                       for k in range(1, len(P) - 1))
        tot = 0.0
        for i in pieces:
            fo = _frame(outp[i])
            if fo is not None:
                tot += fo[3]
        perim = np.linalg.norm(np.roll(P, -1, axis=0) - P, axis=1).sum()
        if abs(tot - area) > rel * max(area, 1e-12) + 1e-3 * res.eps * perim:
            problems.append((f, f"area {tot} != {area}"))
            continue
        if len(pieces) == 1:
            continue
        o = P[0]
        pts = sample_in_polygon(P, n_pts, 1e-6 * np.sqrt(area), rng)
        p2 = np.stack([(pts - o) @ x, (pts - o) @ y], axis=1)
        count = np.zeros(len(pts), int)
        near = np.zeros(len(pts), bool)
        for i in pieces:
            R = outp[i]
            Q2 = np.stack([(R - o) @ x, (R - o) @ y], axis=1)
            ins, d = _inside_2d(p2, Q2)
            count += ins & (d > 1e-7 * np.sqrt(area))
            near |= d <= 1e-7 * np.sqrt(area)
        if ((count != 1) & ~near).any():
            problems.append((f, "overlap or gap"))
    return problems


def t_junctions(scene_V, offsets, corners, res, tol=None):
    """Input edges shared by two input faces (the same two vertices) along which the output
    pieces of the two faces do not run through the same vertices (within ``tol``, default eps):
    a T-junction, where the output mesh would open a crack. Faces thinner than ``tol`` are left
    out. Returns those edges as (face a, face b, inner vertex count on a's side, on b's side)."""
    tol = res.eps if tol is None else tol
    V = np.asarray(scene_V, float)
    offsets, corners = np.asarray(offsets), np.asarray(corners)
    sides = {}
    for f in range(len(offsets) - 1):
        c = corners[offsets[f]:offsets[f + 1]]
        P = V[c]
        area = 0.5 * np.linalg.norm(np.cross(P, np.roll(P, -1, axis=0)).sum(0))
        if area <= tol * np.linalg.norm(np.roll(P, -1, axis=0) - P, axis=1).max():
            continue  # a face thinner than tol covers nothing: no crack can open beside it
        for i in range(len(c)):
            a, b = c[i], c[(i + 1) % len(c)]
            if a != b:  # shared = the same two vertex ids (a soup's faces share none)
                sides.setdefault((min(a, b), max(a, b)), []).append((f, a, b))
    # output edges (end points) of each source face's pieces
    out_e = {}
    src = np.asarray(res.source_face)
    for i in range(len(res.face_offsets) - 1):
        c = res.corner_verts[res.face_offsets[i]:res.face_offsets[i + 1]]
        out_e.setdefault(int(src[i]), []).append(np.stack([c, np.roll(c, -1)], axis=1))
    out_e = {f: (res.vertices[np.concatenate(e)[:, 0]], res.vertices[np.concatenate(e)[:, 1]])
             for f, e in out_e.items()}
    bad = []
    for fs in sides.values():
        if len(fs) != 2 or fs[0][0] == fs[1][0]:
            continue
        (fa, a, b), (fb, a2, _) = fs
        P, Q = V[a], V[b]
        d = Q - P
        L = np.linalg.norm(d)
        ts = []
        for f, sense in ((fa, 1.0), (fb, 1.0 if a2 == a else -1.0)):
            # the ends of the piece edges that run along this edge (split vertices lie on it up
            # to rounding; a vertex a fraction of tol away is an inner point near it), in the
            # sense the face's own outline runs along it (pieces turn like their face): a piece
            # edge along it the other way is the face's outline coming back beside it (a spike
            # of the face thinner than tol), whose vertices are not on this edge
            along = []
            for X in out_e[f]:
                t = (X - P) @ d / (L * L)
                dist = np.linalg.norm(P + t[:, None] * d - X, axis=1)
                along.append((t, (dist <= 1e-3 * tol) & (t * L >= -tol) & ((1 - t) * L >= -tol)))
            on = along[0][1] & along[1][1] & ((along[1][0] - along[0][0]) * sense > 0)
            t = np.unique(np.concatenate([along[0][0][on], along[1][0][on]]))
            ts.append(t[(t * L > tol) & ((1 - t) * L > tol)])
        if len(ts[0]) != len(ts[1]) or (len(ts[0]) and np.abs(ts[0] - ts[1]).max() * L > tol):
            bad.append((fa, fb, len(ts[0]), len(ts[1])))
    return bad
