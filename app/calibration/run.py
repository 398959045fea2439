"""A calibration from first reading to written tables: warm-up, the plan's measurements with
white re-measured for drift, the fits, the tables, and a validation through the gray table.

What it writes into its folder:

- ``readings.csv``: every reading, as it arrived (`quadprobe.calibration.log`);
- ``gray.csv``, ``red.csv``, ``green.csv``, ``blue.csv``: 256 rows of code and cd/m^2, the
  form `display.calibration` (``eotf: lut``) and an anaglyph's per-channel calibration read;
  through an output beyond 8 bits (`Settings.output`), ``gray.csv`` alone (the formatter
  draws grey), at every sixteenth of a code (4081 rows), and the validation shows its levels
  at the output's depth;
- ``calibration.json``: the record (when, the meter and its serial number, the plan, each
  channel's models with their cross-validated errors and the one chosen, the drift, the
  validation's figures, the tables' sha256), which an experiment's calibration refers to;
- ``validation.png``: measured against predicted luminance, and the errors.

Every file is written beside its place and renamed in, never through a link (`nofollow`).

Drift: each reading is divided by white's luminance at its time (straight lines between the
white readings around it) over the last white reading's, so every level is as the warmed-up
display shows it. A reading below the meter's range is recorded as such; at code 0 it stands
for 0 cd/m^2 in the fit (a note says so), elsewhere it is left out.
"""

from __future__ import annotations

import hashlib
import io
import json
import math
from collections.abc import Callable
from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path
from typing import Any, Protocol

import numpy as np

from quadprobe.calibration.fit import Fit, fit_channel
from quadprobe.calibration.log import Logged, ReadingLog
from quadprobe.calibration.plan import CHANNELS, Step, level_codes, plan, validation_targets
from quadprobe.meters.base import Meter, MeterError
from quadprobe.nofollow import replace_file
from quadprobe.stimuli.output import OutputFormat, device_levels, quantize

#: A validation level below this share of the maximum counts as the low end (delta-L/L).
LOW_END = 0.1


class PatchDisplay(Protocol):
    """Where the patches are shown: the lab window, or an emulated display."""

    def show(self, rgb: tuple[int, int, int]) -> None:
        """Show the central patch at these 8-bit codes (and wait until it is on the screen)."""

    def show_drive(self, drive: float) -> None:
        """Show a grey patch at a drive value (0..1) at the output's depth (outputs beyond 8
        bits only)."""

    def wait(self, seconds: float) -> None:
        """Let time pass (the display warms up, the patch settles)."""

    def clock(self) -> float:
        """Seconds on the calibration's clock."""


@dataclass
class Settings:
    """How a calibration measures (its plan is part of its identity: `plan_id`)."""

    levels: int = 17
    validation: int = 33
    white_every: int = 10
    seed: int = 0
    settle_s: float = 0.5
    #: the warm-up gate: white every `warmup_interval_s` until two readings agree to
    #: `warmup_tolerance`, for at most `warmup_max_s`
    warmup_interval_s: float = 30.0
    warmup_tolerance: float = 0.002
    warmup_max_s: float = 3600.0
    #: the display's output: beyond 8 bits, patches go through its formatter
    output: OutputFormat = field(default_factory=OutputFormat)

    def plan_id(self) -> str:
        through = f" output={self.output.mode}" if self.output.formatted else ""
        return (f"levels={self.levels} validation={self.validation} "
                f"white_every={self.white_every} seed={self.seed}{through}")  # fmt: skip

    @property
    def channels(self) -> tuple[str, ...]:
        """What is measured: every channel, or (through a formatter, which draws grey) gray."""
        return ("gray",) if self.output.formatted else CHANNELS

    @property
    def table_rows(self) -> int:
        """Rows of a written table: every code, or every sixteenth of one beyond 8 bits."""
        return 16 * 255 + 1 if self.output.formatted else 256


@dataclass
class Outcome:
    """What a calibration found."""

    folder: Path
    fits: dict[str, list[Fit]]
    validation: dict[str, float]
    notes: list[str] = field(default_factory=list)
    record: dict[str, Any] = field(default_factory=dict)


