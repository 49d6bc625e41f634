"""Sun-study reports and plan drawings. In: a StudyResult and receivers (named sets of input
faces). Out: areas per receiver (total, lit at each step, with at least the minimum hours) as
rows and CSV, and plans on the ground (world XY) as DXF (ezdxf) and SVG: the shadowed region at
each step and the region with at least the minimum hours, merged across faces."""

from __future__ import annotations

import csv
from dataclasses import dataclass
from xml.sax.saxutils import escape

import numpy as np

from . import _util as U
from .export import projected_faces
from .study import StudyResult


@dataclass
class Receiver:
    """A named set of input faces that the report and the plans measure (an object, a material)."""

    kind: str  # "object", "material", ...
    name: str
    faces: np.ndarray  # bool per input face


@dataclass
class ReportRow:
    """Areas of one receiver, in the scene's units squared (m² for a scene in metres)."""

    kind: str
    name: str
    area: float
    lit_area: np.ndarray  # (T,) lit at each step
    hours_area: float  # with at least the minimum hours of sun
    min_hours: float

    @property
    def hours_share(self) -> float:
        """The share (0-1) of the area with at least the minimum hours (0 for no area)."""
        return self.hours_area / self.area if self.area > 0 else 0.0


def step_labels(times) -> list[str]:
    """Labels of a study's steps from their datetimes: "0900", "0930", ... (one more digit
    pair, the seconds, when two steps would share a label)."""
    labels = [t.strftime("%H%M") for t in times]
    if len(set(labels)) < len(labels):
        labels = [t.strftime("%H%M%S") for t in times]
    return labels


def _check_min_hours(min_hours) -> float:
    h = float(min_hours)
    if not np.isfinite(h) or h < 0:
        raise ValueError(f"min_hours must be a number of hours, not negative, got {min_hours!r}")
    return h


def study_report(st: StudyResult, receivers: list[Receiver], min_hours: float = 2.0) -> list[ReportRow]:
    """One row per receiver: its total area, its lit area at each step, and its area with at
    least ``min_hours`` hours of sun (surface areas of the output faces split from it)."""
    h = _check_min_hours(min_hours)
    A = st.face_areas()
    enough = st.sun_hours >= h - 1e-9
    rows = []
    for r in receivers:
        m = np.asarray(r.faces, bool)[st.source_face]
        rows.append(ReportRow(r.kind, r.name, float(A[m].sum()), A[m] @ st.lit[m].astype(np.float64),
                              float(A[m & enough].sum()), h))
    return rows


def write_report_csv(path: str, rows: list[ReportRow], labels: list[str], unit: str = "m2") -> None:
    """The report as CSV: kind, name, total area, lit area per step, area with at least the
    minimum hours and its share in %, one row per receiver."""
    h = rows[0].min_hours if rows else 0.0
    hl = f"{h:g}h"
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["kind", "name", f"area_{unit}"] + [f"lit_{lb}_{unit}" for lb in labels]
                   + [f"sun_ge_{hl}_{unit}", f"sun_ge_{hl}_percent"])
        for r in rows:
            w.writerow([r.kind, r.name, f"{r.area:.6f}"] + [f"{a:.6f}" for a in r.lit_area]
                       + [f"{r.hours_area:.6f}", f"{100 * r.hours_share:.3f}"])


@dataclass
class Plan:
    """A receiver's plan: its shadowed region at each step and its region with at least the
    minimum hours, projected on the ground (manifold3d CrossSections, world XY)."""

    name: str
    shadow: list
    hours: object


def study_plans(st: StudyResult, receivers: list[Receiver], min_hours: float = 2.0) -> list[Plan]:
    """The plans of the receivers (see :class:`Plan`): unions of their output faces projected
    on world XY (faces seen edge-on, walls, project to nothing)."""
    h = _check_min_hours(min_hours)
    enough = st.sun_hours >= h - 1e-9
    out = []
    for r in receivers:
        m = np.asarray(r.faces, bool)[st.source_face]
        sh = [projected_faces(st.vertices, st.face_offsets, st.corner_verts, m & ~st.lit[:, t])
              for t in range(st.n_steps)]
        out.append(Plan(r.name, sh, projected_faces(st.vertices, st.face_offsets, st.corner_verts,
                                                    m & enough)))
    return out


def _layers(labels, min_hours):
    return [f"shadow_{lb}" for lb in labels], f"sun_ge_{min_hours:g}h".replace(".", "_")


