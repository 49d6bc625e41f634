"""Exact cast shadows from the robust visibility skeleton (Duguet & Drettakis, epsilon visibility).

Pure numpy + embreex + manifold3d; no bpy. Arrays in and out, in Blender's mesh layout.
"""

from .lights import PointLight, Sun
from .scene import Scene
from .shadows import Cancelled, CornerWeights, ShadowResult, compute_shadows, default_eps
from .skeleton import Skeleton

__all__ = [
    "Cancelled",
    "CornerWeights",
    "PointLight",
    "Scene",
    "ShadowResult",
    "Skeleton",
    "Sun",
    "compute_shadows",
    "default_eps",
]
__version__ = "0.1.0"
