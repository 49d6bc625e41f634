"""bpy.ops.exact_shadows.compute: the Compute exact shadows operator."""

from __future__ import annotations

import threading

import bpy

from ..robust_skeleton import Cancelled
from .adapter import JobError
from .job import Options, compute, finish, prepare, run_job


class EXACT_SHADOWS_OT_compute(bpy.types.Operator):
    """Split the scene's faces along the exact shadow boundaries of a sun or point lamp"""

    bl_idname = "exact_shadows.compute"
    bl_label = "Compute exact shadows"
    bl_options = {"REGISTER", "UNDO"}

    light: bpy.props.StringProperty(
        name="Light", description="Light object (empty: the active or only light)"
    )
    eps: bpy.props.FloatProperty(name="Epsilon", description="Robustness length; 0 = automatic", min=0.0,
                                 default=0.0, precision=6, unit="LENGTH")
    targets: bpy.props.EnumProperty(
        name="Targets",
        items=[("VISIBLE", "Visible", "All visible objects receive shadows"),
               ("SELECTED", "Selected", "Only selected objects are split (all visible ones cast)"),
               ("ALL", "All", "Every visible object, selected or not")],
        default="VISIBLE",
    )
    output: bpy.props.EnumProperty(
        name="Output",
        items=[("NEW", "New objects", "New objects in the 'Exact Shadows' collection; sources hidden"),
               ("REPLACE", "Replace", "Replace the source mesh data (undo restores it)")],
        default="NEW",
    )
    lit_attribute: bpy.props.StringProperty(name="Lit attribute", default="shadow_lit")
    boundary_attribute: bpy.props.StringProperty(name="Boundary attribute", default="shadow_boundary")
    show_skeleton: bpy.props.BoolProperty(name="Show skeleton", description="Add the skeleton's nodes and "
                                          "arcs as a wire object", default=False)

    def _opts(self):
        return Options(self.light, self.eps, self.targets, self.output, self.lit_attribute,
                       "shadow_facing", self.boundary_attribute, self.show_skeleton)

    def execute(self, context):
        """Synchronous run (scripts, background mode, redo panel)."""
        try:
            summary = run_job(context, self._opts(), progress=lambda s: None)
        except JobError as e:
            self.report({"ERROR"}, str(e))
            return {"CANCELLED"}
        return self._done(context, summary)

    # ---- interactive: the core runs in a worker thread; progress bar, status text, Esc cancels
    def invoke(self, context, event):
        if context.window is None or bpy.app.background:
            return self.execute(context)
        try:
            self._prep = prepare(context, self._opts(), progress=lambda s: None)
        except JobError as e:
            self.report({"ERROR"}, str(e))
            return {"CANCELLED"}
        self._phase, self._frac = "starting", 0.0
        self._cancel = threading.Event()
        self._result, self._error = None, None

        def core_progress(phase, frac):
            self._phase, self._frac = phase, frac
            if self._cancel.is_set():
                raise Cancelled()

        def work():
            try:
                self._result = compute(self._prep, progress=lambda s: None, core_progress=core_progress)
            except BaseException as e:  # reported from the main thread
                self._error = e

        self._thread = threading.Thread(target=work, daemon=True)
        self._thread.start()
        wm = context.window_manager
        self._timer = wm.event_timer_add(0.1, window=context.window)
        wm.progress_begin(0, 100)
        wm.modal_handler_add(self)
        return {"RUNNING_MODAL"}

    def _end(self, context):
        wm = context.window_manager
        wm.event_timer_remove(self._timer)
        wm.progress_end()
        context.workspace.status_text_set(None)

    def modal(self, context, event):
        if event.type == "ESC":
            self._cancel.set()
        if event.type != "TIMER" and event.type != "ESC":
            return {"PASS_THROUGH"}
        if self._thread.is_alive():
            context.window_manager.progress_update(int(100 * self._frac))
            context.workspace.status_text_set(
                f"Exact shadows: {self._phase} ({100 * self._frac:.0f} %) - Esc to cancel"
            )
            return {"RUNNING_MODAL"}
        self._end(context)
        if isinstance(self._error, Cancelled):
            self.report({"WARNING"}, "Exact shadows cancelled: the scene is unchanged")
            return {"CANCELLED"}
        if self._error is not None:
            e = self._error
            msg = str(e) if isinstance(e, JobError) else f"Exact shadows failed: {e}"
            self.report({"ERROR"}, msg)
            return {"CANCELLED"}
        try:
            summary = finish(context, self._prep, self._result, progress=lambda s: None)
        except JobError as e:
            self.report({"ERROR"}, str(e))
            return {"CANCELLED"}
        return self._done(context, summary)

    def _done(self, context, summary):
        st = getattr(context.scene, "exact_shadows", None)
        if st is not None:
            st.last_summary = summary.text()
            st.last_faces_in = summary.faces_in
            st.last_faces_out = summary.faces_out
            st.last_lit_area = summary.lit_area
            st.last_total_area = summary.total_area
            st.last_seconds = summary.seconds
        self.report({"INFO"}, summary.text())
        return {"FINISHED"}
