"""Exact cast shadows from the robust visibility skeleton (Duguet & Drettakis, epsilon visibility).

Pure numpy + embreex + manifold3d; no bpy. Arrays in and out, in Blender's mesh layout.
"""

from .lights import LIGHTS, Light, PointLight, Sun
from .pipeline import compute_shadows, default_eps
from .result import Cancelled, CornerWeights, ShadowResult
from .scene import Scene
from .skeleton import Skeleton
from .study import StudyResult, study_times, sun_direction, sun_study

__all__ = [
    "LIGHTS",
    "Cancelled",
    "Light",
    "CornerWeights",
    "PointLight",
    "Scene",
    "ShadowResult",
    "Skeleton",
    "StudyResult",
    "Sun",
    "compute_shadows",
    "default_eps",
    "study_times",
    "sun_direction",
    "sun_study",
]
__version__ = "0.1.0"
