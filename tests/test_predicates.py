"""Unit tests of the float64 predicates (interval Pluecker side tests, stabs, slices, dimensions)."""

from __future__ import annotations

import numpy as np

from robust_skeleton import predicates as P


def test_side_sign_and_interval():
    # line along x through the origin vs a line along y at height z: side sign follows z
    p1, u1 = np.array([[0.0, 0, 0]]), np.array([[1.0, 0, 0]])
    for z, want in ((1.0, -1), (-1.0, 1), (1e-9, 0), (-1e-9, 0)):
        p2, u2 = np.array([[0.0, 0, z]]), np.array([[0.0, 1, 0]])
        s = P.side_sign(p1, u1, p2, u2, eps=1e-6)
        assert s[0] == want
        # the Pluecker product agrees with the point/direction form
        assert np.sign(P.side(P.plucker(p1, u1), P.plucker(p2, u2))[0]) == np.sign(-z)
        lo, hi = P.side_interval(p1, u1, p2, u2)
        assert lo[0] <= -z <= hi[0]
    # opposite signs for lines passing on either side
    a = P.side_sign(p1, u1, np.array([[0, 0, 1.0]]), np.array([[0, 1.0, 0]]), 1e-6)
    b = P.side_sign(p1, u1, np.array([[0, 0, -1.0]]), np.array([[0, 1.0, 0]]), 1e-6)
    assert a[0] == -b[0] != 0


