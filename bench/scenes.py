"""Benchmark scenes: bunny field, procedural forest, city of aligned blocks."""

from __future__ import annotations

import os

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
MESHES = os.path.join(HERE, "..", "..", "shared", "meshes")


def read_off(path):
    with open(path) as f:
        tok = f.read().split()
    assert tok[0].upper() == "OFF"
    nv, nf = int(tok[1]), int(tok[2])
    V = np.array(tok[4 : 4 + 3 * nv], dtype=np.float64).reshape(nv, 3)
    rest = np.array(tok[4 + 3 * nv :], dtype=np.int64)
    # assume triangles (bunny); general polygons handled by walking the counts
    if (rest[::4][:nf] == 3).all() and len(rest) >= 4 * nf:
        F = rest[: 4 * nf].reshape(nf, 4)[:, 1:]
        off = np.arange(0, 3 * nf + 1, 3)
        return V, off, F.ravel()
    polys, i = [], 0
    for _ in range(nf):
        k = rest[i]
        polys.append(rest[i + 1 : i + 1 + k])
        i += 1 + k
    off = np.r_[0, np.cumsum([len(p) for p in polys])]
    return V, off, np.concatenate(polys)


def _merge(parts):
    Vs, cvs = [], []
    nv = 0
    o = [np.array([0])]
    base = 0
    for V, off, cv in parts:
        Vs.append(V)
        cvs.append(cv + nv)
        nv += len(V)
        o.append(off[1:] + base)
        base += off[-1]
    return np.concatenate(Vs), np.concatenate(o), np.concatenate(cvs)


def ground(n, size, z=0.0):
    xs = np.linspace(-size, size, n + 1)
    X, Y = np.meshgrid(xs, xs)
    V = np.stack([X.ravel(), Y.ravel(), np.full(X.size, z)], 1)
    a = (np.arange(n)[None, :] + (n + 1) * np.arange(n)[:, None]).ravel()
    F = np.stack([a, a + 1, a + n + 2, a + n + 1], 1)
    return V, np.arange(0, 4 * len(F) + 1, 4), F.ravel()


def rot(rng):
    q = rng.normal(size=4)
    q /= np.linalg.norm(q)
    w, x, y, z = q
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


