"""Sun studies: solar position against pvlib's SPA, the overlay's per-step flags and sun hours
against the independent oracle, the report, CSV, DXF and SVG against each other, and the BRE
figure of a built garden against a dense sampled estimate."""

from __future__ import annotations

import csv
import datetime as dt
import re
import xml.etree.ElementTree as ET

import numpy as np
import pytest

from robust_skeleton import Scene, Sun, compute_shadows, study_times, sun_direction, sun_study
from robust_skeleton.reports import (
    Receiver,
    loop_area,
    study_plans,
    study_report,
    write_plans_dxf,
    write_plans_svg,
    write_report_csv,
)

from .oracle import Blockers, _frame, check_partition, check_shadows, polygons, sample_in_polygon
from .scenes import Builder

UTC = dt.UTC


# ------------------------------------------------------------------ solar position
@pytest.mark.parametrize("lat, lon", [(-33.87, 151.21), (0.0, -78.5), (40.71, -74.0), (51.5, -0.13),
                                      (64.1, -21.9)])
def test_sun_direction_matches_spa(lat, lon):
    """Within 0.05 degrees of pvlib's SPA (apparent position) above 5 degrees of elevation,
    every 97 minutes over a year."""
    pd = pytest.importorskip("pandas")
    pvlib = pytest.importorskip("pvlib")
    times = pd.date_range("2027-01-01", "2027-12-31 23:00", freq="97min", tz="UTC")
    sp = pvlib.solarposition.spa_python(times, lat, lon, altitude=0)
    el = np.radians(sp.apparent_elevation.to_numpy())
    az = np.radians(sp.azimuth.to_numpy())
    toward = np.stack([np.sin(az) * np.cos(el), np.cos(az) * np.cos(el), np.sin(el)], axis=1)
    got = -np.array([sun_direction(t.to_pydatetime(), lat, lon) for t in times])
    m = sp.apparent_elevation.to_numpy() > 5
    assert m.sum() > 1500
    ang = np.degrees(np.arccos(np.clip(np.sum(got * toward, axis=1), -1, 1)))
    assert ang[m].max() < 0.05, ang[m].max()
    # below the horizon the light travels up
    night = sp.apparent_elevation.to_numpy() < -1
    assert (got[night][:, 2] < 0).all()


def test_sun_direction_axes_and_north_offset():
    """Noon in London in March: the sun stands south (light travels north, +Y) and down; a north
    offset of 90 degrees puts true north on +X, so the light then travels along +X."""
    when = dt.datetime(2027, 3, 21, 12, 10, tzinfo=UTC)
    d = sun_direction(when, 51.5, -0.13)
    assert abs(np.linalg.norm(d) - 1) < 1e-12
    assert d[1] > 0.5 and d[2] < -0.5 and abs(d[0]) < 0.02
    e = sun_direction(when, 51.5, -0.13, north_offset=90.0)
    assert e[0] > 0.5 and abs(e[1]) < 0.02 and abs(e[2] - d[2]) < 1e-12
    # the same instant in another time zone is the same sun
    cet = dt.timezone(dt.timedelta(hours=1))
    assert np.allclose(sun_direction(when.astimezone(cet), 51.5, -0.13), d)


@pytest.mark.parametrize("args, word", [
    ((dt.datetime(2027, 3, 21, 12), 51.5, 0.0), "timezone-aware"),
    ((dt.datetime(2027, 3, 21, 12, tzinfo=UTC), 91.0, 0.0), "latitude"),
    ((dt.datetime(2027, 3, 21, 12, tzinfo=UTC), -90.5, 0.0), "latitude"),
    ((dt.datetime(2027, 3, 21, 12, tzinfo=UTC), 51.5, 190.0), "longitude"),
    ((dt.datetime(2027, 3, 21, 12, tzinfo=UTC), float("nan"), 0.0), "latitude"),
    (("2027-03-21", 51.5, 0.0), "datetime"),
])
def test_sun_direction_errors(args, word):
    with pytest.raises(ValueError, match=word):
        sun_direction(*args)


