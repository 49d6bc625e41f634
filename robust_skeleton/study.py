"""Sun studies. In: a Scene, sun positions and the hours each stands for. Out: one exact split
that overlays every step's shadow boundaries (each output face uniformly lit or shadowed at
every step), with per-step flags and sun hours. Also the sun's direction at a time and place
(astral's NOAA solar position, refraction-corrected) and the times of a study's steps."""

from __future__ import annotations

import datetime as _dt
import math
import time
from dataclasses import dataclass, field

import numpy as np

from . import grouping as G
from .assemble import assemble, boundary_edges
from .lights import Sun
from .pipeline import _check_eps, _non_planar, _pieces, _Timer, _to_user
from .result import CornerWeights, ShadowResult, polygon_areas
from .scene import Scene


def sun_direction(when: _dt.datetime, latitude: float, longitude: float,
                  north_offset: float = 0.0) -> np.ndarray:
    """The unit vector the sunlight travels at ``when`` (timezone-aware) seen from ``latitude``,
    ``longitude`` (degrees, north and east positive), in Blender's axes: +X east, +Z up, +Y north
    turned by ``north_offset`` (degrees; true north lies that far clockwise from +Y seen from
    above, as the Sun Position extension's North Offset). The apparent position: corrected for
    refraction. Below the horizon the vector points up (a study shadows such steps)."""
    from astral import Observer
    from astral import sun as asun

    if not isinstance(when, _dt.datetime):
        raise ValueError(f"when must be a datetime, got {type(when).__name__}")
    if when.tzinfo is None or when.tzinfo.utcoffset(when) is None:
        raise ValueError("when must be timezone-aware (e.g. datetime(..., tzinfo=timezone.utc)); "
                         "a naive datetime has no defined instant")
    lat, lon, off = (_finite(latitude, "latitude"), _finite(longitude, "longitude"),
                     _finite(north_offset, "north_offset"))
    if abs(lat) > 90:
        raise ValueError(f"latitude must lie within -90..90 degrees, got {lat}")
    if abs(lon) > 180:
        raise ValueError(f"longitude must lie within -180..180 degrees, got {lon}")
    obs = Observer(latitude=lat, longitude=lon, elevation=0.0)
    el = math.radians(asun.elevation(obs, when, with_refraction=True))
    az = math.radians(asun.azimuth(obs, when) + off)
    toward = np.array([math.sin(az) * math.cos(el), math.cos(az) * math.cos(el), math.sin(el)])
    return -toward


def _finite(x, name: str) -> float:
    try:
        v = float(x)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a number, got {x!r}") from None
    if not math.isfinite(v):
        raise ValueError(f"{name} must be finite, got {v}")
    return v


def study_times(date: _dt.date, start: _dt.time, end: _dt.time, step_minutes: float,
                utc_offset: float) -> tuple[list[_dt.datetime], np.ndarray]:
    """The steps of a day's study: times from ``start`` to ``end`` (local clock time, UTC +
    ``utc_offset`` hours) every ``step_minutes``, and the hours each stands for: a step covers
    the half-steps around it, clipped to [start, end] (8:00-16:00 every 30 min: 17 steps, the
    first and last 0.25 h, the others 0.5 h, 8 h in all)."""
    step = _finite(step_minutes, "step_minutes")
    if step <= 0:
        raise ValueError(f"step_minutes must be positive, got {step}")
    off = _finite(utc_offset, "utc_offset")
    if abs(off) > 14:
        raise ValueError(f"utc_offset must lie within -14..14 hours, got {off}")
    tz = _dt.timezone(_dt.timedelta(hours=off))
    t0 = _dt.datetime.combine(date, start, tzinfo=tz)
    t1 = _dt.datetime.combine(date, end, tzinfo=tz)
    if t1 < t0:
        raise ValueError(f"end ({end}) must not be before start ({start})")
    span = (t1 - t0).total_seconds() / 60.0
    n = int(math.floor(span / step + 1e-9)) + 1
    mins = np.arange(n) * step
    if span - mins[-1] > 1e-6:  # the end is a step too
        mins = np.r_[mins, span]
    lo = np.maximum(mins - 0.5 * np.diff(mins, prepend=mins[0]), 0.0)
    hi = np.minimum(mins + 0.5 * np.diff(mins, append=mins[-1]), span)
    if len(mins) == 1:
        lo, hi = np.zeros(1), np.full(1, step)  # one instant stands for one step
    times = [t0 + _dt.timedelta(minutes=float(m)) for m in mins]
    return times, (hi - lo) / 60.0


