"""Non-planar faces. In: a Scene and eps. Out: the scene the pipeline works on (faces not
planar within eps/2 replaced by their triangles) and the map back to input faces and corners."""

from __future__ import annotations

import numpy as np

from . import _util as U
from . import grouping as G
from .scene import Scene
from .tolerances import Tolerances


def planarize(scene: Scene, eps: float):
    """Faces that are not planar within eps/2 are replaced by their triangles (as a renderer
    does), so that what blocks light and what receives it are the same surface. Returns the scene
    to work on and (internal face -> input face, internal corner -> input corner), or None."""
    cf = scene.corner_face
    rel = scene.vertices[scene.corner_verts] - scene.face_centroid[cf]
    dev = np.abs(U.rowdot(rel, scene.face_normals[cf]))
    dmax = np.maximum.reduceat(dev, scene.face_offsets[:-1])
    bad = (dmax > Tolerances(eps).planar) & (scene.face_sizes > 3)
    if not bad.any():
        return scene, None
    tris, tface, _ = scene.triangles
    tsel = bad[tface]
    good = np.flatnonzero(~bad)
    k = scene.face_sizes[good]
    g_corners = scene.face_offsets[good].repeat(k) + G.ragged_arange(k)
    t_corners = tris[tsel]
    t_face = tface[tsel]
    # internal faces ordered by input face: good faces and the triangles of bad ones
    f_all = np.concatenate([good, t_face])
    sizes = np.concatenate([k, np.full(len(t_face), 3)])
    order = np.argsort(f_all, kind="stable")
    starts = np.concatenate([np.cumsum(k) - k, len(g_corners) + 3 * np.arange(len(t_face))])
    corner_pool = np.concatenate([g_corners, t_corners.ravel()])
    sz = sizes[order]
    idx = starts[order].repeat(sz) + G.ragged_arange(sz)
    corner_src = corner_pool[idx]
    off = G.offsets_from_sizes(sz)
    inner = Scene(scene.vertices, off, scene.corner_verts[corner_src])
    return inner, (f_all[order], corner_src)
