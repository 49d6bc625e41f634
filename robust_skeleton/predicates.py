"""Float64 predicates of the robust skeleton: interval Pluecker side tests, stab classification,
vertex slices and the dimension of the line set of a generator set (seed 5.1, 5.2, 5.5, App. C).

All functions are vectorised over leading array axes.
"""

from __future__ import annotations

import numpy as np

from . import _util as U
from . import grouping as G

# a conservative bound of the relative rounding error of the few float64 operations below
_GAMMA = 16 * np.finfo(np.float64).eps

# stab classes (seed 5.5.2)
MISS, FULL, EDGE, VERTEX, MULTI = 0, 1, 2, 3, 4


def plucker(p: np.ndarray, u: np.ndarray) -> np.ndarray:
    """Pluecker coordinates (u, p x u) of the lines through points p with directions u."""
    return np.concatenate([u, U.cross(p, u)], axis=-1)


def side(l1: np.ndarray, l2: np.ndarray) -> np.ndarray:
    """Permuted inner product l1 . l2: zero iff the lines meet (or are parallel)."""
    return np.sum(l1[..., :3] * l2[..., 3:] + l1[..., 3:] * l2[..., :3], axis=-1)


def _cross3(a0, a1, a2, b0, b1, b2):
    """The components of a x b, from the components of a and b (as np.cross computes them)."""
    return a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0


def _norm3(x0, x1, x2):
    return np.sqrt(x0 * x0 + x1 * x1 + x2 * x2)


def _side_parts(p1, u1, p2, u2):
    """Side product of two lines (point, direction; given by their components), its rounding
    bound and |u1 x u2|: the work of :func:`side_interval` and :func:`side_sign`, on components
    so that the hot loops build no (m,3) temporaries (same float64 operations, same results)."""
    d0, d1, d2 = p1[0] - p2[0], p1[1] - p2[1], p1[2] - p2[2]
    c0, c1, c2 = _cross3(*u1, *u2)
    s = d0 * c0 + d1 * c1 + d2 * c2
    mag = _norm3(d0, d1, d2) * _norm3(*u1) * _norm3(*u2)
    return s, _GAMMA * (mag + np.abs(s)), _norm3(c0, c1, c2)


def _split(x):
    return x[..., 0], x[..., 1], x[..., 2]


def side_interval(p1, u1, p2, u2) -> tuple[np.ndarray, np.ndarray]:
    """Interval [lo, hi] that surely holds the exact side product of two lines given by point and
    direction (computed as (p1 - p2) . (u1 x u2), with a rounding-error bound)."""
    s, err, _ = _side_parts(_split(p1), _split(u1), _split(p2), _split(u2))
    return s - err, s + err


def _sign(s, err, cn, eps: float) -> np.ndarray:
    w = eps * cn
    out = np.zeros(np.shape(s), dtype=np.int8)
    out[s - err > w] = 1
    out[s + err < -w] = -1
    return out


def side_sign(p1, u1, p2, u2, eps: float) -> np.ndarray:
    """Epsilon side test: +1 / -1 when the lines pass each other farther than eps apart on that
    side, 0 when they come within eps (the second line is fattened by eps)."""
    return _sign(*_side_parts(_split(p1), _split(u1), _split(p2), _split(u2)), eps)


