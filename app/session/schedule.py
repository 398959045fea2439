"""The trial schedule: a pure function of the probes, the design and a seed (no I/O).

Every probe appears `repetitions` times among the main trials. Orders:

* ``sequential``: the probes as listed, one pass per repetition;
* ``random``: all main trials shuffled together;
* ``blocked_by_scene``: one block per scene, the blocks in random order and the trials
  shuffled within each block.

A depth_pairs session's units are ordered pairs of one scene's probes (`pair_refs`) instead of
probes; everything below applies to them alike.

`practice_trials` come first, drawn from the probes (each probe once before any repeats) and
marked; they are block 0. Main blocks are numbered from 1: a new block starts after each break
(`break_every` main trials, 0 for none) and, with ``blocked_by_scene``, at each new scene. The
seed of a session is derived from (experiment seed, participant, session), so a session replays
exactly and different participants get different orders.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from quadprobe.config.domain import Order


@dataclass(frozen=True)
class ProbeRef:
    """A probe as the schedule sees it."""

    probe_id: str
    scene_id: str
    #: a depth_pairs trial's second point (the first is `probe_id`)
    second: str | None = None


def pair_refs(probes: Sequence[ProbeRef], *, sample: int | None, seed: int) -> list[ProbeRef]:
    """Return the ordered pairs of a depth_pairs session: pairs of probes of one scene, each
    pair in both orders, the scenes and pairs in the probes' order.

    With `sample`, that many pairs of each scene are drawn without replacement (the same for
    every participant: `seed` is the experiment's); a scene with fewer pairs keeps them all.
    """
    rng = np.random.default_rng([seed, 0x9A1F])
    out: list[ProbeRef] = []
    scenes = list(dict.fromkeys(p.scene_id for p in probes))
    for scene in scenes:
        members = [p for p in probes if p.scene_id == scene]
        pairs = [(a, b) for i, a in enumerate(members) for b in members[i + 1 :]]
        if sample is not None and sample < len(pairs):
            keep = sorted(rng.choice(len(pairs), size=sample, replace=False).tolist())
            pairs = [pairs[k] for k in keep]
        for a, b in pairs:
            out.append(ProbeRef(a.probe_id, scene, b.probe_id))
            out.append(ProbeRef(b.probe_id, scene, a.probe_id))
    return out


@dataclass(frozen=True)
class Trial:
    """One trial of a session.

    Attributes
    ----------
    index
        Position in the session, from 0 (practice trials included).
    block
        0 for practice; main blocks from 1.
    repetition
        Which repetition of its probe this is (practice trials: their draw number).
    break_before
        Whether a break screen comes before this trial.
    """

    index: int
    block: int
    practice: bool
    probe_id: str
    scene_id: str
    repetition: int
    break_before: bool
    second_probe_id: str | None = None  # a depth_pairs trial's second point


def session_seed(experiment_seed: int, participant: str, session: int) -> int:
    """Return the seed of one session: a stable hash of (experiment seed, participant, session)."""
    import hashlib  # imported when a seed is derived: validation needs none

    digest = hashlib.sha256(f"{experiment_seed}\x1f{participant}\x1f{session}".encode()).digest()
    return int.from_bytes(digest[:8], "little")


def build_schedule(
    probes: Sequence[ProbeRef],
    *,
    repetitions: int,
    order: Order,
    practice_trials: int,
    break_every: int,
    seed: int,
) -> tuple[Trial, ...]:
    """Return the trials of a session, practice first.

    Raises
    ------
    ValueError
        For no probes, fewer than one repetition, or negative counts.
    """
    if not probes:
        raise ValueError("a session needs at least one probe")
    if repetitions < 1 or practice_trials < 0 or break_every < 0:
        raise ValueError("repetitions must be >= 1; practice_trials and break_every >= 0")
    rng = np.random.default_rng(seed)
    main: list[tuple[ProbeRef, int]] = [(p, r) for r in range(repetitions) for p in probes]
    groups: list[list[tuple[ProbeRef, int]]]
    if order == "sequential":
        groups = [main]
    elif order == "random":
        groups = [[main[i] for i in rng.permutation(len(main))]]
    elif order == "blocked_by_scene":
        scenes = list(dict.fromkeys(p.scene_id for p in probes))
        by_scene = {s: [m for m in main if m[0].scene_id == s] for s in scenes}
        groups = []
        for k in rng.permutation(len(scenes)):
            members = by_scene[scenes[k]]
            groups.append([members[i] for i in rng.permutation(len(members))])
    else:
        raise ValueError(f"unknown order {order!r}")

    trials: list[Trial] = []
    # practice: every probe once (in random order) before any is drawn again
    draws: list[ProbeRef] = []
    while len(draws) < practice_trials:
        draws.extend(probes[i] for i in rng.permutation(len(probes)))
    for k, p in enumerate(draws[:practice_trials]):
        trials.append(Trial(len(trials), 0, True, p.probe_id, p.scene_id, k, False, p.second))

    block = 0
    count = 0  # main trials so far
    for group in groups:
        for j, (p, rep) in enumerate(group):
            new_block = (j == 0) or (break_every > 0 and count > 0 and count % break_every == 0)
            if new_block:
                block += 1
            # a break before every block after the first (not right after the practice)
            brk = new_block and block > 1
            trials.append(
                Trial(len(trials), block, False, p.probe_id, p.scene_id, rep, brk, p.second)
            )
            count += 1
    return tuple(trials)