def bunny_field(copies=6, seed=0):
    V, off, cv = read_off(os.path.join(MESHES, "bunny00.off"))
    V = V - V.mean(0)
    V /= np.abs(V).max()
    rng = np.random.default_rng(seed)
    parts = [ground(40, 3.5)]
    for i in range(copies):
        R = rot(rng)
        c = np.array([(i % 3 - 1) * 1.6, (i // 3 - 0.5) * 1.7, 0.0]) + rng.uniform(-0.3, 0.3, 3)
        W = V @ R.T
        c[2] = -W[:, 2].min() - rng.uniform(0.1, 0.3)  # partly sunk into the ground
        parts.append((W + c, off, cv))
    return _merge(parts)


def forest(n_trees=29, seed=0):
    """Trees of thin branches (8-sided tubes in 4 rings) and small bent leaves (3x3 quad grids),
    about 200k faces; silhouette ratio near the seed's trees."""
    rng = np.random.default_rng(seed)
    parts = [ground(60, 30)]
    for _ in range(n_trees):
        base = np.r_[rng.uniform(-25, 25, 2), 0.0]
        Vb, Fb = [], []

        def tube(a, b, r, sides=8, rings=4):
            d = b - a
            d /= np.linalg.norm(d)
            t = np.cross(d, [0.3, 0.5, 0.8])
            t /= np.linalg.norm(t)
            s = np.cross(d, t)
            k = len(Vb)
            for i in range(rings + 1):
                p = a + (b - a) * i / rings
                for j in range(sides):
                    ang = 2 * np.pi * j / sides
                    Vb.append(p + r * (np.cos(ang) * t + np.sin(ang) * s))
            for i in range(rings):
                for j in range(sides):
                    j2 = (j + 1) % sides
                    Fb.append([k + i * sides + j, k + i * sides + j2, k + (i + 1) * sides + j2,
                               k + (i + 1) * sides + j])

        def leaf(c):
            u = rng.normal(size=3)
            u /= np.linalg.norm(u)
            w = np.cross(u, rng.normal(size=3))
            w /= np.linalg.norm(w)
            nrm = np.cross(u, w)
            k = len(Vb)
            s = 0.08
            for i in range(4):
                for j in range(4):
                    bend = 0.01 * ((i - 1.5) ** 2 + (j - 1.5) ** 2)
                    Vb.append(c + s * ((i - 1.5) * u + (j - 1.5) * w) + bend * nrm)
            for i in range(3):
                for j in range(3):
                    a0 = k + 4 * i + j
                    Fb.append([a0, a0 + 4, a0 + 5, a0 + 1])

        def grow(p, d, length, r, depth):
            q = p + d * length
            tube(p, q, r)
            if depth == 0:
                for _ in range(4):
                    leaf(q + rng.normal(0, 0.3, 3))
                return
            for _ in range(3):
                nd = d + rng.normal(0, 0.6, 3)
                nd /= np.linalg.norm(nd)
                grow(q, nd, length * 0.7, r * 0.6, depth - 1)

        grow(base, np.array([0, 0, 1.0]), 2.5, 0.15, 4)
        Vb = np.array(Vb)
        Fb = np.array(Fb)
        parts.append((Vb, np.arange(0, 4 * len(Fb) + 1, 4), Fb.ravel()))
    return _merge(parts)


def city(nx=60, ny=60, seed=0):
    rng = np.random.default_rng(seed)
    parts = [ground(2 * nx, nx)]
    boxes = []
    for i in range(nx):
        for j in range(ny):
            x0, y0 = -nx + 2 * i + 0.25, -ny + 2 * j + 0.25
            h = float(rng.integers(1, 6))
            boxes.append((x0, y0, x0 + 1.5, y0 + 1.5, h))
    b = np.array(boxes)
    n = len(b)
    x0, y0, x1, y1, h = b.T
    z = np.zeros(n)
    V = np.stack([np.stack(c, 1) for c in (
        (x0, y0, z), (x1, y0, z), (x1, y1, z), (x0, y1, z), (x0, y0, h), (x1, y0, h), (x1, y1, h), (x0, y1, h)
    )], 1).reshape(-1, 3)
    f = np.array([[0, 3, 2, 1], [4, 5, 6, 7], [0, 1, 5, 4], [1, 2, 6, 5], [2, 3, 7, 6], [3, 0, 4, 7]])
    F = (f[None] + 8 * np.arange(n)[:, None, None]).reshape(-1, 4)
    parts.append((V, np.arange(0, 4 * len(F) + 1, 4), F.ravel()))
    return _merge(parts)


def room(seed=0):
    """A furnished room (walls, floor, ceiling, tables, chairs, shelves) with two bunnies on a table."""
    rng = np.random.default_rng(seed)
    parts = [ground(40, 5.0), ground(40, 5.0, z=3.0)]
    boxes = [(-5, -5, 0, -4.9, 5, 3), (4.9, -5, 0, 5, 5, 3), (-5, -5, 0, 5, -4.9, 3), (-5, 4.9, 0, 5, 5, 3)]
    for tx, ty in ((-2, -2), (2, 1.5)):
        boxes.append((tx - 1, ty - 0.6, 0.75, tx + 1, ty + 0.6, 0.8))
        for lx in (-0.95, 0.9):
            for ly in (-0.55, 0.5):
                boxes.append((tx + lx, ty + ly, 0, tx + lx + 0.05, ty + ly + 0.05, 0.75))
    for _ in range(8):
        cx, cy = rng.uniform(-4, 4, 2)
        boxes.append((cx, cy, 0, cx + 0.45, cy + 0.45, 0.45))
        boxes.append((cx, cy, 0.45, cx + 0.45, cy + 0.05, 0.95))
    for i in range(5):
        boxes.append((-4.8, -3 + i * 1.2, 0, -4.4, -2 + i * 1.2, 2.2))
    b = np.array(boxes, dtype=float)
    n = len(b)
    x0, y0, z0, x1, y1, z1 = b.T
    corners = ((x0, y0, z0), (x1, y0, z0), (x1, y1, z0), (x0, y1, z0),
               (x0, y0, z1), (x1, y0, z1), (x1, y1, z1), (x0, y1, z1))
    V = np.stack([np.stack(c, 1) for c in corners], 1).reshape(-1, 3)
    f = np.array([[0, 3, 2, 1], [4, 5, 6, 7], [0, 1, 5, 4], [1, 2, 6, 5], [2, 3, 7, 6], [3, 0, 4, 7]])
    F = (f[None] + 8 * np.arange(n)[:, None, None]).reshape(-1, 4)
    parts.append((V, np.arange(0, 4 * len(F) + 1, 4), F.ravel()))
    Vb, ob, cb = read_off(os.path.join(MESHES, "bunny00.off"))
    Vb = Vb - Vb.mean(0)
    Vb *= 0.35 / np.abs(Vb).max()
    for c in ((-2.4, -2.0), (-1.5, -1.9)):
        W = Vb @ rot(rng).T
        parts.append((W + [c[0], c[1], 0.8 - W[:, 2].min()], ob, cb))
    return _merge(parts)


def bunny_field2():
    return bunny_field(copies=2)


def bunny_field4():
    return bunny_field(copies=4)