def classify_stab(
    p: np.ndarray, u: np.ndarray, tri: np.ndarray, real: np.ndarray, eps: float
) -> tuple[np.ndarray, np.ndarray]:
    """Classify lines (p, u) against triangles tri (m,3,3) whose edges flagged ``real`` (m,3) are
    face edges (unflagged edges are diagonals inside a polygon, which never stop a line).

    Returns (class, element): FULL (the face blocks), EDGE (element = triangle edge index 0..2 that
    the line grazes), VERTEX (element = triangle corner 0..2), MULTI (the line lies in the face's
    plane, or the face is smaller than eps) or MISS. Orientation plays no part.
    """
    m = len(tri)
    cls = np.full(m, MISS, dtype=np.int8)
    elem = np.full(m, -1, dtype=np.int8)
    if m == 0:
        return cls, elem
    X = [_split(tri[:, k]) for k in range(3)]  # corner k's components
    pc, uc = _split(p), _split(u)
    a, b, c = X
    n = _cross3(*(b[j] - a[j] for j in range(3)), *(c[j] - a[j] for j in range(3)))
    nn = _norm3(*n)
    un = _norm3(*uc)
    edge = [tuple(X[(k + 1) % 3][j] - X[k][j] for j in range(3)) for k in range(3)]
    diam = np.maximum(np.maximum(_norm3(*edge[2]), _norm3(*edge[0])), _norm3(*edge[1]))
    n3 = np.stack(n, axis=1)
    cosang = np.abs(U.rowdot(n3, u)) / np.maximum(nn * un, 1e-300)
    # line in the face's plane (the face is seen edge-on) or a face smaller than eps
    plane_dist = np.abs(U.rowdot(n3, p - tri[:, 0])) / np.maximum(nn, 1e-300)
    edge_on = cosang * diam <= eps
    tiny = diam <= eps
    multi = (tiny | edge_on) & ((plane_dist <= eps + diam) | tiny)
    s = np.stack([_sign(*_side_parts(pc, uc, X[k], edge[k]), eps) for k in range(3)], axis=1)
    pos = G.row_count(s > 0)
    neg = G.row_count(s < 0)
    zero = s == 0
    inside = ((pos == 0) | (neg == 0)) & ~multi & ~edge_on
    zr = zero & real
    nzr = G.row_count(zr)
    full = inside & (nzr == 0) & ((pos > 0) | (neg > 0))
    cls[full] = FULL
    e1 = inside & (nzr == 1)
    cls[e1] = EDGE
    elem[e1] = np.argmax(zr[e1], axis=1)
    v2 = inside & (nzr >= 2)
    # the corner shared by two grazed edges k and k-1 is corner k
    zz = zr & np.roll(zr, 1, axis=1)
    cls[v2] = VERTEX
    elem[v2] = np.argmax(zz[v2], axis=1)
    cls[multi] = MULTI
    return cls, elem


def stab_slices(
    p: np.ndarray, u: np.ndarray, tri: np.ndarray, cls: np.ndarray, elem: np.ndarray, eps: float
) -> tuple[np.ndarray, np.ndarray]:
    """Angular slice (start, width) of each triangle that the line (p, u) grazes (seed 5.5.4,
    5.5.7): the directions, in the plane orthogonal to u, in which moving the line a little
    sideways makes it pass through the triangle. A half-plane at a grazed edge (class EDGE, elem
    = edge k from corner k to k+1), the corner's sector at a grazed vertex (VERTEX, elem = corner),
    nothing for a triangle seen edge-on, and for a triangle smaller than eps (MULTI) its angular
    extent around the line. Orientation plays no part."""
    m = len(tri)
    ax, ay = U.orthonormal_axes(U.normalize(u))
    rel = tri - p[:, None, :]
    Q = np.stack([np.einsum("mkj,mj->mk", rel, ax), np.einsum("mkj,mj->mk", rel, ay)], axis=2)
    r = np.arange(m)
    k = np.maximum(elem.astype(np.int64), 0)
    q0, q1, q2 = Q[r, k], Q[r, (k + 1) % 3], Q[r, (k + 2) % 3]

    def ang(v):
        return np.arctan2(v[:, 1], v[:, 0])

    TWO_PI = 2 * np.pi
    start = np.zeros(m)
    width = np.zeros(m)
    area2 = U.cross2(Q[:, 1] - Q[:, 0], Q[:, 2] - Q[:, 0])
    scale = G.row_max(U.norm(Q - np.roll(Q, 1, axis=1)))
    flat = np.abs(area2) <= 1e-12 * scale * scale  # seen edge-on: no sideways move enters it
    # a grazed edge: the half-plane on the triangle's side of the edge
    e = q1 - q0
    side = U.cross2(e, q2 - q0)
    ie = (cls == EDGE) & ~flat
    start[ie] = np.where(side[ie] > 0, ang(e[ie]), ang(e[ie]) + np.pi)
    width[ie] = np.pi
    # a grazed vertex: the sector between its two edges
    iv = (cls == VERTEX) & ~flat
    a = Q[r, (k + 2) % 3] - q0
    b = q1 - q0
    wab = np.mod(ang(b) - ang(a), TWO_PI)
    start[iv] = np.where(wab[iv] <= np.pi, ang(a[iv]), ang(b[iv]))
    width[iv] = np.where(wab[iv] <= np.pi, wab[iv], TWO_PI - wab[iv])
    # a triangle smaller than eps (or met in its plane but not flat as seen): its extent
    im = np.flatnonzero((cls == MULTI) & ~flat)
    if im.size:
        Qm = Q[im]
        c = np.stack([U.cross2(Qm[:, j], Qm[:, (j + 1) % 3]) for j in range(3)], axis=1)
        inside = G.row_all(c >= 0) | G.row_all(c <= 0)
        t = np.sort(np.arctan2(Qm[..., 1], Qm[..., 0]), axis=1)
        gaps = np.stack([t[:, 1] - t[:, 0], t[:, 2] - t[:, 1], t[:, 0] + TWO_PI - t[:, 2]], axis=1)
        j = np.argmax(gaps, axis=1)
        rr = np.arange(len(im))
        start[im] = np.where(inside, 0.0, t[rr, (j + 1) % 3])
        width[im] = np.where(inside, TWO_PI, TWO_PI - gaps[rr, j])
    return start, width


