"""Exact cast shadows from the robust visibility skeleton (Duguet & Drettakis, epsilon visibility).

Pure numpy + embreex + manifold3d; no bpy. Arrays in and out, in Blender's mesh layout.
"""

from .lights import LIGHTS, Light, PointLight, Sun
from .pipeline import compute_shadows, default_eps
from .result import Cancelled, CornerWeights, ShadowResult
from .scene import Scene
from .skeleton import Skeleton

__all__ = [
    "LIGHTS",
    "Cancelled",
    "Light",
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
