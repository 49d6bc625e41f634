"""Scene builders for the tests: (vertices, polygons) lists, built in code."""

from __future__ import annotations

import numpy as np


class Builder:
    def __init__(self):
        self.V: list = []
        self.F: list = []

    def add(self, verts, polys):
        b = len(self.V)
        self.V += [list(map(float, v)) for v in verts]
        self.F += [[b + i for i in p] for p in polys]
        return self

    def quad(self, a, b, c, d):
        return self.add([a, b, c, d], [[0, 1, 2, 3]])

    def grid(self, x0, y0, x1, y1, nx, ny, z=0.0, tri=False):
        xs = np.linspace(x0, x1, nx + 1)
        ys = np.linspace(y0, y1, ny + 1)
        verts = [[x, y, z] for y in ys for x in xs]
        polys = []
        for j in range(ny):
            for i in range(nx):
                a = j * (nx + 1) + i
                b, c, d = a + 1, a + nx + 2, a + nx + 1
                if tri:
                    polys += [[a, b, c], [a, c, d]]
                else:
                    polys.append([a, b, c, d])
        return self.add(verts, polys)

    def box(self, lo, hi, soup=False, flip=()):
        x0, y0, z0 = lo
        x1, y1, z1 = hi
        v = [[x0, y0, z0], [x1, y0, z0], [x1, y1, z0], [x0, y1, z0],
             [x0, y0, z1], [x1, y0, z1], [x1, y1, z1], [x0, y1, z1]]
        f = [[0, 3, 2, 1], [4, 5, 6, 7], [0, 1, 5, 4], [1, 2, 6, 5], [2, 3, 7, 6], [3, 0, 4, 7]]
        f = [p[::-1] if i in flip else p for i, p in enumerate(f)]
        if soup:
            for p in f:
                self.add([v[i] for i in p], [[0, 1, 2, 3]])
            return self
        return self.add(v, f)

    def random_boxes(self, rng, n, half=8.0):
        """n boxes of random size at random places in [-half, half]^2, from 0.3 below the ground
        to 2 above; about 30 % of them as soups."""
        for _ in range(n):
            c = rng.uniform(-half, half, 2)
            s = rng.uniform(0.3, 1.5, 3)
            z0 = rng.uniform(-0.3, 2.0)
            self.box((c[0], c[1], z0), (c[0] + s[0], c[1] + s[1], z0 + s[2]), soup=bool(rng.random() < 0.3))
        return self

    def icosphere(self, center, r, sub=1):
        t = (1 + 5**0.5) / 2
        v = [[-1, t, 0], [1, t, 0], [-1, -t, 0], [1, -t, 0], [0, -1, t], [0, 1, t], [0, -1, -t],
             [0, 1, -t], [t, 0, -1], [t, 0, 1], [-t, 0, -1], [-t, 0, 1]]
        f = [[0, 11, 5], [0, 5, 1], [0, 1, 7], [0, 7, 10], [0, 10, 11], [1, 5, 9], [5, 11, 4],
             [11, 10, 2], [10, 7, 6], [7, 1, 8], [3, 9, 4], [3, 4, 2], [3, 2, 6], [3, 6, 8],
             [3, 8, 9], [4, 9, 5], [2, 4, 11], [6, 2, 10], [8, 6, 7], [9, 8, 1]]
        v = [list(np.array(p) / np.linalg.norm(p)) for p in v]
        for _ in range(sub):
            cache = {}
            nf = []

            def mid(a, b):
                k = (min(a, b), max(a, b))
                if k not in cache:
                    m = np.array(v[a]) + np.array(v[b])
                    v.append(list(m / np.linalg.norm(m)))
                    cache[k] = len(v) - 1
                return cache[k]

            for a, b, c in f:
                ab, bc, ca = mid(a, b), mid(b, c), mid(c, a)
                nf += [[a, ab, ca], [b, bc, ab], [c, ca, bc], [ab, bc, ca]]
            f = nf
        v = [list(np.array(center) + r * np.array(p)) for p in v]
        return self.add(v, f)

    def arrays(self):
        return np.array(self.V, dtype=np.float64), self.F


def city_block(nx: int = 12, ny: int = 12, seed: int = 0):
    """The benchmark's city (bench/scenes.py) at nx x ny: a ground of unit quads, and a box of
    1.5 x 1.5 and a random whole height from 1 to 5 on every 2 x 2 lot. (vertices, polygons)."""
    rng = np.random.default_rng(seed)
    b = Builder().grid(-nx, -ny, nx, ny, 2 * nx, 2 * ny)
    for i in range(nx):
        for j in range(ny):
            x0, y0 = -nx + 2 * i + 0.25, -ny + 2 * j + 0.25
            b.box((x0, y0, 0.0), (x0 + 1.5, y0 + 1.5, float(rng.integers(1, 6))))
    return b.arrays()