def slices_cover(
    group: np.ndarray, start: np.ndarray, width: np.ndarray, n_groups: int, tol: float = 1e-9
) -> np.ndarray:
    """Whether, for each group, the angular slices [start, start + width] cover the full circle."""
    TWO_PI = 2 * np.pi
    s = np.mod(start, TWO_PI)
    e = s + np.clip(width, 0, TWO_PI)
    wrap = e > TWO_PI
    g = np.concatenate([group, group[wrap]])
    s2 = np.concatenate([s, np.zeros(wrap.sum())])
    e2 = np.concatenate([np.minimum(e, TWO_PI), e[wrap] - TWO_PI])
    covered = np.zeros(n_groups, dtype=bool)
    if g.size == 0:
        return covered
    o = G.lexsort2(s2, g)
    g, s2, e2 = g[o], s2[o], e2[o]
    first = np.r_[True, g[1:] != g[:-1]]
    off = g * 10.0
    runmax = np.maximum.accumulate(e2 + off) - off
    prev = np.r_[0.0, runmax[:-1]]
    prev[first] = 0.0
    gap = s2 > prev + tol
    bad = np.zeros(n_groups, dtype=bool)
    np.logical_or.at(bad, g, gap)
    last = np.r_[g[1:] != g[:-1], True]
    endok = np.zeros(n_groups, dtype=bool)
    endok[g[last]] = runmax[last] >= TWO_PI - tol
    present = np.zeros(n_groups, dtype=bool)
    present[g] = True
    covered = present & ~bad & endok
    return covered


def widest_gap(group: np.ndarray, start: np.ndarray, width: np.ndarray, n_groups: int,
               tol: float = 1e-9) -> np.ndarray:
    """For each group, the middle of the widest arc of the circle that its slices [start, start +
    width] leave uncovered (nan for a group that has no slice or whose free arcs are all within
    tol)."""
    TWO_PI = 2 * np.pi
    s = np.mod(start, TWO_PI)
    e = s + np.clip(width, 0, TWO_PI)
    out = np.full(n_groups, np.nan)
    if len(group) == 0:
        return out
    o = G.lexsort2(s, group)
    g, s, e = group[o], s[o], e[o]
    first = np.r_[True, g[1:] != g[:-1]]
    last = np.r_[g[1:] != g[:-1], True]
    off = g * 10.0 * TWO_PI
    runmax = np.maximum.accumulate(e + off) - off
    prev = np.r_[0.0, runmax[:-1]]
    # the arc before each slice starts: from the end of those before it; the first slice's arc
    # comes round from where the group's last slice ends
    end_of = np.zeros(n_groups)
    end_of[g[last]] = runmax[last]
    prev = np.where(first, end_of[g] - TWO_PI, prev)
    gap = s - prev
    best = np.full(n_groups, 0.0)
    np.maximum.at(best, g, gap)
    pick = (gap > tol) & (gap == best[g])
    out[g[pick]] = np.mod(prev[pick] + 0.5 * gap[pick], TWO_PI)
    return out


