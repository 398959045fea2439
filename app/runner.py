"""Setting up and running one participant's session: the plan, the recorder, the sidecar.

Shared by `quadprobe run` (the lab display) and `quadprobe simulate` (headless, simulated
observer); only the window differs.
"""

from __future__ import annotations

import hashlib
import platform
from dataclasses import dataclass
from datetime import UTC, datetime
from importlib import metadata
from pathlib import Path
from typing import Any

from app import __version__
from app.config import Experiment, ResolvedProbe, build_experiment
from app.recording import RecordingError, TrialWriter, session_csv_path, write_sidecar
from app.schedule import ProbeRef, Trial, build_schedule, session_seed
from app.session import Session, SessionResult, SessionWindow


class SessionSetupError(RuntimeError):
    """The session cannot start; the message says why (nothing was written)."""


@dataclass(frozen=True)
class SessionPlan:
    """Everything a session needs before its window opens."""

    source: Path
    exp: Experiment
    probes: list[ResolvedProbe]
    trials: tuple[Trial, ...]
    participant: str
    session: int
    config_sha256: str
    seed: int
    csv_path: Path

    @property
    def sidecar_path(self) -> Path:
        return self.csv_path.with_suffix(".json")


def versions() -> dict[str, str]:
    """Return the versions of Python, quadprobe and the libraries that shape the stimuli."""
    out = {"python": platform.python_version(), "quadprobe": __version__}
    for name in ("numpy", "moderngl", "pyglet", "pydantic", "colour-science"):
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            out[name] = "not installed"
    return out


def plan_session(
    source: Path, *, participant: str, session: int, out_dir: str | None
) -> SessionPlan:
    """Return a session's plan: the experiment, resolved probes, schedule and CSV path."""
    exp, resolved = build_experiment(source)
    if not resolved:
        raise SessionSetupError(
            f"{source}: the experiment has no probes, so a session has no trials"
        )
    if session < 1:
        raise SessionSetupError("--session must be 1 or more")
    seed = session_seed(exp.seed, participant, session)
    d = exp.model.design
    trials = build_schedule(
        [ProbeRef(r.spec.id, r.spec.scene) for r in resolved], repetitions=d.repetitions,
        order=d.order, practice_trials=d.practice_trials, break_every=d.break_every, seed=seed,
    )  # fmt: skip
    directory = Path(out_dir) if out_dir else Path(exp.model.output.dir)
    try:
        path = session_csv_path(directory, exp.name, participant, session)
    except RecordingError as exc:
        raise SessionSetupError(str(exc)) from None
    sha = hashlib.sha256(source.read_bytes()).hexdigest()
    return SessionPlan(source, exp, resolved, trials, participant, session, sha, seed, path)


def run_planned(
    plan: SessionPlan, window: SessionWindow, writer: TrialWriter, extra: dict[str, Any]
) -> tuple[SessionResult, dict[str, Any]]:
    """Run a planned session on a window, keeping the sidecar up to date; return its result."""
    info: dict[str, Any] = {
        "experiment": plan.exp.name, "config_file": str(plan.source),
        "config_sha256": plan.config_sha256, "config": plan.source.read_text(encoding="utf-8"),
        "participant": plan.participant, "session": plan.session, "session_seed": plan.seed,
        "versions": versions(), "display": plan.exp.model.display.model_dump(mode="json"),
        "refresh_hz_configured": plan.exp.model.display.refresh_hz,
        "refresh_hz_measured": window.refresh_hz, "trials_scheduled": len(plan.trials),
        "trials_on_disk_at_start": len(writer.completed),
        "started_utc": datetime.now(UTC).isoformat(), "status": "running", **extra,
    }  # fmt: skip
    write_sidecar(plan.sidecar_path, info)
    session = Session(
        plan.exp, plan.probes, plan.trials, window, writer, participant=plan.participant,
        session=plan.session, config_sha256=plan.config_sha256, seed=plan.seed,
    )  # fmt: skip
    result = session.run()
    info.update(
        status=result.status, trials_on_disk=len(writer.completed), frames=result.frames,
        frames_dropped=result.frames_dropped, finished_utc=datetime.now(UTC).isoformat(),
    )  # fmt: skip
    write_sidecar(plan.sidecar_path, info)
    return result, info
