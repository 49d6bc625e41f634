"""Run the Exact Shadows job headless with the bpy wheel (no Blender install needed):

    python scripts/exact_shadows_job.py scene.blend --light Sun --output out.blend [--eps E] [--targets T]
    python scripts/exact_shadows_job.py scene.blend study --date 2027-03-21 --latitude 51.5 \
        --longitude -0.13 --csv out.csv --svg out.svg --output out.blend

Same options and exit codes as ``blender -b scene.blend --command exact_shadows ...``.
"""

from __future__ import annotations

import importlib.util
import os
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def load_extension():
    """Import this repository as the package ``exact_shadows`` (whatever its folder is called)."""
    if "exact_shadows" in sys.modules:
        return sys.modules["exact_shadows"]
    spec = importlib.util.spec_from_file_location(
        "exact_shadows", os.path.join(ROOT, "__init__.py"), submodule_search_locations=[ROOT]
    )
    mod = importlib.util.module_from_spec(spec)
    sys.modules["exact_shadows"] = mod
    spec.loader.exec_module(mod)
    return mod


def main(argv=None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if not argv or argv[0].startswith("-"):
        print(__doc__, file=sys.stderr)
        return 2
    blend, rest = argv[0], argv[1:]
    import bpy

    if not os.path.exists(blend):
        print(f"[exact_shadows] error: no such file: {blend}", file=sys.stderr)
        return 1
    bpy.ops.wm.open_mainfile(filepath=blend)
    ext = load_extension()
    from importlib import import_module

    cli = import_module(f"{ext.__name__}.operators.cli")
    return cli.run(rest)


if __name__ == "__main__":
    raise SystemExit(main())