def vertex_slices(
    u: np.ndarray, v: np.ndarray, prev: np.ndarray, nxt: np.ndarray, convex: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Angular slice (start, width) of each face corner at vertex v, seen along direction u (seed
    5.5.4). prev/nxt are the corner's neighbouring vertices; convex tells whether the corner is
    convex within its own face. Edge-on faces give zero-width slices."""
    ax, ay = U.orthonormal_axes(U.normalize(u))
    a, b = prev - v, nxt - v
    w = U.normalize(a) + U.normalize(b)
    w = np.where(convex[:, None], w, -w)

    def ang(x):
        return np.arctan2(U.rowdot(x, ay), U.rowdot(x, ax))

    ta, tb, tw = ang(a), ang(b), ang(w)
    width_ab = np.mod(tb - ta, 2 * np.pi)
    # sector from a to b (counter-clockwise) contains w ?
    inside = np.mod(tw - ta, 2 * np.pi) <= width_ab
    start = np.where(inside, ta, tb)
    width = np.where(inside, width_ab, 2 * np.pi - width_ab)
    pa = np.hypot(U.rowdot(a, ax), U.rowdot(a, ay))
    pb = np.hypot(U.rowdot(b, ax), U.rowdot(b, ay))
    flat = np.abs(U.cross2(np.stack([U.rowdot(a, ax), U.rowdot(a, ay)], 1),
                           np.stack([U.rowdot(b, ax), U.rowdot(b, ay)], 1))) <= 1e-12 * pa * pb
    width = np.where(flat & (np.abs(np.mod(tb - ta, 2 * np.pi) - np.pi) > 1e-9), 0.0, width)
    return start, width


# ----------------------------------------------------------------- line sets of generators
def point_equations(p: np.ndarray) -> np.ndarray:
    """3 linear Pluecker equations of the lines through point p: m - p x u = 0."""
    px = np.array([[0, -p[2], p[1]], [p[2], 0, -p[0]], [-p[1], p[0], 0]], dtype=np.float64)
    return np.concatenate([-px, np.eye(3)], axis=1)


def direction_equations(d: np.ndarray) -> np.ndarray:
    """Linear Pluecker equations of the lines with direction d: u x d = 0 (rank 2)."""
    dx = np.array([[0, -d[2], d[1]], [d[2], 0, -d[0]], [-d[1], d[0], 0]], dtype=np.float64)
    return np.concatenate([-dx, np.zeros((3, 3))], axis=1)


def edge_equations(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """One linear equation per edge (rows (..., 6)): the line meets the edge's supporting line."""
    e = plucker(a, b - a)
    return np.concatenate([e[..., 3:], e[..., :3]], axis=-1)


def variety_dimension(eqs: np.ndarray, rtol: float = 1e-9) -> np.ndarray:
    """Dimension of the set of real lines satisfying stacked linear equations eqs (..., k, 6):
    the null space of the equations meets the Pluecker quadric u . m = 0 (seed App. C).
    Returns -1 for an empty set."""
    eqs = np.asarray(eqs, dtype=np.float64)
    shp = eqs.shape[:-2]
    A = eqs.reshape(-1, eqs.shape[-2], 6)
    A = A / np.maximum(U.norm(A, keepdims=True), 1e-300)
    # pad to 6 rows so that the SVD gives a full basis of R^6
    if A.shape[1] < 6:
        A = np.concatenate([A, np.zeros((len(A), 6 - A.shape[1], 6))], axis=1)
    _, s, vt = np.linalg.svd(A)
    rank = (s > rtol * np.maximum(s[:, :1], 1e-300)).sum(1)
    k = 6 - rank
    om = np.zeros((6, 6))
    om[:3, 3:] = np.eye(3)
    om[3:, :3] = np.eye(3)
    dims = np.full(len(A), -1, dtype=np.int64)
    for kk in np.unique(k):
        sel = np.flatnonzero(k == kk)
        if kk == 0:
            continue
        N = vt[sel, 6 - kk :, :]  # (n, kk, 6) null space basis rows
        Q = N @ om @ np.transpose(N, (0, 2, 1))
        ev = np.linalg.eigvalsh(Q)
        zero = np.abs(ev) <= 1e-9
        allzero = zero.all(1)
        indef = (ev.max(1) > 1e-9) & (ev.min(1) < -1e-9)
        semidef_sing = zero.any(1)
        d = np.where(allzero, kk - 1, np.where(indef | semidef_sing, kk - 2, -1))
        if kk == 1:
            d = np.where(allzero, 0, -1)
        dims[sel] = d
    return dims.reshape(shp)
