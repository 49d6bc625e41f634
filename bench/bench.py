"""Benchmark: one row per scene (run in its own process for its peak memory).

Usage: python bench/bench.py [--profile] [scene[:light] ...]
(scenes: bunny_field forest city room bunny_field2 bunny_field4; light: sun, point, study)
Prints faces, silhouette edges, nodes, arcs, output faces, seconds per phase, total, peak memory,
the floor: Embree building its BVH and casting one shadow ray per input face, and the re-run: the
light moved a little (the sun by about 1.5 degrees, a lamp by 2% of the scene) and run again on
the same Scene, as the Blender adapter does for unchanged geometry; then a table of
what came out (faces, lit faces and area, a hash of the result arrays, and one of the polygons
that no renumbering of vertices changes) to compare code versions.
With --profile, each row runs on one thread under cProfile (which sees its own thread only) and
its top functions (own time) are printed; that row's seconds are then one thread's.
Light "study": a 17-step sun study (21 March 2027, 8:00 to 16:00 every 30 min, London) and, in
the same process, one single-sun run of its noon sun on a fresh Scene: the study's cost in
single runs.
"""

from __future__ import annotations

import hashlib
import json
import os
import resource
import subprocess
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(HERE, ".."))
sys.path.insert(0, HERE)

SUN = (0.4, 0.3, -1.0)
SUN_MOVED = (0.38, 0.32, -1.0)  # the re-run's sun: about 1.5 degrees off



def _profile_rows(prof, n=15) -> list:
    """Top functions by own time: (function, calls, own s, cumulative s)."""
    import pstats

    st = pstats.Stats(prof)
    rows = []
    for (file, line, fn), (_, nc, tt, ct, _) in st.stats.items():
        where = os.path.relpath(file, os.path.join(HERE, "..")) if file.startswith("/") else file
        rows.append((f"{where}:{line}({fn})", nc, tt, ct))
    rows.sort(key=lambda r: -r[2])
    return rows[:n]


def polygon_digest(vertices, offsets, corner_verts, source_face, flags) -> str:
    """A hash of an output as polygons: each face's corner points as a cycle from its smallest
    point, with its source face and flags, the faces sorted. The same for any numbering of the
    vertices and any order of the faces (the output digest changes with both)."""
    import numpy as np

    _, rank = np.unique(vertices[corner_verts], axis=0, return_inverse=True)
    rank = rank.ravel()
    fl = np.asarray(flags).reshape(len(offsets) - 1, -1).astype(np.uint8)
    keys = []
    for f in range(len(offsets) - 1):  # a check of the output, not a phase of the run
        r = rank[offsets[f]:offsets[f + 1]].tolist()
        i = r.index(min(r))
        keys.append((int(source_face[f]), tuple(r[i:] + r[:i]), fl[f].tobytes()))
    keys.sort()
    return hashlib.sha1(repr(keys).encode()).hexdigest()[:12]


