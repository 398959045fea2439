"""The trial schedule: counts, practice, breaks and blocks, determinism per seed."""

from __future__ import annotations

import itertools
from collections import Counter

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from quadprobe.session.schedule import ProbeRef, build_schedule, session_seed

PROBES = [ProbeRef(f"p{k}", "egg" if k < 3 else "saddle") for k in range(5)]


def schedule(**kw):
    args = dict(repetitions=3, order="random", practice_trials=2, break_every=4, seed=1)
    args.update(kw)
    return build_schedule(PROBES, **args)


@settings(max_examples=200, deadline=None)
@given(
    st.integers(1, 5),
    st.sampled_from(["random", "sequential", "blocked_by_scene"]),
    st.integers(0, 12),
    st.integers(0, 9),
    st.integers(0, 2**63),
)
def test_counts_practice_and_breaks(reps, order, practice, break_every, seed) -> None:
    trials = build_schedule(PROBES, repetitions=reps, order=order, practice_trials=practice,
                            break_every=break_every, seed=seed)  # fmt: skip
    assert [t.index for t in trials] == list(range(len(trials)))
    assert len(trials) == practice + reps * len(PROBES)
    # practice first, marked, block 0
    assert all(t.practice and t.block == 0 for t in trials[:practice])
    assert not any(t.practice for t in trials[practice:])
    # practice draws every probe once before repeating any
    first = [t.probe_id for t in trials[: min(practice, len(PROBES))]]
    assert len(set(first)) == len(first)
    # every probe exactly `reps` times among the main trials, each repetition once
    main = trials[practice:]
    assert Counter(t.probe_id for t in main) == {p.probe_id: reps for p in PROBES}
    assert all(
        sorted(t.repetition for t in main if t.probe_id == p.probe_id) == list(range(reps))
        for p in PROBES
    )
    # breaks: only between main blocks, and blocks number from 1 without gaps
    blocks = [t.block for t in main]
    assert blocks[0] == 1 and all(b - a in (0, 1) for a, b in itertools.pairwise(blocks))
    assert [t.break_before for t in main] == [
        k > 0 and blocks[k] != blocks[k - 1] for k in range(len(main))
    ]
    if break_every and order != "blocked_by_scene":
        assert all(sum(1 for t in main if t.block == b) <= break_every for b in set(blocks))
        starts = [k for k, t in enumerate(main) if t.break_before]
        assert starts == list(range(break_every, len(main), break_every))


def test_sequential_is_the_listed_order() -> None:
    trials = schedule(order="sequential", practice_trials=0, break_every=0)
    assert [t.probe_id for t in trials] == [p.probe_id for p in PROBES] * 3
    assert [t.repetition for t in trials] == [r for r in range(3) for _ in PROBES]


def test_blocked_by_scene_keeps_scenes_together() -> None:
    trials = schedule(order="blocked_by_scene", practice_trials=0, break_every=0)
    scenes = [t.scene_id for t in trials]
    changes = sum(1 for a, b in itertools.pairwise(scenes) if a != b)
    assert changes == 1  # two scenes, two contiguous blocks
    assert {t.block for t in trials if t.scene_id == "egg"} != {
        t.block for t in trials if t.scene_id == "saddle"
    }
    # block order varies with the seed
    firsts = {
        schedule(order="blocked_by_scene", practice_trials=0, seed=s)[0].scene_id for s in range(20)
    }
    assert firsts == {"egg", "saddle"}


def test_same_seed_same_schedule_other_participant_other_order() -> None:
    s1 = session_seed(20261213, "P01", 1)
    assert s1 == session_seed(20261213, "P01", 1)
    assert (
        len(
            {
                s1,
                session_seed(20261213, "P02", 1),
                session_seed(20261213, "P01", 2),
                session_seed(7, "P01", 1),
            }
        )
        == 4
    )
    a = schedule(seed=s1)
    assert a == schedule(seed=s1)
    b = schedule(seed=session_seed(20261213, "P02", 1))
    assert [t.probe_id for t in a] != [t.probe_id for t in b]


def test_session_seed_is_stable_across_runs() -> None:
    """A stored session must replay on another machine and version: the derivation is pinned.

    The value is sha256("1\\x1fP01\\x1f1")[:8] read little-endian, as first computed; if this
    changes, --resume would rebuild a different schedule for sessions already on disk.
    """
    import hashlib

    expected = int.from_bytes(hashlib.sha256(b"1\x1fP01\x1f1").digest()[:8], "little")
    assert expected == 2799181882690107711
    assert session_seed(1, "P01", 1) == expected


@pytest.mark.parametrize("kw", [{"repetitions": 0}, {"practice_trials": -1}, {"break_every": -2}])
def test_bad_designs(kw) -> None:
    with pytest.raises(ValueError):
        schedule(**kw)
    with pytest.raises(ValueError, match="at least one probe"):
        build_schedule([], repetitions=1, order="random", practice_trials=0, break_every=0, seed=0)
