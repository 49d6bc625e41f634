"""bpy operators and the bpy <-> numpy adapter (imports bpy: load inside Blender only)."""

from .bake import EXACT_SHADOWS_OT_add_mask, EXACT_SHADOWS_OT_bake_colors
from .compute import EXACT_SHADOWS_OT_compute
from .sun_hours import (
    EXACT_SHADOWS_OT_sun_hours_material,
    EXACT_SHADOWS_OT_sun_study,
    EXACT_SHADOWS_OT_use_sun_position,
)

classes = (EXACT_SHADOWS_OT_compute, EXACT_SHADOWS_OT_add_mask, EXACT_SHADOWS_OT_bake_colors,
           EXACT_SHADOWS_OT_sun_study, EXACT_SHADOWS_OT_sun_hours_material, EXACT_SHADOWS_OT_use_sun_position)