def one(name: str, light: str, profile: bool = False) -> dict:
    import numpy as np
    import scenes
    from embreex import rtcore_scene as rtcs
    from embreex.mesh_construction import TriangleMesh

    from robust_skeleton import PointLight, Scene, Sun, compute_shadows

    V, off, cv = getattr(scenes, name)()
    sc = Scene(V, off, cv)
    if light == "sun":
        L, L2 = Sun(SUN), Sun(SUN_MOVED)
    else:
        lo, hi = sc.bbox
        c = (lo + hi) / 2
        # above the field / bunnies; inside the room: under the ceiling, off-centre
        z = c[2] + 0.8 * (hi[2] - lo[2]) if name != "room" else 2.6
        p = (c[0] + 0.13 * (hi[0] - lo[0]), c[1] + 0.07 * (hi[1] - lo[1]), z)
        L = PointLight(p)
        L2 = PointLight((p[0] + 0.02 * (hi[0] - lo[0]), p[1] - 0.02 * (hi[1] - lo[1]), p[2]))
    prof = None
    if profile:
        import cProfile

        prof = cProfile.Profile()
        prof.enable()
    t0 = time.perf_counter()
    res = compute_shadows(sc, L)
    total = time.perf_counter() - t0
    if prof is not None:
        prof.disable()
    # floor: Embree, one shadow ray per input face (centroid towards the light)
    t1 = time.perf_counter()
    tris, _, _ = sc.triangles
    tv = sc.tri_vertices.astype(np.float32)
    es = rtcs.EmbreeScene()
    TriangleMesh(es, tv)
    c = sc.face_centroid.astype(np.float32)
    d = -L.travel(sc.face_centroid).astype(np.float32)
    es.run(c + d * np.float32(1e-4 * sc.diagonal), d, query="OCCLUDED")
    floor = time.perf_counter() - t1
    st = res.stats
    peak_mb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024  # before the digests
    polygons = polygon_digest(res.vertices, res.face_offsets, res.corner_verts, res.source_face, res.lit)
    A = res.face_areas()
    h = hashlib.sha1()
    for arr in (res.face_offsets, res.corner_verts, res.lit, res.source_face, res.vertices):
        h.update(np.ascontiguousarray(arr).tobytes())
    # moving the light and running again on the same Scene (what the Blender adapter does for
    # unchanged geometry): the light-independent work is done already
    t2 = time.perf_counter()
    compute_shadows(sc, L2)
    rerun = time.perf_counter() - t2
    return dict(
        lit_faces=int(res.lit.sum()), lit_area=float(A[res.lit].sum()), area=float(A.sum()),
        digest=h.hexdigest()[:12],
        polygons=polygons,
        scene=name, light=light, faces=sc.n_faces, sil=st["silhouette_edges"], nodes=st["nodes"],
        arcs=st["arcs"], out=st["faces_out"], phases=st["seconds"], total=total, rerun=rerun,
        peak_mb=peak_mb, floor=floor,
        single_ray=st.get("single_ray_regions", 0), by_cell=st.get("cell_regions", 0), rays=st.get("rays", 0),
        profile=_profile_rows(prof) if prof is not None else None,
    )


STUDY = dict(date=(2027, 3, 21), start=8, end=16, step=30, latitude=51.5, longitude=-0.13, utc=0.0)


