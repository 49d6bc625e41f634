"""The sun-study job, shared by the operator, the CLI command and the headless script: read the
scene, run robust_skeleton.sun_study once for all steps, write the results (FACE FLOAT
``sun_hours``, optionally one FACE BOOLEAN per step), the report (panel, CSV) and the plans (DXF,
SVG). Nothing is changed before the core has succeeded, so an error leaves the scene as it was."""

from __future__ import annotations

import datetime as dt
import os
import re
import time
from dataclasses import dataclass, field

import bpy
import numpy as np

from ..robust_skeleton import Sun, study_times, sun_direction, sun_study
from ..robust_skeleton.reports import (
    Receiver,
    step_labels,
    study_plans,
    study_report,
    write_plans_dxf,
    write_plans_svg,
    write_report_csv,
)
from .adapter import JobError, write_results
from .job import _locate, _unique_name, check_options, place_results, read_checked, scene_of


@dataclass
class StudyOptions:
    """A day's study: local clock times from ``start`` to ``end`` every ``step`` minutes on
    ``date``, at ``latitude``/``longitude`` (degrees), clock at UTC + ``utc_offset`` hours,
    true north ``north_offset`` degrees clockwise from +Y."""

    date: str = "2027-03-21"
    start: str = "08:00"
    end: str = "16:00"
    step: float = 30.0
    latitude: float = 51.5
    longitude: float = -0.13
    utc_offset: float = 0.0
    north_offset: float = 0.0
    min_hours: float = 2.0
    targets: str = "VISIBLE"
    output: str = "NEW"
    eps: float = 0.0
    per_step: bool = False
    hours_attribute: str = "sun_hours"
    boundary_attribute: str = "shadow_boundary"
    csv: str = ""
    dxf: str = ""
    svg: str = ""


def parse_date(s: str) -> dt.date:
    try:
        return dt.date.fromisoformat(str(s).strip())
    except ValueError:
        raise JobError(f"date must be YYYY-MM-DD, got '{s}'") from None


def parse_clock(s: str, name: str) -> dt.time:
    m = re.fullmatch(r"\s*(\d{1,2})(?::(\d{2}))?\s*", str(s))
    if not m or int(m.group(1)) > 24 or int(m.group(2) or 0) > 59 or (int(m.group(1)) == 24 and m.group(2)
                                                                       not in (None, "00")):
        raise JobError(f"{name} must be a clock time HH:MM, got '{s}'")
    h, mi = int(m.group(1)), int(m.group(2) or 0)
    return dt.time(23, 59, 59) if h == 24 else dt.time(h, mi)


def study_steps(opts: StudyOptions):
    """The study's times, suns, hours per step and step labels; a JobError names a bad setting."""
    day = parse_date(opts.date)
    t0, t1 = parse_clock(opts.start, "start"), parse_clock(opts.end, "end")
    try:
        times, hours = study_times(day, t0, t1, opts.step, opts.utc_offset)
        suns = [Sun(tuple(sun_direction(t, opts.latitude, opts.longitude, opts.north_offset)))
                for t in times]
    except ValueError as e:
        raise JobError(str(e)) from e
    if not np.isfinite(opts.min_hours) or opts.min_hours < 0:
        raise JobError(f"minimum hours must be 0 or more, got {opts.min_hours}")
    return times, suns, hours, step_labels(times)


@dataclass
class StudyPrepared:
    """Everything read from the scene before the core runs (main thread only)."""

    opts: StudyOptions
    times: list
    suns: list
    hours: np.ndarray
    labels: list
    used: list
    V: object
    off: object
    cv: object
    vo: object
    fo: object
    co: object
    t0: float


@dataclass
class StudySummary:
    opts: StudyOptions
    steps: int
    steps_up: int
    faces_in: int
    faces_out: int
    objects: int
    rows: list = field(default_factory=list)  # ReportRow per receiver (objects, then materials)
    seconds: float = 0.0
    files: list = field(default_factory=list)
    hours_name: str = "sun_hours"

    def total(self) -> tuple[float, float]:
        objs = [r for r in self.rows if r.kind == "object"]
        return sum(r.hours_area for r in objs), sum(r.area for r in objs)

    def text(self) -> str:
        good, area = self.total()
        pct = 100.0 * good / area if area > 0 else 0.0
        o = self.opts
        return (f"Sun study {o.date} {o.start}-{o.end} every {o.step:g} min ({self.steps} steps, "
                f"{self.steps_up} with the sun up): {self.objects} objects, {self.faces_in} faces split "
                f"into {self.faces_out}; {pct:.1f} % with at least {o.min_hours:g} h of sun "
                f"({good:.3f} m2 of {area:.3f} m2), {self.seconds:.2f} s; attribute '{self.hours_name}'")


def prepare_study(context, opts: StudyOptions, progress=print) -> StudyPrepared:
    """Check the settings, read and check the scene. Changes nothing."""
    t0 = time.perf_counter()
    times, suns, hours, labels = study_steps(opts)
    check_options(opts)
    progress(f"study: {len(times)} steps from {times[0].isoformat()} to {times[-1].isoformat()}")
    used, V, off, cv, vo, fo, co = read_checked(context, opts, progress)
    return StudyPrepared(opts, times, suns, hours, labels, used, V, off, cv, vo, fo, co, t0)


