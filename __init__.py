"""Exact Shadows: a Blender extension computing exact cast shadows with the robust visibility
skeleton. The core lives in ``robust_skeleton`` (no bpy); ``operators`` adapts it to Blender and
``ui`` draws the panel. bpy is imported only when Blender registers the extension, so the package
stays importable (and testable) without Blender."""

_cli_handle = None


def _classes():
    from . import operators, ui

    return operators.classes + ui.classes


def register():
    import bpy

    from .operators import cli

    global _cli_handle
    for cls in _classes():
        bpy.utils.register_class(cls)
    from . import ui

    ui.register_properties()
    _cli_handle = bpy.utils.register_cli_command("exact_shadows", cli.execute)
    # the scene kept for the next run (operators.job.scene_of) goes with the file it came from
    bpy.app.handlers.load_pre.append(bpy.app.handlers.persistent(_forget_scene))


def _forget_scene(*_args):
    """On loading a file: drop the scene kept for the next run (operators.job.scene_of)."""
    from .operators import job

    job.forget_scene()


def unregister():
    import bpy

    from . import ui

    global _cli_handle
    if _cli_handle is not None:
        bpy.utils.unregister_cli_command(_cli_handle)
        _cli_handle = None
    if _forget_scene in bpy.app.handlers.load_pre:
        bpy.app.handlers.load_pre.remove(_forget_scene)
    _forget_scene()
    ui.unregister_properties()
    for cls in reversed(_classes()):
        bpy.utils.unregister_class(cls)