def one_study(name: str) -> dict:
    import datetime as dt

    import numpy as np
    import scenes

    from robust_skeleton import Scene, Sun, compute_shadows, study_times, sun_direction, sun_study

    V, off, cv = getattr(scenes, name)()
    S = STUDY
    times, hours = study_times(dt.date(*S["date"]), dt.time(S["start"]), dt.time(S["end"]), S["step"],
                               S["utc"])
    suns = [Sun(tuple(sun_direction(t, S["latitude"], S["longitude"]))) for t in times]
    t0 = time.perf_counter()
    res1 = compute_shadows(Scene(V, off, cv), suns[len(suns) // 2])
    single = time.perf_counter() - t0
    t0 = time.perf_counter()
    st = sun_study(Scene(V, off, cv), suns, hours)
    total = time.perf_counter() - t0
    peak_mb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024  # before the digests
    polygons = polygon_digest(st.vertices, st.face_offsets, st.corner_verts, st.source_face, st.lit)
    A = st.face_areas()
    h = hashlib.sha1()
    for arr in (st.face_offsets, st.corner_verts, st.lit, st.source_face, st.vertices):
        h.update(np.ascontiguousarray(arr).tobytes())
    return dict(scene=name, light="study", faces=int(len(off) - 1), steps=len(suns), out=st.n_faces,
                single_out=res1.n_faces, single=single, total=total, phases=st.stats["seconds"],
                hours_area=float(A @ st.sun_hours), area=float(A.sum()), digest=h.hexdigest()[:12],
                polygons=polygons, peak_mb=peak_mb)


def main(argv):
    if len(argv) >= 3 and argv[0] == "--one":
        if argv[2] == "study":
            print(json.dumps(one_study(argv[1])))
            return 0
        print(json.dumps(one(argv[1], argv[2], profile=len(argv) > 3 and argv[3] == "--profile")))
        return 0
    profile = "--profile" in argv
    argv = [a for a in argv if a != "--profile"]
    jobs = [a.split(":") if ":" in a else (a, "sun") for a in argv] or [
        ("bunny_field", "sun"), ("bunny_field", "point"), ("forest", "sun"), ("city", "sun"),
        ("room", "sun"), ("room", "point"), ("bunny_field2", "sun"), ("bunny_field4", "sun"),
        ("city", "study"), ("bunny_field", "study"),
    ]
    rows = []
    for name, light in jobs:
        # cProfile sees the thread it runs in only: a profiled row runs on one thread, so that
        # the work of every phase is in its table (and the row's seconds are one thread's)
        env = dict(os.environ, EXACT_SHADOWS_THREADS="1") if profile else None
        out = subprocess.run(
            [sys.executable, __file__, "--one", name, light] + (["--profile"] if profile else []),
            capture_output=True, text=True, env=env,
        )
        if out.returncode != 0:
            print(f"{name}: failed\n{out.stderr[-2000:]}", file=sys.stderr)
            continue
        rows.append(json.loads(out.stdout.strip().splitlines()[-1]))
        r = rows[-1]
        print(f"# {name}/{light}: {r['total']:.2f} s", file=sys.stderr)
    studies = [r for r in rows if r["light"] == "study"]
    rows = [r for r in rows if r["light"] != "study"]
    phases = ["setup", "intersections", "silhouettes", "nodes", "arcs", "split", "classify", "merge",
              "check", "output"]
    if rows:
        print("| scene | light | faces | silh. edges | nodes | arcs | faces out | "
              + " | ".join(phases) + " | total s | peak MB | Embree floor s | ratio | re-run s |")
        print("|" + "---|" * (12 + len(phases)))
    for r in rows:
        ph = " | ".join(f"{r['phases'].get(p, 0):.2f}" for p in phases)
        print(f"| {r['scene']} | {r['light']} | {r['faces']} | {r['sil']} | {r['nodes']} | {r['arcs']} | "
              f"{r['out']} | {ph} | {r['total']:.2f} | {r['peak_mb']:.0f} | {r['floor']:.3f} | "
              f"{r['total'] / r['floor']:.0f}x | {r['rerun']:.2f} |")
    # what came out, to compare runs of different code: counts, lit area, a hash of the arrays
    if rows:
        print("\n| scene | light | faces out | lit faces | lit area | total area | output digest | "
              "polygon digest | pieces decided by 1-2 rays (by their cell) | rays |")
        print("|---|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        print(f"| {r['scene']} | {r['light']} | {r['out']} | {r['lit_faces']} | {r['lit_area']:.6f} | "
              f"{r['area']:.6f} | {r['digest']} | {r['polygons']} | {r['single_ray']} ({r['by_cell']}) | "
              f"{r['rays']} |")
    if studies:
        print("\n| scene | study steps | faces out | " + " | ".join(phases)
              + " | study s | peak MB | single sun s (its faces out) | study / single | digest | "
              "polygon digest |")
        print("|" + "---|" * (9 + len(phases)))
        for r in studies:
            ph = " | ".join(f"{r['phases'].get(p, 0):.2f}" for p in phases)
            print(f"| {r['scene']} | {r['steps']} | {r['out']} | {ph} | {r['total']:.2f} | "
                  f"{r['peak_mb']:.0f} | {r['single']:.2f} ({r['single_out']}) | "
                  f"{r['total'] / r['single']:.1f}x | {r['digest']} | {r['polygons']} |")
    for r in rows:
        if r.get("profile"):
            print(f"\n{r['scene']}/{r['light']}: top functions by own time (cProfile on one thread, "
                  "EXACT_SHADOWS_THREADS=1, which slows the run)")
            print("| function | calls | own s | cumulative s |\n|---|---|---|---|")
            for fn, nc, tt, ct in r["profile"]:
                print(f"| `{fn}` | {nc} | {tt:.2f} | {ct:.2f} |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
