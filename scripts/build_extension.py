"""Build the extension zip(s) with Blender's own builder (blender_ext.py, shipped in the bpy wheel).

    python scripts/build_extension.py --out dist                 # zip without bundled wheels
    python scripts/build_extension.py --out dist --wheels        # per-platform zips with wheels

With --wheels, the cp311 and cp313 wheels of BUNDLED (embreex, manifold3d, and astral and ezdxf for
sun studies, with ezdxf's dependencies; versions from requirements.txt) are downloaded for
linux-x64, windows-x64, macos-arm64 and macos-x64, so that each platform's zip
installs on Blender 4.2 to 5.0 (Python 3.11) and 5.1 to 5.2 (Python 3.13): Blender picks the wheels
of its own Python. A missing wheel is an error. numpy comes with Blender and is never bundled. The
manifest is validated before building.
"""

from __future__ import annotations

import argparse
import glob
import os
import re
import shutil
import subprocess
import sys
import tempfile

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
# Blender platform -> the wheel platform tags pip may pick from (best first is pip's business)
PLATFORMS = {
    "linux-x64": ["manylinux_2_28_x86_64", "manylinux_2_27_x86_64", "manylinux_2_17_x86_64",
                  "manylinux2014_x86_64"],
    "windows-x64": ["win_amd64"],
    "macos-arm64": [f"macosx_{v}_0_arm64" for v in (11, 12, 13, 14, 15)],
    "macos-x64": [f"macosx_10_{v}_x86_64" for v in (9, 13, 14, 15)]
                 + [f"macosx_{v}_0_x86_64" for v in (11, 12, 13, 14, 15)],
}
# Blender 4.2 LTS to 5.0 run Python 3.11; Blender 5.1 and 5.2 run Python 3.13
PYTHONS = ("3.11", "3.13")
# the core's compiled libraries, and what sun studies need: solar position (astral) and DXF
# plans (ezdxf and its dependencies)
BUNDLED = ("embreex", "manifold3d", "astral", "ezdxf", "pyparsing", "fonttools", "typing_extensions")


def blender_ext() -> str:
    import importlib.util

    spec = importlib.util.find_spec("bpy")
    if spec is None or not spec.submodule_search_locations:
        raise SystemExit("the bpy wheel is needed for Blender's extension builder (pip install bpy)")
    base = list(spec.submodule_search_locations)[0]
    hits = glob.glob(os.path.join(base, "*", "scripts", "addons_core", "bl_pkg", "cli", "blender_ext.py"))
    if not hits:
        raise SystemExit(f"blender_ext.py not found under {base}")
    return hits[0]


def pinned() -> dict:
    out = {}
    with open(os.path.join(ROOT, "requirements.txt")) as f:
        for line in f:
            m = re.match(r"^([A-Za-z0-9_.-]+)==([^\s#]+)", line)
            if m:
                out[m.group(1).lower()] = m.group(2)
    return out


def download_wheels(dest: str, platforms, pythons=PYTHONS) -> dict:
    """The wheels of BUNDLED for every platform and Python version: {platform: [wheel paths]}.

    Raises SystemExit naming the package, platform and Python when PyPI has no such wheel: a zip
    that silently lacks a Python version would refuse to install on that Blender."""
    pins = pinned()
    got = {}
    for plat in platforms:
        if plat not in PLATFORMS:
            raise SystemExit(f"unknown platform {plat!r}; known: {', '.join(PLATFORMS)}")
        got[plat] = []
        for pyv in pythons:
            for pkg in BUNDLED:
                d = os.path.join(dest, plat, pyv, pkg)
                os.makedirs(d, exist_ok=True)
                cmd = [sys.executable, "-m", "pip", "download", "--quiet", "--no-deps", "--only-binary=:all:",
                       "--python-version", pyv, "--implementation", "cp", "-d", d, f"{pkg}=={pins[pkg]}"]
                for tag in PLATFORMS[plat]:
                    cmd += ["--platform", tag]
                r = subprocess.run(cmd, capture_output=True, text=True)
                whl = glob.glob(os.path.join(d, "*.whl"))
                if r.returncode != 0 or len(whl) != 1:
                    raise SystemExit(f"no wheel of {pkg}=={pins[pkg]} for {plat}, Python {pyv} on PyPI:\n"
                                     + (r.stderr.strip() or r.stdout.strip()))
                got[plat].append(whl[0])
    return got


