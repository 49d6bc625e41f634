"""What a sun study's steps share: python bench/study_steps.py [SCENE]. For the benchmark's day
(bench.STUDY: 21 March 2027, 8:00 to 16:00 every 30 min, London) on a scene of bench/scenes.py
(city by default), each step's silhouette edges and skeleton nodes are found on their own, as
the study finds them, and a line per step prints: how many silhouette edges, the share of them
that the step before has too, the crossing pairs (silhouette edge, edge or i-edge crossing it
seen from the sun), the share of those that the step before has too, the candidate pairs the
grid gave to the exact test, and the nodes. Work that steps could share is bounded by these
shares; the study's cost against a single run by the nodes (the single run uses the noon sun).
"""

from __future__ import annotations

import contextlib
import datetime as dt
import os
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(HERE, ".."))
sys.path.insert(0, HERE)


def main(name: str = "city") -> None:
    import numpy as np
    import scenes

    import bench
    from robust_skeleton import Scene, Sun, study_times, sun_direction
    from robust_skeleton import skeleton as SK
    from robust_skeleton.pipeline import _light_free, default_eps

    sc = Scene(*getattr(scenes, name)())
    S = bench.STUDY
    times, _ = study_times(dt.date(*S["date"]), dt.time(S["start"]), dt.time(S["end"]), S["step"], S["utc"])
    suns = [Sun(tuple(sun_direction(t, S["latitude"], S["longitude"]))) for t in times]
    eps = default_eps(sc)
    inner, _, _, iel = _light_free(sc, eps, lambda *a: contextlib.nullcontext())
    print("| step | time | silhouette edges | shared with the step before | crossing pairs | shared with "
          "the step before | candidate pairs tested | nodes |")
    print("|---|---|---|---|---|---|---|---|")
    prev_sil = prev_pairs = None
    total = 0
    for k, (t, sun) in enumerate(zip(times, suns, strict=True)):
        if sun.d[2] >= 0:
            print(f"| {k} | {t:%H:%M} | below the horizon | | | | | |")
            prev_sil = prev_pairs = None
            continue
        sil, _ = SK.silhouette_edges(inner, sun, eps)
        nodes, (ce, _, co), _, n_pairs = SK._nodes(inner, sun, eps, iel, sil)
        pairs = np.unique(np.c_[sil[ce], co], axis=0)
        total += len(nodes[0])

        def shared(a, b):
            if b is None or not len(a):
                return ""
            if a.ndim == 2:  # pairs as one key (i-edges are negative ids, above -2**31)
                a, b = a[:, 0] * (1 << 32) + a[:, 1], b[:, 0] * (1 << 32) + b[:, 1]
            return f"{np.isin(a, b).mean():.0%}"

        print(f"| {k} | {t:%H:%M} | {len(sil)} | {shared(sil, prev_sil)} | {len(pairs)} | "
              f"{shared(pairs, prev_pairs)} | {n_pairs} | {len(nodes[0])} |")
        prev_sil, prev_pairs = sil, pairs
    print(f"\nnodes over the steps: {total}")


if __name__ == "__main__":
    main(*sys.argv[1:2])
