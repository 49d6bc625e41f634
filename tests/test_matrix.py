"""Cross-column tests: the per-platform zips, each installed into every column's Blender (bpy
5.0.1 under Python 3.11, bpy 5.2.x under Python 3.13), and the core's results on numpy 1.26 and
numpy 2.x compared array by array.

The columns' Pythons come from EXACT_SHADOWS_PYTHONS (space-separated; `make test` sets both);
without it only this Python is used. Each runs the scripts in tests/columns/ in its own process."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import zipfile

import numpy as np
import pytest

pytestmark = pytest.mark.matrix

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
COLS = os.path.join(ROOT, "tests", "columns")
PYTHONS = os.environ.get("EXACT_SHADOWS_PYTHONS", "").split() or [sys.executable]
PLATFORMS = {"linux_x64": "manylinux", "windows_x64": "win_amd64", "macos_arm64": "_arm64",
             "macos_x64": "_x86_64"}


def _run(args, timeout=900):
    r = subprocess.run(args, capture_output=True, text=True, timeout=timeout)
    return r, r.stdout + r.stderr


@pytest.fixture(scope="module")
def zips():
    """The four zips, built as `make extension` builds them."""
    out = tempfile.mkdtemp(prefix="es_zips_")
    build = os.path.join(ROOT, "scripts", "build_extension.py")
    r, text = _run([sys.executable, build, "--wheels", "--out", out])
    assert r.returncode == 0, text
    return {f: os.path.join(out, f) for f in os.listdir(out) if f.endswith(".zip")}


def _blender_ext():
    sys.path.insert(0, os.path.join(ROOT, "scripts"))
    try:
        import build_extension
    finally:
        sys.path.pop(0)
    return build_extension


def test_pythons_exist_and_differ():
    """The columns given are real interpreters of distinct Python versions."""
    seen = []
    for py in PYTHONS:
        assert os.path.exists(py), f"column Python {py} does not exist (make creates the venvs)"
        r, text = _run([py, "-c", "import sys, numpy, bpy; print('%d.%d' % sys.version_info[:2], "
                                  "numpy.__version__, bpy.app.version_string)"])
        assert r.returncode == 0, text
        seen.append(r.stdout.split()[0])
    assert len(set(seen)) == len(seen), seen


def test_four_zips_bundle_both_pythons_and_no_numpy(zips):
    """Each platform's zip holds the cp311 and cp313 wheels of the compiled packages and one
    wheel of each pure-Python one, no numpy, and a manifest listing them all."""
    assert sorted(zips) == sorted(f"exact_shadows-0.1.0-{p}.zip" for p in PLATFORMS)
    be = _blender_ext()
    for name, path in zips.items():
        plat = name[len("exact_shadows-0.1.0-"):-len(".zip")]
        with zipfile.ZipFile(path) as z:
            names = z.namelist()
            manifest = z.read("blender_manifest.toml").decode()
        wheels = [n for n in names if n.startswith("wheels/") and n.endswith(".whl")]
        assert not any("numpy" in n for n in names), name
        for pkg in ("embreex", "manifold3d", "ezdxf", "fonttools"):  # compiled: one per Python
            tags = sorted(os.path.basename(w).split("-")[2] for w in wheels
                          if os.path.basename(w).startswith(pkg + "-"))
            assert tags == ["cp311", "cp313"], (name, pkg, tags)
        for pkg in ("astral", "pyparsing", "typing_extensions"):  # pure Python: one for both
            assert len([w for w in wheels if os.path.basename(w).startswith(pkg + "-")
                        and w.endswith("-py3-none-any.whl")]) == 1, (name, pkg, wheels)
        compiled = [w for w in wheels if not w.endswith("-none-any.whl")]
        assert all(PLATFORMS[plat] in w or (plat.startswith("macos") and "universal2" in w)
                   for w in compiled), (name, compiled)
        assert f'platforms = ["{plat.replace("_", "-")}"]' in manifest, manifest
        # what Blender itself derives from the wheels when it installs the zip
        assert be.python_versions(wheels) == ["3.11", "3.13"], name
        for w in wheels:
            assert f'"./{w}"' in manifest, (name, w)


@pytest.mark.parametrize("py", PYTHONS)
def test_linux_zip_installs_and_computes_in_each_blender(zips, py, tmp_path):
    """The linux-x64 zip installs into this column's bpy, its installed copy computes a sun and
    then a lamp on the sun's results (both checked against the oracle) with embreex and
    manifold3d from the zip's own wheels, the CLI command runs, then the job script; no
    deprecation warning is raised or printed."""
    work = str(tmp_path)
    linux = zips["exact_shadows-0.1.0-linux_x64.zip"]
    r, text = _run([py, os.path.join(COLS, "blender_zip_check.py"), linux, work])
    assert r.returncode == 0, text[-4000:]
    facts = json.loads(next(ln for ln in r.stdout.splitlines() if ln.startswith("ZIPCHECK "))[9:])
    user = facts["user_resources"]
    assert facts["installed_at"].startswith(os.path.join(user, "extensions", "user_default", "exact_shadows"))
    for lib in ("embreex", "manifold3d", "astral", "ezdxf"):
        assert facts[lib].startswith(facts["wheels_dir"]), (lib, facts[lib])
        assert f"python{facts['python']}" in facts[lib]
    # a sun study through the CLI command, with its DXF (ezdxf) and SVG plans
    assert facts["study_ok"] == 0 and facts["study_files"] == [True, True, True], facts
    assert facts["sun_checked"] > 500 and facts["sun_bad"] == 0, facts
    assert facts["lamp_objects"] == 4 and facts["lamp_checked"] > 500 and facts["lamp_bad"] == 0, facts
    assert facts["cli_handle"] and facts["cli_ok"] == 0 and facts["cli_bad"] == 1 and facts["cli_saved"]
    assert facts["warnings"] == []
    lines = [ln for ln in text.splitlines() if not ln.startswith("ZIPCHECK ")]
    assert not [ln for ln in lines if "deprecat" in ln.lower()]
    # the bpy-wheel job script, in the same column
    job = os.path.join(ROOT, "scripts", "exact_shadows_job.py")
    out = os.path.join(work, "job_out.blend")
    r, text = _run([py, job, os.path.join(work, "scene.blend"), "--light", "Lamp", "--output", out])
    assert r.returncode == 0 and os.path.exists(out), text[-3000:]
    assert "[exact_shadows]" in r.stdout and "deprecat" not in text.lower()
    scene = os.path.join(work, "scene.blend")
    r, text = _run([py, job, scene, "--light", "Sun", "--output", out, "--eps", "-1"])
    assert r.returncode == 1 and "eps" in r.stderr, text[-3000:]


def test_core_same_results_on_numpy_1_and_2(tmp_path):
    """Every result array of the core on fixed scenes (aligned, touching, soup, n-gon, random;
    sun and lamp) is the same in every column: integers and flags equal, coordinates, weights and
    areas within 1e-12 relative."""
    if len(PYTHONS) < 2:
        pytest.skip("one column only: nothing to compare with (make test runs both)")
    got = {}
    for i, py in enumerate(PYTHONS):
        path = str(tmp_path / f"digest{i}.npz")
        r, text = _run([py, os.path.join(COLS, "core_digest.py"), path])
        assert r.returncode == 0, text[-3000:]
        got[py] = dict(np.load(path))
    versions = {str(d.pop("numpy_version")) for d in got.values()}
    assert len(versions) == len(PYTHONS), versions  # numpy 1.26 and 2.x really were compared
    a, *rest = got.values()
    for b in rest:
        assert sorted(a) == sorted(b)
        for k in a:
            x, y = a[k], b[k]
            assert x.shape == y.shape and x.dtype == y.dtype, (k, x.shape, y.shape, x.dtype, y.dtype)
            if x.dtype.kind == "f":
                scale = max(1.0, float(np.abs(x).max(initial=0)))
                assert np.abs(x - y).max(initial=0) <= 1e-12 * scale, k
            else:
                assert (x == y).all(), k
