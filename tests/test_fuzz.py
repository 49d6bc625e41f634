"""The exactness fuzzer: hypothesis scenes (tests/fuzz_scenes.py) judged by the independent
oracle: every unambiguous sample's flag, and the area partition of every input face.

`make test` runs a bounded, derandomized number of examples (profile "ci"); `make fuzz` runs
thousands (profile "fuzz", seed printed). Every failure that hypothesis shrinks is kept below as
an explicit regression example; whole failing scenes worth keeping as found are judged from
tests/data/fuzz_scene_*.txt."""

from __future__ import annotations

import os
from contextlib import contextmanager
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from robust_skeleton import Scene, Sun, arrangement, sun_study

from .fuzz_judge import judge
from .fuzz_regressions import REGRESSIONS
from .fuzz_scenes import SUN_DIRS, fuzz_scenes, load_scene, resplit_scenes
from .oracle import check_partition, check_shadows


def _save(fs, why):
    """With FUZZ_FAILURES=dir set, every failing scene is also written there (for debugging)."""
    d = os.environ.get("FUZZ_FAILURES")
    if d:
        os.makedirs(d, exist_ok=True)
        path = os.path.join(d, f"{fs.label.replace('/', '_')}_{abs(hash(repr(fs))) % 10**8}.txt")
        with open(path, "w") as f:
            f.write(f"# {why}\n{fs!r}\n")


def _assert_exact(fs):
    res, probs, n, bad, where = judge(fs)
    if probs or bad:
        _save(fs, f"probs={probs[:5]} bad={bad}/{n} faces={where[:10].tolist()}")
    assert not probs, f"{fs.label}: partition problems {probs[:5]}"
    assert bad == 0, f"{fs.label} {fs.light}: {bad} of {n} samples wrong, in faces {where[:10].tolist()}"
    return res


@contextmanager
def _bins(binned: bool):
    """With ``binned``, every split of more than one segment is built in bins (as large scenes'
    are): the fuzz scenes are too small to be otherwise."""
    old = arrangement.BIN_SEGMENTS
    arrangement.BIN_SEGMENTS = 1 if binned else old
    try:
        yield
    finally:
        arrangement.BIN_SEGMENTS = old


@given(fuzz_scenes(), st.booleans())
def test_fuzz_scenes_are_exact(fs, binned):
    with _bins(binned):
        _assert_exact(fs)


@settings(max_examples=int(os.environ.get("FUZZ_RESPLITS", max(5, settings().max_examples // 3))))
@given(resplit_scenes(), st.booleans())
def test_fuzz_resplit_is_exact(fs, binned):
    """The output of compute_shadows, split again by another light: every piece of the first run
    is partitioned again, and the flags agree with the oracle."""
    with _bins(binned):
        _assert_exact(fs)


@st.composite
def study_scenes(draw):
    """A fuzz scene under 2 to 4 of the fuzzer's suns at once (a sun study's overlay), one of
    them at times below the horizon."""
    fs = draw(fuzz_scenes(max_parts=4))
    dirs = draw(st.lists(st.sampled_from(SUN_DIRS), min_size=2, max_size=4, unique=True))
    if draw(st.booleans()):
        dirs = dirs + [(0.3, -0.2, 0.5)]
    hours = draw(st.lists(st.sampled_from([0.25, 0.5, 1.0]), min_size=len(dirs), max_size=len(dirs)))
    return fs, [tuple(float(c) for c in d) for d in dirs], hours


@settings(max_examples=int(os.environ.get("FUZZ_STUDIES", max(5, settings().max_examples // 3))))
@given(study_scenes(), st.booleans())
def test_fuzz_study_is_exact(case, binned):
    """The overlay of several suns: every step's flags against the oracle, the partition of every
    input face, sun hours the sum of the steps' hours where lit."""
    fs, dirs, hours = case
    sc = Scene.from_polygons(fs.V, fs.F)
    with _bins(binned):
        stu = sun_study(sc, [Sun(d) for d in dirs], hours)
    probs = check_partition(sc, stu)
    if stu.stats.get("fallback_faces"):
        probs = probs + [("fallback", stu.stats["fallback_faces"])]
    if probs:
        _save(fs, f"study {dirs}: probs={probs[:5]}")
    assert not probs, f"{fs.label} study {dirs}: partition problems {probs[:5]}"
    for t, d in enumerate(dirs):
        if d[2] >= 0:  # below the horizon: shadowed everywhere, by definition
            assert not stu.lit[:, t].any()
            continue
        n, bad, where = check_shadows(sc.vertices, sc.face_offsets, sc.corner_verts, stu.step(t), ("sun", d),
                                      n_per_face=3, per_area=20)
        if bad:
            _save(fs, f"study {dirs}, step {t}: bad={bad}/{n} faces={where[:10].tolist()}")
        assert bad == 0, f"{fs.label} study {dirs}, step {t} ({d}): {bad} of {n} samples wrong"
    assert np.allclose(stu.sun_hours, stu.lit.astype(float) @ np.asarray(hours))


@pytest.mark.parametrize("why,fs", REGRESSIONS, ids=[f"r{i}" for i in range(len(REGRESSIONS))])
def test_fuzz_regressions(why, fs):
    """Each scene once shrunk from a fuzzer failure: {why} says what it exposed."""
    _assert_exact(fs)


WHOLE = sorted((Path(__file__).parent / "data").glob("fuzz_scene_*.txt"))


@pytest.mark.parametrize("path", WHOLE, ids=[p.stem for p in WHOLE])
def test_fuzz_whole_scenes(path):
    """Whole scenes found by the fuzzer (their header says what they exposed)."""
    _assert_exact(load_scene(path))


OPEN = sorted((Path(__file__).parent / "data").glob("open_fuzz_scene_*.txt"))


@pytest.mark.parametrize("path", OPEN, ids=[p.stem for p in OPEN])
@pytest.mark.xfail(strict=True, reason="open: the file's header says how it fails (README, Known limits)")
def test_open_fuzz_scenes(path):
    """Scenes the fuzzer found that are still wrong (their header says how): kept so that the
    next change is judged on them; each must fail until it is fixed (then it moves to the
    whole scenes above)."""
    _assert_exact(load_scene(path))

