"""compute_shadows, the orchestration: setup -> intersections -> silhouettes -> skeleton (nodes,
arcs) -> split -> classify -> merge -> self-check -> output. Each phase lives in its own module."""

from __future__ import annotations

import time
from contextlib import contextmanager

import numpy as np

from .arrangement import Arrangement
from .assemble import assemble
from .check import area_check, fallback, restore_missing
from .classify import classify, region_neighbours
from .intersections import compute_ielements
from .lights import LIGHTS, Light
from .planarize import planarize
from .raycast import Tracer
from .regions import drop_repeats, merge_equal, regions_of, segments_2d, split_faces
from .result import ShadowResult
from .scene import Scene
from .skeleton import build_skeleton, edge_sides, node_blockers

DEFAULT_EPS_RELATIVE = 1e-5


_PHASE_START = {
    "setup": 0.0, "intersections": 0.08, "silhouettes": 0.28, "nodes": 0.31, "arcs": 0.43,
    "split": 0.47, "classify": 0.68, "merge": 0.94, "check": 0.95, "output": 0.96,
}


class _Timer:
    def __init__(self, progress=None):
        self.t = {}
        self.progress = progress

    @contextmanager
    def __call__(self, name):
        if self.progress is not None:
            self.progress(name, _PHASE_START.get(name, 0.0))
        t0 = time.perf_counter()
        yield
        self.t[name] = self.t.get(name, 0.0) + time.perf_counter() - t0


def _light_free(scene: Scene, eps: float, timer):
    """What does not depend on the light: the planarized scene, the ray tracer (Embree's BVH)
    and the intersection elements. Kept on the Scene for the next run with the same eps (another
    light, each step of a sun study); a Scene is not to be changed once made."""
    cache = scene.__dict__.get("_light_free")
    if cache is not None and cache[0] == eps:
        tracer = cache[1][2]
        tracer.n_queries = tracer.n_rays = 0
        return cache[1]
    with timer("setup"):
        inner, back_map = planarize(scene, eps)
        tracer = Tracer(inner, eps)
    with timer("intersections"):
        iel = compute_ielements(inner, eps, tracer.tri_ids)
    out = (inner, back_map, tracer, iel)
    scene.__dict__["_light_free"] = (eps, out)
    return out


def default_eps(scene: Scene) -> float:
    """The default eps: 1e-5 times the diagonal of the scene's bounding box."""
    return DEFAULT_EPS_RELATIVE * scene.diagonal


def compute_shadows(
    scene: Scene, light: Light, eps: float | None = None, progress=None, validate_nodes: bool = False
) -> ShadowResult:
    """Exact cast shadows of a sun or point lamp on every face of the scene (see README).

    ``progress(phase, fraction)``, if given, is called at the start of every phase; it may raise
    :class:`Cancelled` (or any exception) to stop the computation, which then returns nothing.
    ``validate_nodes`` also traces every skeleton node's line (its blockers, counted in
    ``stats["valid_nodes"]``); the result does not depend on it."""
    if not isinstance(scene, Scene):
        raise ValueError("scene must be a robust_skeleton.Scene")
    if not isinstance(light, tuple(LIGHTS.values())):
        names = " or ".join(c.__name__ for c in LIGHTS.values())
        raise ValueError(f"light must be a {names}")
    if eps is None:
        eps = default_eps(scene)
    eps = float(eps)
    if not np.isfinite(eps) or eps <= 0:
        raise ValueError(f"eps must be a positive length, got {eps}")
    timer = _Timer(progress)
    t_all = time.perf_counter()
    user_scene = scene
    scene, back_map, tracer, iel = _light_free(scene, eps, timer)
    with timer("silhouettes"):
        sides = edge_sides(scene, light, eps)
    sk, segs = build_skeleton(scene, light, eps, tracer, iel, timer, sides)
    if validate_nodes:
        with timer("validation"):
            valid_nodes = int(node_blockers(sk, scene, light, eps, tracer).valid.sum())
    with timer("split"):
        arr = Arrangement(scene, eps)
        sf, q0, q1 = segments_2d(scene, segs, eps)
        graph, verts, cyc, island_faces = split_faces(arr, sf, q0, q1)
    with timer("classify"):
        regions = regions_of(scene, cyc, verts, arr, island_faces)
        nbrs = region_neighbours(scene, eps, sides, segs, regions, verts)
        lit_r, n_fast = classify(scene, light, eps, tracer, regions, verts, arr, nbrs)
    with timer("merge"):
        regions, lit_r = merge_equal(arr, graph, verts, cyc, regions, lit_r)
        regions, lit_r = restore_missing(scene, light, eps, tracer, regions, lit_r, verts, arr)
    with timer("check"):
        # the invariant: the pieces of every face cover it; a face that fails is split again by a
        # fallback that cannot lose area (the lines of its segments, cut with manifold3d)
        bad = area_check(scene, regions, verts, arr)
        if bad.size:
            regions, lit_r, verts = fallback(scene, light, eps, tracer, arr, regions, lit_r, verts,
                                              bad, sf, q0, q1)
    with timer("output"):
        regions, lit_r = drop_repeats(regions, lit_r, scene, verts, arr)
        res = assemble(scene, light, regions, lit_r, verts, sk, eps)
        if back_map is not None:
            face_src, corner_src = back_map
            res.source_face = face_src[res.source_face]
            res.corner_weights.corners = corner_src[res.corner_weights.corners]
    res.eps = eps
    if progress is not None:
        progress("done", 1.0)
    st = res.stats
    if validate_nodes:
        st["valid_nodes"] = valid_nodes
    st.update(
        faces_in=user_scene.n_faces,
        non_planar_faces=0 if back_map is None else int(np.sum(np.bincount(back_map[0]) > 1)),
        faces_out=res.n_faces,
        silhouette_edges=len(sk.silhouette_edges),
        candidate_nodes=sk.n_candidate_nodes,
        nodes=sk.n_nodes,
        arcs=sk.n_arcs,
        crossing_pairs=int(sk.n_crossing_pairs),
        boundary_segments=int(len(sf)),
        i_edges=int(len(iel.edge_p0)),
        i_vertices=int(len(iel.vert_t)),
        split_faces=int(len(np.unique(sf))),
        triangulated_island_faces=int(len(island_faces)),
        fallback_faces=int(len(bad)),
        single_ray_regions=n_fast,
        rays=int(tracer.n_rays),
        ray_batches=int(tracer.n_queries),
        seconds={k: round(v, 4) for k, v in timer.t.items()},
        total_seconds=round(time.perf_counter() - t_all, 4),
    )
    return res