def _measure(meter: Meter, display: PatchDisplay, log: ReadingLog, kind: str, code: int,
             rgb: tuple[int, int, int], settle_s: float,
             drive: float | None = None) -> Logged:  # fmt: skip
    """Show a patch (its codes, or a grey drive value at the output's depth) and read it."""
    from quadprobe.meters.minolta import MeterRangeError

    if drive is None:
        display.show(rgb)
    else:
        display.show_drive(drive)
    display.wait(settle_s)
    try:
        r = meter.measure()
        return log.append(kind, code, r.luminance_cd_m2, r.xyz, display.clock())
    except MeterRangeError:
        return log.append(kind, code, math.nan, None, display.clock())


def _warm_up(meter: Meter, display: PatchDisplay, log: ReadingLog, s: Settings,
             say: Callable[[str], None]) -> float:  # fmt: skip
    """Measure white until two successive readings agree; return the time it took."""
    start = display.clock()
    last: float | None = None
    while True:
        row = _measure(meter, display, log, "warmup", 255, (255, 255, 255), s.settle_s)
        lum = row.luminance_cd_m2
        waited = display.clock() - start
        if last is not None and abs(lum - last) <= s.warmup_tolerance * last:
            say(f"warm-up: white steady at {lum:.4g} cd/m^2 after {waited:.0f} s")
            return waited
        if waited >= s.warmup_max_s:
            say(f"warm-up: white still changing after {waited:.0f} s (the limit): measuring")
            return waited
        last = lum
        display.wait(s.warmup_interval_s)


def _drift_corrected(rows: list[Logged]) -> tuple[list[float], float]:
    """Return every row's luminance as the last white reading's display shows it, and white's
    range over the run (max/min - 1)."""
    whites = [(i, r.luminance_cd_m2) for i, r in enumerate(rows) if r.kind == "white"]
    at = np.array([i for i, _ in whites], dtype=np.float64)
    lum = np.array([v for _, v in whites])
    ref = lum[-1]
    factor = np.interp(np.arange(len(rows)), at, lum / ref)
    return ([r.luminance_cd_m2 / f for r, f in zip(rows, factor, strict=True)],
            float(lum.max() / lum.min() - 1.0))  # fmt: skip


def _table_file(path: Path, lum: np.ndarray, fit: Fit, meter: str) -> None:
    lines = [f"# quadprobe calibration: {path.stem}, model {fit.model} (cross-validated relative "
             f"RMS {fit.cv_rms_relative:.4g}), measured with {meter}", "# code,cd_m2"]  # fmt: skip
    codes = np.linspace(0.0, 255.0, lum.size)  # whole codes, or sixteenths (exact in binary)
    lines += [f"{c:g},{v:.10g}" for c, v in zip(codes, lum, strict=True)]
    replace_file(path, ("\n".join(lines) + "\n").encode("ascii"))