def write_plans_dxf(path: str, plans: list[Plan], labels: list[str], min_hours: float) -> None:
    """The plans as DXF (R2010, metres): layer ``shadow_<label>`` per step and
    ``sun_ge_<h>h`` for the hours region; each receiver's region as closed LWPOLYLINEs (outer
    loops counter-clockwise, holes clockwise) and a solid HATCH, grouped by receiver."""
    import ezdxf
    from ezdxf import units

    doc = ezdxf.new("R2010")
    doc.units = units.M
    msp = doc.modelspace()
    step_layers, hours_layer = _layers(labels, min_hours)
    for i, name in enumerate(step_layers):
        doc.layers.add(name, color=5 + (i % 2))
    doc.layers.add(hours_layer, color=2)
    for k, p in enumerate(plans):
        for layer, cs in list(zip(step_layers, p.shadow, strict=True)) + [(hours_layer, p.hours)]:
            ents = []
            for part in cs.decompose():
                loops = [np.asarray(lp, dtype=np.float64) for lp in part.to_polygons() if len(lp) >= 3]
                if not loops:
                    continue
                hatch = msp.add_hatch(dxfattribs={"layer": layer})
                for lp in loops:
                    ents.append(msp.add_lwpolyline(lp.tolist(), close=True, dxfattribs={"layer": layer}))
                    hatch.paths.add_polyline_path(lp.tolist(), is_closed=True)
                ents.append(hatch)
            if ents:
                doc.groups.new(f"{p.name}|{layer}|{k}").extend(ents)
    doc.saveas(path)


def write_plans_svg(path: str, plans: list[Plan], labels: list[str], min_hours: float,
                    px_per_m: float = 20.0) -> None:
    """The plans as SVG: one ``<g>`` per step (id ``shadow_<label>``) and one for the hours
    region, each holding one ``<g>`` per receiver with one even-odd ``<path>`` per connected
    part, in metres scaled by ``px_per_m`` (y up in the drawing), with a scale bar."""
    step_layers, hours_layer = _layers(labels, min_hours)
    regions = [cs for p in plans for cs in p.shadow + [p.hours] if not cs.is_empty()]
    if regions:
        b = np.array([np.array(cs.bounds()).reshape(2, 2) for cs in regions])
        lo, hi = b[:, 0].min(0), b[:, 1].max(0)
    else:
        lo, hi = np.zeros(2), np.ones(2)
    pad = 0.05 * float(max(hi - lo)) + 1.0
    lo, hi = lo - pad, hi + pad
    s = float(px_per_m)
    w, hgt = (hi - lo) * s

    def pt(q):
        return f"{(q[0] - lo[0]) * s:.4f},{(hi[1] - q[1]) * s:.4f}"

    out = [f'<svg xmlns="http://www.w3.org/2000/svg" width="{w:.2f}" height="{hgt:.2f}" '
           f'viewBox="0 0 {w:.4f} {hgt:.4f}" data-px-per-m="{s}" data-origin-m="{lo[0]:.9g} {hi[1]:.9g}">',
           f"<title>{escape('Exact Shadows: sun study plan')}</title>"]
    layers = [(lay, [p.shadow[t] for p in plans], "#26304d", 0.15) for t, lay in enumerate(step_layers)]
    layers.append((hours_layer, [p.hours for p in plans], "#e8b23a", 0.8))
    for lay, css, colour, opacity in layers:
        out.append(f'<g id="{escape(lay)}" fill="{colour}" fill-opacity="{opacity}" fill-rule="evenodd">')
        for p, cs in zip(plans, css, strict=True):
            out.append(f'<g data-receiver="{escape(p.name, {chr(34): "&quot;"})}">')
            for part in cs.decompose():
                d = " ".join("M " + " L ".join(pt(q) for q in lp) + " Z" for lp in part.to_polygons())
                out.append(f'<path d="{d}"/>')
            out.append("</g>")
        out.append("</g>")
    bar = _bar_length(float(max(hi - lo)))
    x0, y0 = 0.5 * pad * s, hgt - 0.5 * pad * s
    out.append(f'<g id="scale"><path d="M {x0:.4f},{y0:.4f} L {x0 + bar * s:.4f},{y0:.4f}" '
               f'stroke="black" stroke-width="1"/><text x="{x0:.4f}" y="{y0 - 3:.4f}" '
               f'font-size="{max(0.4 * s, 8):.2f}">{bar:g} m</text></g>')
    out.append("</svg>")
    with open(path, "w") as f:
        f.write("\n".join(out) + "\n")


def _bar_length(extent: float) -> float:
    """A round scale-bar length (1, 2 or 5 times a power of ten) near a fifth of the extent."""
    target = max(extent / 5.0, 1e-9)
    p = 10.0 ** np.floor(np.log10(target))
    return float(max(m * p for m in (1, 2, 5) if m * p <= target) if target >= p else p)


def loop_area(loop: np.ndarray) -> float:
    """Signed area of a closed 2-D loop (counter-clockwise positive)."""
    q = np.asarray(loop, dtype=np.float64)
    return 0.5 * float(np.sum(U.cross2(q, np.roll(q, -1, axis=0))))
