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


def _line_edge_distance(S, D, o, x, y, Q):
    """Smallest 3-D distance between lines S + t D and the edges of polygon Q (2-D in (o, x, y))."""
    A = o + np.outer(Q[:, 0], x) + np.outer(Q[:, 1], y)
    Bq = np.roll(A, -1, axis=0)
    E = Bq - A  # (k,3)
    w0 = S[:, None, :] - A[None]  # (m,k,3)
    a = (D * D).sum(1)[:, None]
    b = (D[:, None, :] * E[None]).sum(2)
    c = (E * E).sum(1)[None]
    dd = (D[:, None, :] * w0).sum(2)
    e = (E[None] * w0).sum(2)
    den = a * c - b * b
    with np.errstate(divide="ignore", invalid="ignore"):
        u = np.where(den > 1e-300, (a * e - b * dd) / den, 0.0)
    u = np.clip(u, 0, 1)
    P = A[None] + E[None] * u[..., None]  # closest point on each edge (for the clipped parameter)
    v = P - S[:, None, :]
    tl = (v * D[:, None, :]).sum(2)
    dist = np.linalg.norm(v - D[:, None, :] * tl[..., None], axis=2)
    return dist.min(1)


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
            o = P[0]
            Q = np.stack([(P - o) @ x, (P - o) @ y], axis=1)
            self.polys.append((o, n, x, y, Q))
            self.source.append(i if source is None else int(source[i]))

    def shadowed(self, S, D, tmax, tmin, margin, planes=None, own_source=None):
        """For points S and unit directions D toward the light: 1 blocked, 0 free, -1 ambiguous
        (the ray passes within margin of a polygon's edge or lies in its plane). ``planes``
        (normals, offsets) of the faces the points lie on: polygons in that same plane never
        block (a face does not shadow itself, nor coplanar faces)."""
        m = len(S)
        blocked = np.zeros(m, bool)
        amb = np.zeros(m, bool)
        for (o, n, x, y, Q), src in zip(self.polys, self.source, strict=True):
            if own_source is not None:
                skip = own_source == src  # a face does not shadow itself
            else:
                skip = np.zeros(m, bool)
            if planes is not None:
                pn, _ = planes
                # the blocker's plane is the sample's own face plane, through the sample point
                own = (np.abs(pn @ n) > 1 - 1e-6) & (np.abs((S - o) @ n) < margin)
            else:
                own = np.zeros(m, bool)
            den = D @ n
            num = (o - S) @ n
            with np.errstate(divide="ignore", invalid="ignore"):
                t = num / den
            par = np.abs(den) < 1e-12
            own = own | skip
            cand = ~par & (t > tmin) & (t < tmax) & ~own
            # rays lying in the polygon's plane are ambiguous if they could touch it
            inplane = par & (np.abs(num) < margin) & ~own
            if not cand.any() and not inplane.any():
                continue
            idx = np.flatnonzero(cand)
            if idx.size:
                X = S[idx] + D[idx] * t[idx, None]
                p = np.stack([(X - o) @ x, (X - o) @ y], axis=1)
                ins, d = _inside_2d(p, Q)
                # ambiguous: the ray line comes within margin of an edge of the polygon in 3-D
                # (for grazing rays this is much less than the in-plane distance)
                near = (d <= margin) | (_line_edge_distance(S[idx], D[idx], o, x, y, Q) <= margin)
                blocked[idx[ins & ~near]] = True
                amb[idx[near]] = True
            ii = np.flatnonzero(inplane)
            if ii.size:
                # a ray lying in the polygon's plane: ambiguous if it meets or nears the polygon
                p0 = np.stack([(S[ii] - o) @ x, (S[ii] - o) @ y], axis=1)
                dd = np.stack([D[ii] @ x, D[ii] @ y], axis=1)
                dd /= np.maximum(np.linalg.norm(dd, axis=1, keepdims=True), 1e-300)
                a_ = Q
                b_ = np.roll(Q, -1, axis=0)
                e_ = b_ - a_
                w = a_[None] - p0[:, None]
                den2 = dd[:, None, 0] * e_[None, :, 1] - dd[:, None, 1] * e_[None, :, 0]
                with np.errstate(divide="ignore", invalid="ignore"):
                    s_ = (w[..., 0] * e_[None, :, 1] - w[..., 1] * e_[None, :, 0]) / den2
                    u_ = (w[..., 0] * dd[:, None, 1] - w[..., 1] * dd[:, None, 0]) / den2
                hit = (s_ > 0) & (u_ >= -1e-9) & (u_ <= 1 + 1e-9)
                # end points close to the ray line (ahead of the origin)
                along = (w * dd[:, None, :]).sum(2)
                perp = np.abs(w[..., 0] * dd[:, None, 1] - w[..., 1] * dd[:, None, 0])
                close = (along > 0) & (perp < margin)
                amb[ii[(hit | close).any(1)]] = True
        out = blocked.astype(int)
        out[amb & ~blocked] = -1
        return out


def check_shadows(scene_V, offsets, corners, res, light, n_per_face=6, margin=None, seed=0,
                  max_faces=None, allow_bad=0, blocker_source=None):
    """Compare every output face's lit flag with brute-force shadow rays from random interior
    points. Returns (checked points, disagreements). Points whose ray is ambiguous are skipped."""
    rng = np.random.default_rng(seed)
    eps = res.eps
    if margin is None:
        margin = 20 * eps
    B = Blockers(scene_V, offsets, corners, blocker_source)
    outp = polygons(res.vertices, res.face_offsets, res.corner_verts)
    faces = np.arange(len(outp))
    if max_faces is not None and len(faces) > max_faces:
        faces = rng.choice(faces, max_faces, replace=False)
    S, F = [], []
    for f in faces:
        pts = sample_in_polygon(outp[f], n_per_face, margin, rng)
        S.append(pts)
        F.append(np.full(len(pts), f))
    S = np.concatenate(S)
    F = np.concatenate(F)
    if light[0] == "sun":
        d = np.asarray(light[1], float)
        d = d / np.linalg.norm(d)
        D = np.broadcast_to(-d, S.shape).copy()
        tmax = np.full(len(S), np.inf)
    else:
        L = np.asarray(light[1], float)
        D = L - S
        dist = np.linalg.norm(D, axis=1)
        D = D / dist[:, None]
        # surfaces within a few eps of the lamp itself do not block it (documented convention)
        tmax = dist - 3 * eps
    # the plane of each sample's output face
    pl_n = np.zeros((len(outp), 3))
    pl_d = np.zeros(len(outp))
    for i, P in enumerate(outp):
        fr = _frame(P)
        if fr is not None:
            pl_n[i] = fr[0]
            pl_d[i] = P.mean(0) @ fr[0]
    src = getattr(res, "source_face", None)
    own = None if src is None else np.asarray(src)[F]
    sh = B.shadowed(S, D, tmax, 2 * eps, margin, planes=(pl_n[F], pl_d[F]), own_source=own)
    ok = sh >= 0
    expect_lit = sh == 0
    got = res.lit[F]
    bad = ok & (expect_lit != got)
    return int(ok.sum()), int(bad.sum()), F[bad]


def check_partition(scene, res, n_pts=40, seed=1, rel=1e-7):
    """Output faces of each input face: same total area, and random points of the input face are
    covered exactly once (no overlap, no gap)."""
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
        tot = 0.0
        for i in pieces:
            fo = _frame(outp[i])
            if fo is not None:
                tot += fo[3]
        if abs(tot - area) > rel * max(area, 1e-12) + 1e-9 * scene.diagonal**2 * 1e-3:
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