def test_study_times():
    times, hours = study_times(dt.date(2027, 3, 21), dt.time(8), dt.time(16), 30, 0)
    assert len(times) == 17 and times[0].hour == 8 and times[-1].hour == 16
    assert times[0].tzinfo is not None and times[0].utcoffset() == dt.timedelta(0)
    assert hours[0] == hours[-1] == 0.25 and np.all(hours[1:-1] == 0.5) and hours.sum() == 8.0
    # an end that is not on the step grid is a step of its own
    times, hours = study_times(dt.date(2027, 3, 21), dt.time(9), dt.time(10, 10), 30, 10)
    assert [t.strftime("%H%M") for t in times] == ["0900", "0930", "1000", "1010"]
    assert abs(hours.sum() - 70 / 60) < 1e-12
    with pytest.raises(ValueError, match="step_minutes"):
        study_times(dt.date(2027, 3, 21), dt.time(8), dt.time(16), 0, 0)
    with pytest.raises(ValueError, match="end"):
        study_times(dt.date(2027, 3, 21), dt.time(16), dt.time(8), 30, 0)


# ------------------------------------------------------------------ the study itself
def _scene():
    """A ground grid with touching and aligned boxes, a box sunk into the ground, and a
    floating slab whose edge lies over a box's face (coincident shadow lines at some steps)."""
    b = Builder().grid(-6, -6, 6, 6, 6, 6)
    b.box((-2, -2, 0), (-1, -1, 2)).box((-1, -2, 0), (0, -1, 1))  # touching, aligned
    b.box((1, 1, -0.5), (2, 2.5, 1.5))  # sunk into the ground
    b.box((-3, 2, 1.5), (-1, 3, 1.7))  # a floating slab
    return b


def _suns():
    times, hours = study_times(dt.date(2027, 3, 21), dt.time(6), dt.time(16), 120, 0)
    return [Sun(tuple(sun_direction(t, 51.5, -0.13))) for t in times], hours


def test_study_errors():
    V, F = _scene().arrays()
    sc = Scene.from_polygons(V, F)
    s = Sun((0.3, 0.2, -1))
    with pytest.raises(ValueError, match="suns is empty"):
        sun_study(sc, [], [])
    with pytest.raises(ValueError, match="hours has 1 values for 2 suns"):
        sun_study(sc, [s, s], [1.0])
    with pytest.raises(ValueError, match=r"hours\[1\]"):
        sun_study(sc, [s, s], [1.0, -0.5])
    with pytest.raises(ValueError, match="item 1"):
        sun_study(sc, [s, (0, 0, -1)], [1.0, 1.0])
    with pytest.raises(ValueError, match="eps"):
        sun_study(sc, [s], [1.0], eps=-1)


def test_every_step_agrees_with_the_oracle():
    """Each step of the overlay against brute-force shadow rays; the partition keeps every
    input face's area; a step below the horizon is shadowed everywhere."""
    V, F = _scene().arrays()
    sc = Scene.from_polygons(V, F)
    suns, hours = _suns()
    st = sun_study(sc, suns, hours)
    assert st.n_steps == len(suns) == 6
    assert not st.above_horizon[0] and st.above_horizon[1:].all()  # 6:00 in March: before sunrise
    assert not st.lit[:, 0].any()
    probs = check_partition(sc, st)
    assert not probs, probs[:5]
    assert st.stats["fallback_faces"] == 0 and st.stats["weight_errors"] == 0
    for t in np.flatnonzero(st.above_horizon):
        n, bad, where = check_shadows(sc.vertices, sc.face_offsets, sc.corner_verts, st.step(t),
                                      ("sun", suns[t].direction), n_per_face=4)
        assert n > 500 and bad == 0, (t, n, bad, sorted(set(where.tolist()))[:10])
    # the overlay holds every step's boundary: as many pieces as any single run, at least
    single = max(compute_shadows(sc, suns[t]).n_faces for t in (2, 4))
    assert st.n_faces > single


