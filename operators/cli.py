"""The headless commands:

    blender -b scene.blend --command exact_shadows --light Sun --output out.blend
    blender -b scene.blend --command exact_shadows study --date 2027-03-21 --start 08:00 --end 16:00 \\
        --step 30 --latitude 51.5 --longitude -0.13 --utc-offset 0 --min-hours 2 \\
        --csv out.csv --dxf out.dxf --svg out.svg --output out.blend
"""

from __future__ import annotations

import argparse
import sys


def parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="exact_shadows", description="Exact cast shadows of a sun or point lamp "
                                "(or, with the first argument 'study', a sun study: see 'study --help')")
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


def study_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="exact_shadows study", description="Exact sun study: hours of sun of "
                                "every face over a day, an area report and plan drawings")
    p.add_argument("--date", required=True, help="YYYY-MM-DD")
    p.add_argument("--start", default="08:00", help="first step, local clock HH:MM (default 08:00)")
    p.add_argument("--end", default="16:00", help="last step, local clock HH:MM (default 16:00)")
    p.add_argument("--step", type=float, default=30.0, help="minutes between steps (default 30)")
    p.add_argument("--latitude", type=float, required=True, help="degrees, north positive")
    p.add_argument("--longitude", type=float, required=True, help="degrees, east positive")
    p.add_argument("--utc-offset", type=float, default=0.0, help="hours the local clock is ahead of UTC")
    p.add_argument("--north-offset", type=float, default=0.0,
                   help="degrees from +Y to true north, clockwise seen from above")
    p.add_argument("--min-hours", type=float, default=2.0, help="the report's threshold (default 2)")
    p.add_argument("--targets", default="VISIBLE", choices=["VISIBLE", "SELECTED", "ALL"],
                   help="the receivers")
    p.add_argument("--output-mode", "--mode", dest="output_mode", default="NEW", choices=["NEW", "REPLACE"])
    p.add_argument("--eps", type=float, default=0.0, help="robustness length; 0 = automatic")
    p.add_argument("--per-step", action="store_true", help="also a FACE BOOLEAN attribute per step")
    p.add_argument("--csv", default="", help="write the area report here")
    p.add_argument("--dxf", default="", help="write the plan drawing here (DXF)")
    p.add_argument("--svg", default="", help="write the plan drawing here (SVG)")
    p.add_argument("--output", default="", help="where to save the resulting .blend (default: not saved)")
    return p


def _parse(p, argv):
    try:
        return p.parse_args(argv), None
    except SystemExit as e:
        return None, (int(e.code or 0) if e.code not in (None, 0) else 2)


def run(argv, context=None) -> int:
    """Parse argv, run the job on the open file, save; 0 on success, 1 with a message on error."""
    import bpy

    from .adapter import JobError

    argv = list(argv)
    study = bool(argv) and argv[0] == "study"
    a, code = _parse(study_parser() if study else parser(), argv[1:] if study else argv)
    if a is None:
        return code
    ctx = context or bpy.context

    def progress(msg):
        print(f"[exact_shadows] {msg}", flush=True)

    try:
        if study:
            from .study import StudyOptions, run_study

            opts = StudyOptions(a.date, a.start, a.end, a.step, a.latitude, a.longitude, a.utc_offset,
                                a.north_offset, a.min_hours, a.targets, a.output_mode, a.eps, a.per_step,
                                csv=a.csv, dxf=a.dxf, svg=a.svg)
            run_study(ctx, opts, progress)
        else:
            from .job import Options, run_job

            opts = Options(a.light, a.eps, a.targets, a.output_mode, a.lit_attribute, "shadow_facing",
                           a.boundary_attribute, a.show_skeleton)
            run_job(ctx, opts, progress)
    except JobError as e:
        print(f"[exact_shadows] error: {e}", file=sys.stderr, flush=True)
        return 1
    if a.output:
        bpy.ops.wm.save_as_mainfile(filepath=a.output, copy=True)
        progress(f"saved {a.output}")
    return 0


def execute(argv) -> int:
    """Entry point for bpy.utils.register_cli_command."""
    return run(list(argv))