@dataclass
class StudyResult:
    """The overlay of a sun study's steps (Blender mesh layout, as ShadowResult): ``lit`` and
    ``facing`` (k, T) per output face and step, ``hours`` (T,) per step; see README."""

    vertices: np.ndarray
    face_offsets: np.ndarray
    corner_verts: np.ndarray
    source_face: np.ndarray
    corner_weights: CornerWeights
    lit: np.ndarray
    facing: np.ndarray
    hours: np.ndarray
    above_horizon: np.ndarray
    boundary_edges: np.ndarray
    suns: list
    skeletons: list
    stats: dict = field(default_factory=dict)
    eps: float = 0.0

    @property
    def n_faces(self) -> int:
        return len(self.face_offsets) - 1

    @property
    def n_steps(self) -> int:
        return len(self.hours)

    @property
    def sun_hours(self) -> np.ndarray:
        """Hours of sun per output face: the sum of ``hours[t]`` over the steps where it is lit."""
        return self.lit.astype(np.float64) @ self.hours

    def face_areas(self) -> np.ndarray:
        """Area of every output face (Newell)."""
        return polygon_areas(self.vertices, self.face_offsets, self.corner_verts)

    def step(self, t: int) -> ShadowResult:
        """Step ``t`` as a ShadowResult (the same polygons, that step's flags; its boundary edges
        are where its own flag changes)."""
        lit = self.lit[:, t]
        be = boundary_edges(self.face_offsets, self.corner_verts, len(self.vertices), lit)
        return ShadowResult(self.vertices, self.face_offsets, self.corner_verts, lit.copy(),
                            self.facing[:, t].copy(), self.source_face, self.corner_weights, be,
                            self.skeletons[t], {}, self.eps)


def sun_study(scene: Scene, suns: list, hours, eps: float | None = None,
              progress=None) -> StudyResult:
    """Exact shadows of every sun in ``suns`` at once: one split holding every step's boundaries,
    each output face lit or shadowed uniformly at each step. ``hours[t]`` is the time step t
    stands for (its share of ``sun_hours``). Suns at or below the horizon (light travelling up
    or level) shadow everything and cost nothing. Light-independent work (welding, topology,
    intersections, the BVH) is done once. ``progress(phase, fraction)`` as in compute_shadows."""
    if not isinstance(scene, Scene):
        raise ValueError("scene must be a robust_skeleton.Scene")
    try:
        suns = list(suns)
    except TypeError:
        raise ValueError("suns must be a list of Sun") from None
    if not suns:
        raise ValueError("suns is empty: give at least one Sun")
    bad = [i for i, s in enumerate(suns) if not isinstance(s, Sun)]
    if bad:
        raise ValueError(f"suns must all be Sun; item {bad[0]} is a {type(suns[bad[0]]).__name__}")
    try:
        h = np.asarray(hours, dtype=np.float64).reshape(-1)
    except (TypeError, ValueError):
        raise ValueError("hours must be a list of numbers, one per sun") from None
    if h.shape != (len(suns),):
        raise ValueError(f"hours has {h.size} values for {len(suns)} suns: give one per sun")
    if not np.all(np.isfinite(h)) or np.any(h < 0):
        i = int(np.flatnonzero(~np.isfinite(h) | (h < 0))[0])
        raise ValueError(f"hours must be finite and not negative; hours[{i}] is {h[i]}")
    eps = _check_eps(scene, eps)
    up = np.array([s.d[2] < 0 for s in suns])
    lights = [s for s, u in zip(suns, up, strict=True) if u]
    timer = _Timer(progress)
    t_all = time.perf_counter()
    nT = len(suns)
    if lights:
        p = _pieces(scene, lights, eps, timer)
        with timer("output"):
            res = assemble(p.scene, None, p.regions, p.lit, p.verts, None, eps)
            inner_face = res.source_face
            n = G.take_rows(p.scene.face_normals, inner_face)  # gathered once for every light
            q = G.take_rows(p.scene.face_centroid, inner_face)
            facing_up = np.stack([lt.plane_side(n, q) < 0 for lt in lights], axis=1)
            _to_user(res, p.back_map)
        lit = np.zeros((res.n_faces, nT), bool)
        facing = np.zeros((res.n_faces, nT), bool)
        lit[:, up], facing[:, up] = res.lit, facing_up
        sks = iter(p.skeletons)
        skeletons = [next(sks) if u else None for u in up]
        weight_errors = res.stats.get("weight_errors", 0)
        counts = dict(p.counts, rays=int(p.tracer.n_rays), ray_batches=int(p.tracer.n_queries),
                      non_planar_faces=_non_planar(p.back_map))
        out = (res.vertices, res.face_offsets, res.corner_verts, res.source_face,
               res.corner_weights, res.boundary_edges)
    else:  # night: every face as it is, shadowed
        k = scene.n_faces
        lit = np.zeros((k, nT), bool)
        facing = np.zeros((k, nT), bool)
        skeletons = [None] * nT
        weight_errors = 0
        counts = {}
        corners = np.arange(len(scene.corner_verts))
        out = (scene.vertices.copy(), scene.face_offsets.copy(), scene.corner_verts.copy(),
               np.arange(k), CornerWeights(np.arange(len(corners) + 1), corners, np.ones(len(corners))),
               np.zeros((0, 2), np.int64))
    if progress is not None:
        progress("done", 1.0)
    st = StudyResult(*out[:5], lit, facing, h, up, out[5], suns, skeletons, eps=eps)
    st.stats.update(
        faces_in=scene.n_faces,
        faces_out=st.n_faces,
        steps=nT,
        steps_above_horizon=int(up.sum()),
        silhouette_edges=[len(s.silhouette_edges) if s is not None else 0 for s in skeletons],
        nodes=[s.n_nodes if s is not None else 0 for s in skeletons],
        arcs=[s.n_arcs if s is not None else 0 for s in skeletons],
        weight_errors=weight_errors,
        **counts,
        seconds={k: round(v, 4) for k, v in timer.t.items()},
        total_seconds=round(time.perf_counter() - t_all, 4),
    )
    return st