def test_sun_hours_equal_the_oracles_sum():
    """Sun hours per output face against the sum, over the steps, of brute-force answers at
    random points inside it (points whose answer a sideways nudge changes at any step do not
    count)."""
    V, F = _scene().arrays()
    sc = Scene.from_polygons(V, F)
    suns, hours = _suns()
    st = sun_study(sc, suns, hours)
    rng = np.random.default_rng(5)
    eps = st.eps
    outp = polygons(st.vertices, st.face_offsets, st.corner_verts)
    S, Fo = [], []
    for f, P in enumerate(outp):
        pts = sample_in_polygon(P, 12, 3 * eps, rng)
        S.append(pts)
        Fo.append(np.full(len(pts), f))
    S, Fo = np.concatenate(S), np.concatenate(Fo)
    # the plane of each point's output face: polygons in it never block (as in check_shadows)
    nrm = np.array([_frame(P)[0] if _frame(P) is not None else np.zeros(3) for P in outp])
    off = np.array([P.mean(0) @ n for P, n in zip(outp, nrm, strict=True)])
    B = Blockers(sc.vertices, sc.face_offsets, sc.corner_verts)
    want = np.zeros(len(S))
    ok = np.ones(len(S), bool)
    for t, s in enumerate(suns):
        if s.d[2] >= 0:
            continue
        D = np.broadcast_to(-s.d, S.shape).copy()
        sh = B.shadowed(S, D, np.full(len(S), np.inf), 2 * eps, 3 * eps, planes=(nrm[Fo], off[Fo]),
                        own_source=st.source_face[Fo])
        ok &= sh >= 0
        want += hours[t] * (sh == 0)
    assert ok.sum() > 1800
    got = st.sun_hours[Fo]
    bad = ok & (np.abs(got - want) > 1e-9)
    assert not bad.any(), (int(bad.sum()), np.flatnonzero(bad)[:10])
    assert len(np.unique(want[ok])) >= 4  # the scene has faces of many different sun hours


def test_single_step_study_equals_compute_shadows():
    """A one-step study is the single-light pipeline: the same pieces and flags."""
    V, F = _scene().arrays()
    s = Sun((0.4, 0.3, -1.0))
    a = compute_shadows(Scene.from_polygons(V, F), s)
    b = sun_study(Scene.from_polygons(V, F), [s], [1.0])
    assert np.array_equal(a.face_offsets, b.face_offsets)
    assert np.array_equal(a.corner_verts, b.corner_verts)
    assert np.array_equal(a.lit, b.lit[:, 0]) and np.array_equal(a.facing, b.facing[:, 0])
    assert np.array_equal(a.boundary_edges, b.boundary_edges)


def test_night_only_study():
    V, F = _scene().arrays()
    sc = Scene.from_polygons(V, F)
    st = sun_study(sc, [Sun((0.2, 0.1, 0.5)), Sun((1.0, 0.0, 0.0))], [1.0, 1.0])
    assert st.n_faces == sc.n_faces and not st.lit.any() and (st.sun_hours == 0).all()
    assert np.array_equal(st.corner_verts, sc.corner_verts)


# ------------------------------------------------------------------ report and drawings
def _dxf_areas(path):
    ezdxf = pytest.importorskip("ezdxf")
    doc = ezdxf.readfile(path)
    assert doc.units == 6  # metres
    out = {}
    for e in doc.modelspace().query("LWPOLYLINE"):
        assert e.closed
        out[e.dxf.layer] = out.get(e.dxf.layer, 0.0) + loop_area(np.array(e.get_points("xy")))
    return out


_PAIR = re.compile(r"[-\d.]+,[-\d.]+")


def _svg_areas(path):
    root = ET.parse(path).getroot()
    ns = {"s": "http://www.w3.org/2000/svg"}
    s = float(root.get("data-px-per-m"))
    out = {}
    for g in root.findall("s:g", ns):
        tot = 0.0
        for p in g.iter("{http://www.w3.org/2000/svg}path"):
            if g.get("id") == "scale":
                continue
            loops = [np.array([[float(v) for v in xy.split(",")] for xy in _PAIR.findall(part)])
                     for part in p.get("d").split("Z") if part.strip()]
            tot += abs(sum(loop_area(lp) for lp in loops)) / s**2
        out[g.get("id")] = tot
    return out


