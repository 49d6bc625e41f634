"""Judge one fuzz scene with the independent oracle: flags, area partition, T-junctions."""

from __future__ import annotations

import numpy as np

from robust_skeleton import PointLight, Scene, Sun, compute_shadows

from .oracle import check_partition, check_shadows, t_junctions


def make_light(light):
    return Sun(light[1]) if light[0] == "sun" else PointLight(light[1])


def judge(fs, eps=None, per_area=40, n_per_face=4, scene=None):
    """(result, partition problems, checked samples, wrong samples, wrong output faces)."""
    sc = scene if scene is not None else Scene.from_polygons(fs.V, fs.F)
    res = compute_shadows(sc, make_light(fs.light), eps=eps)
    probs = check_partition(sc, res)
    if res.stats["fallback_faces"]:  # the core's own invariant failed somewhere (a net, not a fix)
        probs = probs + [("fallback", res.stats["fallback_faces"])]
    if res.stats["weight_errors"]:  # corner weights that do not reproduce a point's position
        probs = probs + [("weights", res.stats["weight_errors"])]
    # the corner weights carry positions: interpolating the input corners' positions gives each
    # output corner's position (to eps; non-planar faces are planarized within eps/2)
    got = res.corner_weights.interpolate(sc.vertices[sc.corner_verts])
    off = np.linalg.norm(got - res.vertices[res.corner_verts], axis=1) > res.eps
    if off.any():
        probs = probs + [("corner weights", int(off.sum()))]
    tj = t_junctions(sc.vertices, sc.face_offsets, sc.corner_verts, res)
    if tj:  # pieces of two faces sharing an edge that do not meet along it vertex for vertex
        probs = probs + [("T-junctions", tj[:5])]
    n, bad, where = check_shadows(sc.vertices, sc.face_offsets, sc.corner_verts, res, fs.light,
                                  n_per_face=n_per_face, per_area=per_area)
    return res, probs, n, bad, np.unique(where)
