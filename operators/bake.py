"""Baking the shadow mask: a node group in the result materials, or a corner colour attribute."""

from __future__ import annotations

import bpy
import numpy as np

GROUP = "Exact Shadow Mask"
NODE = "Exact Shadow Mask"  # name of the group node inserted in a material


def mask_group(attribute: str) -> bpy.types.ShaderNodeTree:
    """The node group: Color in, Color out, darkened towards Shadow Color where the face's
    ``attribute`` (shadow_lit) is False, by Strength."""
    name = f"{GROUP} ({attribute})" if attribute != "shadow_lit" else GROUP
    g = bpy.data.node_groups.get(name)
    if g is not None:
        return g
    g = bpy.data.node_groups.new(name, "ShaderNodeTree")
    g.interface.new_socket("Color", in_out="INPUT", socket_type="NodeSocketColor")
    sc = g.interface.new_socket("Shadow Color", in_out="INPUT", socket_type="NodeSocketColor")
    sc.default_value = (0.05, 0.07, 0.15, 1.0)
    st = g.interface.new_socket("Strength", in_out="INPUT", socket_type="NodeSocketFloat")
    st.default_value = 0.8
    st.min_value, st.max_value = 0.0, 1.0
    g.interface.new_socket("Color", in_out="OUTPUT", socket_type="NodeSocketColor")
    nin = g.nodes.new("NodeGroupInput")
    nout = g.nodes.new("NodeGroupOutput")
    attr = g.nodes.new("ShaderNodeAttribute")
    attr.attribute_type = "GEOMETRY"
    attr.attribute_name = attribute
    inv = g.nodes.new("ShaderNodeMath")
    inv.operation = "SUBTRACT"
    inv.inputs[0].default_value = 1.0
    mul = g.nodes.new("ShaderNodeMath")
    mul.operation = "MULTIPLY"
    mix = g.nodes.new("ShaderNodeMix")
    mix.data_type = "RGBA"
    lk = g.links.new
    lk(attr.outputs["Fac"], inv.inputs[1])
    lk(inv.outputs[0], mul.inputs[0])
    lk(nin.outputs["Strength"], mul.inputs[1])
    lk(mul.outputs[0], mix.inputs["Factor"])
    lk(nin.outputs["Color"], mix.inputs["A"])
    lk(nin.outputs["Shadow Color"], mix.inputs["B"])
    lk(mix.outputs["Result"], nout.inputs["Color"])
    for i, n in enumerate((nin, attr, inv, mul, mix, nout)):
        n.location = (200 * i, 0)
    return g


def _principled(mat):
    if mat.node_tree is None:
        return None
    for n in mat.node_tree.nodes:
        if n.type == "BSDF_PRINCIPLED":
            return n
    return None


def add_mask(mat, attribute: str = "shadow_lit") -> bool:
    """Insert the mask before the Principled BSDF's Base Color (once); the previous link or value
    feeds the mask, so the user's tree keeps working and :func:`remove_mask` restores it."""
    if mat.node_tree is None:
        mat.use_nodes = True
    nt = mat.node_tree
    if nt.nodes.get(NODE) is not None:
        return False
    bsdf = _principled(mat)
    if bsdf is None:
        bsdf = nt.nodes.new("ShaderNodeBsdfPrincipled")
        out = next((n for n in nt.nodes if n.type == "OUTPUT_MATERIAL"), None) or nt.nodes.new(
            "ShaderNodeOutputMaterial"
        )
        nt.links.new(bsdf.outputs["BSDF"], out.inputs["Surface"])
    base = bsdf.inputs["Base Color"]
    node = nt.nodes.new("ShaderNodeGroup")
    node.node_tree = mask_group(attribute)
    node.name = node.label = NODE
    node.location = (bsdf.location.x - 250, bsdf.location.y)
    if base.is_linked:
        src = base.links[0].from_socket
        nt.links.new(src, node.inputs["Color"])
    else:
        node.inputs["Color"].default_value = base.default_value
    nt.links.new(node.outputs["Color"], base)
    return True


