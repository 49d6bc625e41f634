"""Judge a change by the oracle where it changed the output: python bench/judge_changes.py OLD NEW
SCENE LIGHT [N_PER_FACE]. OLD and NEW are checkouts of this repository (a worktree of the commit
before, and this one); SCENE a scene of bench/scenes.py, LIGHT sun or point (the benchmark's).
Each checkout computes the shadows with its own code (out/judge/SCENE_LIGHT_{old,new}.npz, reused
when present unless REDO=1); the source faces whose pieces or lit area differ are judged in both
outputs by the tests' independent oracle (tests.oracle.check_shadows, seeds 1 and 2). The oracle
tests every input polygon by brute force; here it sees only the polygons whose box, grown by 50
eps, meets the box of a judged piece swept towards the light (no other polygon can meet a ray
from that piece, nudged or not), which gives the same answers in a fraction of the time."""

from __future__ import annotations

import os
import subprocess
import sys
import types

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.join(HERE, "..")
sys.path.insert(0, ROOT)
sys.path.insert(0, HERE)

RUN = """
import sys, numpy as np
sys.path.insert(0, {repo!r}); sys.path.insert(0, {bench!r})
import scenes
from robust_skeleton import PointLight, Scene, Sun, compute_shadows
sc = Scene(*getattr(scenes, {scene!r})())
light = {light!r}
res = compute_shadows(sc, Sun(light[1]) if light[0] == "sun" else PointLight(light[1]))
np.savez({out!r}, V=res.vertices, off=res.face_offsets, cv=res.corner_verts, lit=res.lit,
         src=res.source_face)
"""


def bench_light(sc, scene: str, light: str):
    """The benchmark's light (bench/bench.py) as the oracle's key."""
    if light == "sun":
        return ("sun", (0.4, 0.3, -1.0))
    lo, hi = sc.bbox
    c = (lo + hi) / 2
    z = c[2] + 0.8 * (hi[2] - lo[2]) if scene != "room" else 2.6
    return ("point", (float(c[0] + 0.13 * (hi[0] - lo[0])), float(c[1] + 0.07 * (hi[1] - lo[1])), float(z)))


def per_source(r: dict, n_faces: int):
    """Pieces and lit area per source face of a saved result."""
    from robust_skeleton.result import polygon_areas

    area = polygon_areas(r["V"], r["off"], r["cv"])
    return (np.bincount(r["src"], minlength=n_faces),
            np.bincount(r["src"], weights=area * r["lit"], minlength=n_faces))


def swept_blockers(V, off, cv, lo, hi, key, pad):
    """Input faces whose box grown by ``pad`` meets one of the boxes [lo, hi] swept towards the
    light: along the sun's direction without end, or shrinking onto the lamp."""
    P = V[cv]
    plo = np.minimum.reduceat(P, off[:-1], axis=0) - pad
    phi = np.maximum.reduceat(P, off[:-1], axis=0) + pad
    keep = np.zeros(len(plo), bool)
    for b0, b1 in zip(lo, hi, strict=True):
        # the swept box at s: [b0 + s u0, b1 + s u1], s in [0, s_end]; the face's box meets it
        # for the s where b0 + s u0 <= phi and b1 + s u1 >= plo on every axis
        if key[0] == "sun":
            d = -np.asarray(key[1], float) / np.linalg.norm(key[1])
            u0 = u1 = d
            s_end = np.inf
        else:
            u0, u1 = np.asarray(key[1], float) - b0, np.asarray(key[1], float) - b1
            s_end = 1.0
        s_lo, s_hi = np.zeros(len(plo)), np.full(len(plo), s_end)
        for ax in range(3):
            for a, u, c, below in ((b0[ax], u0[ax], phi[:, ax], True), (b1[ax], u1[ax], plo[:, ax], False)):
                if u == 0:
                    ok = a <= c if below else a >= c
                    s_hi = np.where(ok, s_hi, -1.0)
                elif below == (u > 0):
                    s_hi = np.minimum(s_hi, (c - a) / u)
                else:
                    s_lo = np.maximum(s_lo, (c - a) / u)
        keep |= s_lo <= s_hi
    return np.flatnonzero(keep)


def main(old: str, new: str, scene: str, light: str, n_per_face: int = 6) -> None:
    import scenes

    from robust_skeleton import Scene, default_eps
    from robust_skeleton import grouping as G
    from tests.oracle import check_shadows

    V, off, cv = getattr(scenes, scene)()
    sc = Scene(V, off, cv)
    eps = default_eps(sc)
    key = bench_light(sc, scene, light)
    os.makedirs(os.path.join(ROOT, "out", "judge"), exist_ok=True)
    R = {}
    for repo, tag in ((old, "old"), (new, "new")):
        out = os.path.abspath(os.path.join(ROOT, "out", "judge", f"{scene}_{light}_{tag}.npz"))
        if not os.path.exists(out) or os.environ.get("REDO"):
            code = RUN.format(repo=os.path.abspath(repo), bench=os.path.join(os.path.abspath(repo), "bench"),
                              scene=scene, light=key, out=out)
            subprocess.run([sys.executable, "-c", code], check=True)
        R[tag] = dict(np.load(out))
    (c0, l0), (c1, l1) = (per_source(R[t], sc.n_faces) for t in ("old", "new"))
    changed = np.flatnonzero((c0 != c1) | (np.abs(l1 - l0) > 1e-9))
    print(f"{scene} {light}: {len(changed)} source faces changed; pieces {c0[changed].sum()} -> "
          f"{c1[changed].sum()}; lit area {l0.sum():.6f} -> {l1.sum():.6f}", flush=True)
    if not len(changed):
        return
    nin = np.diff(off)
    for tag in ("old", "new"):
        r = R[tag]
        sel = np.flatnonzero(np.isin(r["src"], changed))
        n = np.diff(r["off"])
        sub = types.SimpleNamespace(vertices=r["V"], face_offsets=np.r_[0, np.cumsum(n[sel])],
                                    corner_verts=r["cv"][G.csr_gather(r["off"], sel)[0]], lit=r["lit"][sel],
                                    source_face=r["src"][sel], eps=eps)
        Q = r["V"][sub.corner_verts]
        lo = np.minimum.reduceat(Q, sub.face_offsets[:-1], axis=0) if len(sel) else np.zeros((0, 3))
        hi = np.maximum.reduceat(Q, sub.face_offsets[:-1], axis=0) if len(sel) else np.zeros((0, 3))
        near = swept_blockers(V, off, cv, lo, hi, key, 50 * eps)
        b_off, b_cv = np.r_[0, np.cumsum(nin[near])], cv[G.csr_gather(off, near)[0]]
        tot = bad = 0
        wrong = set()
        for seed in (1, 2):
            k, b, F = check_shadows(V, b_off, b_cv, sub, key, n_per_face=n_per_face, seed=seed,
                                    blocker_source=near)
            tot, bad = tot + k, bad + b
            wrong |= {int(x) for x in sub.source_face[F]}
        print(f"  {tag}: {len(sel)} pieces, {tot} samples judged, {bad} wrong (source faces "
              f"{sorted(wrong)[:20]}); the oracle saw {len(near)} of {len(nin)} polygons", flush=True)


if __name__ == "__main__":
    if len(sys.argv) < 5:
        sys.exit(__doc__)
    main(*sys.argv[1:5], *(int(a) for a in sys.argv[5:6]))
