"""The Blender extension, in this column's bpy wheel (5.0.1 under Python 3.11, 5.2.4 under 3.13):
installed from a zip built by Blender's own extension builder, run on scenes built here, checked
against the independent oracle."""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile

import numpy as np
import pytest

os.environ.setdefault("BLENDER_USER_RESOURCES", tempfile.mkdtemp(prefix="es_user_"))
bpy = pytest.importorskip("bpy")

from .blender_scenes import build_scene, fresh, mask_scene, output_arrays, sun_dir, world_polys  # noqa: E402
from .oracle import check_shadows  # noqa: E402

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


@pytest.fixture(scope="module")
def ext():
    """Build the zip with blender_ext.py and install it the way a user does."""
    out = tempfile.mkdtemp(prefix="es_dist_")
    r = subprocess.run([sys.executable, os.path.join(ROOT, "scripts", "build_extension.py"), "--out", out],
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stdout + r.stderr
    zips = [f for f in os.listdir(out) if f.endswith(".zip")]
    assert len(zips) == 1
    bpy.ops.wm.read_factory_settings(use_empty=True)
    res = bpy.ops.extensions.package_install_files(
        filepath=os.path.join(out, zips[0]), repo="user_default", enable_on_install=True
    )
    assert res == {"FINISHED"}
    assert hasattr(bpy.ops.exact_shadows, "compute")
    mod = sys.modules["bl_ext.user_default.exact_shadows"]
    return mod


@pytest.fixture(autouse=True)
def _empty_scene(ext):
    """Every test starts from an empty scene (the installed extension stays), whatever ran before."""
    fresh()
    yield


def test_compute_new_objects_oracle_uvs_materials(ext):
    s = build_scene()
    sources = [s["ground"], s["cube"], s["inst"], s["txt"]]
    V, off, cv = world_polys(sources)
    assert bpy.ops.exact_shadows.compute(light="Sun") == {"FINISHED"}
    coll = bpy.data.collections["Exact Shadows"]
    outs = {o["exact_shadows_source"]: o for o in coll.objects}
    assert set(outs) == {"Ground", "Cube", "ConeInstance", "Label"}
    assert "HiddenBox" not in outs
    for src in sources:
        assert src.hide_get() and src.hide_render  # hidden, not deleted
        assert src.name in bpy.data.objects
    # lit flags against the independent oracle, in world space
    res = output_arrays(list(outs.values()))
    n, bad, _ = check_shadows(V, off, cv, res, ("sun", sun_dir()), n_per_face=4, margin=2e-3)
    assert n > 100 and bad == 0, (n, bad)
    g = outs["Ground"].data
    assert len(g.polygons) > 36  # split
    # planar-projected UVs at every corner, new ones included, match the positions
    co = np.array([v.co for v in g.vertices])
    lv = np.array([lp.vertex_index for lp in g.loops])
    uv = np.zeros(2 * len(g.loops), np.float32)
    g.attributes["UVMap"].data.foreach_get("vector", uv)
    assert np.allclose(uv.reshape(-1, 2), co[lv][:, :2] * [0.05, 0.1] + [0.5, 0.25], atol=1e-5)
    # colour attribute interpolated at points
    colv = np.zeros(4 * len(g.vertices), np.float32)
    g.attributes["tint"].data.foreach_get("color", colv)
    assert np.allclose(colv.reshape(-1, 4)[:, :2], (co[:, :2] + 6) / 12, atol=1e-5)
    # materials per face: Grass where x < 0, Stone where x > 0
    assert [m.name for m in g.materials] == ["Grass", "Stone"]
    mi = np.zeros(len(g.polygons), np.int32)
    g.polygons.foreach_get("material_index", mi)
    cx = np.array([p.center.x for p in g.polygons])
    assert (mi[cx < -1e-6] == 0).all() and (mi[cx > 1e-6] == 1).all()
    # transform kept: result in the source's object space
    assert np.allclose(np.array(outs["Cube"].matrix_world), np.array(s["cube"].matrix_world))
    # boundary edges exist where lit changes
    be = np.zeros(len(g.edges), bool)
    g.attributes["shadow_boundary"].data.foreach_get("value", be)
    assert be.any()


def test_operator_declares_undo_and_second_lamp_keeps_attributes(ext):
    build_scene()
    rna = bpy.ops.exact_shadows.compute.get_rna_type()
    assert rna.identifier == "EXACT_SHADOWS_OT_compute"
    from bl_ext.user_default.exact_shadows.operators.compute import EXACT_SHADOWS_OT_compute as Op

    assert {"REGISTER", "UNDO"} <= Op.bl_options
    assert bpy.ops.exact_shadows.compute(light="Sun") == {"FINISHED"}
    first = {o.name for o in bpy.data.collections["Exact Shadows"].objects}
    # run again on the results, for the lamp
    V, off, cv = world_polys([bpy.data.objects[n] for n in first])
    assert bpy.ops.exact_shadows.compute(light="Lamp") == {"FINISHED"}
    new = [o for o in bpy.data.collections["Exact Shadows"].objects if o.name not in first]
    assert new
    for o in new:
        names = set(o.data.attributes.keys())
        assert {"shadow_lit", "shadow_lit_Lamp", "shadow_facing_Lamp"} <= names
    lamp = np.array(bpy.data.objects["Lamp"].matrix_world)[:3, 3]
    res = output_arrays(new, attr="shadow_lit_Lamp")
    n, bad, _ = check_shadows(V, off, cv, res, ("point", lamp), n_per_face=3, margin=2e-3)
    assert n > 100 and bad == 0, (n, bad)


def test_replace_mode(ext):
    s = build_scene()
    n_before = len(bpy.data.objects)
    old_mesh = s["ground"].data.name
    bpy.ops.object.select_all(action="DESELECT")
    with pytest.raises(RuntimeError, match="No mesh targets"):
        bpy.ops.exact_shadows.compute(light="Sun", output="REPLACE", targets="SELECTED")
    assert len(bpy.data.objects) == n_before and bpy.data.objects["Ground"].data.name == old_mesh
    bpy.ops.object.select_all(action="DESELECT")
    s["ground"].select_set(True)
    s["cube"].select_set(True)
    assert bpy.ops.exact_shadows.compute(light="Sun", output="REPLACE", targets="SELECTED") == {"FINISHED"}
    assert len(bpy.data.objects) == n_before
    assert len(s["ground"].data.polygons) > 36 and "shadow_lit" in s["ground"].data.attributes
    assert s["ground"].data.name == old_mesh and not s["cube"].modifiers
    assert not s["ground"].hide_get()


def _world_area_perimeter(ob):
    """Total area and perimeter of an object's evaluated faces (modifiers applied) in world space,
    Newell normal per face."""
    ev = ob.evaluated_get(bpy.context.evaluated_depsgraph_get())
    me = ev.to_mesh()
    M = np.array(ob.matrix_world)
    co = np.array([v.co for v in me.vertices]) @ M[:3, :3].T + M[:3, 3]
    area = perim = 0.0
    for p in me.polygons:
        P = co[list(p.vertices)]
        Q = np.roll(P, -1, axis=0)
        area += 0.5 * np.linalg.norm(np.cross(P, Q).sum(0))
        perim += np.linalg.norm(Q - P, axis=1).sum()
    ev.to_mesh_clear()
    return area, perim


def test_sun_then_lamp_replace_keeps_area_and_both_attributes_agree(ext):
    """The operator run twice in place (a sun, then a lamp on the results): every object keeps
    its area to eps x perimeter, and both lit attributes agree with the oracle."""
    s = build_scene()
    sources = [s["ground"], s["cube"], s["inst"], s["txt"]]
    before = {o.name: _world_area_perimeter(o) for o in (s["ground"], s["cube"])}
    n_faces = len(s["ground"].data.polygons)
    bpy.ops.object.select_all(action="DESELECT")
    s["ground"].select_set(True)
    s["cube"].select_set(True)
    for light in ("Sun", "Lamp"):
        res = bpy.ops.exact_shadows.compute(light=light, targets="SELECTED", output="REPLACE")
        assert res == {"FINISHED"}
    assert "Exact Shadows" not in bpy.data.collections
    assert len(s["ground"].data.polygons) > n_faces and not s["cube"].modifiers
    V, off, cv = world_polys(sources)
    eps = 1e-5 * float(np.linalg.norm(V.max(0) - V.min(0)))
    for name, (a0, p0) in before.items():
        a1, _ = _world_area_perimeter(bpy.data.objects[name])
        assert abs(a1 - a0) <= eps * p0, (name, a0, a1)
    lamp = np.array(bpy.data.objects["Lamp"].matrix_world)[:3, 3]
    objs = [s["ground"], s["cube"]]
    for attr, light in (("shadow_lit", ("sun", sun_dir())), ("shadow_lit_Lamp", ("point", lamp))):
        res = output_arrays(objs, attr=attr)
        n, bad, _ = check_shadows(V, off, cv, res, light, n_per_face=3, margin=2e-3)
        assert n > 300 and bad == 0, (attr, n, bad)


def _names():
    return sorted(o.name for o in bpy.data.objects)


@pytest.mark.parametrize("case", ["no_light", "spot", "area", "no_targets", "nan", "empty"])
def test_error_paths_leave_scene_unchanged(ext, case):
    fresh()
    if case != "no_targets":
        bpy.ops.mesh.primitive_plane_add(size=4)
    if case == "nan":
        me = bpy.data.meshes.new("Bad")
        me.from_pydata([(0, 0, 1), (1, 0, 1), (float("nan"), 1, 1)], [], [(0, 1, 2)])
        bpy.context.scene.collection.objects.link(bpy.data.objects.new("BadObj", me))
    if case == "empty":
        me = bpy.data.meshes.new("Empty")
        me.from_pydata([(0, 0, 1), (1, 0, 1)], [(0, 1)], [])
        bpy.context.scene.collection.objects.link(bpy.data.objects.new("EmptyMesh", me))
    kind = {"spot": "SPOT", "area": "AREA"}.get(case, "SUN")
    if case != "no_light":
        bpy.ops.object.light_add(type=kind)
    before = _names()
    want = {"no_light": "No light", "spot": "spot lamp", "area": "area lamp", "no_targets": "No mesh targets",
            "nan": "Object 'BadObj': vertex 2", "empty": "Object 'EmptyMesh' has an empty mesh"}[case]
    # a cancelled operator with an error report: bpy raises it with the report's text
    with pytest.raises(RuntimeError) as info:
        bpy.ops.exact_shadows.compute()
    assert want in str(info.value) and "Traceback" not in str(info.value)
    assert _names() == before and "Exact Shadows" not in bpy.data.collections


def test_cli_command_and_script(ext, tmp_path):
    build_scene()
    blend = str(tmp_path / "scene.blend")
    bpy.ops.wm.save_as_mainfile(filepath=blend, copy=True)
    cli = sys.modules["bl_ext.user_default.exact_shadows.operators.cli"]
    assert ext._cli_handle is not None  # registered with bpy.utils.register_cli_command
    out = str(tmp_path / "out_cli.blend")
    assert cli.execute(["--light", "Sun", "--output", out, "--targets", "VISIBLE"]) == 0
    assert os.path.exists(out)
    assert cli.execute(["--light", "Nope", "--output", out]) == 1
    # the bpy-wheel script, in its own process
    out2 = str(tmp_path / "out_script.blend")
    r = subprocess.run([sys.executable, os.path.join(ROOT, "scripts", "exact_shadows_job.py"), blend,
                        "--light", "Sun", "--output", out2, "--eps", "0"], capture_output=True, text=True)
    assert r.returncode == 0, r.stdout[-2000:] + r.stderr[-2000:]
    assert "[exact_shadows]" in r.stdout and os.path.exists(out2)
    r = subprocess.run([sys.executable, os.path.join(ROOT, "scripts", "exact_shadows_job.py"), blend,
                        "--light", "Lamp", "--output", out2, "--eps", "-1"], capture_output=True, text=True)
    assert r.returncode == 1 and "eps" in r.stderr
    bpy.ops.wm.open_mainfile(filepath=out2)
    assert "Exact Shadows" in bpy.data.collections
    assert any("shadow_lit" in o.data.attributes for o in bpy.data.collections["Exact Shadows"].objects)


def _render(path, res=48):
    sc = bpy.context.scene
    sc.render.engine = "CYCLES"
    sc.cycles.device = "CPU"
    sc.cycles.samples = 4
    sc.render.resolution_x = sc.render.resolution_y = res
    sc.render.resolution_percentage = 100
    sc.render.filepath = path
    sc.render.image_settings.file_format = "PNG"
    bpy.ops.render.render(write_still=True)
    img = bpy.data.images.load(path)
    px = np.array(img.pixels[:]).reshape(res, res, -1)
    bpy.data.images.remove(img)
    return px


def test_mask_node_group_render_and_removal(ext, tmp_path):
    mask_scene()
    assert bpy.ops.exact_shadows.compute(light="Sun") == {"FINISHED"}
    res = bpy.data.objects["Plane_shadows"]
    roof = bpy.data.objects["Cube_shadows"]
    roof.hide_render = True  # only the mask may darken the ground in the render
    bpy.data.objects["Sun"].hide_render = True
    world = bpy.data.worlds.new("W")
    if world.node_tree is None:  # Blender 4.x; 5.x always has a tree
        world.use_nodes = True
    world.node_tree.nodes["Background"].inputs["Strength"].default_value = 1.0
    bpy.context.scene.world = world
    plain = _render(str(tmp_path / "plain.png"))
    assert bpy.ops.exact_shadows.add_mask() == {"FINISHED"}
    mat = res.data.materials[0]
    node = mat.node_tree.nodes["Exact Shadow Mask"]
    assert node.node_tree.name == "Exact Shadow Mask"
    attr = [n for n in node.node_tree.nodes if n.type == "ATTRIBUTE"][0]
    assert attr.attribute_name == "shadow_lit"
    masked = _render(str(tmp_path / "masked.png"))
    # image x goes with world x: the shadowed half (x < 0) is darker with the mask, the lit half not
    h = plain.shape[1] // 2
    lum = lambda p: p[..., :3].mean()  # noqa: E731
    assert lum(masked[:, : h - 3]) < 0.6 * lum(plain[:, : h - 3])
    assert abs(lum(masked[:, h + 3 :]) - lum(plain[:, h + 3 :])) < 0.05 * lum(plain[:, h + 3 :])
    # removable: the tree goes back to the user's
    assert bpy.ops.exact_shadows.add_mask(remove=True) == {"FINISHED"}
    assert "Exact Shadow Mask" not in mat.node_tree.nodes
    back = _render(str(tmp_path / "back.png"))
    assert abs(lum(back) - lum(plain)) < 0.05 * lum(plain)


def test_bake_mask_to_corner_colours(ext):
    mask_scene()
    assert bpy.ops.exact_shadows.compute(light="Sun") == {"FINISHED"}
    assert bpy.ops.exact_shadows.bake_colors() == {"FINISHED"}
    me = bpy.data.objects["Plane_shadows"].data
    ca = me.color_attributes["shadow_mask"]
    assert ca.domain == "CORNER" and ca.data_type == "BYTE_COLOR"
    col = np.zeros(4 * len(me.loops), np.float32)
    ca.data.foreach_get("color", col)
    col = col.reshape(-1, 4)
    lit = np.zeros(len(me.polygons), bool)
    me.attributes["shadow_lit"].data.foreach_get("value", lit)
    lt = np.array([p.loop_total for p in me.polygons])
    cl = np.repeat(lit, lt)
    assert lit.any() and (~lit).any()
    assert np.allclose(col[cl, :3], 1.0, atol=0.01) and (col[~cl, :3] < 0.5).all()


def test_cancel_leaves_scene_unchanged_and_invoke_in_background(ext):
    build_scene()
    job = sys.modules["bl_ext.user_default.exact_shadows.operators.job"]
    core = sys.modules["bl_ext.user_default.exact_shadows.robust_skeleton"]
    before = _names()
    prep = job.prepare(bpy.context, job.Options(light="Sun"), progress=lambda m: None)

    def esc(phase, frac):  # what Esc does in the modal operator: stop at the next phase
        if phase == "split":
            raise core.Cancelled()

    with pytest.raises(core.Cancelled):
        job.compute(prep, progress=lambda m: None, core_progress=esc)
    assert _names() == before and "Exact Shadows" not in bpy.data.collections
    # INVOKE in background mode runs synchronously
    assert bpy.ops.exact_shadows.compute("INVOKE_DEFAULT", light="Sun") == {"FINISHED"}
    st = bpy.context.scene.exact_shadows
    assert st.last_faces_in > 0 and st.last_faces_out >= st.last_faces_in and 0 < st.last_lit_area
    assert "lit" in st.last_summary


def test_second_run_on_the_same_geometry_reuses_the_scene(ext):
    """Moving the light and running again reuses the first run's Scene (operators.job.scene_of):
    its light-independent phases are skipped, and its result is a fresh Scene's exactly; other
    geometry, or opening a file, makes a new one."""
    build_scene()
    job = sys.modules["bl_ext.user_default.exact_shadows.operators.job"]
    job.forget_scene()

    lights = []

    def run():
        prep = job.prepare(bpy.context, job.Options(light="Sun"), progress=lambda m: None)
        lights.append(np.array(prep.light.direction))
        return job.compute(prep, progress=lambda m: None)

    assert "intersections" in run().stats["seconds"]
    bpy.data.objects["Sun"].rotation_euler[0] += 0.2
    bpy.context.view_layer.update()
    again = run()
    assert np.abs(lights[1] - lights[0]).max() > 0.05  # the light moved
    assert not {"setup", "intersections"} & set(again.stats["seconds"])
    job.forget_scene()
    new = run()
    assert "intersections" in new.stats["seconds"]
    for name in ("vertices", "face_offsets", "corner_verts", "lit", "source_face"):
        assert np.array_equal(getattr(again, name), getattr(new, name)), name
    bpy.data.objects["Cube"].location.x += 0.25  # other geometry
    bpy.context.view_layer.update()
    assert "intersections" in run().stats["seconds"]
    assert "intersections" not in run().stats["seconds"]
    fresh()  # opening a file (here the empty home file) forgets the kept scene
    assert not job._LAST_SCENE


def test_panel_and_preferences_registered(ext):
    assert hasattr(bpy.types, "EXACT_SHADOWS_PT_panel")
    pt = bpy.types.EXACT_SHADOWS_PT_panel
    assert pt.bl_space_type == "VIEW_3D" and pt.bl_region_type == "UI" and pt.bl_category == "Exact Shadows"
    prefs = bpy.context.preferences.addons["bl_ext.user_default.exact_shadows"].preferences
    assert prefs.lit_attribute == "shadow_lit" and prefs.default_eps == 0.0
    st = bpy.context.scene.exact_shadows
    assert st.targets == "VISIBLE" and st.output == "NEW"


def test_show_skeleton_wire_object(ext):
    build_scene()
    assert bpy.ops.exact_shadows.compute(light="Sun", show_skeleton=True) == {"FINISHED"}
    sk = bpy.data.objects["Sun_skeleton"]
    assert sk.display_type == "WIRE" and len(sk.data.vertices) > 10 and len(sk.data.edges) > 10
    assert len(sk.data.polygons) == 0


def _gn_instances_object():
    """A plane whose geometry-nodes modifier instances small cubes on a 3x3 grid above it."""
    bpy.ops.mesh.primitive_plane_add(size=1, location=(0, 0, 0))
    ob = bpy.context.active_object
    ob.name = "Instancer"
    ng = bpy.data.node_groups.new("Scatter", "GeometryNodeTree")
    ng.interface.new_socket("Geometry", in_out="INPUT", socket_type="NodeSocketGeometry")
    ng.interface.new_socket("Geometry", in_out="OUTPUT", socket_type="NodeSocketGeometry")
    gi = ng.nodes.new("NodeGroupInput")
    go = ng.nodes.new("NodeGroupOutput")
    grid = ng.nodes.new("GeometryNodeMeshGrid")
    grid.inputs["Size X"].default_value = 4.0
    grid.inputs["Size Y"].default_value = 4.0
    grid.inputs["Vertices X"].default_value = 3
    grid.inputs["Vertices Y"].default_value = 3
    tr = ng.nodes.new("GeometryNodeTransform")
    tr.inputs["Translation"].default_value = (0, 0, 1.5)
    cube = ng.nodes.new("GeometryNodeMeshCube")
    cube.inputs["Size"].default_value = (0.5, 0.5, 0.5)
    iop = ng.nodes.new("GeometryNodeInstanceOnPoints")
    ng.links.new(grid.outputs["Mesh"], tr.inputs["Geometry"])
    ng.links.new(tr.outputs["Geometry"], iop.inputs["Points"])
    ng.links.new(cube.outputs["Mesh"], iop.inputs["Instance"])
    ng.links.new(iop.outputs["Instances"], go.inputs["Geometry"])
    del gi
    mod = ob.modifiers.new("GN", "NODES")
    mod.node_group = ng
    return ob


def test_geometry_nodes_instances_and_metaball(ext):
    fresh()
    bpy.ops.mesh.primitive_plane_add(size=10)
    bpy.context.active_object.name = "Floor"
    inst = _gn_instances_object()
    bpy.ops.object.metaball_add(type="BALL", radius=0.8, location=(-3, 3, 1.0))
    bpy.context.active_object.name = "Blob"
    bpy.ops.object.light_add(type="SUN", rotation=(0.5, 0.2, 0.4))
    bpy.context.active_object.name = "Sun"
    objs = [bpy.data.objects["Floor"], inst, bpy.data.objects["Blob"]]
    V, off, cv = world_polys(objs)
    assert len(off) - 1 > 9 * 12  # the nine instanced cubes (as triangles) are part of the input
    assert bpy.ops.exact_shadows.compute(light="Sun") == {"FINISHED"}
    outs = {o["exact_shadows_source"]: o for o in bpy.data.collections["Exact Shadows"].objects}
    assert {"Floor", "Instancer"} <= set(outs)
    assert len(outs["Instancer"].data.polygons) >= 9 * 6  # instances realised into the result
    res = output_arrays(list(outs.values()))
    n, bad, _ = check_shadows(V, off, cv, res, ("sun", sun_dir()), n_per_face=3, margin=2e-3)
    assert n > 100 and bad == 0, (n, bad)
