"""N-panel (View3D > Sidebar > Exact Shadows) and the scene settings it edits."""

from __future__ import annotations

import bpy

from ..robust_skeleton.lights import LIGHTS


def _is_light(self, ob):
    return ob.type == "LIGHT" and ob.data.type in LIGHTS


class ExactShadowsSettings(bpy.types.PropertyGroup):
    light: bpy.props.PointerProperty(name="Light", type=bpy.types.Object, poll=_is_light)
    eps: bpy.props.FloatProperty(name="Epsilon", min=0.0, default=0.0, precision=6, unit="LENGTH",
                                 description="Robustness length; 0 = automatic (1e-5 x scene size)")
    targets: bpy.props.EnumProperty(
        name="Targets",
        items=[("VISIBLE", "Visible", ""), ("SELECTED", "Selected", ""), ("ALL", "All", "")],
    )
    output: bpy.props.EnumProperty(
        name="Output", items=[("NEW", "New objects", ""), ("REPLACE", "Replace", "")]
    )
    last_summary: bpy.props.StringProperty()
    last_faces_in: bpy.props.IntProperty()
    last_faces_out: bpy.props.IntProperty()
    last_lit_area: bpy.props.FloatProperty()
    last_total_area: bpy.props.FloatProperty()
    last_seconds: bpy.props.FloatProperty()


_ADDON = __package__.rpartition(".")[0] or __package__


class ExactShadowsPreferences(bpy.types.AddonPreferences):
    """Defaults used by the panel: epsilon and the attribute names."""

    bl_idname = _ADDON

    default_eps: bpy.props.FloatProperty(name="Default epsilon", min=0.0, default=0.0, precision=6,
                                         unit="LENGTH", description="0 = automatic (1e-5 x scene size)")
    lit_attribute: bpy.props.StringProperty(name="Lit attribute", default="shadow_lit")
    boundary_attribute: bpy.props.StringProperty(name="Boundary attribute", default="shadow_boundary")

    def draw(self, context):
        col = self.layout.column()
        col.prop(self, "default_eps")
        col.prop(self, "lit_attribute")
        col.prop(self, "boundary_attribute")


def preferences(context):
    addon = context.preferences.addons.get(_ADDON)
    return addon.preferences if addon else None


class EXACT_SHADOWS_PT_panel(bpy.types.Panel):
    bl_label = "Exact Shadows"
    bl_space_type = "VIEW_3D"
    bl_region_type = "UI"
    bl_category = "Exact Shadows"

    def draw(self, context):
        st = context.scene.exact_shadows
        col = self.layout.column()
        col.prop(st, "light")
        col.prop(st, "eps")
        col.prop(st, "targets")
        col.prop(st, "output")
        prefs = preferences(context)
        op = col.operator("exact_shadows.compute", icon="LIGHT_SUN")
        op.light = st.light.name if st.light else ""
        op.eps = st.eps if st.eps > 0 or prefs is None else prefs.default_eps
        if prefs is not None:
            op.lit_attribute = prefs.lit_attribute
            op.boundary_attribute = prefs.boundary_attribute
        op.targets = st.targets
        op.output = st.output
        row = col.row(align=True)
        row.operator("exact_shadows.add_mask", text="Mask in materials", icon="NODE_MATERIAL")
        row.operator("exact_shadows.bake_colors", text="Bake to colours", icon="COLOR")
        if st.last_faces_in:
            box = col.box()
            box.label(text=f"Faces: {st.last_faces_in} in, {st.last_faces_out} out")
            pct = 100 * st.last_lit_area / st.last_total_area if st.last_total_area else 0
            box.label(text=f"Lit: {pct:.1f} % ({st.last_lit_area:.2f} m²)")
            box.label(text=f"Time: {st.last_seconds:.2f} s")


classes = (ExactShadowsPreferences, ExactShadowsSettings, EXACT_SHADOWS_PT_panel)


def register_properties():
    bpy.types.Scene.exact_shadows = bpy.props.PointerProperty(type=ExactShadowsSettings)


def unregister_properties():
    del bpy.types.Scene.exact_shadows
