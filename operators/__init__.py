"""bpy operators and the bpy <-> numpy adapter (imports bpy: load inside Blender only)."""

from .compute import EXACT_SHADOWS_OT_compute

classes = (EXACT_SHADOWS_OT_compute,)
