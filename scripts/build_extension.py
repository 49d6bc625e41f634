"""Build the extension zip(s) with Blender's own builder (blender_ext.py, shipped in the bpy wheel).

    python scripts/build_extension.py --out dist                 # zip without bundled wheels
    python scripts/build_extension.py --out dist --wheels        # per-platform zips with wheels

With --wheels, the cp311 wheels of embreex and manifold3d (versions from requirements.txt) are
downloaded for linux-x64, windows-x64, macos-arm64 and macos-x64 where PyPI has them; numpy comes
with Blender and is never bundled. The manifest is validated before building.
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
PLATFORMS = {
    "linux-x64": ["manylinux_2_28_x86_64", "manylinux_2_17_x86_64", "manylinux2014_x86_64"],
    "windows-x64": ["win_amd64"],
    "macos-arm64": ["macosx_11_0_arm64", "macosx_12_0_arm64", "macosx_13_0_arm64", "macosx_14_0_arm64"],
    "macos-x64": ["macosx_10_9_x86_64", "macosx_10_14_x86_64", "macosx_11_0_x86_64", "macosx_13_0_x86_64"],
}
BUNDLED = ("embreex", "manifold3d")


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


def download_wheels(dest: str, platforms) -> dict:
    """cp311 wheels per platform; returns {platform: [wheel paths]}."""
    pins = pinned()
    got = {}
    for plat in platforms:
        got[plat] = []
        for pkg in BUNDLED:
            ok = False
            for tag in PLATFORMS[plat]:
                r = subprocess.run(
                    [sys.executable, "-m", "pip", "download", "--quiet", "--no-deps",
                     "--only-binary=:all:", "--python-version", "3.11", "--implementation", "cp",
                     "--platform", tag, "-d", dest, f"{pkg}=={pins[pkg]}"],
                    capture_output=True, text=True,
                )
                if r.returncode == 0:
                    ok = True
                    break
            if not ok:
                print(f"note: no cp311 wheel of {pkg}=={pins[pkg]} for {plat} on PyPI; skipping {plat}")
                got[plat] = None
                break
        if got[plat] is not None:
            name = {"linux-x64": "linux", "windows-x64": "win", "macos-arm64": "arm64",
                    "macos-x64": "x86_64"}[plat]
            got[plat] = sorted(w for w in glob.glob(os.path.join(dest, "*.whl"))
                               if any(w.split(os.sep)[-1].startswith(p) for p in BUNDLED) and name in w
                               and (plat != "macos-x64" or "macosx" in w))
    return {k: v for k, v in got.items() if v}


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
    a = ap.parse_args(argv)
    os.makedirs(a.out, exist_ok=True)
    be = blender_ext()
    if a.wheels:
        wdir = tempfile.mkdtemp(prefix="exact_shadows_wheels_")
        per = download_wheels(wdir, a.platforms.split(","))
        allw = sorted({w for ws in per.values() for w in ws})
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
    for z in sorted(glob.glob(os.path.join(a.out, "*.zip"))):
        print(f"built {z}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
