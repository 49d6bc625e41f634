"""N-panel (View3D > Sidebar > Exact Shadows) with its Sun study subpanel, and the scene settings
they edit. Areas are shown in the scene's unit system."""

from __future__ import annotations

import bpy

from ..operators.props import FROM_SUN_POSITION, OUTPUTS, TARGETS, study_props
from ..robust_skeleton.lights import LIGHTS


def _is_light(self, ob):
    return ob.type == "LIGHT" and ob.data.type in LIGHTS


def fmt_area(context, m2: float) -> str:
    """An area in Blender units squared, in the scene's unit system (m², ft², ...)."""
    us = context.scene.unit_settings
    if us.system == "NONE":
        return f"{m2:.3f}"
    return bpy.utils.units.to_string(us.system, "AREA", m2 * us.scale_length ** 2, precision=3)


class ExactShadowsReportRow(bpy.types.PropertyGroup):
    kind: bpy.props.StringProperty(description="object or material")
    name: bpy.props.StringProperty(description="The receiver's name")
    area: bpy.props.FloatProperty(description="Total area")
    hours_area: bpy.props.FloatProperty(description="Area with at least the minimum hours of sun")
    min_hours: bpy.props.FloatProperty(description="The minimum hours of the report")


class ExactShadowsStudySettings(bpy.types.PropertyGroup):
    __annotations__ = {**study_props(), **dict(
        last_summary=bpy.props.StringProperty(description="The last study's summary"),
        last_attribute=bpy.props.StringProperty(default="sun_hours", description="The study's attribute"),
        last_max_hours=bpy.props.FloatProperty(description="The hours the last study stands for"),
        report=bpy.props.CollectionProperty(type=ExactShadowsReportRow),
        use_sun_position=bpy.props.BoolProperty(
            name="Use Sun Position", default=True,
            description="Take location, date, UTC offset and north offset from the Sun Position "
                        "extension when it is installed and set on the scene"),
    )}


class ExactShadowsSettings(bpy.types.PropertyGroup):
    light: bpy.props.PointerProperty(name="Light", type=bpy.types.Object, poll=_is_light,
                                     description="The sun or point lamp (empty: the active or only light)")
    eps: bpy.props.FloatProperty(name="Epsilon", min=0.0, default=0.0, precision=6, unit="LENGTH",
                                 description="Robustness length; 0 = automatic (1e-5 x scene size)")
    targets: bpy.props.EnumProperty(name="Targets", description="Which objects are split", items=TARGETS)
    output: bpy.props.EnumProperty(name="Output", description="Where the split faces go", items=OUTPUTS)
    last_summary: bpy.props.StringProperty()
    last_faces_in: bpy.props.IntProperty()
    last_faces_out: bpy.props.IntProperty()
    last_lit_area: bpy.props.FloatProperty()
    last_total_area: bpy.props.FloatProperty()
    last_seconds: bpy.props.FloatProperty()
    study: bpy.props.PointerProperty(type=ExactShadowsStudySettings)


_ADDON = __package__.rpartition(".")[0] or __package__


class ExactShadowsPreferences(bpy.types.AddonPreferences):
    """Defaults used by the panel: epsilon and the attribute names."""

    bl_idname = _ADDON

    default_eps: bpy.props.FloatProperty(name="Default epsilon", min=0.0, default=0.0, precision=6,
                                         unit="LENGTH", description="0 = automatic (1e-5 x scene size)")
    lit_attribute: bpy.props.StringProperty(name="Lit attribute", default="shadow_lit",
                                            description="FACE BOOLEAN attribute: True where lit")
    boundary_attribute: bpy.props.StringProperty(name="Boundary attribute", default="shadow_boundary",
                                                 description="EDGE BOOLEAN attribute: True on boundaries")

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
            box.label(text=f"Lit: {pct:.1f} % ({fmt_area(context, st.last_lit_area)})")
            box.label(text=f"Time: {st.last_seconds:.2f} s")


def _sun_position(context):
    from ..operators.study import sun_position_defaults

    return sun_position_defaults(context.scene)


class EXACT_SHADOWS_PT_study(bpy.types.Panel):
    bl_label = "Sun study"
    bl_space_type = "VIEW_3D"
    bl_region_type = "UI"
    bl_category = "Exact Shadows"
    bl_parent_id = "EXACT_SHADOWS_PT_panel"

    def draw(self, context):
        s = context.scene.exact_shadows
        st = s.study
        col = self.layout.column()
        sp = _sun_position(context)
        use_sp = sp is not None and st.use_sun_position
        if sp is not None:
            col.prop(st, "use_sun_position")
        sub = col.column()
        sub.enabled = not use_sp
        vals = dict(sp) if use_sp else {}
        for k in FROM_SUN_POSITION:
            if use_sp:
                sub.label(text=f"{st.bl_rna.properties[k].name}: {vals[k]:g}" if k != "date"
                          else f"Date: {vals[k]}")
            else:
                sub.prop(st, k)
        row = col.row(align=True)
        row.prop(st, "start")
        row.prop(st, "end")
        col.prop(st, "step")
        col.prop(st, "min_hours")
        col.prop(st, "targets")
        col.prop(st, "per_step")
        col.prop(st, "csv")
        col.prop(st, "dxf")
        col.prop(st, "svg")
        prefs = preferences(context)
        op = col.operator("exact_shadows.sun_study", icon="TIME")
        for k in study_props():
            setattr(op, k, vals[k] if use_sp and k in FROM_SUN_POSITION else getattr(st, k))
        op.output = s.output
        op.eps = s.eps if s.eps > 0 or prefs is None else prefs.default_eps
        op = col.operator("exact_shadows.sun_hours_material", icon="NODE_MATERIAL")
        op.attribute = st.last_attribute or "sun_hours"
        if st.report:
            box = col.box()
            box.label(text=f"At least {st.report[0].min_hours:g} h of sun:")
            for r in st.report:
                pct = 100 * r.hours_area / r.area if r.area > 0 else 0.0
                icon = "OBJECT_DATA" if r.kind == "object" else "MATERIAL"
                box.label(text=f"{r.name}: {fmt_area(context, r.hours_area)} of {fmt_area(context, r.area)} "
                               f"({pct:.1f} %)", icon=icon)


classes = (ExactShadowsPreferences, ExactShadowsReportRow, ExactShadowsStudySettings, ExactShadowsSettings,
           EXACT_SHADOWS_PT_panel, EXACT_SHADOWS_PT_study)


def register_properties():
    bpy.types.Scene.exact_shadows = bpy.props.PointerProperty(type=ExactShadowsSettings)


def unregister_properties():
    del bpy.types.Scene.exact_shadows