def compute_study(prep: StudyPrepared, progress=print, core_progress=None):
    """Run the core (no bpy: safe in a worker thread). ``core_progress`` may raise Cancelled."""
    try:
        scene = scene_of(prep.V, prep.off, prep.cv)
        progress(f"computing: {scene.n_faces} faces, {len(prep.suns)} suns")
        eps = prep.opts.eps if prep.opts.eps > 0 else None
        return sun_study(scene, prep.suns, prep.hours, eps=eps, progress=core_progress)
    except ValueError as e:
        raise JobError(_locate(str(e), prep.used, prep.vo, prep.fo)) from e


def receivers(prep: StudyPrepared) -> list[Receiver]:
    """The report's receivers: every target object, then every material of the targets."""
    n = int(prep.fo[-1])
    objs: dict = {}
    mats: dict = {}
    for k, it in enumerate(prep.used):
        if not it.target:
            continue
        lo, hi = int(prep.fo[k]), int(prep.fo[k + 1])
        m = objs.setdefault(it.source.name, np.zeros(n, bool))
        m[lo:hi] = True
        a = it.attrs.get("material_index")
        idx = a[2].astype(np.int64) if a is not None and a[0] == "FACE" else np.zeros(hi - lo, np.int64)
        names = [mt.name if mt is not None else "(no material)" for mt in it.materials] or ["(no material)"]
        for j in np.unique(idx):
            name = names[int(np.clip(j, 0, len(names) - 1))]
            mm = mats.setdefault(name, np.zeros(n, bool))
            mm[lo:hi] |= idx == j
    return [Receiver("object", k, v) for k, v in objs.items()] + \
        [Receiver("material", k, v) for k, v in sorted(mats.items())]


def _path(p: str) -> str:
    return bpy.path.abspath(p) if p else ""


def finish_study(context, prep: StudyPrepared, st, progress=print) -> StudySummary:
    """Write the results, the report and the plans (main thread)."""
    opts, used, fo = prep.opts, prep.used, prep.fo
    existing = set()
    for it in used:
        existing |= set(it.attrs)
    hours_name = _unique_name(existing, opts.hours_attribute, opts.date)
    face_attrs = [(hours_name, "FLOAT", st.sun_hours)]
    if opts.per_step:
        face_attrs += [(_unique_name(existing, f"shadow_lit_{lb}", opts.date), "BOOLEAN", st.lit[:, t])
                       for t, lb in enumerate(prep.labels)]
    names = dict(lit_name=None, face_attrs=face_attrs, scene_corner_verts=prep.cv,
                 boundary_name=_unique_name(existing, opts.boundary_attribute, opts.date))
    rec = receivers(prep)
    rows = study_report(st, rec, opts.min_hours)
    files = []
    # files first: a path that cannot be written leaves the scene unchanged
    try:
        if opts.csv:
            write_report_csv(_path(opts.csv), rows, prep.labels)
            files.append(_path(opts.csv))
        if opts.dxf or opts.svg:
            plans = study_plans(st, [r for r in rec if r.kind == "object"], opts.min_hours)
            if opts.dxf:
                write_plans_dxf(_path(opts.dxf), plans, prep.labels, opts.min_hours)
                files.append(_path(opts.dxf))
            if opts.svg:
                write_plans_svg(_path(opts.svg), plans, prep.labels, opts.min_hours)
                files.append(_path(opts.svg))
    except OSError as e:
        raise JobError(f"cannot write {e.filename}: {e.strerror}") from e
    meshes = write_results(st, used, prep.vo, fo, prep.co, names)
    _, obs = place_results(context, meshes, opts.output)
    for ob in obs:
        ob["exact_shadows_study"] = f"{opts.date} {opts.start}-{opts.end}/{opts.step:g}min"
        ob["exact_shadows_max_hours"] = float(prep.hours.sum())
    tgt = np.zeros(st.n_faces, bool)
    for k, it in enumerate(used):
        if it.target:
            tgt |= (st.source_face >= fo[k]) & (st.source_face < fo[k + 1])
    summary = StudySummary(
        opts, st.n_steps, int(st.above_horizon.sum()),
        int(sum(fo[k + 1] - fo[k] for k, it in enumerate(used) if it.target)), int(tgt.sum()),
        len(meshes), rows, time.perf_counter() - prep.t0, files, hours_name)
    progress(summary.text())
    for f in files:
        progress(f"wrote {os.path.basename(f)}")
    return summary


def run_study(context, opts: StudyOptions, progress=print) -> StudySummary:
    """Run a sun study of the scene in ``context`` and write the results."""
    prep = prepare_study(context, opts, progress)
    st = compute_study(prep, progress)
    return finish_study(context, prep, st, progress)


def sun_position_defaults(scene) -> dict | None:
    """Location, date, UTC offset and north offset of the Sun Position extension, when it is
    installed and set on the scene (None otherwise)."""
    sp = getattr(scene, "sun_pos_properties", None)
    if sp is None:
        return None
    try:
        import math

        return dict(latitude=float(sp.latitude), longitude=float(sp.longitude),
                    utc_offset=float(sp.UTC_zone) + float(bool(getattr(sp, "use_daylight_savings", False))),
                    north_offset=math.degrees(float(sp.north_offset)),
                    date=f"{int(sp.year):04d}-{int(sp.month):02d}-{int(sp.day):02d}")
    except (AttributeError, TypeError, ValueError):
        return None