def test_report_csv_dxf_svg_agree(tmp_path):
    """On flat receivers (the ground, a slab's top), the report's areas, the CSV's, the DXF's
    and the SVG's agree: the hours region and every step's shadow."""
    V, F = _scene().arrays()
    sc = Scene.from_polygons(V, F)
    suns, hours = _suns()
    st = sun_study(sc, suns, hours)
    c = sc.face_centroid
    ground = np.arange(sc.n_faces) < 36  # the grid's 6 x 6 tiles come first
    roof = np.abs(c[:, 2] - 1.7) < 1e-9
    recv = [Receiver("object", "ground", ground), Receiver("object", "slab roof", roof)]
    rows = study_report(st, recv, min_hours=4.0)
    labels = [f"{6 + 2 * k:02d}00" for k in range(len(suns))]
    write_report_csv(tmp_path / "r.csv", rows, labels)
    plans = study_plans(st, recv, min_hours=4.0)
    write_plans_dxf(str(tmp_path / "p.dxf"), plans, labels, 4.0)
    write_plans_svg(str(tmp_path / "p.svg"), plans, labels, 4.0)
    g = rows[0]
    assert abs(g.area - 144.0) < 1e-6
    assert 0.2 < g.hours_share < 0.99
    with open(tmp_path / "r.csv") as f:
        table = list(csv.DictReader(f))
    assert [r["name"] for r in table] == ["ground", "slab roof"]
    assert abs(float(table[0]["sun_ge_4h_m2"]) - g.hours_area) < 1e-5
    assert abs(float(table[0]["sun_ge_4h_percent"]) - 100 * g.hours_share) < 1e-2
    dxf, svg = _dxf_areas(str(tmp_path / "p.dxf")), _svg_areas(str(tmp_path / "p.svg"))
    hours_area = sum(r.hours_area for r in rows)
    assert abs(dxf["sun_ge_4h"] - hours_area) < 1e-6 * 144
    assert abs(svg["sun_ge_4h"] - hours_area) < 1e-3
    for t, lb in enumerate(labels):
        shadow = sum(r.area - r.lit_area[t] for r in rows)
        assert abs(float(table[0][f"lit_{lb}_m2"]) - g.lit_area[t]) < 1e-5
        assert abs(dxf.get(f"shadow_{lb}", 0.0) - shadow) < 1e-6 * 144, lb
        assert abs(svg[f"shadow_{lb}"] - shadow) < 1e-3, lb
    assert dxf["shadow_0600"] == pytest.approx(sum(r.area for r in rows))  # before sunrise


def test_bre_garden_against_dense_sampling():
    """The BRE test of a garden (at least half of it with 2 hours of sun on 21 March), on a
    garden between a house and fences: the study's exact share against a dense grid of points
    and brute-force rays at every step."""
    b = Builder().grid(0, 0, 12, 20, 12, 20)  # the garden, 12 m x 20 m, 1 m tiles
    b.box((-1, -10, 0), (13, 0, 8))  # a house south of it, 8 m high, its wall on the garden's edge
    b.box((-0.1, 0, 0), (0, 20, 1.8)).box((12, 0, 0), (12.1, 20, 1.8))  # fences, touching
    b.box((0, 20, 0), (12, 20.1, 1.8))
    V, F = b.arrays()
    sc = Scene.from_polygons(V, F)
    times, hours = study_times(dt.date(2027, 3, 21), dt.time(8), dt.time(16), 30, 0)
    suns = [Sun(tuple(sun_direction(t, 51.5, -0.13))) for t in times]
    st = sun_study(sc, suns, hours)
    c = sc.face_centroid
    garden = (np.abs(c[:, 2]) < 1e-9) & (c[:, 0] > 0) & (c[:, 0] < 12) & (c[:, 1] > 0) & (c[:, 1] < 20)
    (row,) = study_report(st, [Receiver("object", "garden", garden)], min_hours=2.0)
    assert abs(row.area - 240.0) < 1e-6
    # dense estimate: a 240 x 400 grid of cell centres, one ray per step
    gx, gy = np.meshgrid((np.arange(240) + 0.5) / 20, (np.arange(400) + 0.5) / 20)
    P = np.stack([gx.ravel(), gy.ravel(), np.zeros(gx.size)], axis=1)
    Bk = Blockers(sc.vertices, sc.face_offsets, sc.corner_verts)
    own = np.flatnonzero(garden)[np.minimum(np.floor(P[:, 1]).astype(int), 19) * 12
                                 + np.minimum(np.floor(P[:, 0]).astype(int), 11)]
    assert np.all(sc.face_centroid[own, :2].round(6) == (np.floor(P[:, :2]) + 0.5).round(6))
    h = np.zeros(len(P))
    for t, s in enumerate(suns):
        D = np.broadcast_to(-s.d, P.shape).copy()
        sh = Bk.shadowed(P, D, np.full(len(P), np.inf), 1e-9, 0.0, own_source=own)
        h += hours[t] * (sh == 0)
    sampled = float(np.mean(h >= 2.0 - 1e-9))
    assert 0.05 < row.hours_share < 0.95  # the scene is a real test: part passes, part fails
    assert abs(row.hours_share - sampled) < 0.01, (row.hours_share, sampled)


