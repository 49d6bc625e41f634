"""Non-planar and pinched faces. In: a Scene and eps. Out: the scene the pipeline works on (faces
not planar within eps/2, and faces whose outline comes within eps of itself, replaced by their
triangles) and the map back to input faces and corners."""

from __future__ import annotations

import numpy as np

from . import _util as U
from . import grouping as G
from .scene import Scene
from .tolerances import Tolerances


def planarize(scene: Scene, eps: float):
    """Faces that are not planar within eps/2 are replaced by their triangles (as a renderer
    does), so that what blocks light and what receives it are the same surface; so are the
    faces whose outline is not simple at eps resolution (:func:`pinched_faces`). Returns the
    scene to work on and (internal face -> input face, internal corner -> input corner), or
    None."""
    cf = scene.corner_face
    rel = scene.vertices[scene.corner_verts] - scene.face_centroid[cf]
    dev = np.abs(U.rowdot(rel, scene.face_normals[cf]))
    dmax = np.maximum.reduceat(dev, scene.face_offsets[:-1])
    bad = (dmax > Tolerances(eps).planar) & (scene.face_sizes > 3)
    bad[pinched_faces(scene, eps)] = True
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


def pinched_faces(scene: Scene, eps: float) -> np.ndarray:
    """Concave faces whose outline passes within eps of itself away from a corner's own edges: a
    notch or a slit narrower than eps, a keyhole's bridge. The split works at eps resolution, so
    it would see such an outline touch itself (its cycles then lose area); their triangles are
    simple. A corner counts against an edge more than 4 eps away from it along the outline (a
    run of edges shorter than eps, as a re-split face has, is no pinch)."""
    from .arrangement import points_near_segments

    cc = np.flatnonzero(~scene.face_convex)
    if not cc.size:
        return cc
    k = scene.face_sizes[cc]
    c = scene.face_offsets[cc].repeat(k) + G.ragged_arange(k)
    P = scene.corner_2d()
    nxt = scene.corner_next
    f = scene.corner_face[c]
    tol = float(eps)
    pi, si, _ = points_near_segments(f, P[c], f, P[c], P[nxt[c]], tol, clip=False)
    cp, ce = c[pi], c[si]
    # arc length along the outline from the face's first corner to each corner, and the perimeter
    seg = U.norm(P[nxt[c]] - P[c])
    arc = np.zeros(len(scene.corner_verts))
    cum = np.cumsum(seg)
    start = np.repeat(np.cumsum(k) - k, k)
    arc[c] = cum - seg - np.r_[0.0, cum][start]
    per = np.bincount(f, weights=seg, minlength=scene.n_faces)

    def along(a, b):  # the shorter way round the outline between corners a and b
        d = np.abs(arc[a] - arc[b])
        return np.minimum(d, per[scene.corner_face[a]] - d)

    far = np.minimum(along(cp, ce), along(cp, nxt[ce])) > 4 * tol
    return np.unique(scene.corner_face[cp[far]])