def calibrate(meter: Meter, display: PatchDisplay, folder: Path, settings: Settings | None = None,
              *, say: Callable[[str], None] = print) -> Outcome:  # fmt: skip
    """Run (or resume) a calibration into `folder` (module docstring)."""
    s = settings or Settings()
    folder.mkdir(parents=True, exist_ok=True)
    meter_id = f"{meter.name}, serial {meter.serial_number or '-'}"
    log = ReadingLog(folder / "readings.csv", plan_id=s.plan_id(), meter=meter_id)
    notes: list[str] = []
    if log.removed_tail:
        notes.append(f"a reading cut short ({len(log.removed_tail)} bytes) was removed")
    steps = plan(s.levels, white_every=s.white_every, seed=s.seed, channels=s.channels)
    done = [r for r in log.rows if r.kind not in ("warmup", "validate")]
    if log.rows:
        say(f"resuming: {len(done)} of {len(steps)} readings on disk")
    warm = _warm_up(meter, display, log, s, say) if len(done) < len(steps) else 0.0
    for k, step in enumerate(steps[len(done) :], start=len(done)):
        _measure(meter, display, log, step.kind, step.code, step.rgb(), s.settle_s)
        if (k + 1) % max(1, len(steps) // 10) == 0 or k + 1 == len(steps):
            say(f"reading {k + 1}/{len(steps)} ({100 * (k + 1) // len(steps)} %)")
    measured = [r for r in log.rows if r.kind not in ("warmup", "validate")]
    corrected, drift = _drift_corrected(measured)
    white_ref = next(r.luminance_cd_m2 for r in reversed(measured) if r.kind == "white")
    fits: dict[str, list[Fit]] = {}
    tables: dict[str, np.ndarray] = {}
    for channel in s.channels:
        points: dict[int, float] = {}
        for r, lum in zip(measured, corrected, strict=True):
            if r.kind == channel:
                if math.isnan(lum) and r.code == 0:
                    notes.append(f"{channel}: black is below the meter's range: taken as 0")
                    lum = 0.0
                if not math.isnan(lum):
                    points[r.code] = lum
        codes = sorted(points)
        fits[channel] = fit_channel([c / 255 for c in codes], [points[c] for c in codes])
        tables[channel] = fits[channel][0].table(s.table_rows)
        _table_file(folder / f"{channel}.csv", tables[channel], fits[channel][0], meter_id)
    validation = _validate(meter, display, log, s, folder, tables["gray"], white_ref, say)
    record = _record(folder, meter, s, fits, drift, warm, validation, notes)
    replace_file(folder / "calibration.json", (json.dumps(record, indent=2) + "\n").encode())
    return Outcome(folder, fits, validation, notes, record)


def _validate(
    meter: Meter, display: PatchDisplay, log: ReadingLog, s: Settings, folder: Path,
    table: np.ndarray, white_ref: float, say: Callable[[str], None],
) -> dict[str, float]:  # fmt: skip
    """Show gray targets through the written table (the engine's own encoder) at codes the fit
    did not measure; compare each reading with the table's luminance at its code."""
    from quadprobe.stimuli.colour import load_lut

    encoding = load_lut(folder / "gray.csv")
    peak = float(table[-1])
    fitted = set(level_codes(s.levels))
    deep = s.output.formatted
    # the levels shown: 8-bit codes, or the output's own (a bits++ CLUT's 16-bit entries)
    n = (65535 if s.output.mode == "bits++" else s.output.levels) if deep else 255
    levels: list[int] = []
    for target in validation_targets(s.validation, float(table[0]) / peak * 1.01):
        if deep:  # the kernel's own final step, then the output's rounding
            q = int(quantize(encoding.shader_drive(np.array([target])), n)[0])
        else:
            q = int(encoding.to_8bit(np.array([target]))[0])
        # held out: a level the fit did not see (nor another target)
        while (q * 255 % n == 0 and q * 255 // n in fitted) or q in levels:
            q = q + 1 if q < n else q - 1
        levels.append(q)
    levels.sort()
    plan_v = [Step("white", 255), *(Step("validate", q) for q in levels), Step("white", 255)]
    held = [r for r in log.rows if r.kind in ("validate", "vwhite")]  # a resume's, on disk
    for step in plan_v[len(held) :]:
        at = step.code / n if deep and step.kind == "validate" else None
        _measure(meter, display, log, "validate" if step.kind == "validate" else "vwhite",
                 step.code, step.rgb() if at is None else (0, 0, 0), s.settle_s,
                 drive=at)  # fmt: skip
    rows = [r for r in log.rows if r.kind in ("validate", "vwhite")]
    lum = np.array([r.luminance_cd_m2 for r in rows])
    white = lum[[0, -1]]  # the drift across the validation, as the plan's last white saw it
    factor = np.interp(np.arange(len(rows)), [0, len(rows) - 1], white / white_ref)
    measured = (lum / factor)[1:-1]
    codes = [q * 255 / n for q in levels]  # on the 8-bit scale, fractions beyond 8 bits
    predicted = np.interp(codes, np.linspace(0.0, 255.0, table.size), table)
    err = (measured - predicted) / peak * 100.0
    low = predicted < LOW_END * peak
    rel = np.abs(measured - predicted)[low] / predicted[low]
    out = {
        "levels": float(len(codes)),
        "rms_percent_of_max": float(np.sqrt(np.nanmean(err**2))),
        "max_percent_of_max": float(np.nanmax(np.abs(err))),
        "low_end_levels": float(low.sum()),
        "low_end_max_delta_l_over_l": float(rel.max()) if rel.size else math.nan,
        "low_end_rms_delta_l_over_l": float(np.sqrt(np.mean(rel**2))) if rel.size else math.nan,
    }
    if deep:  # the levels the output has (the log's validation rows give each as one of them)
        out["shown_at_levels"] = float(n + 1)
    say(f"validation on {len(codes)} held-out levels: RMS {out['rms_percent_of_max']:.3f} % of "
        f"the maximum, max {out['max_percent_of_max']:.3f} %; at the low end (below "
        f"{LOW_END:.0%}) delta-L/L at most {out['low_end_max_delta_l_over_l']:.4f}")  # fmt: skip
    _plot(folder / "validation.png", codes, predicted, measured, peak)
    return out


def _plot(path: Path, codes: list[float], predicted: np.ndarray, measured: np.ndarray,
          peak: float) -> None:  # fmt: skip
    from quadprobe.reports import pyplot

    plt = pyplot()
    fig, (a, b) = plt.subplots(1, 2, figsize=(10, 4.2))
    a.loglog(predicted, measured, "o", ms=4)
    a.loglog([predicted.min(), peak], [predicted.min(), peak], color="grey", lw=0.8)
    a.set_xlabel("predicted by the gray table (cd/m$^2$)")
    a.set_ylabel("measured (cd/m$^2$)")
    a.set_title("validation: held-out gray levels", fontsize=10)
    b.plot(codes, (measured - predicted) / peak * 100.0, "o-", ms=3)
    b.axhline(0.0, color="grey", lw=0.8)
    b.set_xlabel("code")
    b.set_ylabel("measured - predicted (% of the maximum)")
    fig.tight_layout()
    png = io.BytesIO()
    fig.savefig(png, format="png", dpi=110)
    plt.close(fig)
    replace_file(path, png.getvalue())


def _record(
    folder: Path, meter: Meter, s: Settings, fits: dict[str, list[Fit]], drift: float,
    warm: float, validation: dict[str, float], notes: list[str],
) -> dict[str, Any]:  # fmt: skip
    from quadprobe import __version__

    return {
        "calibrated_utc": datetime.now(UTC).isoformat(timespec="seconds"),
        "quadprobe": __version__,
        "meter": {"name": meter.name, "serial_number": meter.serial_number},
        "plan": s.plan_id(),
        "warm_up_s": warm,
        "white_drift_fraction": drift,
        "channels": {
            ch: {
                "chosen": f[0].model,
                "params": f[0].params,
                "rms_cd_m2": f[0].rms_cd_m2,
                "cv_rms_relative": {x.model: x.cv_rms_relative for x in f},
                "table": f"{ch}.csv",
                "sha256": hashlib.sha256((folder / f"{ch}.csv").read_bytes()).hexdigest(),
            }
            for ch, f in fits.items()
        },
        "validation": validation,
        "notes": notes,
    }


class EmulatedPatches:
    """The emulated display (`quadprobe.meters.emulator.DisplayModel`) as a patch display:
    codes shown at 8 bits, or through an output's formatter (the bytes read as the device
    reads them, then the model's DAC), time on its own clock."""

    def __init__(self, model: Any, output: OutputFormat | None = None) -> None:
        self.model = model
        self.output = output if output is not None else OutputFormat()

    def show(self, rgb: tuple[int, int, int]) -> None:
        if self.output.formatted:
            if len(set(rgb)) != 1:
                raise ValueError("an output beyond 8 bits draws grey patches only")
            self.show_drive(rgb[0] / 255.0)
            return
        self.model.show(tuple(c / 255.0 for c in rgb))

    def show_drive(self, drive: float) -> None:
        fmt = self.output
        patch = np.full((2, 2), drive, dtype=np.float32)
        clut = None
        if fmt.mode == "bits++":  # the patch's index 1 holds its level, at 16 bits
            clut = np.arange(256) * 257
            clut[1] = int(quantize(np.array([drive]), 65535)[0])
            patch[:] = 1.0 / 255.0
        levels = device_levels(fmt.encode(patch, clut=clut), fmt, clut=clut)
        self.model.show(tuple(float(v) for v in levels[-1, 0]))

    def wait(self, seconds: float) -> None:
        self.model.wait(seconds)

    def clock(self) -> float:
        return float(self.model.now())


__all__ = ["EmulatedPatches", "MeterError", "Outcome", "PatchDisplay", "Settings", "calibrate"]