def test_city_block_day_is_exact():
    """The benchmark's city on a 12 x 12 block, nine steps of a London day (21 March, 8:00 to
    16:00 every hour): roof edges of successive steps shadow the walls along lines a few eps
    apart, and the overlay's pieces there are pinched cycles split in two. Pieces of one cycle
    that get different states must not merge into one (the 12:00 step had a lit part of a south
    wall shadowed). Every step's flags against the oracle."""
    from .scenes import city_block

    V, F = city_block()
    sc = Scene.from_polygons(V, F)
    times, _ = study_times(dt.date(2027, 3, 21), dt.time(8), dt.time(16), 60, 0.0)
    suns = [Sun(tuple(sun_direction(t, 51.5, -0.13))) for t in times]
    st = sun_study(sc, suns, [1.0] * len(suns))
    assert not check_partition(sc, st.step(4), n_pts=6)
    for t in (3, 4, 5):  # the steps where the pinched pieces were wrong (11:00, 12:00, 13:00)
        n, bad, where = check_shadows(sc.vertices, sc.face_offsets, sc.corner_verts, st.step(t),
                                      ("sun", suns[t].direction), n_per_face=2, seed=t)
        assert n > 14000 and bad == 0, (t, n, bad, sorted(set(st.source_face[where].tolist())))


