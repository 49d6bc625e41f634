"""The README demo: a built-in scene (ground, Suzanne, primitives, a table, the sun on 21 June at
15:00 in Paris), exact shadows computed headless with the bpy wheel, then out/demo.blend and a
Cycles render out/demo.png where lit and shadowed faces and the boundary edges are plainly visible.
Then a sun study of the same scene (21 March 2027, 8:00 to 16:00 every 30 minutes): its results in
out/demo_study.blend, a render coloured by hours of sun out/demo_sun_hours.png, the report
out/demo_study.csv and the plans out/demo_study.svg and out/demo_study.dxf.

    python scripts/demo.py --out out        (make demo)
"""

from __future__ import annotations

import argparse
import os
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
sys.path.insert(0, os.path.dirname(HERE))


def build_scene(bpy, sun_dir):
    import mathutils

    bpy.ops.wm.read_factory_settings(use_empty=True)
    bpy.ops.mesh.primitive_grid_add(x_subdivisions=12, y_subdivisions=12, size=14)
    bpy.context.active_object.name = "Ground"
    bpy.ops.mesh.primitive_monkey_add(size=1.6, location=(-2.2, 1.2, 1.05), rotation=(0.35, 0, -0.5))
    monkey = bpy.context.active_object
    monkey.name = "Suzanne"
    monkey.modifiers.new("Subdivision", "SUBSURF").levels = 1
    bpy.ops.object.shade_smooth()
    bpy.ops.mesh.primitive_cube_add(size=1.2, location=(2.4, 2.2, 0.6), rotation=(0, 0, 0.4))
    bpy.context.active_object.name = "Box"
    bpy.ops.mesh.primitive_cylinder_add(radius=0.45, depth=2.2, location=(3.2, -1.4, 1.1))
    bpy.context.active_object.name = "Column"
    bpy.ops.mesh.primitive_uv_sphere_add(radius=0.7, location=(-3.4, -2.4, 0.55))
    bpy.context.active_object.name = "Ball"  # sunk a little into the ground
    # a table whose legs touch the floor and the top
    bpy.ops.mesh.primitive_cube_add(size=1, location=(0.2, -1.6, 1.05), scale=(1.8, 1.1, 0.06))
    bpy.context.active_object.name = "TableTop"
    for x in (-0.8, 0.8):
        for y in (-0.45, 0.45):
            bpy.ops.mesh.primitive_cube_add(
                size=1, location=(0.2 + x, -1.6 + y, 0.51), scale=(0.08, 0.08, 1.02)
            )
            bpy.context.active_object.name = "TableLeg"
    bpy.ops.object.light_add(type="SUN")
    sun = bpy.context.active_object
    sun.name = "Sun"
    sun.data.energy = 3.0
    sun.rotation_euler = mathutils.Vector(sun_dir).to_track_quat("-Z", "Y").to_euler()
    bpy.ops.object.camera_add(location=(9.5, -9.5, 8.0))
    cam = bpy.context.active_object
    direction = mathutils.Vector((0.0, 0.0, 0.6)) - cam.location
    cam.rotation_euler = direction.to_track_quat("-Z", "Y").to_euler()
    cam.data.lens = 38
    bpy.context.scene.camera = cam
    world = bpy.data.worlds.new("World")
    if world.node_tree is None:  # Blender 4.x; 5.x always has a tree
        world.use_nodes = True
    world.node_tree.nodes["Background"].inputs["Strength"].default_value = 0.6
    bpy.context.scene.world = world


def style_results(bpy, bake):
    """Lit faces warm, shadowed faces blue (the mask node group), boundary edges as red tubes."""
    coll = bpy.data.collections["Exact Shadows"]
    mat = bpy.data.materials.new("Demo")
    if mat.node_tree is None:  # Blender 4.x; 5.x always has a tree
        mat.use_nodes = True
    bsdf = mat.node_tree.nodes["Principled BSDF"]
    bsdf.inputs["Base Color"].default_value = (0.9, 0.72, 0.45, 1)
    bake.add_mask(mat)
    node = mat.node_tree.nodes[bake.NODE]
    node.inputs["Shadow Color"].default_value = (0.05, 0.12, 0.45, 1)
    node.inputs["Strength"].default_value = 0.85
    edge_mat = bpy.data.materials.new("Boundary")
    if edge_mat.node_tree is None:  # Blender 4.x; 5.x always has a tree
        edge_mat.use_nodes = True
    em = edge_mat.node_tree.nodes["Principled BSDF"]
    em.inputs["Base Color"].default_value = (0.9, 0.05, 0.03, 1)
    em.inputs["Emission Color"].default_value = (0.9, 0.05, 0.03, 1)
    em.inputs["Emission Strength"].default_value = 2.0
    import numpy as np

    for ob in list(coll.objects):
        if ob.type != "MESH":
            continue
        ob.data.materials.clear()
        ob.data.materials.append(mat)
        me = ob.data
        be = np.zeros(len(me.edges), bool)
        me.attributes["shadow_boundary"].data.foreach_get("value", be)
        if not be.any():
            continue
        ev = np.zeros(2 * len(me.edges), np.int32)
        me.edges.foreach_get("vertices", ev)
        ev = ev.reshape(-1, 2)[be]
        co = np.zeros(3 * len(me.vertices), np.float32)
        me.vertices.foreach_get("co", co)
        curve = bpy.data.curves.new(f"{ob.name}_boundary", "CURVE")
        curve.dimensions = "3D"
        curve.bevel_depth = 0.012
        co = co.reshape(-1, 3)
        for a, b in ev:
            sp = curve.splines.new("POLY")
            sp.points.add(1)
            sp.points[0].co = (*co[a], 1.0)
            sp.points[1].co = (*co[b], 1.0)
        curve.materials.append(edge_mat)
        cob = bpy.data.objects.new(curve.name, curve)
        cob.matrix_world = ob.matrix_world
        coll.objects.link(cob)


