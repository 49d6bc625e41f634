"""Export a ShadowResult without Blender: OBJ with lit / shadowed groups, and SVG of the shadow
outlines projected on a plane (a plan drawing). In: a ShadowResult. Out: files."""

from __future__ import annotations

import os
from xml.sax.saxutils import escape

import numpy as np

from . import _util as U
from . import grouping as G
from .result import ShadowResult

# Kd colours of the two OBJ materials
_MATERIALS = {"lit": (0.95, 0.85, 0.6), "shadowed": (0.15, 0.18, 0.3)}


def write_obj(path: str, res: ShadowResult, title: str = "Exact Shadows") -> str:
    """Write ``path`` (.obj) with groups and materials ``lit`` and ``shadowed`` (an .mtl of the
    same name next to it). Returns the .mtl path."""
    mtl = os.path.splitext(path)[0] + ".mtl"
    corners = res.corner_verts.astype(np.int64) + 1  # OBJ counts from 1
    with open(path, "w") as f:
        f.write(f"# {title}: {res.n_faces} faces, {int(res.lit.sum())} lit\n")
        f.write(f"mtllib {os.path.basename(mtl)}\n")
        np.savetxt(f, res.vertices, fmt="v %.17g %.17g %.17g")
        for state, name in ((True, "lit"), (False, "shadowed")):
            faces = np.flatnonzero(res.lit == state)
            if not len(faces):
                continue
            f.write(f"g {name}\nusemtl {name}\n")
            f.writelines(
                "f " + " ".join(map(str, corners[res.face_offsets[i]:res.face_offsets[i + 1]])) + "\n"
                for i in faces
            )
    with open(mtl, "w") as f:
        for name, kd in _MATERIALS.items():
            f.write(f"newmtl {name}\nKd {kd[0]} {kd[1]} {kd[2]}\n")
    return mtl


def plane_axes(normal) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(normal, x axis, y axis) of a drawing plane; for the ground (0, 0, 1) x is +X and y is +Y."""
    n = np.asarray(normal, dtype=np.float64)
    n = n / np.linalg.norm(n)
    if abs(n[2]) > 1 - 1e-12:
        x = np.array([1.0, 0.0, 0.0])
        y = np.cross(n, x)
        return n, x, y
    x, y = U.orthonormal_axes(n[None, :])
    return n, x[0], y[0]


def projected_region(res: ShadowResult, lit: bool = False, normal=(0.0, 0.0, 1.0), origin=(0.0, 0.0, 0.0)):
    """The union of the output faces of one state (shadowed by default) projected along
    ``normal`` onto the plane through ``origin``, as a manifold3d CrossSection in plane
    coordinates (faces seen edge-on project to nothing)."""
    return projected_faces(res.vertices, res.face_offsets, res.corner_verts, res.lit == lit, normal, origin)


def projected_faces(V, face_offsets, corner_verts, mask, normal=(0.0, 0.0, 1.0), origin=(0.0, 0.0, 0.0)):
    """The union of the polygons flagged in ``mask`` projected along ``normal`` onto the plane
    through ``origin``: a manifold3d CrossSection in plane coordinates (metres for a scene in
    metres; polygons seen edge-on project to nothing)."""
    from manifold3d import CrossSection, FillRule, OpType

    n, x, y = plane_axes(normal)
    P = np.asarray(V, dtype=np.float64) - np.asarray(origin, dtype=np.float64)
    xy = np.stack([P @ x, P @ y], axis=1)
    offs = np.asarray(face_offsets)
    faces = np.flatnonzero(mask)
    if not len(faces):
        return CrossSection()
    corners, k = G.csr_gather(offs, faces)
    q = xy[corner_verts[corners]]
    row = np.repeat(np.arange(len(faces)), k)
    sub = G.offsets_from_sizes(k)
    nxt = G.next_in_rows(sub)
    a = 0.5 * np.bincount(row, weights=U.cross2(q, q[nxt]), minlength=len(faces))
    span = np.maximum(np.maximum.reduceat(q, sub[:-1]) - np.minimum.reduceat(q, sub[:-1]), 0).max(1)
    keep = np.abs(a) > 1e-12 * np.maximum(span, 1e-300) ** 2
    loops = [lp if ai > 0 else lp[::-1]
             for lp, ai, kp in zip(np.split(q, sub[1:-1]), a, keep, strict=True) if kp]
    if not loops:
        return CrossSection()
    # polygons that do not overlap in 3-D may overlap in projection: union, not even-odd
    return CrossSection.batch_boolean([CrossSection([lp], fillrule=FillRule.Positive) for lp in loops],
                                      OpType.Add)


def write_svg(path: str, res: ShadowResult, normal=(0.0, 0.0, 1.0), origin=(0.0, 0.0, 0.0),
              px_per_m: float = 20.0, with_lit: bool = True) -> float:
    """Write ``path`` (.svg): the shadowed region (and the lit one, when ``with_lit``) projected on
    a plane, one ``<g>`` per state with one even-odd ``<path>`` per connected part, in plane
    metres scaled by ``px_per_m`` (y up in the drawing), with a 1 m scale bar. Returns the
    shadowed area drawn (m²)."""
    regions = {"shadowed": projected_region(res, False, normal, origin)}
    if with_lit:
        regions["lit"] = projected_region(res, True, normal, origin)
    boxes = [np.array(r.bounds()).reshape(2, 2) for r in regions.values() if not r.is_empty()]
    if boxes:
        lo = np.min([b[0] for b in boxes], axis=0)
        hi = np.max([b[1] for b in boxes], axis=0)
    else:
        lo, hi = np.zeros(2), np.ones(2)
    pad = 0.05 * float(max(hi - lo)) + 1.0
    lo, hi = lo - pad, hi + pad
    w, h = (hi - lo) * px_per_m
    s = px_per_m

    def pt(p):
        return f"{(p[0] - lo[0]) * s:.4f},{(hi[1] - p[1]) * s:.4f}"

    out = [f'<svg xmlns="http://www.w3.org/2000/svg" width="{w:.2f}" height="{h:.2f}" '
           f'viewBox="0 0 {w:.4f} {h:.4f}" data-px-per-m="{s}" data-origin-m="{lo[0]:.9g} {hi[1]:.9g}">',
           f"<title>{escape('Exact Shadows: plan of the shadowed region')}</title>"]
    colours = {"shadowed": "#26304d", "lit": "#f2d99a"}
    for name in ("lit", "shadowed"):
        if name not in regions:
            continue
        out.append(f'<g id="{name}" fill="{colours[name]}" fill-rule="evenodd" stroke="none">')
        for part in regions[name].decompose():
            d = " ".join("M " + " L ".join(pt(p) for p in loop) + " Z" for loop in part.to_polygons())
            out.append(f'<path d="{d}"/>')
        out.append("</g>")
    # scale bar: 1 m
    x0, y0 = 0.5 * pad * s, h - 0.5 * pad * s
    out.append(f'<g id="scale"><path d="M {x0:.4f},{y0:.4f} L {x0 + s:.4f},{y0:.4f}" stroke="black" '
               f'stroke-width="1"/><text x="{x0:.4f}" y="{y0 - 3:.4f}" '
               f'font-size="{0.4 * s:.2f}">1 m</text></g>')
    out.append("</svg>")
    with open(path, "w") as f:
        f.write("\n".join(out) + "\n")
    return float(regions["shadowed"].area())
