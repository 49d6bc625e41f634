"""The sun study in Blender (this column's bpy wheel, the extension installed from its zip): the
operator's results against the independent oracle, the report in the panel's settings and in the
CSV, the plans, the sun-hours material and legend, the CLI command and the bpy-wheel script, and
errors that leave the scene as it was."""

from __future__ import annotations

import csv
import datetime as dt
import os
import subprocess
import sys

import numpy as np
import pytest

from .test_blender import ROOT, bpy, ext  # noqa: F401  (sets Blender's user folder first, then bpy)

# isort: split
from robust_skeleton import study_times, sun_direction  # noqa: E402

from .blender_scenes import build_scene, fresh, output_arrays, world_polys  # noqa: E402
from .oracle import check_shadows  # noqa: E402

STUDY = dict(date="2027-06-21", start="08:00", end="16:00", step=120.0, latitude=48.85, longitude=2.35,
             utc_offset=2.0, north_offset=20.0, min_hours=4.0)


@pytest.fixture(autouse=True)
def _empty_scene(ext):  # noqa: F811
    fresh()
    yield


def _suns():
    times, hours = study_times(dt.date(2027, 6, 21), dt.time(8), dt.time(16), 120, 2.0)
    return [sun_direction(t, 48.85, 2.35, 20.0) for t in times], hours


def _face_attr(me, name, dtype):
    a = me.attributes[name]
    assert a.domain == "FACE"
    v = np.zeros(len(me.polygons), dtype)
    a.data.foreach_get("value", v)
    return v


def test_study_operator_oracle_report_files(tmp_path):
    s = build_scene()
    sources = [s["ground"], s["cube"], s["inst"], s["txt"]]
    V, off, cv = world_polys(sources)
    paths = {k: str(tmp_path / f"study.{k}") for k in ("csv", "dxf", "svg")}
    r = bpy.ops.exact_shadows.sun_study(**STUDY, per_step=True, **paths)
    assert r == {"FINISHED"}
    outs = {o["exact_shadows_source"]: o for o in bpy.data.collections["Exact Shadows"].objects}
    assert set(outs) == {"Ground", "Cube", "ConeInstance", "Label"}
    assert all(src.hide_get() for src in sources)
    suns, hours = _suns()
    labels = ["0800", "1000", "1200", "1400", "1600"]
    obs = list(outs.values())
    # every step's flags against the oracle, and sun_hours the sum of the flags' hours
    for t, lb in enumerate(labels):
        res = output_arrays(obs, f"shadow_lit_{lb}")
        n, bad, _ = check_shadows(V, off, cv, res, ("sun", suns[t]), n_per_face=3, margin=2e-3)
        assert n > 100 and bad == 0, (lb, n, bad)
    for ob in obs:
        h = _face_attr(ob.data, "sun_hours", np.float32)
        flags = np.stack([_face_attr(ob.data, f"shadow_lit_{lb}", bool) for lb in labels], axis=1)
        assert np.allclose(h, flags @ hours, atol=1e-5)
    g = outs["Ground"].data
    assert len(np.unique(_face_attr(g, "sun_hours", np.float32).round(4))) >= 3
    # the report: per object and per material, in the scene's settings and in the CSV
    rep = bpy.context.scene.exact_shadows.study.report
    rows = {(r.kind, r.name): r for r in rep}
    assert ("object", "Ground") in rows and ("material", "Grass") in rows and ("material", "Stone") in rows
    assert abs(rows["object", "Ground"].area - 144.0) < 1e-3
    assert abs(rows["material", "Grass"].area + rows["material", "Stone"].area - 144.0) < 1e-3
    A = np.array([p.area for p in g.polygons])
    good = A[_face_attr(g, "sun_hours", np.float32) >= 4.0 - 1e-6].sum()
    assert abs(rows["object", "Ground"].hours_area - good) < 1e-3
    with open(paths["csv"]) as f:
        table = {(r["kind"], r["name"]): r for r in csv.DictReader(f)}
    assert abs(float(table["object", "Ground"]["sun_ge_4h_m2"]) - good) < 1e-3
    assert set(table) == set(rows)
    assert os.path.getsize(paths["dxf"]) > 1000 and "<svg" in open(paths["svg"]).read()
    # the sun-hours material and its legend
    assert bpy.ops.exact_shadows.sun_hours_material() == {"FINISHED"}
    assert "Exact Sun Hours" in bpy.data.node_groups
    assert all(m.node_tree.nodes.get("Exact Sun Hours") for m in g.materials)
    assert "Exact Sun Hours legend" in bpy.data.objects
    assert abs(g.materials[0].node_tree.nodes["Exact Sun Hours"].inputs["Max Hours"].default_value
               - hours.sum()) < 1e-6


def test_study_errors_leave_the_scene_unchanged(tmp_path):
    build_scene()

    def names():
        return sorted(o.name for o in bpy.data.objects), sorted(m.name for m in bpy.data.meshes)

    before = names()
    for bad, word in ((dict(date="2027-02-30"), "date"), (dict(start="25:00"), "start"),
                      (dict(end="06:00"), "end"), (dict(latitude=0.0, longitude=0.0, step=0.5), "step")):
        args = dict(STUDY, **bad)
        if "step" in bad:
            args["step"] = 1.0
            args["start"], args["end"] = "12:00", "11:00"
        with pytest.raises(RuntimeError, match=word if "step" not in bad else "end"):
            bpy.ops.exact_shadows.sun_study(**args)
        assert names() == before
    # a report path that cannot be written
    with pytest.raises(RuntimeError, match="cannot write"):
        bpy.ops.exact_shadows.sun_study(**STUDY, csv=str(tmp_path / "no" / "such" / "dir" / "r.csv"))
    assert names() == before and "Exact Shadows" not in bpy.data.collections


def test_study_cli_command_and_script(ext, tmp_path):  # noqa: F811
    build_scene()
    blend = str(tmp_path / "scene.blend")
    bpy.ops.wm.save_as_mainfile(filepath=blend, copy=True)
    cli = sys.modules["bl_ext.user_default.exact_shadows.operators.cli"]
    out = str(tmp_path / "out.blend")
    args = ["study", "--date", "2027-03-21", "--start", "08:00", "--end", "16:00", "--step", "60",
            "--latitude", "51.5", "--longitude", "-0.13", "--utc-offset", "0", "--min-hours", "2"]
    assert cli.execute(args + ["--csv", str(tmp_path / "a.csv"), "--output", out]) == 0
    assert os.path.exists(out) and os.path.exists(tmp_path / "a.csv")
    assert cli.execute(["study", "--date", "2027-13-01", "--latitude", "0", "--longitude", "0"]) == 1
    fresh()
    r = subprocess.run([sys.executable, os.path.join(ROOT, "scripts", "exact_shadows_job.py"), blend] + args
                       + ["--svg", str(tmp_path / "b.svg"), "--dxf", str(tmp_path / "b.dxf"), "--output",
                          str(tmp_path / "out2.blend")], capture_output=True, text=True)
    assert r.returncode == 0, r.stdout[-2000:] + r.stderr[-2000:]
    assert "Sun study 2027-03-21" in r.stdout
    assert os.path.exists(tmp_path / "b.svg") and os.path.exists(tmp_path / "b.dxf")
    bpy.ops.wm.open_mainfile(filepath=str(tmp_path / "out2.blend"))
    obs = bpy.data.collections["Exact Shadows"].objects
    assert all("sun_hours" in o.data.attributes for o in obs)
