"""The exactness fuzzer: hypothesis scenes (tests/fuzz_scenes.py) judged by the independent
oracle: every unambiguous sample's flag, and the area partition of every input face.

`make test` runs a bounded, derandomized number of examples (profile "ci"); `make fuzz` runs
thousands (profile "fuzz", seed printed). Every failure that hypothesis shrinks is kept below as
an explicit regression example."""

from __future__ import annotations

import os

import pytest
from hypothesis import given, settings

from .fuzz_judge import judge
from .fuzz_regressions import REGRESSIONS
from .fuzz_scenes import fuzz_scenes, resplit_scenes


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


@given(fuzz_scenes())
def test_fuzz_scenes_are_exact(fs):
    _assert_exact(fs)


@settings(max_examples=int(os.environ.get("FUZZ_RESPLITS", max(5, settings().max_examples // 3))))
@given(resplit_scenes())
def test_fuzz_resplit_is_exact(fs):
    """The output of compute_shadows, split again by another light: every piece of the first run
    is partitioned again, and the flags agree with the oracle."""
    _assert_exact(fs)


@pytest.mark.parametrize("why,fs", REGRESSIONS, ids=[f"r{i}" for i in range(len(REGRESSIONS))])
def test_fuzz_regressions(why, fs):
    """Each scene once shrunk from a fuzzer failure: {why} says what it exposed."""
    _assert_exact(fs)