def remove_mask(mat) -> bool:
    """Take the mask out again, reconnecting what fed it."""
    nt = mat.node_tree
    node = nt.nodes.get(NODE) if nt else None
    if node is None:
        return False
    targets = [lk.to_socket for lk in node.outputs["Color"].links]
    inp = node.inputs["Color"]
    for t in targets:
        if inp.is_linked:
            nt.links.new(inp.links[0].from_socket, t)
        else:
            t.default_value = inp.default_value
    nt.nodes.remove(node)
    return True


def result_objects(context):
    """Objects made by Exact Shadows (or selected meshes carrying a shadow_lit attribute)."""
    coll = bpy.data.collections.get("Exact Shadows")
    obs = list(coll.objects) if coll else []
    obs += [o for o in context.selected_objects if o.type == "MESH" and o not in obs]
    return [o for o in obs if o.type == "MESH"]


def bake_colors(me, attribute: str = "shadow_lit", name: str = "shadow_mask",
                shadow_color=(0.05, 0.07, 0.15, 1.0), strength: float = 0.8) -> None:
    """Write the mask into a corner colour attribute (BYTE_COLOR), for glTF / FBX export."""
    a = me.attributes.get(attribute)
    if a is None or a.domain != "FACE":
        raise ValueError(f"mesh '{me.name}' has no face attribute '{attribute}'")
    lit = np.zeros(len(me.polygons), bool)
    a.data.foreach_get("value", lit)
    ls = np.zeros(len(me.polygons), np.int32)
    lt = np.zeros(len(me.polygons), np.int32)
    me.polygons.foreach_get("loop_start", ls)
    me.polygons.foreach_get("loop_total", lt)
    corner_lit = np.repeat(lit, lt)
    white = np.ones(4)
    shade = (1 - strength) * white + strength * np.asarray(shadow_color, float)
    cols = np.where(corner_lit[:, None], white, shade)
    if name in me.attributes:
        me.attributes.remove(me.attributes[name])
    ca = me.color_attributes.new(name, "BYTE_COLOR", "CORNER")
    ca.data.foreach_set("color", cols.astype(np.float32).ravel())
    me.color_attributes.active_color = ca


class EXACT_SHADOWS_OT_add_mask(bpy.types.Operator):
    """Add the "Exact Shadow Mask" node group to the materials of the shadow results"""

    bl_idname = "exact_shadows.add_mask"
    bl_label = "Add shadow mask to materials"
    bl_options = {"REGISTER", "UNDO"}

    attribute: bpy.props.StringProperty(name="Attribute", default="shadow_lit")
    remove: bpy.props.BoolProperty(
        name="Remove", default=False, description="Take the mask out again"
    )

    def execute(self, context):
        obs = result_objects(context)
        if not obs:
            self.report({"ERROR"}, "No shadow results: run Compute exact shadows first")
            return {"CANCELLED"}
        n = 0
        for ob in obs:
            if not ob.data.materials:
                m = bpy.data.materials.new(f"{ob.name}_material")
                ob.data.materials.append(m)
            for m in ob.data.materials:
                if m is None:
                    continue
                n += remove_mask(m) if self.remove else add_mask(m, self.attribute)
        self.report({"INFO"}, f"{'Removed' if self.remove else 'Added'} the shadow mask in {n} materials")
        return {"FINISHED"}


class EXACT_SHADOWS_OT_bake_colors(bpy.types.Operator):
    """Write the shadow mask into a corner colour attribute of the shadow results (for export)"""

    bl_idname = "exact_shadows.bake_colors"
    bl_label = "Bake mask to colour attribute"
    bl_options = {"REGISTER", "UNDO"}

    attribute: bpy.props.StringProperty(name="Attribute", default="shadow_lit")
    name: bpy.props.StringProperty(name="Colour attribute", default="shadow_mask")
    strength: bpy.props.FloatProperty(name="Strength", default=0.8, min=0.0, max=1.0)

    def execute(self, context):
        obs = [o for o in result_objects(context) if self.attribute in o.data.attributes]
        if not obs:
            self.report({"ERROR"}, f"No mesh with attribute '{self.attribute}': compute shadows first")
            return {"CANCELLED"}
        for ob in obs:
            bake_colors(ob.data, self.attribute, self.name, strength=self.strength)
        self.report({"INFO"}, f"Baked '{self.name}' on {len(obs)} objects")
        return {"FINISHED"}
