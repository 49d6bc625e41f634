"""Judge saved fuzz scenes with this checkout's core, and shrink one by dropping faces.

Usage (from the repository, with a column's venv):
    .venv/bin/python scripts/fuzz_replay.py FILE...            # each: faces in/out, wrong samples
    .venv/bin/python scripts/fuzz_replay.py --shrink FILE      # greedy: drop faces while it fails

FILE: a scene as ``make fuzz`` writes it to out/fuzz_failures/ (or tests/data/*fuzz_scene_*.txt):
comment lines, then a ``FuzzScene(...)`` expression. The shrunk scene is printed as one.
"""

from __future__ import annotations

import os
import sys

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))

from tests.fuzz_judge import judge  # noqa: E402
from tests.fuzz_scenes import FuzzScene, load_scene  # noqa: E402


def fails(fs: FuzzScene) -> tuple[bool, str]:
    """Whether the oracle rejects the core's result on the scene, and a one-line summary."""
    try:
        res, probs, n, bad, where = judge(fs)
    except Exception as e:  # a crash counts as a failure too
        return True, f"error: {e!r}"
    out = len(res.face_offsets) - 1
    return bool(probs or bad), (f"{len(fs.F)} faces in, {out} out; {bad} of {n} samples wrong "
                                f"in faces {where[:10].tolist()}; partition {probs[:3]}")


def subscene(fs: FuzzScene, F: list) -> FuzzScene:
    """The scene with only the faces F (its vertices renumbered)."""
    used = sorted({v for f in F for v in f})
    m = {v: i for i, v in enumerate(used)}
    return FuzzScene(V=fs.V[used], F=[[m[v] for v in f] for f in F], light=fs.light, label=fs.label)


def shrink(fs: FuzzScene) -> FuzzScene:
    """Drop faces one at a time, last first, while the scene still fails; until none can go."""
    F = list(fs.F)
    changed = True
    while changed:
        changed = False
        for k in range(len(F) - 1, -1, -1):
            G = F[:k] + F[k + 1:]
            if G and fails(subscene(fs, G))[0]:
                F, changed = G, True
                print(f"{len(F)} faces", file=sys.stderr, flush=True)
    return subscene(fs, F)


def main(argv: list[str]) -> int:
    if argv[:1] == ["--shrink"] and len(argv) == 2:
        fs = load_scene(argv[1])
        if not fails(fs)[0]:
            print("the scene passes: nothing to shrink", file=sys.stderr)
            return 1
        small = shrink(fs)
        print(fails(small)[1], file=sys.stderr)
        print(repr(small))
        return 0
    if not argv or argv[0].startswith("-"):
        print(__doc__)
        return 2
    bad = 0
    for path in argv:
        f, line = fails(load_scene(path))
        bad += f
        print(f"{os.path.basename(path)}: {'FAILS' if f else 'passes'}: {line}", flush=True)
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
