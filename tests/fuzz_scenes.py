"""Hypothesis strategies for the exactness fuzzer: scenes that look like architecture and CAD, with
every coordinate on the half-integer lattice, and lights with small integer components.

What it builds (each drawn at random, combined at random):
- a ground grid (quads or triangles) at z = 0, or none;
- boxes, each free, stacked on the previous one, abutting it with a coincident face,
  overlapping it, or sunk into the ground;
- walls (vertical quads) with window quads lying exactly on them, some touching the wall's edges;
- slabs on posts, stairs, houses with gabled roofs (pentagonal gable walls);
- concave L- and U-shaped n-gons, flat or extruded;
then, at random, the whole scene as a triangle soup, with random windings, or triangulated.
Lights: suns along small integer vectors (some grazing the walls, some turned by a few eps off
the lattice), point lamps on lattice and half-lattice points, some of
them in the plane of a face or on the line of an edge.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from hypothesis import strategies as st

from .scenes import Builder

SUN_DIRS = [(1, 1, -1), (1, 0, -1), (2, 1, -1), (0, 0, -1), (1, 2, -2), (-1, 1, -1), (0, 1, -1),
            (1, -2, -1), (2, 2, -1), (1, 1, -2), (-2, 1, -2), (1, 0, -2), (3, 1, -1), (1, 1, -3)]

# suns that graze the lattice's walls (|cos| 0.1-0.2 on one wall direction)
GRAZING_DIRS = [(1, 8, -6), (8, 1, -6), (-1, 6, -3), (5, 1, -2)]


def half(lo: int, hi: int):
    """Half-integers in [lo, hi]."""
    return st.integers(2 * lo, 2 * hi).map(lambda k: k / 2)


@dataclass
class FuzzScene:
    V: np.ndarray
    F: list
    light: tuple  # ("sun", direction) or ("point", position)
    label: str

    def __repr__(self) -> str:  # what hypothesis prints for a failing example: enough to rebuild it
        return (f"FuzzScene(V=np.array({self.V.tolist()}), F={self.F}, light={self.light!r}, "
                f"label={self.label!r})")


def load_scene(path) -> FuzzScene:
    """A scene saved as the fuzzer writes it (out/fuzz_failures/, tests/data/*fuzz_scene_*.txt):
    comment lines, then a ``FuzzScene(...)`` expression."""
    with open(path) as f:
        text = "\n".join(line for line in f.read().splitlines() if not line.startswith("#"))
    return eval(text, {"np": np, "FuzzScene": FuzzScene})  # our own data files


class _Boxes:
    def __init__(self):
        self.items = []  # (lo, hi)


@st.composite
def box_near(draw, prev):
    """A box relative to the previous one: stacked, abutting, overlapping, sunk or free."""
    size = (draw(half(1, 3)), draw(half(1, 3)), draw(half(1, 3)))
    mode = draw(st.sampled_from(["free", "stacked", "abut", "overlap", "sunk", "inside"]))
    if prev is None or mode in ("free", "sunk"):
        x0, y0 = draw(half(-4, 3)), draw(half(-4, 3))
        z0 = draw(half(-1, 0)) if mode == "sunk" else draw(st.sampled_from([0.0, 0.0, 0.5, 1.0]))
    else:
        (px0, py0, pz0), (px1, py1, pz1) = prev
        if mode == "stacked":
            x0 = draw(half(int(px0) - 1, int(px1)))
            y0 = draw(half(int(py0) - 1, int(py1)))
            z0 = pz1
        elif mode == "abut":
            axis = draw(st.sampled_from(["x+", "x-", "y+", "y-"]))
            x0 = draw(half(int(px0) - 1, int(px1)))
            y0 = draw(half(int(py0) - 1, int(py1)))
            if axis[0] == "x":
                x0 = px1 if axis == "x+" else px0 - size[0]
            else:
                y0 = py1 if axis == "y+" else py0 - size[1]
            z0 = draw(st.sampled_from([pz0, pz0, 0.0, pz1 - 0.5]))
        elif mode == "inside":  # shares faces with the previous box
            x0, y0, z0 = px0, py0, pz0
            size = (min(size[0], px1 - px0), min(size[1], py1 - py0), size[2])
        else:  # overlap
            x0 = draw(half(int(px0), int(px1)))
            y0 = draw(half(int(py0), int(py1)))
            z0 = draw(half(int(pz0), int(pz1)))
    return (x0, y0, z0), (x0 + size[0], y0 + size[1], z0 + size[2])


def _wall(b: Builder, draw):
    """A vertical quad with window quads lying exactly in its plane."""
    along_x = draw(st.booleans())
    c = draw(half(-3, 3))
    a0 = draw(half(-4, 1))
    a1 = a0 + draw(half(1, 5))
    h = draw(half(1, 3))

    def P(s, z):
        return [s, c, z] if along_x else [c, s, z]

    b.quad(P(a0, 0), P(a1, 0), P(a1, h), P(a0, h))
    for _ in range(draw(st.integers(0, 3))):
        w0 = draw(st.integers(int(2 * a0), int(2 * a1) - 1)) / 2
        w1 = draw(st.integers(int(2 * w0) + 1, int(2 * a1))) / 2
        z0 = draw(st.integers(0, int(2 * h) - 1)) / 2
        z1 = draw(st.integers(int(2 * z0) + 1, int(2 * h))) / 2
        quad = [P(w0, z0), P(w1, z0), P(w1, z1), P(w0, z1)]
        b.quad(*(quad[::-1] if draw(st.booleans()) else quad))


def _slab_on_posts(b: Builder, draw):
    x0, y0 = draw(half(-4, 2)), draw(half(-4, 2))
    x1, y1 = x0 + draw(half(1, 3)), y0 + draw(half(1, 3))
    z = draw(half(1, 3))
    t = draw(st.sampled_from([0.0, 0.5]))
    if t == 0:
        b.quad([x0, y0, z], [x1, y0, z], [x1, y1, z], [x0, y1, z])
    else:
        b.box((x0, y0, z), (x1, y1, z + t))
    for px, py in ((x0, y0), (x1 - 0.5, y0), (x0, y1 - 0.5), (x1 - 0.5, y1 - 0.5)):
        if draw(st.booleans()):
            b.box((px, py, 0), (px + 0.5, py + 0.5, z))


def _stairs(b: Builder, draw):
    x0, y0 = draw(half(-4, 1)), draw(half(-4, 1))
    w = draw(half(1, 2))
    along_x = draw(st.booleans())
    for k in range(draw(st.integers(2, 4))):
        if along_x:
            b.box((x0 + 0.5 * k, y0, 0), (x0 + 0.5 * k + 0.5, y0 + w, 0.5 * (k + 1)))
        else:
            b.box((x0, y0 + 0.5 * k, 0), (x0 + w, y0 + 0.5 * k + 0.5, 0.5 * (k + 1)))


def _house(b: Builder, draw):
    """Walls as a box, a gabled roof: two pentagonal gable walls and two roof quads."""
    x0, y0 = draw(half(-4, 1)), draw(half(-4, 1))
    x1, y1 = x0 + draw(half(1, 3)), y0 + draw(half(1, 3))
    h = draw(half(1, 2))
    r = h + draw(half(1, 2))
    z0 = draw(st.sampled_from([0.0, 0.0, -0.5]))
    xm = 0.5 * (x0 + x1)
    # box walls without top; gable ends at x = const planes? along y: ridge along y at x = xm
    v = [[x0, y0, z0], [x1, y0, z0], [x1, y1, z0], [x0, y1, z0],
         [x0, y0, h], [x1, y0, h], [x1, y1, h], [x0, y1, h], [xm, y0, r], [xm, y1, r]]
    f = [[0, 3, 2, 1],  # floor
         [0, 1, 5, 8, 4],  # gable y0 (pentagon)
         [2, 3, 7, 9, 6],  # gable y1
         [1, 2, 6, 5], [3, 0, 4, 7],  # side walls
         [4, 8, 9, 7], [5, 6, 9, 8]]  # roof
    if draw(st.booleans()):  # the ridge along x instead: swap x and y
        v = [[p[1], p[0], p[2]] for p in v]
        f = [p[::-1] for p in f]
    b.add(v, f)


def _ngon(b: Builder, draw):
    """A concave n-gon, flat on the ground, raised, or extruded as a prism: an L, a U, a keyhole
    (a square with a square hole joined to its outline by a bridge of zero width, as CAD exports
    holes) or a square with a slit from its edge to its centre (zero or 1e-5 wide at its mouth)."""
    x0, y0 = draw(half(-4, 0)), draw(half(-4, 0))
    s = draw(half(1, 2))
    shape = draw(st.sampled_from(["L", "U", "keyhole", "slit"]))
    if shape == "L":
        pts = [(0, 0), (2, 0), (2, 1), (1, 1), (1, 2), (0, 2)]
    elif shape == "U":  # with collinear runs along its base
        pts = [(0, 0), (1, 0), (2, 0), (3, 0), (3, 2), (2, 2), (2, 1), (1, 1), (1, 2), (0, 2)]
    elif shape == "keyhole":  # the hole clockwise, the bridge's two sides on the same points
        pts = [(0, 0), (3, 0), (3, 3), (0, 3), (0, 1.5), (1, 1.5), (1, 2), (2, 2), (2, 1), (1, 1),
               (1, 1.5), (0, 1.5)]
    else:
        w = draw(st.sampled_from([0.0, 1e-5]))
        pts = [(0, 0), (3, 0), (3, 3), (0, 3), (0, 1.5 + w), (1.5, 1.5), (0, 1.5)]
    xy = [(x0 + s * px, y0 + s * py) for px, py in pts]
    z = draw(st.sampled_from([0.0, 0.5, 1.0]))
    n = len(xy)
    if draw(st.booleans()):
        b.add([[x, y, z] for x, y in xy], [list(range(n))])
    else:
        h = draw(half(1, 2))
        v = [[x, y, z] for x, y in xy] + [[x, y, z + h] for x, y in xy]
        f = [list(range(n))[::-1], list(range(n, 2 * n))]
        f += [[i, (i + 1) % n, n + (i + 1) % n, n + i] for i in range(n)]
        b.add(v, f)


@st.composite
def lights(draw, V: np.ndarray, F: list):
    kind = draw(st.sampled_from(["sun", "sun", "point"]))
    if kind == "sun":
        d = np.array(draw(st.sampled_from(SUN_DIRS + GRAZING_DIRS)), dtype=np.float64)
        # near-lattice suns: turned by a few eps per unit of distance, so that shadows miss the
        # lattice's edges and corners by a few eps instead of meeting them exactly
        k = draw(st.sampled_from([0, 0, 1, -1, 3, -3, 10]))
        if k:
            d[draw(st.integers(0, 2))] += k * 2e-5 * np.linalg.norm(d)
        return ("sun", tuple(float(c) for c in d))
    how = draw(st.sampled_from(["lattice", "face_plane", "edge_line"]))
    if how == "lattice":
        p = (draw(half(-4, 4)), draw(half(-4, 4)), draw(half(2, 6)))
    elif how == "face_plane":  # in the plane of a face (above the scene)
        f = F[draw(st.integers(0, len(F) - 1))]
        a = V[f[0]]
        p = (float(a[0]), draw(half(-4, 4)), draw(half(2, 6))) if draw(st.booleans()) else \
            (draw(half(-4, 4)), draw(half(-4, 4)), float(max(a[2], 1.5)))
    else:  # on the line of an edge
        f = F[draw(st.integers(0, len(F) - 1))]
        i = draw(st.integers(0, len(f) - 1))
        a, c = V[f[i]], V[f[(i + 1) % len(f)]]
        k = draw(st.sampled_from([-2.0, -1.0, 2.0, 3.0]))
        p = tuple(float(x) for x in a + k * (c - a))
        if p[2] < 0.5:
            p = (p[0], p[1], float(max(a[2], c[2]) + 2.0))
    return ("point", tuple(float(x) for x in p))


@st.composite
def fuzz_scenes(draw, max_parts: int = 5):
    b = Builder()
    parts = []
    if draw(st.integers(0, 4)) > 0:
        n = draw(st.sampled_from([4, 8]))
        tri = draw(st.booleans())
        b.grid(-4, -4, 4, 4, n, n, tri=tri)
        parts.append(f"ground{n}{'t' if tri else ''}")
    prev = None
    for _ in range(draw(st.integers(1, max_parts))):
        kind = draw(st.sampled_from(["box", "box", "box", "wall", "slab", "stairs", "house", "ngon"]))
        parts.append(kind)
        if kind == "box":
            lo, hi = draw(box_near(prev))
            b.box(lo, hi)
            prev = (lo, hi)
        elif kind == "wall":
            _wall(b, draw)
        elif kind == "slab":
            _slab_on_posts(b, draw)
        elif kind == "stairs":
            _stairs(b, draw)
        elif kind == "house":
            _house(b, draw)
        else:
            _ngon(b, draw)
    V, F = b.arrays()
    form = draw(st.sampled_from(["plain", "plain", "soup", "windings", "triangles"]))
    if form == "soup":
        V = np.concatenate([V[f] for f in F])
        off = np.cumsum([0] + [len(f) for f in F])
        F = [list(range(off[i], off[i + 1])) for i in range(len(F))]
    if form in ("soup", "windings"):
        flips = draw(st.lists(st.booleans(), min_size=len(F), max_size=len(F)))
        F = [f[::-1] if fl else f for f, fl in zip(F, flips, strict=True)]
    if form == "triangles":
        F = [t for f in F for t in ([[f[0], f[k], f[k + 1]] for k in range(1, len(f) - 1)]
                                     if len(f) == 4 else [f])]
    light = draw(lights(V, F))
    return FuzzScene(np.asarray(V, dtype=np.float64), [list(map(int, f)) for f in F], light,
                     "+".join(parts) + f"/{form}")


@st.composite
def resplit_scenes(draw):
    """A fuzz scene split once by its light, as the next scene (what the operator does for a
    second light): its many-vertex concave pieces with collinear runs, under a second light."""
    from robust_skeleton import PointLight, Scene, Sun, compute_shadows

    fs = draw(fuzz_scenes(max_parts=4))
    first = Sun(fs.light[1]) if fs.light[0] == "sun" else PointLight(fs.light[1])
    r = compute_shadows(Scene.from_polygons(fs.V, fs.F), first)
    F = [r.corner_verts[r.face_offsets[i]:r.face_offsets[i + 1]].tolist() for i in range(r.n_faces)]
    light = draw(lights(r.vertices, F))
    return FuzzScene(r.vertices, F, light, f"{fs.label}/resplit{fs.light}")
