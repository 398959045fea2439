"""Display calibration on the emulator: the models against hand-made curves, the plan, the
validation target on seeded displays, and readings that survive a kill."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest

from quadprobe.calibration.fit import fit_channel, fit_one
from quadprobe.calibration.log import LogError
from quadprobe.calibration.plan import CHANNELS, level_codes, plan
from quadprobe.calibration.run import EmulatedPatches, Settings, calibrate
from quadprobe.meters.emulator import DisplayModel, EmulatedMeter
from quadprobe.meters.minolta import Minolta
from quadprobe.stimuli.colour import load_lut

ROOT = Path(__file__).resolve().parent.parent
QUIET = Settings(settle_s=0.0)


def _quiet(_: str) -> None:
    pass


# -- the models ----------------------------------------------------------------------------


def test_each_gamma_form_recovers_its_own_curve() -> None:
    """Noiseless samples of L = a + (b + kV)^gamma (a 0.3, b 0.02, k 4.1, gamma 2.4) at 17
    levels: gamma_4 returns those parameters (least squares on exact data: to 1e-6) and
    predicts every code to 1e-9 of the maximum."""
    v = np.array(level_codes(17)) / 255
    lum = 0.3 + (0.02 + 4.1 * v) ** 2.4
    params, predict = fit_one("gamma_4", v, lum)
    assert params["gamma"] == pytest.approx(2.4, abs=1e-6)
    assert params["a"] == pytest.approx(0.3, abs=1e-6) and params["b"] == pytest.approx(
        0.02, abs=1e-6
    )
    every = np.arange(256) / 255
    np.testing.assert_allclose(
        predict(every), 0.3 + (0.02 + 4.1 * every) ** 2.4, atol=1e-9 * lum.max()
    )
    g1 = 0.1 + (3.0 * v) ** 2.0
    params1, _ = fit_one("gamma_1", v, g1)
    assert params1["gamma"] == pytest.approx(2.0, abs=1e-6)


def test_cross_validation_prefers_the_true_form_and_the_tables_rise() -> None:
    v = np.array(level_codes(17)) / 255
    lum = 0.3 + (0.02 + 4.1 * v) ** 2.4
    fits = fit_channel(v, lum)
    assert fits[0].model == "gamma_4" and fits[0].cv_rms_relative < 1e-6
    rng = np.random.default_rng(0)
    noisy = lum * (1 + 0.01 * rng.normal(size=lum.size))
    for f in fit_channel(v, noisy):
        table = f.table()
        assert table.shape == (256,) and np.all(np.diff(table) > 0), f.model
    with pytest.raises(ValueError, match="0 and 1"):
        fit_channel(v[1:], lum[1:])


def test_the_plan_measures_every_channel_at_its_levels_in_a_seeded_order() -> None:
    steps = plan(17, white_every=10, seed=1)
    for channel in CHANNELS:
        codes = sorted(s.code for s in steps if s.kind == channel)
        assert codes == level_codes(17) and codes[0] == 0 and codes[-1] == 255
    assert steps[0].kind == steps[-1].kind == "white"
    gaps = np.diff([i for i, s in enumerate(steps) if s.kind == "white"])
    assert gaps.max() <= 11  # white again at least every 10 measurements
    assert plan(17, seed=1) == steps and plan(17, seed=2) != steps


# -- the whole calibration on emulated displays -------------------------------------------


@pytest.mark.parametrize("gamma", [2.0, 2.2, 2.6])
@pytest.mark.parametrize("kind", ["steady", "drifting, dithered 6-bit panel"])
def test_a_calibration_validates_within_half_a_percent(tmp_path, gamma, kind) -> None:
    """The target: RMS at most 0.5 % of the maximum on 33 held-out levels, each seeded display
    model (meter noise 0.2 % + 0.002 cd/m^2; the drifting one 5 % short at switch-on)."""
    drifting = kind != "steady"
    model = DisplayModel(gamma=(gamma,) * 3, noise_rel=0.002, noise_abs_cd_m2=0.002,
                         drift=0.05 if drifting else 0.0, dithering=drifting,
                         dac_bits=6 if drifting else 8, seed=7)  # fmt: skip
    with EmulatedMeter(model) as em:
        meter = Minolta(em.port)
        out = calibrate(meter, EmulatedPatches(model), tmp_path, QUIET, say=_quiet)
        meter.close()
    v = out.validation
    assert v["levels"] == 33
    assert v["rms_percent_of_max"] <= 0.5, v
    record = json.loads((tmp_path / "calibration.json").read_text())
    assert record["meter"]["name"] == "Konica Minolta LS-100"
    for channel in CHANNELS:
        enc = load_lut(tmp_path / f"{channel}.csv")  # what display.calibration reads
        assert enc.eotf == "lut"
        import hashlib

        sha = hashlib.sha256((tmp_path / f"{channel}.csv").read_bytes()).hexdigest()
        assert record["channels"][channel]["sha256"] == sha
    # the validation's codes were held out of the fit
    held = {int(line.split(",")[2]) for line in (tmp_path / "readings.csv").read_text().splitlines()
            if ",validate," in line}  # fmt: skip
    assert len(held) == 33 and not held & set(level_codes(17))
    assert (tmp_path / "validation.png").stat().st_size > 5000


def test_a_calibration_killed_while_measuring_loses_no_reading_and_resumes(tmp_path) -> None:
    """The calibration runs in a child process, killed with SIGKILL once 30 readings are on
    disk; the resume keeps every one of them byte for byte and measures each step once."""
    out = tmp_path / "cal"
    child = textwrap.dedent(f"""
        from pathlib import Path
        from quadprobe.calibration.run import EmulatedPatches, Settings, calibrate
        from quadprobe.meters.emulator import DisplayModel, EmulatedMeter
        from quadprobe.meters.minolta import Minolta

        class Slow(Minolta):
            def measure(self):
                import time
                time.sleep(0.02)
                return super().measure()

        model = DisplayModel(noise_rel=0.002, seed=3)
        with EmulatedMeter(model) as em:
            calibrate(Slow(em.port), EmulatedPatches(model), Path({str(out)!r}),
                      Settings(settle_s=0.0), say=lambda s: None)
    """)
    proc = subprocess.Popen(
        [sys.executable, "-c", child], env={**os.environ, "PYTHONPATH": str(ROOT)}
    )
    readings = out / "readings.csv"
    deadline = time.time() + 60
    while time.time() < deadline:
        if readings.exists() and readings.read_bytes().count(b"\n") >= 4 + 30:
            break
        time.sleep(0.005)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait(timeout=30)
    before = readings.read_bytes()
    kept = before[: before.rfind(b"\n") + 1]  # the complete readings the kill left
    assert kept.count(b"\n") >= 4 + 30
    model = DisplayModel(noise_rel=0.002, seed=4)
    with EmulatedMeter(model) as em:
        meter = Minolta(em.port)
        said: list[str] = []
        calibrate(meter, EmulatedPatches(model), out, QUIET, say=said.append)
        meter.close()
    after = readings.read_bytes()
    assert after.startswith(kept)  # nothing that was recorded changed
    assert any(s.startswith("resuming:") for s in said)
    rows = [line.split(",") for line in after.decode().splitlines()[4:]]
    assert [int(r[0]) for r in rows] == list(range(len(rows)))
    steps = plan(17, white_every=10, seed=0)
    measured = [(r[1], int(r[2])) for r in rows if r[1] not in ("warmup", "validate", "vwhite")]
    assert measured == [(s.kind, s.code) for s in steps]  # each step once, in order


def test_a_readings_file_of_another_plan_is_refused(tmp_path) -> None:
    model = DisplayModel()
    with EmulatedMeter(model) as em:
        meter = Minolta(em.port)
        calibrate(meter, EmulatedPatches(model), tmp_path, Settings(levels=9, settle_s=0.0),
                  say=_quiet)  # fmt: skip
        with pytest.raises(LogError, match="another calibration"):
            calibrate(meter, EmulatedPatches(model), tmp_path, QUIET, say=_quiet)
        meter.close()


def test_calibrate_simulate_on_the_command_line(tmp_path) -> None:
    from tests.cli_run import run

    code, out, err = run("calibrate", "--simulate", "--out", str(tmp_path / "c"),
                         "--simulate-gamma", "2.4")  # fmt: skip
    assert code == 0, err
    assert "validation: 33 held-out levels" in out and "warm-up:" in err
    assert (tmp_path / "c" / "gray.csv").is_file()
    code, _, err = run("calibrate", "--out", str(tmp_path / "d"))
    assert code == 2 and "give --meter KIND" in err
    code, _, err = run("calibrate", "--out", str(tmp_path / "d"), "--meter", "ls100")
    assert code == 2 and "needs --port" in err
    code, _, err = run("calibrate", "--out", str(tmp_path / "d"), "--meter", "ls100", "--port",
                       "/dev/quadprobe-none")  # fmt: skip
    assert code == 2 and "cannot open port /dev/quadprobe-none" in err
    code, _, err = run("calibrate", "--simulate", "--out", str(tmp_path / "c"), "--levels", "9")
    assert code == 2  # fewer than 17 levels is refused by the parser
    for flag, value in (("--simulate-gamma", "9"), ("--simulate-drift", "1.5")):
        code, _, err = run("calibrate", "--simulate", "--out", str(tmp_path / "e"), flag, value)
        assert code == 2 and len(err.strip().splitlines()) == 1, err


def test_an_experiment_names_its_calibration_record_and_sessions_carry_it(tmp_path) -> None:
    """The table and the record of `calibrate --simulate` in an experiment: it validates, a
    session's sidecar holds the record's sha256, date and meter; a record older than
    max_age_days warns; a record of another table, or none at all with max_age_days, is
    refused with its key path."""
    import hashlib
    from datetime import UTC, datetime, timedelta

    from quadprobe.config import ConfigError, build_experiment
    from tests.cli_run import DEMO, run

    cal = tmp_path / "cal"
    assert run("calibrate", "--simulate", "--out", str(cal))[0] == 0
    text = DEMO.read_text()
    assert "calibration: {eotf: sRGB}" in text
    exp_path = tmp_path / "calibrated.yaml"

    def write(calibration: str) -> None:
        exp_path.write_text(text.replace("calibration: {eotf: sRGB}", calibration, 1)
                            .replace("max_luminance_cd_m2: 100", "max_luminance_cd_m2: 90"))  # fmt: skip

    write("calibration: {eotf: lut, lut_csv: cal/gray.csv, record: cal/calibration.json, "
          "max_age_days: 30}")  # fmt: skip
    exp, _ = build_experiment(exp_path, resolve=False)
    ((key, rec),) = exp.display.calibration_records.items()
    assert key == "display.calibration"
    assert rec["sha256"] == hashlib.sha256((cal / "calibration.json").read_bytes()).hexdigest()
    assert not [w for w in exp.warnings if "days old" in w]
    code, _, err = run("simulate", str(exp_path), "--participant", "C1", "--out-dir",
                       str(tmp_path / "d"), "--no-draw")  # fmt: skip
    assert code == 0, err
    (sidecar,) = (tmp_path / "d").glob("*.json")
    assert json.loads(sidecar.read_text())["calibration_records"] == {key: rec}
    record = json.loads((cal / "calibration.json").read_text())
    record["calibrated_utc"] = (datetime.now(UTC) - timedelta(days=45)).isoformat()
    (cal / "calibration.json").write_text(json.dumps(record))
    exp, _ = build_experiment(exp_path, resolve=False)
    assert any("45 days old, more than its max_age_days of 30" in w for w in exp.warnings)
    (cal / "other.csv").write_text((cal / "gray.csv").read_text() + "# edited\n")
    write("calibration: {eotf: lut, lut_csv: cal/other.csv, record: cal/calibration.json}")
    with pytest.raises(ConfigError, match=r"display\.calibration\.record: .* is not the record"):
        build_experiment(exp_path, resolve=False)
    write("calibration: {eotf: lut, lut_csv: cal/gray.csv, max_age_days: 30}")
    with pytest.raises(ConfigError, match="give record too"):
        build_experiment(exp_path, resolve=False)


def test_calibration_files_are_not_written_through_links_and_a_bad_out_is_named(tmp_path) -> None:
    from tests.cli_run import run

    victim = tmp_path / "victim.txt"
    victim.write_text("keep me\n")
    out = tmp_path / "cal"
    out.mkdir()
    (out / "readings.csv").symlink_to(victim)
    code, _, err = run("calibrate", "--simulate", "--out", str(out))
    assert code == 2 and "symbolic link" in err
    assert victim.read_text() == "keep me\n"
    (out / "readings.csv").unlink()
    (out / "gray.csv").symlink_to(victim)  # a table's place: replaced only by a file of its own
    code, _, err = run("calibrate", "--simulate", "--out", str(out))
    assert code == 2 and "link" in err and victim.read_text() == "keep me\n"
    code, _, err = run("calibrate", "--simulate", "--out", str(victim))
    assert code == 2 and len(err.strip().splitlines()) == 1


# -- through an output beyond 8 bits ------------------------------------------------------------


@pytest.mark.parametrize(("mode", "gamma", "drift"),
                         [("mono++", 2.2, 0.0), ("mono++", 2.6, 0.05), ("m16", 2.0, 0.0),
                          ("bits++", 2.2, 0.0), ("videoswitcher", 2.2, 0.05),
                          ("pseudo_gray", 2.2, 0.0)])  # fmt: skip
def test_a_calibration_through_a_deep_output_validates_at_its_depth(tmp_path, mode, gamma,
                                                                    drift) -> None:  # fmt: skip
    """Through the formatter onto the device's DAC (14-bit for CRS, 16-bit for VPixx and the
    VideoSwitcher's mix, 8-bit channels for pseudo-grey): the gray ramp alone, a table at every
    sixteenth of a code, and 33 held-out levels shown at the output's own depth, validated
    within 0.5 % RMS of the maximum."""
    from quadprobe.stimuli.output import TYPICAL_DAC_BITS, OutputFormat

    fmt = OutputFormat(mode, blue_to_red=128)  # type: ignore[arg-type]
    model = DisplayModel(gamma=(gamma,) * 3, noise_rel=0.002, noise_abs_cd_m2=0.002,
                         drift=drift, dac_bits=TYPICAL_DAC_BITS[mode], seed=11)  # fmt: skip
    settings = Settings(levels=17, validation=33, white_every=10, seed=3, settle_s=0.0,
                        warmup_interval_s=30.0, output=fmt)  # fmt: skip
    with EmulatedMeter(model) as em:
        meter = Minolta(em.port)
        out = calibrate(meter, EmulatedPatches(model, fmt), tmp_path, settings, say=_quiet)
        meter.close()
    v = out.validation
    assert v["levels"] == 33 and v["rms_percent_of_max"] <= 0.5, v
    n = 65535 if mode == "bits++" else fmt.levels
    assert v["shown_at_levels"] == n + 1
    assert set(out.fits) == {"gray"} and not (tmp_path / "red.csv").exists()
    rows = [ln for ln in (tmp_path / "gray.csv").read_text().splitlines() if ln[0] != "#"]
    assert len(rows) == 4081 and rows[1].startswith("0.0625,")
    enc = load_lut(tmp_path / "gray.csv")
    assert enc.table_codes is not None and enc.table_codes.size == 4081
    held = [int(line.split(",")[2]) for line in (tmp_path / "readings.csv").read_text().splitlines()
            if ",validate," in line]  # fmt: skip
    assert len(set(held)) == 33 and max(held) <= n
    # shown at the output's depth: levels that no 8-bit code gives (pseudo-grey: 6 in 7 are
    # not whole codes, 16-bit outputs: 256 in 257)
    assert sum(q * 255 % n != 0 for q in held) >= 25
    header = (tmp_path / "readings.csv").read_text().splitlines()[1]
    assert header.endswith(f"output={mode}")  # a resume through another output is refused


def test_the_sixteenth_code_table_tracks_the_model_within_a_sixteen_bit_level() -> None:
    """Why sixteenths, on the curve L = 0.002 + (1 - 0.002) (c/255)^2.2 and the encoder's linear
    interpolation of its table: in the first step above black the inverse is a power law,
    x^(1/2.2) of the step, which a straight line misses by max (x^(1/2.2) - x) = 0.2828 steps
    (at x = (1/2.2)^(2.2/1.2) = 0.236): 72.67 levels of 16 bits at whole codes, 16 times less
    at sixteenths. Above code 1 the error falls with the square of the step: under half a
    16-bit level at sixteenths, over 20 levels at whole codes."""
    black = 0.002
    first = black + (1 - black) * (1 / 255) ** 2.2
    spans = {"first step": np.linspace(black, first, 400001),
             "above": np.linspace(first, 1.0, 400001)}  # fmt: skip
    err: dict[tuple[str, int], float] = {}
    for name, lum in spans.items():
        exact = ((lum - black) / (1 - black)) ** (1 / 2.2)
        for rows in (256, 4081):
            c = np.linspace(0.0, 255.0, rows)
            table = black + (1 - black) * (c / 255) ** 2.2
            err[name, rows] = float(np.abs(np.interp(lum, table, c) / 255 - exact).max() * 65535)
    x = (1 / 2.2) ** (2.2 / 1.2)
    hand = (x ** (1 / 2.2) - x) * 65535 / 255
    assert abs(err["first step", 256] - hand) < 0.01 and abs(hand - 72.67) < 0.01
    assert abs(err["first step", 4081] - hand / 16) < 0.01
    assert err["above", 4081] < 0.5 < 20 < err["above", 256]
