"""bpy operators and the bpy <-> numpy adapter (imports bpy: load inside Blender only)."""

from .bake import EXACT_SHADOWS_OT_add_mask, EXACT_SHADOWS_OT_bake_colors
from .compute import EXACT_SHADOWS_OT_compute

classes = (EXACT_SHADOWS_OT_compute, EXACT_SHADOWS_OT_add_mask, EXACT_SHADOWS_OT_bake_colors)