def python_versions(wheels: list[str]) -> list[str]:
    """The Python versions Blender derives from the bundled wheels (its own python_versions_from_wheels)."""
    import importlib.util

    spec = importlib.util.spec_from_file_location("blender_ext", blender_ext())
    be = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(be)
    vs = be.python_versions_from_wheels([os.path.basename(w) for w in wheels])
    if isinstance(vs, str):
        raise SystemExit(f"Blender cannot read the wheels' Python versions: {vs}")
    return [".".join(map(str, v)) for v in sorted(vs)]


def stage(wheels: list[str] | None, platforms: list[str] | None) -> str:
    """A copy of the extension's files, with a manifest listing the given wheels and platforms."""
    d = tempfile.mkdtemp(prefix="exact_shadows_stage_")
    for name in ("__init__.py", "blender_manifest.toml", "README.md"):
        shutil.copy(os.path.join(ROOT, name), d)
    for pkg in ("robust_skeleton", "operators", "ui"):
        shutil.copytree(os.path.join(ROOT, pkg), os.path.join(d, pkg),
                        ignore=shutil.ignore_patterns("__pycache__"))
    man = open(os.path.join(d, "blender_manifest.toml")).read()
    extra = ""
    if wheels:
        os.makedirs(os.path.join(d, "wheels"))
        for w in wheels:
            shutil.copy(w, os.path.join(d, "wheels"))
        extra += "wheels = [\n" + "".join(f'  "./wheels/{os.path.basename(w)}",\n' for w in wheels) + "]\n"
    if platforms:
        extra += "platforms = [" + ", ".join(f'"{p}"' for p in platforms) + "]\n"
    man = man.replace("\n[build]", "\n" + extra + "\n[build]") if extra else man
    man = man.replace('"/wheels/",', "")
    open(os.path.join(d, "blender_manifest.toml"), "w").write(man)
    return d


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", default=os.path.join(ROOT, "dist"))
    ap.add_argument("--wheels", action="store_true", help="bundle per-platform wheels (downloads them)")
    ap.add_argument("--platforms", default=",".join(PLATFORMS))
    ap.add_argument("--pythons", default=",".join(PYTHONS), help="Python versions to bundle wheels for")
    a = ap.parse_args(argv)
    os.makedirs(a.out, exist_ok=True)
    be = blender_ext()
    if a.wheels:
        wdir = tempfile.mkdtemp(prefix="exact_shadows_wheels_")
        per = download_wheels(wdir, a.platforms.split(","), a.pythons.split(","))
        # one copy of each wheel: a pure-Python wheel serves every platform and Python
        by_name = {os.path.basename(w): w for ws in per.values() for w in ws}
        # a macOS universal2 wheel serves both Macs: a Mac-only wheel of the same package and
        # Python beside it would put two copies in one zip
        uni = {tuple(n.split("-")[:3]) for n in by_name if "universal2" in n}
        by_name = {n: w for n, w in by_name.items() if "macosx" not in n or "universal2" in n
                   or tuple(n.split("-")[:3]) not in uni}
        allw = [by_name[n] for n in sorted(by_name)]
        for plat, ws in per.items():
            print(f"{plat}: Python {', '.join(python_versions(ws))}: " + ", ".join(map(os.path.basename, ws)))
        src = stage(allw, sorted(per))
        cmd = [sys.executable, be, "build", "--source-dir", src, "--output-dir", a.out, "--split-platforms"]
    else:
        src = stage(None, None)
        cmd = [sys.executable, be, "build", "--source-dir", src, "--output-dir", a.out]
    r = subprocess.run([sys.executable, be, "validate", src], capture_output=True, text=True)
    print(r.stdout.strip() or r.stderr.strip())
    if r.returncode != 0:
        return r.returncode
    r = subprocess.run(cmd, capture_output=True, text=True)
    print(r.stdout.strip())
    if r.returncode != 0:
        print(r.stderr, file=sys.stderr)
        return r.returncode
    shutil.rmtree(src, ignore_errors=True)
    if a.wheels:
        shutil.rmtree(wdir, ignore_errors=True)
    for z in sorted(glob.glob(os.path.join(a.out, "*.zip"))):
        print(f"built {z}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
