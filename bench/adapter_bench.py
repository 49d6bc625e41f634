"""Time reading and writing the 452k-triangle bunny field through the Blender adapter (bpy wheel).

Usage: .venv/bin/python bench/adapter_bench.py   (needs ../shared/meshes)
"""

import os
import sys
import tempfile
import time
from importlib import import_module

os.environ.setdefault("BLENDER_USER_RESOURCES", tempfile.mkdtemp())
HERE = os.path.dirname(os.path.abspath(__file__))
sys.path[:0] = [HERE, os.path.join(HERE, "..", "scripts")]

import bpy
import scenes
from exact_shadows_job import load_extension

load_extension()
job = import_module("exact_shadows.operators.job")
adapter = import_module("exact_shadows.operators.adapter")
bpy.ops.wm.read_factory_settings(use_empty=True)
V, off, cv = scenes.bunny_field()
me = adapter.build_mesh("field", V, off, cv)
me.uv_layers.new(name="UVMap")
ob = bpy.data.objects.new("Field", me)
bpy.context.scene.collection.objects.link(ob)
bpy.ops.object.light_add(type="SUN", rotation=(0.4, 0.3, 0))
bpy.context.active_object.name = "Sun"
t0 = time.perf_counter()
prep = job.prepare(bpy.context, job.Options(light="Sun"), progress=lambda m: None)
t1 = time.perf_counter()
res = job.compute(prep, progress=lambda m: None)
t2 = time.perf_counter()
summ = job.finish(bpy.context, prep, res, progress=lambda m: None)
t3 = time.perf_counter()
print(f"faces {len(off) - 1}: read {t1 - t0:.2f} s, core {t2 - t1:.2f} s, write {t3 - t2:.2f} s, "
      f"out faces {summ.faces_out}")
print("core phases", res.stats["seconds"])