def test_shared_edge_ends_follow_their_keys(monkeypatch):
    """The overlay's shared edges (pipeline._Shared) give each end's position in the order of
    the edge's key (lower vertex id first): each step finds the ends near its segments by
    (face, vertex), so every edge with one end vertex must give it the same position (on
    d27c527, which paired the lower id with the half-edge's start, half the ends of a city
    block's overlay had the other end's position, metres away)."""
    from robust_skeleton import pipeline

    from .scenes import city_block

    seen = []
    step = pipeline._classify_step

    def spy(scene, light, eps, tracer, regions, verts, arr, sides, segs, shared, *rest):
        seen.append((shared, verts.n + 1))
        return step(scene, light, eps, tracer, regions, verts, arr, sides, segs, shared, *rest)

    monkeypatch.setattr(pipeline, "_classify_step", spy)
    V, F = city_block(4, 4)
    times, _ = study_times(dt.date(2027, 3, 21), dt.time(9), dt.time(15), 180, 0.0)
    suns = [Sun(tuple(sun_direction(t, 51.5, -0.13))) for t in times]
    sun_study(Scene.from_polygons(V, F), suns, [1.0] * len(suns))
    shared, nv = seen[0]
    assert len(shared.key) > 400
    ends = np.r_[shared.key // nv, shared.key // (nv * nv) * nv + shared.key % nv]
    xy = np.r_[shared.p, shared.q]
    o = np.lexsort((xy[:, 1], xy[:, 0], ends))
    same = ends[o][1:] == ends[o][:-1]
    assert same.sum() > 250
    assert np.abs(xy[o][1:] - xy[o][:-1])[same].max() < 1e-12


def _bench_city_day(nx: int, checks, n_per_face: int, seed: int) -> list:
    """The benchmark's city at nx x nx (bench/scenes.py), its 17-step day (21 March, 8:00 to
    16:00 every 30 min, London), one study: for each (step, input faces) of ``checks``, the
    pieces of those faces at that step judged by the oracle (n_per_face samples each).
    Returns (pieces, samples, wrong) per check."""
    import importlib.util
    import os
    import types

    path = os.path.join(os.path.dirname(__file__), "..", "bench", "scenes.py")
    spec = importlib.util.spec_from_file_location("bench_scenes", path)
    bench_scenes = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(bench_scenes)
    sc = Scene(*bench_scenes.city(nx, nx, 0))
    times, hours = study_times(dt.date(2027, 3, 21), dt.time(8), dt.time(16), 30, 0.0)
    suns = [Sun(tuple(sun_direction(t, 51.5, -0.13))) for t in times]
    study = sun_study(sc, suns, hours)
    out = []
    for step, faces in checks:
        r = study.step(step)
        sel = np.flatnonzero(np.isin(r.source_face, faces))
        cnt = np.diff(r.face_offsets)[sel]
        corners = np.concatenate([np.arange(r.face_offsets[f], r.face_offsets[f + 1]) for f in sel])
        part = types.SimpleNamespace(vertices=r.vertices, face_offsets=np.r_[0, np.cumsum(cnt)],
                                     corner_verts=r.corner_verts[corners], lit=r.lit[sel],
                                     source_face=r.source_face[sel], eps=r.eps)
        n, bad, _ = check_shadows(sc.vertices, sc.face_offsets, sc.corner_verts, part,
                                  ("sun", suns[step].direction), n_per_face=n_per_face, seed=seed)
        out.append((len(sel), n, bad))
    return out


def _bench_city_day_on_face(nx: int, step: int, face: int, n_per_face: int, seed: int):
    """:func:`_bench_city_day` for one face at one step: (pieces, samples, wrong)."""
    return _bench_city_day(nx, [(step, [face])], n_per_face, seed)[0]


def test_sub_edge_bent_across_a_shadow_line_is_split_where_it_crosses():
    """The 20 x 20 city's day: on four south walls (faces 1638, 1644, 1650, 1656) at 14:30,
    seven near-parallel lines of other steps cross a line that ends just beside them; merging
    chained their crossings into that end, 2.6 eps along it, and the farthest one's sub-edge,
    bent to it, crossed the step's own shadow line between two of its vertices: one piece lay
    on both sides of the line (5 to 11 wrong of about 20 samples per wall on fb1fc6e, 7 of
    1,489,543 in the whole-day oracle). The split now cuts crossing sub-edges. And where three
    sub-edges cross at one point (face 3816 at 11:00), their three crossings are one vertex:
    as three, a flat triangle folded the cycles (23 wrong at 11:00 and 92 in the whole day on
    the first version of the cut). Every piece of those faces at those steps, 20 oracle samples
    each."""
    walls, wall = _bench_city_day(20, [(13, [1638, 1644, 1650, 1656]), (6, [3816])], 20, 1)
    assert walls[0] > 100 and walls[1] > 1300 and walls[2] == 0, walls
    assert wall[0] > 60 and wall[1] > 1000 and wall[2] == 0, wall


def test_sliver_between_two_steps_lines_takes_its_state_off_the_segment():
    """The 6 x 6 city's day: on the west wall of a block (face 213), two other steps' shadow
    lines 0.5 mm apart cut a lit wedge that touches the 10:00 step's roof shadow line only at a
    1 mm edge. Its neighbours off that line were slivers too, so it took the shadow across the
    line in the first round (1 wrong sample of 7,952 on efcea58). Every piece of that face at
    10:00, 400 oracle samples each."""
    pieces, n, bad = _bench_city_day_on_face(6, 4, 213, 400, 4)
    assert pieces > 30 and n > 7000 and bad == 0, (pieces, n, bad)


def test_folded_overlay_piece_joins_no_cell():
    """The 9 x 9 city's day: on a south wall (face 548) near-parallel lines of several steps
    meet at a corner of the 13:30 step's shadow, and the overlay's cycle there folded back on
    itself (a spike along one line); that piece lay on both sides of the step's segment, and
    as one cell with its neighbours it joined the lit part of the wall to the shadowed part
    (1,666 wrong samples of 2,449 on 33af714). A folded piece joins no cell, and the split
    now cuts sub-edges at the vertices that merging left within eps of them (17 wrong samples
    before that, 0 now). Every piece of that face at 13:30, 50 oracle samples each."""
    pieces, n, bad = _bench_city_day_on_face(9, 11, 548, 50, 1)
    assert pieces > 40 and n > 1500 and bad == 0, (pieces, n, bad)


def test_vertex_merged_past_a_sub_edge_splits_it():
    """The 12 x 12 city's day: on a west wall (face 1004) at 9:30 the step's shadow line ends
    on near-vertical lines of other steps; merging points within eps left the vertex where it
    meets them 0.17 eps beyond the sub-edge it should split, so the shadow line's sub-edges
    crossed that sub-edge, fell out of every cycle, and one piece covered both sides of the
    line: the wall's whole lit part took the shadow (22 wrong of 78 samples in the whole-day
    oracle at 2 per piece, on acc3626). The split cuts sub-edges at the vertices within eps of
    them. Every piece of that face at 9:30, and of face 1382 at 9:00 (the same at 9:00: 6
    wrong), 50 oracle samples each."""
    pieces, n, bad = _bench_city_day_on_face(12, 3, 1004, 50, 3)
    assert pieces > 30 and n > 1200 and bad == 0, (pieces, n, bad)
    pieces, n, bad = _bench_city_day_on_face(12, 2, 1382, 50, 2)
    assert pieces > 60 and n > 2500 and bad == 0, (pieces, n, bad)
