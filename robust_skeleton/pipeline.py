"""compute_shadows, the orchestration: setup -> intersections -> silhouettes -> skeleton (nodes,
arcs) -> split -> classify -> merge -> self-check -> output. Each phase lives in its own module."""

from __future__ import annotations

import time
from contextlib import contextmanager
from dataclasses import dataclass

import numpy as np

from . import grouping as G
from .arrangement import Arrangement
from .assemble import assemble
from .check import area_check, fallback, restore_missing
from .classify import _subset, classify, region_neighbours
from .intersections import compute_ielements
from .lights import LIGHTS, Light
from .planarize import planarize
from .raycast import Tracer
from .regions import Regions, drop_repeats, merge_equal, regions_of, segments_2d, split_faces
from .result import ShadowResult
from .scene import Scene
from .skeleton import Segments, build_skeleton, edge_sides, node_blockers

DEFAULT_EPS_RELATIVE = 1e-5


_PHASE_START = {
    "setup": 0.0, "intersections": 0.08, "silhouettes": 0.28, "nodes": 0.31, "arcs": 0.43,
    "split": 0.47, "classify": 0.68, "merge": 0.94, "check": 0.95, "output": 0.96,
}
_PER_LIGHT = ("silhouettes", "nodes", "arcs")


class _Timer:
    """Seconds per phase, summed over the lights of a study; calls ``progress(phase, fraction)``
    at the start of every phase (a study's per-light phases name the step, "nodes (sun 3/17)")."""

    def __init__(self, progress=None):
        self.t = {}
        self.progress = progress
        self.step = None  # (k, n): the light whose skeleton is being built

    def _fraction(self, name, step):
        f = _PHASE_START.get(name, 0.0)
        if step is None or step[1] <= 1:
            return name, f
        k, n = step
        # per-light phases share their span of the bar among the lights
        lo, hi = (_PHASE_START["silhouettes"], _PHASE_START["split"]) if name in _PER_LIGHT \
            else (_PHASE_START["classify"], _PHASE_START["merge"])
        return f"{name} (sun {k + 1}/{n})", lo + (hi - lo) * (k + (f - lo) / (hi - lo)) / n

    def report(self, name, k, n):
        """Progress within a phase that runs once per light (classification)."""
        if self.progress is not None and n > 1:
            self.progress(*self._fraction(name, (k, n)))

    @contextmanager
    def __call__(self, name):
        if self.progress is not None:
            self.progress(*self._fraction(name, self.step))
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


def _check_eps(scene: Scene, eps) -> float:
    if eps is None:
        eps = default_eps(scene)
    eps = float(eps)
    if not np.isfinite(eps) or eps <= 0:
        raise ValueError(f"eps must be a positive length, got {eps}")
    return eps


@dataclass
class _Pieces:
    """What the phases up to the self-check leave: the planarized scene and its map back, the
    pieces of every face with one lit flag per light (n, L), and each light's skeleton."""

    scene: Scene
    back_map: tuple | None
    tracer: Tracer
    iel: object
    arr: Arrangement
    regions: object
    lit: np.ndarray
    verts: object
    skeletons: list
    counts: dict


def _pieces(scene: Scene, lights: list, eps: float, timer, validate_nodes: bool = False) -> _Pieces:
    """setup -> intersections -> per light: silhouettes, skeleton -> one split of every light's
    segments -> per light: classify -> merge -> self-check. With several lights (the steps of a
    sun study) the split is the overlay of all their boundaries, so that every piece has one
    state under each light."""
    scene, back_map, tracer, iel = _light_free(scene, eps, timer)
    sides_l, segs_l, sks = [], [], []
    for k, light in enumerate(lights):
        timer.step = (k, len(lights))
        with timer("silhouettes"):
            sides = edge_sides(scene, light, eps)
        sk, segs = build_skeleton(scene, light, eps, tracer, iel, timer, sides)
        sides_l.append(sides)
        segs_l.append(segs)
        sks.append(sk)
    timer.step = None
    counts = {}
    if validate_nodes:
        with timer("validation"):
            counts["valid_nodes"] = int(node_blockers(sks[0], scene, lights[0], eps, tracer).valid.sum())
    with timer("split"):
        arr = Arrangement(scene, eps)
        segs = segs_l[0] if len(segs_l) == 1 else _union(segs_l)
        sf, q0, q1 = segments_2d(scene, segs, eps)
        graph, verts, cyc, island_faces = split_faces(arr, sf, q0, q1)
    with timer("classify"):
        regions = regions_of(scene, cyc, verts, arr, island_faces)
        lit = np.zeros((len(regions.face), len(lights)), bool)
        n_fast = 0
        for k, light in enumerate(lights):
            timer.report("classify", k, len(lights))
            if len(lights) == 1:
                nbrs = region_neighbours(scene, eps, sides_l[k], segs_l[k], regions, verts)
                lit[:, k], nf = classify(scene, light, eps, tracer, regions, verts, arr, nbrs)
            else:
                lit[:, k], nf = _classify_step(scene, light, eps, tracer, regions, verts, arr,
                                               sides_l[k], segs_l[k])
            n_fast += nf
    with timer("merge"):
        regions, lit = merge_equal(arr, graph, verts, cyc, regions, lit)
        regions, lit = restore_missing(scene, lights, eps, tracer, regions, lit, verts, arr)
    with timer("check"):
        # the invariant: the pieces of every face cover it; a face that fails is split again by a
        # fallback that cannot lose area (the lines of its segments, cut with manifold3d)
        bad = area_check(scene, regions, verts, arr)
        if bad.size:
            regions, lit, verts = fallback(scene, lights, eps, tracer, arr, regions, lit, verts,
                                           bad, sf, q0, q1)
    with timer("output"):
        regions, lit = drop_repeats(regions, lit, scene, verts, arr)
    counts.update(
        boundary_segments=int(len(sf)),
        split_faces=int(len(np.unique(sf))),
        triangulated_island_faces=int(len(island_faces)),
        fallback_faces=int(len(bad)),
        single_ray_regions=n_fast,
    )
    return _Pieces(scene, back_map, tracer, iel, arr, regions, lit, verts, sks, counts)


