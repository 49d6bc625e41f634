"""The bpy-free export layer: OBJ and SVG files read back with plain parsers (no code shared
with robust_skeleton.export) and compared with the result and with known areas."""

from __future__ import annotations

import re
import xml.etree.ElementTree as ET

import numpy as np

from robust_skeleton import Scene, Sun, compute_shadows
from robust_skeleton.export import write_obj, write_svg

from .scenes import Builder

SUN = (0.5, 0.0, -1.0)


def _scene():
    """A ground and a 2 x 2 x 2 box on it; under SUN the plan's shadow is [-1, 2] x [-1, 1]."""
    V, F = Builder().grid(-4, -4, 4, 4, 4, 4).box((-1, -1, 0), (1, 1, 2)).arrays()
    return compute_shadows(Scene.from_polygons(V, F), Sun(SUN))


def _signed_area(P):
    P = np.asarray(P, float)
    return 0.5 * np.sum(P[:, 0] * np.roll(P[:, 1], -1) - np.roll(P[:, 0], -1) * P[:, 1])


def _region_area(polys):
    """Area of an even-odd region drawn as outlines and holes of opposite orientation."""
    return abs(sum(_signed_area(P) for P in polys))


def test_obj_groups_read_back(tmp_path):
    res = _scene()
    path = tmp_path / "plan.obj"
    mtl = write_obj(str(path), res)
    V, faces, group = [], [], None
    for line in path.read_text().splitlines():
        tok = line.split()
        if not tok:
            continue
        if tok[0] == "v":
            V.append([float(t) for t in tok[1:4]])
        elif tok[0] == "g":
            group = tok[1]
        elif tok[0] == "f":
            faces.append(([int(t) - 1 for t in tok[1:]], group))
    V = np.array(V)
    assert np.array_equal(V, res.vertices)  # %.17g round-trips float64
    assert len(faces) == res.n_faces
    # every output face once, in its state's group
    want = {tuple(res.corner_verts[res.face_offsets[i]:res.face_offsets[i + 1]]): bool(res.lit[i])
            for i in range(res.n_faces)}
    got = {tuple(c): g == "lit" for c, g in faces}
    assert got == want
    assert {g for _, g in faces} == {"lit", "shadowed"}
    text = open(mtl).read()
    assert "newmtl lit" in text and "newmtl shadowed" in text


def _svg_polys(root, gid):
    ns = {"s": "http://www.w3.org/2000/svg"}
    g = root.find(f".//s:g[@id='{gid}']", ns)
    polys = []
    for p in g.findall("s:path", ns):
        for sub in re.findall(r"M([^MZ]*)Z", p.get("d")):
            pts = re.findall(r"(-?[\d.]+),(-?[\d.]+)", sub)
            polys.append(np.array(pts, float))
    return polys


def test_svg_plan_area_reads_back(tmp_path):
    res = _scene()
    path = tmp_path / "plan.svg"
    drawn = write_svg(str(path), res, px_per_m=10.0)
    root = ET.parse(path).getroot()
    s = float(root.get("data-px-per-m"))
    polys = _svg_polys(root, "shadowed")
    # even-odd parts: an outline and its holes; the footprint and the cast shadow touch: one part
    area = _region_area(polys) / s**2
    assert abs(area - 6.0) < 1e-6 and abs(drawn - 6.0) < 1e-9
    # in plane metres: x from -1 to 2, y from -1 to 1 (the drawing's y axis points down)
    ox, oy = (float(v) for v in root.get("data-origin-m").split())
    P = np.concatenate(polys) / s
    xs, ys = P[:, 0] + ox, oy - P[:, 1]
    assert np.allclose([xs.min(), xs.max(), ys.min(), ys.max()], [-1, 2, -1, 1], atol=1e-6)
    # the lit group: the rest of the ground (64 - 6) and the box top inside the hole (4)
    lit = _region_area(_svg_polys(root, "lit")) / s**2
    assert abs(lit - 62.0) < 1e-6
    assert root.find(".//{http://www.w3.org/2000/svg}g[@id='scale']") is not None
