"""Sessions exported as a BIDS dataset, checked by the official BIDS validator."""

from __future__ import annotations

import csv
import json
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from tests.cli_run import DEMO, run

ROOT = Path(__file__).resolve().parent.parent
VALIDATOR = Path(sys.executable).with_name("bids-validator-deno")


@pytest.fixture(scope="module")
def sessions(tmp_path_factory) -> list[Path]:
    """Two simulated demo sessions and a stereo one: the layouts a lab exports."""
    data = tmp_path_factory.mktemp("sessions")
    out = []
    for participant, exp in (
        ("P01", DEMO),
        ("P02", DEMO),
        ("S01", ROOT / "experiments" / "stereo.yaml"),
    ):
        code, _, err = run("simulate", str(exp), "--participant", participant, "--out-dir",
                           str(data), "--no-draw", "--noise-deg", "4")  # fmt: skip
        assert code == 0, err
        out += sorted(data.glob(f"sub-{participant}_*.csv"))
    return out


def validate(root: Path) -> list[dict]:
    """Return the validator's issues (all severities) for a dataset."""
    assert VALIDATOR.exists(), "bids-validator-deno is a test dependency (pyproject.toml)"
    done = subprocess.run([str(VALIDATOR), str(root), "--format", "json"], capture_output=True,
                          text=True, timeout=300, check=False)  # fmt: skip
    report = json.loads(done.stdout)
    issues: list[dict] = report["issues"]["issues"]
    return issues


def test_exported_sessions_pass_the_bids_validator(sessions, tmp_path) -> None:
    code, _, err = run("export-bids", *map(str, sessions), "--out", str(tmp_path / "bids"))
    assert code == 0, err
    root = tmp_path / "bids"
    errors = [i for i in validate(root) if i["severity"] == "error"]
    assert errors == [], errors
    assert (root / "participants.tsv").read_text().split() == [
        "participant_id", "sub-P01", "sub-P02", "sub-S01"]  # fmt: skip
    beh = root / "sub-P01" / "ses-1" / "beh"
    tsv, meta = beh / "sub-P01_ses-1_task-demo_beh.tsv", beh / "sub-P01_ses-1_task-demo_beh.json"
    with tsv.open() as f:
        rows = list(csv.reader(f, delimiter="\t"))
    described = json.loads(meta.read_text())
    # every column described, with units where it has them; the original rows, n/a for empty
    for column in rows[0]:
        assert described[column]["Description"], column
    assert described["true_slant_deg"]["Units"] == "degree"
    assert described["probe_x_px"]["Units"] == "pixel"
    assert described["practice"]["Levels"] == {"true": "yes", "false": "no"}
    assert "view convention" in described["true_slant_deg"]["Description"]
    with sessions[0].open() as f:
        original = list(csv.reader(f))
    assert len(rows) == len(original)
    for a, b in zip(rows[1:], original[1:], strict=True):
        assert a == [c if c else "n/a" for c in b]
    # the stimulus and the provenance: the experiment file and every start of the session
    stim = described["StimulusDescription"]
    assert stim["ExperimentFile"] == DEMO.read_text()
    assert stim["Provenance"]["config_sha256"] == original[1][3]
    first = stim["Provenance"]["starts"][0]
    assert first["command"] and first["versions"]["numpy"]  # the machine and its versions
    assert described["TaskName"] == "demo" and described["TaskDescription"]
    # the stereo session's columns too
    stereo = json.loads(next((root / "sub-S01").rglob("*_beh.json")).read_text())
    assert stereo["disparity_x_arcmin"]["Units"] == "arcminute"
    assert (root / "sourcedata" / "sub-P01" / "ses-1" / sessions[0].name).read_bytes() == (
        sessions[0].read_bytes()
    )
    # the check can fail: a file BIDS does not name is an error
    (beh / "trials.tsv").write_text("a\tb\n1\t2\n")
    assert any(i["severity"] == "error" for i in validate(root))


def test_a_torn_last_row_is_left_out_and_said(sessions, tmp_path) -> None:
    src = tmp_path / "torn"
    src.mkdir()
    csv_path = src / sessions[0].name
    shutil.copy(sessions[0], csv_path)
    shutil.copy(sessions[0].with_suffix(".json"), csv_path.with_suffix(".json"))
    data = csv_path.read_bytes()
    csv_path.write_bytes(data[:-40])  # a crash in the middle of the last row
    code, _, err = run("export-bids", str(csv_path), "--out", str(tmp_path / "bids"))
    assert code == 0, err
    assert "torn last row" in err
    tsv = next((tmp_path / "bids").rglob("*_beh.tsv"))
    assert len(tsv.read_text().splitlines()) == len(data.splitlines()) - 1


def test_bad_inputs_are_refused_with_a_message(sessions, tmp_path) -> None:
    code, _, err = run("export-bids", str(tmp_path / "nope.csv"), "--out", str(tmp_path / "b"))
    assert code == 2 and "no such file" in err
    other = tmp_path / "other.csv"
    other.write_text("a,b\n1,2\n")
    code, _, err = run("export-bids", str(other), "--out", str(tmp_path / "b"))
    assert code == 2 and "not a quadprobe session file" in err
    code, _, err = run("export-bids", str(sessions[0]), str(sessions[0]), "--out",
                       str(tmp_path / "b"))  # fmt: skip
    assert code == 2 and "are the same BIDS session" in err
    busy = tmp_path / "busy"
    busy.mkdir()
    (busy / "notes.txt").write_text("mine")
    code, _, err = run("export-bids", str(sessions[0]), "--out", str(busy))
    assert code == 2 and "is not a BIDS dataset" in err
    assert (busy / "notes.txt").read_text() == "mine"


def test_task_sessions_pass_the_bids_validator(tmp_path) -> None:
    """The task layouts (depth_pairs, shape_index, slant_2afc): every column described,
    categories levelled."""
    data = tmp_path / "data"
    for participant, exp in (("T01", "depth_pairs.yaml"), ("T02", "shapes.yaml"),
                             ("T03", "slant.yaml")):  # fmt: skip
        code, _, err = run("simulate", str(ROOT / "experiments" / exp), "--participant",
                           participant, "--out-dir", str(data), "--no-draw")  # fmt: skip
        assert code == 0, err
    code, _, err = run("export-bids", *map(str, sorted(data.glob("*.csv"))), "--out",
                       str(tmp_path / "bids"))  # fmt: skip
    assert code == 0, err
    errors = [i for i in validate(tmp_path / "bids") if i["severity"] == "error"]
    assert errors == [], errors
    pairs = json.loads(next((tmp_path / "bids" / "sub-T01").rglob("*_beh.json")).read_text())
    assert set(pairs["response_closer"]["Levels"]) == {"a", "b"}
    assert set(pairs["true_closer"]["Levels"]) == {"a", "b"}
    assert pairs["correct"]["Levels"] == {"true": "yes", "false": "no"}
    shapes = json.loads(next((tmp_path / "bids" / "sub-T02").rglob("*_beh.json")).read_text())
    assert list(shapes["response_category"]["Levels"]) == ["cup", "rut", "saddle", "ridge", "cap"]
    assert shapes["k1_per_px"]["Units"] == "1/pixel"
    assert shapes["probe_x_px"]["Units"] == "pixel"
    slant = json.loads(next((tmp_path / "bids" / "sub-T03").rglob("*_beh.json")).read_text())
    assert slant["difference_deg"]["Units"] == "degree"
    assert slant["catch"]["Levels"] == {"true": "yes", "false": "no"}