def _classify_step(scene, light, eps, tracer, regions, verts, arr, sides, segs):
    """Lit flags of the overlay's pieces under one light of several. A face that receives none
    of this light's segments has one state under it (the state changes only across them), so
    it is classified once, as a whole, and its pieces take that state; only the pieces of the
    faces this light splits are classified one by one."""
    has = np.zeros(scene.n_faces, bool)
    has[segments_2d(scene, segs, eps)[0]] = True
    own = np.flatnonzero(has[regions.face])
    whole = np.unique(regions.face[~has[regions.face]])
    corners, k = G.csr_gather(scene.face_offsets, whole)
    sub = _subset(regions, own)
    sub = Regions(np.r_[sub.face, whole], np.r_[sub.offsets, sub.offsets[-1] + np.cumsum(k)],
                  np.r_[sub.vids, scene.corner_verts[corners]],
                  np.r_[sub.cycle, np.full(len(whole), -1)])
    nbrs = region_neighbours(scene, eps, sides, segs, sub, verts)
    lit_sub, n_fast = classify(scene, light, eps, tracer, sub, verts, arr, nbrs)
    face_lit = np.zeros(scene.n_faces, bool)
    face_lit[whole] = lit_sub[len(own):]
    lit = face_lit[regions.face]
    lit[own] = lit_sub[: len(own)]
    return lit, n_fast


def _union(segs_l: list) -> Segments:
    """The segments of several lights, one copy of each (i-edges are every light's segments)."""
    face = np.concatenate([s.face for s in segs_l])
    p0 = np.concatenate([s.p0 for s in segs_l])
    p1 = np.concatenate([s.p1 for s in segs_l])
    _, first = np.unique(np.c_[face, p0, p1], axis=0, return_index=True)
    first = np.sort(first)
    return Segments(face[first], p0[first], p1[first])


def _to_user(res, back_map) -> None:
    """Source faces and corners of a result made on the planarized scene, in the user's scene."""
    if back_map is not None:
        face_src, corner_src = back_map
        res.source_face = face_src[res.source_face]
        res.corner_weights.corners = corner_src[res.corner_weights.corners]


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
    eps = _check_eps(scene, eps)
    timer = _Timer(progress)
    t_all = time.perf_counter()
    p = _pieces(scene, [light], eps, timer, validate_nodes)
    sk = p.skeletons[0]
    with timer("output"):
        res = assemble(p.scene, light, p.regions, p.lit[:, 0], p.verts, sk, eps)
        _to_user(res, p.back_map)
    res.eps = eps
    if progress is not None:
        progress("done", 1.0)
    st = res.stats
    st.update(
        faces_in=scene.n_faces,
        non_planar_faces=_non_planar(p.back_map),
        faces_out=res.n_faces,
        silhouette_edges=len(sk.silhouette_edges),
        candidate_nodes=sk.n_candidate_nodes,
        nodes=sk.n_nodes,
        arcs=sk.n_arcs,
        crossing_pairs=int(sk.n_crossing_pairs),
        i_edges=int(len(p.iel.edge_p0)),
        i_vertices=int(len(p.iel.vert_t)),
        **p.counts,
        rays=int(p.tracer.n_rays),
        ray_batches=int(p.tracer.n_queries),
        seconds={k: round(v, 4) for k, v in timer.t.items()},
        total_seconds=round(time.perf_counter() - t_all, 4),
    )
    return res


def _non_planar(back_map) -> int:
    return 0 if back_map is None else int(np.sum(np.bincount(back_map[0]) > 1))
