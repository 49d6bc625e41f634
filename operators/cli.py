"""The headless command: ``blender -b scene.blend --command exact_shadows --light Sun --output out.blend``."""

from __future__ import annotations

import argparse
import sys


def parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="exact_shadows", description="Exact cast shadows of a sun or point lamp")
    p.add_argument("--light", default="", help="light object name (default: the only sun / point lamp)")
    p.add_argument("--output", required=True, help="where to save the resulting .blend")
    p.add_argument("--eps", type=float, default=0.0, help="robustness length; 0 = automatic")
    p.add_argument("--targets", default="VISIBLE", choices=["VISIBLE", "SELECTED", "ALL"])
    p.add_argument("--output-mode", "--mode", dest="output_mode", default="NEW", choices=["NEW", "REPLACE"],
                   help="the operator's Output setting: new objects, or replace the source meshes")
    p.add_argument("--lit-attribute", default="shadow_lit")
    p.add_argument("--boundary-attribute", default="shadow_boundary")
    p.add_argument("--show-skeleton", action="store_true")
    return p


def run(argv, context=None) -> int:
    """Parse argv, run the job on the open file, save; 0 on success, 1 with a message on error."""
    import bpy

    from .adapter import JobError
    from .job import Options, run_job

    try:
        a = parser().parse_args(argv)
    except SystemExit as e:
        return int(e.code or 0) if e.code not in (None, 0) else 2
    ctx = context or bpy.context

    def progress(msg):
        print(f"[exact_shadows] {msg}", flush=True)

    opts = Options(a.light, a.eps, a.targets, a.output_mode, a.lit_attribute, "shadow_facing",
                   a.boundary_attribute, a.show_skeleton)
    try:
        run_job(ctx, opts, progress)
    except JobError as e:
        print(f"[exact_shadows] error: {e}", file=sys.stderr, flush=True)
        return 1
    bpy.ops.wm.save_as_mainfile(filepath=a.output, copy=True)
    progress(f"saved {a.output}")
    return 0


def execute(argv) -> int:
    """Entry point for bpy.utils.register_cli_command."""
    return run(list(argv))
