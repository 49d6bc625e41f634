"""Lit or shadowed. In: Regions. Out: one flag per region, from shadow rays cast from sample
points inside it (grazing contacts decided by the seed's rules in raycast.Tracer)."""

from __future__ import annotations

import numpy as np

from . import _util as U
from . import grouping as G
from .raycast import Tracer
from .regions import Regions, region_xy
from .tolerances import Tolerances


def sample_points(scene, regions: Regions, verts, arr, ranks=(0, 3), fracs=(0.5,), only=None):
    """Points strictly inside each region (or each region flagged in ``only``): from the
    midpoints of its edges of length rank ranks[0] .. ranks[1] - 1 (longest first), a fraction
    ``fracs`` of the way to the nearest boundary crossing along the inward normal."""
    rf, xy = region_xy(scene, regions, verts, arr)
    n = np.diff(regions.offsets)
    ridx = np.repeat(np.arange(len(n)), n)
    nxt = G.next_in_rows(regions.offsets)
    e = xy[nxt] - xy
    L = np.linalg.norm(e, axis=1)
    # region orientation (positive = CCW); unsplit faces are CCW in their frame by construction
    area = np.bincount(ridx, weights=U.cross2(xy, xy[nxt]), minlength=len(n))
    sgn = np.where(area >= 0, 1.0, -1.0)
    o = np.lexsort((-L, ridx))
    pos = np.arange(len(o)) - np.repeat(regions.offsets[:-1], n)
    rank = np.empty(len(o), dtype=np.int64)
    rank[o] = pos
    sel = (rank >= ranks[0]) & (rank < ranks[1])
    if only is not None:
        sel &= only[ridx]
    pick = np.tile(np.flatnonzero(sel), len(fracs))
    frac = np.repeat(np.asarray(fracs, dtype=np.float64), int(sel.sum()))
    sr = ridx[pick]
    m = xy[pick] + 0.5 * e[pick]
    nin = np.stack([-e[pick, 1], e[pick, 0]], axis=1) / np.maximum(L[pick], 1e-300)[:, None]
    nin *= sgn[sr, None]
    # nearest crossing of the inward ray with the region's other edges
    cnt = n[sr]
    s_rep = np.repeat(np.arange(len(pick)), cnt)
    ed = regions.offsets[sr].repeat(cnt) + G.ragged_arange(cnt)
    a = xy[ed]
    b = xy[nxt[ed]]
    mm = m[s_rep]
    dd = nin[s_rep]
    ab = b - a
    den = U.cross2(dd, ab)
    with np.errstate(divide="ignore", invalid="ignore"):
        t = U.cross2(a - mm, ab) / den
        u = U.cross2(a - mm, dd) / den
    hit = (ed != pick[s_rep]) & (np.abs(den) > 1e-300) & (t > 0) & (u >= 0) & (u <= 1)
    tmin = np.full(len(pick), np.inf)
    np.minimum.at(tmin, s_rep[hit], t[hit])
    tmin = np.where(np.isfinite(tmin), tmin, L[pick])
    pts = m + nin * (frac * tmin)[:, None]
    f = regions.face[sr]
    o3, ax, ay = scene.face_frame
    P3 = o3[f] + ax[f] * pts[:, :1] + ay[f] * pts[:, 1:]
    return sr, P3


def classify(scene, light, eps, tracer: Tracer, regions: Regions, verts, arr) -> np.ndarray:
    """Lit flag per region, by a vote of shadow rays from points inside it. A ray is certain when
    it passes farther than eps from every surface it does not cross; the others are decided by
    the blocker fan and count far less. Regions where no ray was certain get a second, denser
    set of points, so that a region is not flagged by rays that all graze a boundary."""
    sr, P = sample_points(scene, regions, verts, arr)
    blocked, certain = shadow_rays(light, eps, tracer, P, regions.face[sr])
    n_reg = len(regions.face)
    sure = np.bincount(sr, weights=certain, minlength=n_reg) > 0
    if not sure.all():
        sr2, P2 = sample_points(scene, regions, verts, arr, ranks=(0, 8), fracs=(0.2, 0.8), only=~sure)
        b2, c2 = shadow_rays(light, eps, tracer, P2, regions.face[sr2])
        sr, blocked, certain = np.r_[sr, sr2], np.r_[blocked, b2], np.r_[certain, c2]
    w = np.where(certain, 1.0, Tolerances(eps).graze_vote)
    vote = np.bincount(sr, weights=np.where(blocked, w, -w), minlength=n_reg)
    return vote <= 0


def shadow_rays(light, eps, tracer: Tracer, P, face):
    """Blocked and certain flags of the shadow rays from points P on the given faces. A face
    does not shadow itself (each triangle of a non-planar input face is a face of its own: it
    may shadow its neighbours, as in a render of the triangulated mesh); surfaces within eps
    of a lamp do not block it. Rays that nothing blocks outright may still pass within eps of
    surfaces (grazes, or no hit at all along an edge or in a face's plane): the blocker fan of
    what they meet decides (seed 5.5.4-5.5.7), and they are not certain."""
    D = -light.travel(P)
    tmax = light.distance(P) - eps
    tr = tracer.trace(P, D, eps, tmax, ignore=face)
    blocked = tr.solid_face >= 0
    certain = ~tr.unresolved
    free = np.flatnonzero(~blocked)
    pr, pt = tracer.probe(P, D, free, eps, tmax, ignore=face)
    gsel = ~blocked[tr.graze_ray]
    er = np.concatenate([tr.graze_ray[gsel], pr])
    et = np.concatenate([tr.graze_t[gsel], pt])
    if er.size:
        blocked |= tracer.fan_blocked(P, D, er, et, eps, tmax, ignore=face)
        certain[er] = False
    return blocked, certain
