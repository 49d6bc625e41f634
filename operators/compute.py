"""bpy.ops.exact_shadows.compute: the Compute exact shadows operator."""

from __future__ import annotations

import bpy

from .adapter import JobError
from .job import Options, run_job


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

    def execute(self, context):
        opts = Options(self.light, self.eps, self.targets, self.output, self.lit_attribute,
                       "shadow_facing", self.boundary_attribute, self.show_skeleton)
        try:
            summary = run_job(context, opts, progress=lambda s: None)
        except JobError as e:
            self.report({"ERROR"}, str(e))
            return {"CANCELLED"}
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
