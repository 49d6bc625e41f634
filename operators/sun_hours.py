"""The sun-study operators: Sun study (modal, cancellable), Sun Position defaults, and the
"Exact Sun Hours" node group with a legend object the user can render."""

from __future__ import annotations

import bpy
import numpy as np

from .adapter import JobError, build_mesh
from .bake import _principled
from .compute import WorkerOperator
from .props import OUTPUTS, study_props
from .study import (
    StudyOptions,
    compute_study,
    finish_study,
    prepare_study,
    run_study,
    study_steps,
    sun_position_defaults,
)

GROUP = "Exact Sun Hours"
NODE = "Exact Sun Hours"
LEGEND = "Exact Sun Hours legend"
# the ramp: no sun (deep blue), a little (violet), half the day (orange), all of it (pale yellow)
RAMP = [(0.0, (0.02, 0.04, 0.3, 1.0)), (0.25, (0.4, 0.08, 0.5, 1.0)), (0.6, (0.95, 0.35, 0.05, 1.0)),
        (1.0, (1.0, 0.85, 0.15, 1.0))]


def sun_hours_group(attribute: str = "sun_hours") -> bpy.types.ShaderNodeTree:
    """The node group: Color in, Color out, the ramp over the face's ``attribute`` (hours, from 0
    to Max Hours) mixed over Color by Strength; also the ramp's Factor."""
    name = f"{GROUP} ({attribute})" if attribute != "sun_hours" else GROUP
    g = bpy.data.node_groups.get(name)
    if g is not None:
        return g
    g = bpy.data.node_groups.new(name, "ShaderNodeTree")
    g.interface.new_socket("Color", in_out="INPUT", socket_type="NodeSocketColor")
    mh = g.interface.new_socket("Max Hours", in_out="INPUT", socket_type="NodeSocketFloat")
    mh.default_value, mh.min_value = 8.0, 0.0
    st = g.interface.new_socket("Strength", in_out="INPUT", socket_type="NodeSocketFloat")
    st.default_value, st.min_value, st.max_value = 1.0, 0.0, 1.0
    g.interface.new_socket("Color", in_out="OUTPUT", socket_type="NodeSocketColor")
    g.interface.new_socket("Factor", in_out="OUTPUT", socket_type="NodeSocketFloat")
    nin, nout = g.nodes.new("NodeGroupInput"), g.nodes.new("NodeGroupOutput")
    attr = g.nodes.new("ShaderNodeAttribute")
    attr.attribute_type = "GEOMETRY"
    attr.attribute_name = attribute
    div = g.nodes.new("ShaderNodeMath")
    div.operation = "DIVIDE"
    div.use_clamp = True
    ramp = g.nodes.new("ShaderNodeValToRGB")
    els = ramp.color_ramp.elements
    els[0].position, els[0].color = RAMP[0]
    els[1].position, els[1].color = RAMP[-1]
    for pos, col in RAMP[1:-1]:
        e = els.new(pos)
        e.color = col
    mix = g.nodes.new("ShaderNodeMix")
    mix.data_type = "RGBA"
    lk = g.links.new
    lk(attr.outputs["Fac"], div.inputs[0])
    lk(nin.outputs["Max Hours"], div.inputs[1])
    lk(div.outputs[0], ramp.inputs["Fac"])
    lk(nin.outputs["Strength"], mix.inputs["Factor"])
    lk(nin.outputs["Color"], mix.inputs["A"])
    lk(ramp.outputs["Color"], mix.inputs["B"])
    lk(mix.outputs["Result"], nout.inputs["Color"])
    lk(div.outputs[0], nout.inputs["Factor"])
    for i, n in enumerate((nin, attr, div, ramp, mix, nout)):
        n.location = (220 * i, 0)
    return g