def test_side_interval_holds_exact_value_on_hard_inputs():
    rng = np.random.default_rng(3)
    p1 = rng.normal(size=(1000, 3)) * 1e3
    u1 = rng.normal(size=(1000, 3))
    p2 = p1 + rng.normal(size=(1000, 3)) * 1e-10
    u2 = rng.normal(size=(1000, 3))
    lo, hi = P.side_interval(p1, u1, p2, u2)
    from fractions import Fraction as Fr

    for i in range(0, 1000, 50):
        d = [Fr(float(a)) - Fr(float(b)) for a, b in zip(p1[i], p2[i], strict=True)]
        a, b = [Fr(float(x)) for x in u1[i]], [Fr(float(x)) for x in u2[i]]
        c = [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
        ex = sum(x * y for x, y in zip(d, c, strict=True))
        assert Fr(float(lo[i])) <= ex <= Fr(float(hi[i]))


def test_stab_classification():
    tri = np.array([[[0.0, 0, 0], [1, 0, 0], [0, 1, 0]]])
    real = np.array([[True, True, True]])
    d = np.array([[0.0, 0, -1]])
    cases = {
        (0.2, 0.2): P.FULL,
        (0.5, 0.0): P.EDGE,
        (0.0, 0.0): P.VERTEX,
        (2.0, 2.0): P.MISS,
        (0.5, 0.5): P.EDGE,  # hypotenuse
    }
    for (x, y), want in cases.items():
        c, e = P.classify_stab(np.array([[x, y, 5.0]]), d, tri, real, 1e-6)
        assert c[0] == want, (x, y, c[0])
    # grazing a diagonal (not a face edge) is a full stab
    c, _ = P.classify_stab(np.array([[0.5, 0.5, 5.0]]), d, tri, np.array([[True, False, True]]), 1e-6)
    assert c[0] == P.FULL
    # a line in the face's plane, and a face smaller than eps, are multi stabs
    c, _ = P.classify_stab(np.array([[-1.0, 0.3, 0]]), np.array([[1.0, 0, 0]]), tri, real, 1e-6)
    assert c[0] == P.MULTI
    c, _ = P.classify_stab(np.array([[0.0, 0, 1]]), d, tri * 1e-8, real, 1e-6)
    assert c[0] == P.MULTI
    # orientation plays no part
    c1, _ = P.classify_stab(np.array([[0.2, 0.2, 5.0]]), d, tri[:, ::-1], real, 1e-6)
    c2, _ = P.classify_stab(np.array([[0.2, 0.2, -5.0]]), -d, tri, real, 1e-6)
    assert c1[0] == c2[0] == P.FULL


def _fan(n_faces, missing=0):
    """Corners of a fan of faces around the origin in the z=0 plane (seen along z)."""
    ang = np.linspace(0, 2 * np.pi, n_faces + 1)
    pv, nx = [], []
    for i in range(n_faces - missing):
        nx.append([np.cos(ang[i]), np.sin(ang[i]), 0.0])
        pv.append([np.cos(ang[i + 1]), np.sin(ang[i + 1]), 0.0])
    m = len(pv)
    return np.zeros((m, 3)), np.array(pv), np.array(nx)


def test_vertex_slices_cover_full_circle():
    u = np.array([[0.0, 0, 1]])
    v, pv, nx = _fan(6)
    s, w = P.vertex_slices(np.repeat(u, len(v), 0), v, pv, nx, np.ones(len(v), bool))
    assert np.allclose(w.sum(), 2 * np.pi)
    assert P.slices_cover(np.zeros(len(v), int), s, w, 1)[0]
    v, pv, nx = _fan(6, missing=1)
    s, w = P.vertex_slices(np.repeat(u, len(v), 0), v, pv, nx, np.ones(len(v), bool))
    assert not P.slices_cover(np.zeros(len(v), int), s, w, 1)[0]
    # seen edge-on, the slices have no width: they cannot block
    s, w = P.vertex_slices(np.repeat([[1.0, 0, 0]], len(v), 0), v, pv, nx, np.ones(len(v), bool))
    assert np.all(w <= 1e-9) or not P.slices_cover(np.zeros(len(v), int), s, w, 1)[0]


def test_widest_gap_is_the_middle_of_the_widest_uncovered_arc():
    """Per group: the middle of the widest arc its slices leave free, across 0 too; nan when
    the slices cover the circle."""
    tau = 2 * np.pi
    g = np.array([0, 0, 1, 1, 2, 2, 3])
    s = np.array([0.0, np.pi + 0.2, 0.5, 3.0, 1.0, 1.0 + np.pi, 2.0])
    w = np.array([np.pi, np.pi - 0.2, 2.0, 3.0, np.pi, np.pi, 0.5])
    mid = P.widest_gap(g, s, w, 4)
    # group 0: free (pi, pi + 0.2); group 1: free (6, 2 pi + 0.5), the wider of two, across 0
    assert np.isclose(mid[0], np.pi + 0.1)
    assert np.isclose(np.mod(mid[1] - (6.0 + (tau + 0.5 - 6.0) / 2), tau), 0.0, atol=1e-12)
    assert np.isnan(mid[2])
    assert np.isclose(mid[3], np.mod(2.5 + (tau - 0.5) / 2, tau))


def test_variety_dimension():
    d = np.array([0.0, 0, 1])
    sun = P.direction_equations(d)
    e = P.edge_equations(np.array([[0.0, 0, 0]]), np.array([[1.0, 0, 0]]))[0]
    e_par = P.edge_equations(np.array([[0.0, 0, 0]]), np.array([[0.0, 0, 1]]))[0]
    e2 = P.edge_equations(np.array([[0.0, 1, 1]]), np.array([[1.0, 1, 3]]))[0]
    v = P.point_equations(np.array([0.5, 0.5, 0.5]))
    cases = [
        (sun, 2),  # all lines of one direction
        (np.vstack([sun, e]), 1),  # sun + edge: an arc
        (np.vstack([sun, e_par]), 2),  # an edge along the light: not an arc
        (np.vstack([sun, e, e2]), 0),  # sun + 2 edges: a node
        (v, 2),  # lines through a point
        (np.vstack([v, e]), 1),  # lamp + edge
        (np.vstack([sun, v]), 0),  # sun + vertex: a node
        (np.vstack([e]), 3),
    ]
    for eqs, want in cases:
        assert P.variety_dimension(eqs[None])[0] == want, (eqs.shape, want)
