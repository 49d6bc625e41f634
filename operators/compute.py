"""bpy.ops.exact_shadows.compute (Compute exact shadows) and the modal worker it shares with the
sun study: the core runs in a worker thread, with a progress bar and Esc to cancel."""

from __future__ import annotations

import threading

import bpy

from ..robust_skeleton import Cancelled
from .adapter import JobError
from .job import Options, compute, finish, prepare, run_job
from .props import OUTPUTS, TARGETS


class WorkerOperator:
    """A modal operator whose core runs in a worker thread. Subclasses give ``_prepare(context)``
    (main thread, reads the scene), ``_compute(prep, core_progress)`` (no bpy), ``_finish(context,
    prep, result)`` (main thread, writes) and ``_done(context, summary)``."""

    _what = "Exact shadows"

    def execute(self, context):
        """Synchronous run (scripts, background mode, redo panel)."""
        try:
            prep = self._prepare(context)
            summary = self._finish(context, prep, self._compute(prep, None))
        except JobError as e:
            self.report({"ERROR"}, str(e))
            return {"CANCELLED"}
        return self._done(context, summary)

    def invoke(self, context, event):
        if context.window is None or bpy.app.background:
            return self.execute(context)
        try:
            self._prep = self._prepare(context)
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
                self._result = self._compute(self._prep, core_progress)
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
                f"{self._what}: {self._phase} ({100 * self._frac:.0f} %) - Esc to cancel"
            )
            return {"RUNNING_MODAL"}
        self._end(context)
        if isinstance(self._error, Cancelled):
            self.report({"WARNING"}, f"{self._what} cancelled: the scene is unchanged")
            return {"CANCELLED"}
        if self._error is not None:
            e = self._error
            msg = str(e) if isinstance(e, JobError) else f"{self._what} failed: {e}"
            self.report({"ERROR"}, msg)
            return {"CANCELLED"}
        try:
            summary = self._finish(context, self._prep, self._result)
        except JobError as e:
            self.report({"ERROR"}, str(e))
            return {"CANCELLED"}
        return self._done(context, summary)


class EXACT_SHADOWS_OT_compute(WorkerOperator, bpy.types.Operator):
    """Split the scene's faces along the exact shadow boundaries of a sun or point lamp"""

    bl_idname = "exact_shadows.compute"
    bl_label = "Compute exact shadows"
    bl_options = {"REGISTER", "UNDO"}

    light: bpy.props.StringProperty(
        name="Light", description="Light object (empty: the active or only light)"
    )
    eps: bpy.props.FloatProperty(name="Epsilon", description="Robustness length; 0 = automatic", min=0.0,
                                 default=0.0, precision=6, unit="LENGTH")
    targets: bpy.props.EnumProperty(name="Targets", description="Which objects are split", items=TARGETS,
                                    default="VISIBLE")
    output: bpy.props.EnumProperty(name="Output", description="Where the split faces go", items=OUTPUTS,
                                   default="NEW")
    lit_attribute: bpy.props.StringProperty(name="Lit attribute", default="shadow_lit",
                                            description="FACE BOOLEAN attribute: True where lit")
    boundary_attribute: bpy.props.StringProperty(name="Boundary attribute", default="shadow_boundary",
                                                 description="EDGE BOOLEAN attribute: True on boundaries")
    show_skeleton: bpy.props.BoolProperty(name="Show skeleton", description="Add the skeleton's nodes and "
                                          "arcs as a wire object", default=False)

    def _opts(self):
        return Options(self.light, self.eps, self.targets, self.output, self.lit_attribute,
                       "shadow_facing", self.boundary_attribute, self.show_skeleton)

    def _prepare(self, context):
        return prepare(context, self._opts(), progress=lambda s: None)

    def _compute(self, prep, core_progress):
        return compute(prep, progress=lambda s: None, core_progress=core_progress)

    def _finish(self, context, prep, result):
        return finish(context, prep, result, progress=lambda s: None)

    def execute(self, context):
        """Synchronous run (scripts, background mode, redo panel)."""
        try:
            summary = run_job(context, self._opts(), progress=lambda s: None)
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
