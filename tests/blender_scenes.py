"""Blender scene builders and readers shared by the Blender tests and the column scripts (bpy only)."""

from __future__ import annotations

from types import SimpleNamespace

import bpy
import numpy as np


def fresh():
    """An empty scene; preferences (and so the installed extension) stay."""
    bpy.ops.wm.read_homefile(use_empty=True)
    assert hasattr(bpy.ops.exact_shadows, "compute")


def world_polys(objs):
    """Evaluated geometry of objects (and their instances) in world space, as oracle input."""
    dg = bpy.context.evaluated_depsgraph_get()
    Vs, offs, cvs = [], [0], []
    nv = 0
    names = {o.name for o in objs}
    # a text object also appears as a mesh instance of itself; take the instance only
    doubled = {i.parent.original.name for i in dg.object_instances if i.is_instance and i.parent}
    for inst in dg.object_instances:
        src = inst.parent.original if inst.is_instance and inst.parent else inst.object.original
        if src.name not in names or inst.object.type not in {"MESH", "FONT", "CURVE", "META"}:
            continue
        if not inst.is_instance and inst.object.type != "MESH" and src.name in doubled:
            continue
        me = inst.object.to_mesh()
        M = np.array(inst.matrix_world)
        co = np.array([M[:3, :3] @ v.co + M[:3, 3] for v in me.vertices]).reshape(-1, 3)
        for p in me.polygons:
            vs = list(p.vertices)
            # non-planar faces block as their fan triangles (documented); planar ones are unchanged
            for k in range(1, len(vs) - 1):
                cvs.extend([nv + vs[0], nv + vs[k], nv + vs[k + 1]])
                offs.append(len(cvs))
        Vs.append(co)
        nv += len(co)
        inst.object.to_mesh_clear()
    return np.concatenate(Vs), np.array(offs), np.array(cvs)


def output_arrays(objs, attr="shadow_lit"):
    """The result objects in world space, as the oracle reads a result; eps is the job's default
    (1e-5 of the diagonal of what it read, here the results themselves)."""
    Vs, offs, cvs, lit = [], [0], [], []
    nv = 0
    for ob in objs:
        me = ob.data
        M = np.array(ob.matrix_world)
        co = np.array([v.co for v in me.vertices]) @ M[:3, :3].T + M[:3, 3]
        a = me.attributes[attr]
        vals = np.zeros(len(me.polygons), bool)
        a.data.foreach_get("value", vals)
        for p in me.polygons:
            cvs.extend([nv + i for i in p.vertices])
            offs.append(len(cvs))
        lit.append(vals)
        Vs.append(co)
        nv += len(co)
    V = np.concatenate(Vs)
    return SimpleNamespace(vertices=V, face_offsets=np.array(offs), corner_verts=np.array(cvs),
                           lit=np.concatenate(lit), eps=1e-5 * float(np.linalg.norm(V.max(0) - V.min(0))))


def build_scene():
    """Ground with planar UVs, a colour attribute and two materials; a bevelled cube parented to
    a turned empty; a collection instance; a text object; a hidden box; a sun and a point lamp."""
    fresh()
    bpy.ops.mesh.primitive_grid_add(x_subdivisions=6, y_subdivisions=6, size=12)
    ground = bpy.context.active_object
    ground.name = "Ground"
    me = ground.data
    co = np.array([v.co for v in me.vertices])
    uv = me.uv_layers[0] if me.uv_layers else me.uv_layers.new(name="UVMap")
    loops_v = np.array([lp.vertex_index for lp in me.loops])
    uvv = co[loops_v][:, :2] * [0.05, 0.1] + [0.5, 0.25]  # planar projection
    uv.data.foreach_set("uv", uvv.astype(np.float32).ravel())
    col = me.color_attributes.new("tint", "FLOAT_COLOR", "POINT")
    c = np.c_[(co[:, :2] + 6) / 12, np.zeros(len(co)), np.ones(len(co))]
    col.data.foreach_set("color", c.astype(np.float32).ravel())
    m0 = bpy.data.materials.new("Grass")
    m1 = bpy.data.materials.new("Stone")
    me.materials.append(m0)
    me.materials.append(m1)
    cx = np.array([p.center.x for p in me.polygons])
    me.polygons.foreach_set("material_index", (cx > 0).astype(np.int32))
    bpy.ops.object.empty_add(location=(1, 0.5, 0), rotation=(0, 0, 0.4))
    pivot = bpy.context.active_object
    bpy.ops.mesh.primitive_cube_add(size=1.5, location=(0, 0, 2.0))
    cube = bpy.context.active_object
    cube.name = "Cube"
    cube.modifiers.new("Bevel", "BEVEL").width = 0.1
    cube.parent = pivot
    coll = bpy.data.collections.new("Props")
    bpy.context.scene.collection.children.link(coll)
    bpy.ops.mesh.primitive_cone_add(radius1=0.5, depth=1.5, location=(0, 0, 0.75))
    cone = bpy.context.active_object
    for c_ in cone.users_collection:
        c_.objects.unlink(cone)
    coll.objects.link(cone)
    coll.hide_render = False
    bpy.context.view_layer.layer_collection.children["Props"].exclude = True
    bpy.ops.object.collection_instance_add(collection="Props", location=(-3, 3, 0))
    inst = bpy.context.active_object
    inst.name = "ConeInstance"
    bpy.ops.object.text_add(location=(2, -4, 0.5), rotation=(1.2, 0, 0))
    txt = bpy.context.active_object
    txt.name = "Label"
    txt.data.extrude = 0.05
    bpy.ops.mesh.primitive_cube_add(size=3, location=(-3, -3, 3))
    hidden = bpy.context.active_object
    hidden.name = "HiddenBox"
    hidden.hide_set(True)
    bpy.ops.object.light_add(type="SUN", rotation=(0.6, 0.25, 0.3))
    sun = bpy.context.active_object
    sun.name = "Sun"
    bpy.ops.object.light_add(type="POINT", location=(2.5, 1.5, 5))
    bpy.context.active_object.name = "Lamp"
    return dict(ground=ground, cube=cube, inst=inst, txt=txt, hidden=hidden, sun=sun)


def sun_dir():
    M = np.array(bpy.data.objects["Sun"].matrix_world)
    d = -M[:3, 2]
    return d / np.linalg.norm(d)


def mask_scene():
    """A ground half in the shadow of a wall, seen from above by an orthographic camera."""
    fresh()
    bpy.ops.mesh.primitive_plane_add(size=4)
    ground = bpy.context.active_object
    m = bpy.data.materials.new("White")
    if m.node_tree is None:  # Blender 4.x; 5.x always has a tree
        m.use_nodes = True
    ground.data.materials.append(m)
    bpy.ops.mesh.primitive_cube_add(size=1, location=(0, 0, 3), scale=(3, 3, 0.05))  # roof over x<0
    bpy.context.active_object.location.x = -1.5
    bpy.ops.object.light_add(type="SUN", rotation=(0, 0, 0))
    bpy.context.active_object.name = "Sun"
    bpy.ops.object.camera_add(location=(0, 0, 10))
    cam = bpy.context.active_object
    cam.data.type = "ORTHO"
    cam.data.ortho_scale = 4
    bpy.context.scene.camera = cam
    return ground