def add_sun_hours(mat, attribute: str = "sun_hours", max_hours: float = 8.0) -> bool:
    """Insert the group before the Principled BSDF's Base Color (once; the previous link or
    value feeds it), with Max Hours set."""
    if mat.node_tree is None:
        mat.use_nodes = True
    nt = mat.node_tree
    node = nt.nodes.get(NODE)
    if node is not None:
        node.inputs["Max Hours"].default_value = max_hours
        return False
    bsdf = _principled(mat)
    if bsdf is None:
        bsdf = nt.nodes.new("ShaderNodeBsdfPrincipled")
        out = next((n for n in nt.nodes if n.type == "OUTPUT_MATERIAL"), None) or nt.nodes.new(
            "ShaderNodeOutputMaterial")
        nt.links.new(bsdf.outputs["BSDF"], out.inputs["Surface"])
    base = bsdf.inputs["Base Color"]
    node = nt.nodes.new("ShaderNodeGroup")
    node.node_tree = sun_hours_group(attribute)
    node.name = node.label = NODE
    node.location = (bsdf.location.x - 250, bsdf.location.y)
    node.inputs["Max Hours"].default_value = max_hours
    if base.is_linked:
        nt.links.new(base.links[0].from_socket, node.inputs["Color"])
    else:
        node.inputs["Color"].default_value = base.default_value
    nt.links.new(node.outputs["Color"], base)
    return True


def study_objects(context, attribute: str):
    """Objects holding a sun study's results (a FACE attribute ``attribute``)."""
    coll = bpy.data.collections.get("Exact Shadows")
    obs = list(coll.objects) if coll else []
    obs += [o for o in context.scene.objects if o.type == "MESH" and o not in obs]
    return [o for o in obs if o.type == "MESH" and o.name != LEGEND and attribute in o.data.attributes
            and o.data.attributes[attribute].domain == "FACE"]


def make_legend(context, obs, attribute: str, max_hours: float, steps: int = 8):
    """A legend behind the results (beyond them along +Y): a strip of quads whose ``attribute`` runs from 0 to
    ``max_hours`` (coloured by the same group), and a text label per tick (children of the
    strip: move the strip to move the legend)."""
    for name in [o.name for o in bpy.data.objects if o.name.startswith(LEGEND)]:
        bpy.data.objects.remove(bpy.data.objects[name])
    lo = np.min([np.array(o.matrix_world) @ np.r_[c[:], 1] for o in obs for c in o.bound_box], axis=0)[:3]
    hi = np.max([np.array(o.matrix_world) @ np.r_[c[:], 1] for o in obs for c in o.bound_box], axis=0)[:3]
    width = max(float(hi[0] - lo[0]), 1.0) * 0.6
    cell = width / 32
    x = np.linspace(0, width, 33)
    V = np.concatenate([np.stack([x, np.zeros(33), np.zeros(33)], 1),
                        np.stack([x, np.full(33, 2 * cell), np.zeros(33)], 1)])
    i = np.arange(32)
    F = np.stack([i, i + 1, 33 + i + 1, 33 + i], 1)
    me = build_mesh(LEGEND, V, np.arange(0, 4 * 32 + 1, 4), F.ravel())
    a = me.attributes.new(attribute, "FLOAT", "FACE")
    a.data.foreach_set("value", ((i + 0.5) / 32 * max_hours).astype(np.float32))
    mat = bpy.data.materials.get(LEGEND) or bpy.data.materials.new(LEGEND)
    add_sun_hours(mat, attribute, max_hours)
    me.materials.append(mat)
    coll = obs[0].users_collection[0] if obs[0].users_collection else context.scene.collection
    leg = bpy.data.objects.new(LEGEND, me)
    leg.location = (lo[0], hi[1] + 4 * cell, lo[2])  # behind the results (+Y)
    coll.objects.link(leg)
    tm = bpy.data.materials.get(f"{LEGEND} text") or bpy.data.materials.new(f"{LEGEND} text")
    if tm.node_tree is None:  # Blender 4.x; 5.x always has a tree
        tm.use_nodes = True
    b = _principled(tm)
    if b is not None:  # light text that shows on dark and light backgrounds
        b.inputs["Base Color"].default_value = (0.95, 0.95, 0.95, 1.0)
        b.inputs["Emission Color"].default_value = (0.95, 0.95, 0.95, 1.0)
        b.inputs["Emission Strength"].default_value = 0.6
    for k in range(steps + 1):
        h = max_hours * k / steps
        cu = bpy.data.curves.new(f"{LEGEND} {h:g} h", "FONT")
        cu.body = f"{h:g} h"
        cu.size = 2.0 * cell
        cu.materials.append(tm)
        cu.align_x = "CENTER"
        t = bpy.data.objects.new(f"{LEGEND} {h:g} h", cu)
        t.location = (width * k / steps, 2.8 * cell, 0.0)  # beyond the strip
        t.parent = leg
        coll.objects.link(t)
    return leg


