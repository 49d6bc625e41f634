"""The result types: ShadowResult (split polygons, flags, source faces, corner weights,
skeleton, stats) and CornerWeights; Cancelled, raised by a progress callback to stop."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from . import grouping as G
from .skeleton import Skeleton


@dataclass
class CornerWeights:
    """For output corner i: source corners ``corners[offsets[i]:offsets[i+1]]`` (indices into the
    input's corner arrays) with ``weights`` summing to 1. Interpolate any per-corner attribute
    with :meth:`interpolate`; per-vertex attributes via ``values[corner_verts]`` first."""

    offsets: np.ndarray
    corners: np.ndarray
    weights: np.ndarray

    def interpolate(self, values: np.ndarray) -> np.ndarray:
        """Per-output-corner values from per-input-corner values (n_corners_in, ...)."""
        v = np.asarray(values, dtype=np.float64)
        w = self.weights.reshape((-1,) + (1,) * (v.ndim - 1))
        return np.add.reduceat(v[self.corners] * w, self.offsets[:-1], axis=0)


@dataclass
class ShadowResult:
    """Split polygons (Blender layout) with per-face lit / facing flags; see README."""

    vertices: np.ndarray
    face_offsets: np.ndarray
    corner_verts: np.ndarray
    lit: np.ndarray
    facing: np.ndarray
    source_face: np.ndarray
    corner_weights: CornerWeights
    boundary_edges: np.ndarray
    skeleton: Skeleton
    stats: dict = field(default_factory=dict)
    eps: float = 0.0

    @property
    def n_faces(self) -> int:
        return len(self.face_offsets) - 1

    def face_areas(self) -> np.ndarray:
        """Area of every output face (Newell)."""
        return polygon_areas(self.vertices, self.face_offsets, self.corner_verts)


def polygon_areas(V: np.ndarray, offsets: np.ndarray, cv: np.ndarray) -> np.ndarray:
    """Area of every polygon of a mesh in Blender's layout (Newell)."""
    if len(offsets) < 2:
        return np.zeros(0)
    nxt = G.next_in_rows(offsets)
    c = V.mean(0)
    cr = G.row_cross(V[cv] - c, V[cv[nxt]] - c)
    return 0.5 * G.row_norm(np.add.reduceat(cr, offsets[:-1], axis=0))


class Cancelled(Exception):
    """Raised by a progress callback to stop compute_shadows between two phases."""


# typical share of the total time at the start of each phase (measured on the bunny field)