def render(bpy, a, png):
    """A Cycles render on the CPU of the scene's camera into ``png``."""
    sc = bpy.context.scene
    sc.render.engine = "CYCLES"
    sc.cycles.device = "CPU"
    sc.cycles.samples = a.samples
    sc.cycles.use_denoising = False
    sc.render.resolution_x, sc.render.resolution_y = a.resolution
    sc.render.resolution_percentage = 100
    sc.render.filepath = png
    sc.render.image_settings.file_format = "PNG"
    bpy.ops.render.render(write_still=True)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", default="out")
    ap.add_argument("--samples", type=int, default=24)
    ap.add_argument("--resolution", type=int, nargs=2, default=(800, 500))
    a = ap.parse_args(argv)
    import bpy
    from exact_shadows_job import load_extension

    from robust_skeleton.demo import demo_sun

    ext = load_extension()
    from importlib import import_module

    job = import_module(f"{ext.__name__}.operators.job")
    bake = import_module(f"{ext.__name__}.operators.bake")
    d = demo_sun(15.0)
    build_scene(bpy, tuple(d))
    t0 = time.perf_counter()
    summary = job.run_job(
        bpy.context, job.Options(light="Sun"), progress=lambda m: print(f"[exact_shadows] {m}")
    )
    t_job = time.perf_counter() - t0
    style_results(bpy, bake)
    os.makedirs(a.out, exist_ok=True)
    blend = os.path.abspath(os.path.join(a.out, "demo.blend"))
    png = os.path.abspath(os.path.join(a.out, "demo.png"))
    bpy.ops.wm.save_as_mainfile(filepath=blend)
    t1 = time.perf_counter()
    render(bpy, a, png)
    print(f"sun direction {[round(float(x), 4) for x in d]} (21 June 2027, 15:00 in Paris)")
    print(summary.text())
    print(f"job {t_job:.2f} s, render {time.perf_counter() - t1:.1f} s")
    print(f"wrote {blend}\nwrote {png}")
    study_demo(bpy, ext, a)
    return 0


def study_demo(bpy, ext, a):
    """The sun study of the demo scene, its render by hours of sun, report and plans."""
    from importlib import import_module

    study = import_module(f"{ext.__name__}.operators.study")
    sun_hours = import_module(f"{ext.__name__}.operators.sun_hours")
    build_scene(bpy, (0.0, 0.0, -1.0))
    out = {k: os.path.abspath(os.path.join(a.out, f"demo_study.{k}")) for k in ("csv", "svg", "dxf")}
    opts = study.StudyOptions(date="2027-03-21", start="08:00", end="16:00", step=30, latitude=48.85,
                              longitude=2.35, utc_offset=1.0, min_hours=2.0, **out)
    t0 = time.perf_counter()
    summary = study.run_study(bpy.context, opts, progress=lambda m: print(f"[exact_shadows] {m}"))
    t_job = time.perf_counter() - t0
    coll = bpy.data.collections["Exact Shadows"]
    obs = [o for o in coll.objects if o.type == "MESH"]
    mat = bpy.data.materials.new("Demo study")
    if mat.node_tree is None:  # Blender 4.x; 5.x always has a tree
        mat.use_nodes = True
    for ob in obs:
        ob.data.materials.clear()
        ob.data.materials.append(mat)
    hours = float(sum(study.study_steps(opts)[2]))
    sun_hours.add_sun_hours(mat, summary.hours_name, hours)
    # the hours' colours as they are: emitted, with no lamp (a render's own shadows would mislead)
    nt = mat.node_tree
    bsdf = nt.nodes["Principled BSDF"]
    nt.links.new(nt.nodes[sun_hours.NODE].outputs["Color"], bsdf.inputs["Emission Color"])
    bsdf.inputs["Emission Strength"].default_value = 0.5
    bpy.data.objects["Sun"].hide_render = True
    leg = sun_hours.make_legend(bpy.context, obs, summary.hours_name, hours)
    leg.data.materials[0] = mat
    bpy.context.scene.view_settings.view_transform = "Standard"
    blend = os.path.abspath(os.path.join(a.out, "demo_study.blend"))
    png = os.path.abspath(os.path.join(a.out, "demo_sun_hours.png"))
    bpy.ops.wm.save_as_mainfile(filepath=blend)
    t1 = time.perf_counter()
    render(bpy, a, png)
    print(summary.text())
    for r in summary.rows:
        print(f"  {r.kind} {r.name}: {r.hours_area:.3f} of {r.area:.3f} m2 with >= {r.min_hours:g} h "
              f"({100 * r.hours_share:.1f} %)")
    print(f"study {t_job:.2f} s, render {time.perf_counter() - t1:.1f} s")
    print("wrote " + "\nwrote ".join([blend, png] + list(out.values())))


if __name__ == "__main__":
    raise SystemExit(main())