class EXACT_SHADOWS_OT_sun_study(WorkerOperator, bpy.types.Operator):
    """Exact sun study: the overlay of the sun's exact shadows over a day, with the hours of sun
    of every face, an area report and plan drawings"""

    bl_idname = "exact_shadows.sun_study"
    bl_label = "Run sun study"
    bl_options = {"REGISTER", "UNDO"}
    _what = "Sun study"

    __annotations__ = {
        **study_props(),
        "output": bpy.props.EnumProperty(name="Output", description="Where the split faces go",
                                         items=OUTPUTS, default="NEW"),
        "eps": bpy.props.FloatProperty(name="Epsilon", description="Robustness length; 0 = automatic",
                                       min=0.0, default=0.0, precision=6, unit="LENGTH"),
    }

    def _opts(self) -> StudyOptions:
        return StudyOptions(**{k: getattr(self, k) for k in study_props()}, output=self.output,
                            eps=self.eps)

    def _prepare(self, context):
        return prepare_study(context, self._opts(), progress=lambda s: None)

    def _compute(self, prep, core_progress):
        return compute_study(prep, progress=lambda s: None, core_progress=core_progress)

    def _finish(self, context, prep, result):
        return finish_study(context, prep, result, progress=lambda s: None)

    def execute(self, context):
        try:
            summary = run_study(context, self._opts(), progress=lambda s: None)
        except JobError as e:
            self.report({"ERROR"}, str(e))
            return {"CANCELLED"}
        return self._done(context, summary)

    def _done(self, context, summary):
        s = getattr(context.scene, "exact_shadows", None)
        if s is not None:
            r = s.study
            r.last_summary = summary.text()
            r.last_attribute = summary.hours_name
            r.last_max_hours = float(study_steps(summary.opts)[2].sum())
            r.report.clear()
            for row in summary.rows:
                it = r.report.add()
                it.kind, it.name, it.area, it.hours_area = row.kind, row.name, row.area, row.hours_area
                it.min_hours = row.min_hours
        self.report({"INFO"}, summary.text())
        return {"FINISHED"}


class EXACT_SHADOWS_OT_sun_hours_material(bpy.types.Operator):
    """Colour the sun study's results by their hours of sun (the "Exact Sun Hours" node group in
    their materials) and add a legend object beside them"""

    bl_idname = "exact_shadows.sun_hours_material"
    bl_label = "Sun hours material"
    bl_options = {"REGISTER", "UNDO"}

    attribute: bpy.props.StringProperty(name="Attribute", default="sun_hours",
                                        description="FACE FLOAT attribute holding the hours of sun")
    max_hours: bpy.props.FloatProperty(name="Max hours", default=0.0, min=0.0,
                                       description="Hours at the top of the ramp; 0 = the study's total")
    legend: bpy.props.BoolProperty(name="Legend", default=True, description="Add a legend object")

    def execute(self, context):
        obs = study_objects(context, self.attribute)
        if not obs:
            self.report({"ERROR"}, f"No object with a face attribute '{self.attribute}': "
                                   "run a sun study first")
            return {"CANCELLED"}
        mh = self.max_hours or max(float(o.get("exact_shadows_max_hours", 0.0)) for o in obs) or 8.0
        n = 0
        for ob in obs:
            if not ob.data.materials:
                ob.data.materials.append(bpy.data.materials.new(f"{ob.name}_material"))
            for m in ob.data.materials:
                if m is not None:
                    n += add_sun_hours(m, self.attribute, mh)
        if self.legend:
            make_legend(context, obs, self.attribute, mh)
        extra = ", with a legend" if self.legend else ""
        self.report({"INFO"}, f"Sun hours (0 to {mh:g} h) in {n} materials{extra}")
        return {"FINISHED"}


class EXACT_SHADOWS_OT_use_sun_position(bpy.types.Operator):
    """Take the location, date, UTC offset and north offset from the Sun Position extension"""

    bl_idname = "exact_shadows.use_sun_position"
    bl_label = "From Sun Position"
    bl_options = {"REGISTER", "UNDO"}

    @classmethod
    def poll(cls, context):
        return sun_position_defaults(context.scene) is not None

    def execute(self, context):
        d = sun_position_defaults(context.scene)
        st = context.scene.exact_shadows.study
        for k, v in d.items():
            setattr(st, k, v)
        self.report({"INFO"}, f"Sun Position: {d['latitude']:.4f}, {d['longitude']:.4f}, {d['date']}, "
                              f"UTC{d['utc_offset']:+g}, north offset {d['north_offset']:.1f} deg")
        return {"FINISHED"}
