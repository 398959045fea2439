"""export-bids into an existing dataset: what a lab added stays, labels never name two people,
a session file is replaced only by the same session grown, and the lab's metadata go in."""

from __future__ import annotations

import errno
import json
import os
import shutil
from pathlib import Path

import pytest

from quadprobe.nofollow import replace_file
from tests.cli_run import DEMO, edited_demo, run
from tests.test_bids import validate

CSV = "sub-{}_ses-1_task-demo.csv"


@pytest.fixture(scope="module")
def data(tmp_path_factory) -> Path:
    """Demo sessions of P01, P02 and P-02 (labelled P02 in BIDS), and P01's session of the
    demo with another seed (another experiment sha256, the same BIDS names)."""
    folder = tmp_path_factory.mktemp("sessions")
    for participant in ("P01", "P02", "P-02"):
        code, _, err = run("simulate", str(DEMO), "--participant", participant, "--out-dir",
                           str(folder), "--no-draw", "--noise-deg", "4")  # fmt: skip
        assert code == 0, err
    other = edited_demo(tmp_path_factory.mktemp("other"), "seed: ", "seed: 1")
    code, _, err = run("simulate", str(other), "--participant", "P01", "--out-dir",
                       str(folder / "other"), "--no-draw")  # fmt: skip
    assert code == 0, err
    return folder


def snapshot(root: Path) -> dict[str, bytes]:
    """Every file of a dataset and its bytes."""
    return {str(p.relative_to(root)): p.read_bytes() for p in sorted(root.rglob("*"))
            if p.is_file()}  # fmt: skip


def lab_edits(root: Path) -> None:
    """What a lab adds to a dataset by hand: authors and funding, its README, age and sex."""
    description = json.loads((root / "dataset_description.json").read_text())
    description["Name"] = "Perceived slant of quadrics"
    description["Authors"] = ["A. Researcher", "B. Researcher"]
    description["Funding"] = ["Grant 123"]
    (root / "dataset_description.json").write_text(json.dumps(description, indent=2))
    (root / "README").write_text("Our lab's description of the study.\n")
    (root / "participants.tsv").write_text(
        "participant_id\tage\tsex\nsub-P01\t31\tF\nsub-X9\t25\tM\n")  # fmt: skip
    pjson = json.loads((root / "participants.json").read_text())
    pjson["age"] = {"Description": "age at the first session", "Units": "year"}
    (root / "participants.json").write_text(json.dumps(pjson, indent=2))


def test_an_export_into_a_dataset_keeps_what_the_lab_added(data, tmp_path) -> None:
    root = tmp_path / "bids"
    code, _, err = run("export-bids", str(data / CSV.format("P01")), "--out", str(root))
    assert code == 0, err
    lab_edits(root)
    before = snapshot(root)
    code, _, err = run("export-bids", str(data / CSV.format("P02")), "--out", str(root))
    assert code == 0, err
    assert "added to the existing dataset" in err and "new participant(s): sub-P02" in err
    description = json.loads((root / "dataset_description.json").read_text())
    assert description["Name"] == "Perceived slant of quadrics"
    assert description["Authors"] == ["A. Researcher", "B. Researcher"]
    assert description["Funding"] == ["Grant 123"]
    assert [g["Name"] for g in description["GeneratedBy"]] == ["quadprobe"]
    assert (root / "README").read_bytes() == before["README"]
    assert (root / "participants.tsv").read_text() == (
        "participant_id\tage\tsex\nsub-P01\t31\tF\nsub-X9\t25\tM\nsub-P02\tn/a\tn/a\n")  # fmt: skip
    assert json.loads((root / "participants.json").read_text())["age"]["Units"] == "year"
    for name, content in before.items():  # P01's files are untouched
        if name.startswith(("sub-P01", "sourcedata/sub-P01")):
            assert (root / name).read_bytes() == content, name
    assert (root / "sub-P02" / "ses-1" / "beh" / "sub-P02_ses-1_task-demo_beh.tsv").is_file()
    errors = [i for i in validate(root) if i["severity"] == "error"]
    assert errors == [], errors


def test_a_label_that_names_another_participant_is_refused(data, tmp_path) -> None:
    root = tmp_path / "bids"
    code, _, err = run("export-bids", str(data / CSV.format("P-02")), "--out", str(root))
    assert code == 0, err
    before = snapshot(root)
    code, _, err = run("export-bids", str(data / CSV.format("P02")), "--out", str(root))
    assert code == 2, err
    assert "sub-P02 is participant 'P-02'" in err and "nothing was written" in err
    assert snapshot(root) == before
    # the same two in one call
    code, _, err = run("export-bids", str(data / CSV.format("P02")),
                       str(data / CSV.format("P-02")), "--out", str(tmp_path / "new"))  # fmt: skip
    assert code == 2 and "would both be sub-P02" in err, err


def test_a_session_file_is_replaced_only_by_the_same_session_grown(data, tmp_path) -> None:
    short = tmp_path / "short"
    short.mkdir()
    full = data / CSV.format("P01")
    lines = full.read_bytes().splitlines(keepends=True)
    (short / full.name).write_bytes(b"".join(lines[:6]))  # the header and 5 trials
    shutil.copy(full.with_suffix(".json"), short / full.with_suffix(".json").name)
    root = tmp_path / "bids"
    tsv = root / "sub-P01" / "ses-1" / "beh" / "sub-P01_ses-1_task-demo_beh.tsv"
    code, _, err = run("export-bids", str(short / full.name), "--out", str(root))
    assert code == 0, err
    assert len(tsv.read_text().splitlines()) == 6
    beh_json = tsv.with_suffix(".json")
    meta = json.loads(beh_json.read_text())
    meta["LabNote"] = "observer wore glasses"  # a key the lab added
    beh_json.write_text(json.dumps(meta))
    code, _, err = run("export-bids", str(full), "--out", str(root))  # the session, grown
    assert code == 0, err
    assert f"{tsv.name}: already in the dataset, {len(lines) - 6} trial(s) added" in err
    assert len(tsv.read_text().splitlines()) == len(lines)
    assert json.loads(beh_json.read_text())["LabNote"] == "observer wore glasses"
    assert (root / "sourcedata" / "sub-P01" / "ses-1" / full.name).read_bytes() == (
        full.read_bytes())  # fmt: skip
    before = snapshot(root)
    # an older copy of the session would lose trials; another experiment is another session
    for older, why in ((short / full.name, "holds rows this session's file does not"),
                       (data / "other" / full.name, "holds another session")):  # fmt: skip
        code, _, err = run("export-bids", str(older), "--out", str(root))
        assert code == 2 and why in err and "nothing was written" in err, err
        assert snapshot(root) == before


def test_the_lab_metadata_go_in_from_a_file_and_options(data, tmp_path) -> None:
    meta = tmp_path / "lab.yaml"
    meta.write_text("Authors: [A. Researcher, B. Researcher]\nLicense: CC-BY-4.0\n"
                    "InstitutionName: Some University\nInstitutionAddress: 1 Main Street\n"
                    "InstitutionalDepartmentName: Psychology\nFunding: Grant 123\n")  # fmt: skip
    root = tmp_path / "bids"
    code, _, err = run("export-bids", str(data / CSV.format("P01")), "--out", str(root),
                       "--dataset-meta", str(meta), "--license", "CC0")  # fmt: skip
    assert code == 0, err
    description = json.loads((root / "dataset_description.json").read_text())
    assert description["Authors"] == ["A. Researcher", "B. Researcher"]
    assert description["License"] == "CC0"  # the option over the file
    assert description["Funding"] == ["Grant 123"]  # one text is a list of one
    beh = json.loads(next(root.rglob("*_beh.json")).read_text())
    assert beh["InstitutionName"] == "Some University"
    assert beh["InstitutionalDepartmentName"] == "Psychology"
    warned = {i.get("subCode") or i["code"] for i in validate(root) if i["severity"] == "warning"}
    assert not warned & {"Authors", "License", "TOO_FEW_AUTHORS", "InstitutionName",
                         "InstitutionAddress", "InstitutionalDepartmentName"}, warned  # fmt: skip
    # a replaced value is said
    code, _, err = run("export-bids", str(data / CSV.format("P02")), "--out", str(root),
                       "--author", "C. Researcher")  # fmt: skip
    assert code == 0, err
    assert "Authors ['A. Researcher', 'B. Researcher'] replaced by ['C. Researcher']" in err


@pytest.mark.parametrize(("text", "said"), [
    ("Authors: []\n", "Authors must be a non-empty list of non-empty texts"),
    ("Author: [A]\n", "'Author' is not one of the keys it may set"),
    ("License: 4\n", "License must be a non-empty text"),
    ("- A\n", "must be a mapping of BIDS keys"),
    ("", "the file is empty"),
    ("Authors: [A\n", "not valid YAML"),
])  # fmt: skip
def test_a_bad_metadata_file_is_refused_with_a_message(data, tmp_path, text, said) -> None:
    meta = tmp_path / "lab.yaml"
    meta.write_text(text)
    code, _, err = run("export-bids", str(data / CSV.format("P01")), "--out",
                       str(tmp_path / "bids"), "--dataset-meta", str(meta))  # fmt: skip
    assert code == 2 and said in err, err
    assert not (tmp_path / "bids").exists()


def test_options_are_checked_too(data, tmp_path) -> None:
    code, _, err = run("export-bids", str(data / CSV.format("P01")), "--out",
                       str(tmp_path / "bids"), "--license", " ")  # fmt: skip
    assert code == 2 and "options: License must be a non-empty text" in err, err
    code, _, err = run("export-bids", str(data / CSV.format("P01")), "--out",
                       str(tmp_path / "bids"), "--dataset-meta", str(tmp_path / "nope.yaml"))  # fmt: skip
    assert code == 2 and "nope.yaml: no such file" in err, err


@pytest.mark.parametrize(("name", "text", "said"), [
    ("dataset_description.json", "{not json", "cannot be read as JSON"),
    ("dataset_description.json", "[1, 2]", "holds a JSON list, not an object"),
    ("participants.tsv", "age\tparticipant_id\n31\tsub-P01\n", "first column must be participant_id"),
    ("participants.tsv", "participant_id\tage\nsub-P01\n", "1 cells under a header of 2"),
    ("participants.json", "{", "cannot be read as JSON"),
])  # fmt: skip
def test_a_dataset_that_cannot_be_merged_is_refused_untouched(data, tmp_path, name, text,
                                                              said) -> None:  # fmt: skip
    root = tmp_path / "bids"
    code, _, err = run("export-bids", str(data / CSV.format("P01")), "--out", str(root))
    assert code == 0, err
    (root / name).write_text(text)
    before = snapshot(root)
    code, _, err = run("export-bids", str(data / CSV.format("P02")), "--out", str(root))
    assert code == 2 and said in err and "nothing was written" in err, err
    assert snapshot(root) == before


def test_a_failed_write_leaves_the_old_file_whole(tmp_path, monkeypatch) -> None:
    path = tmp_path / "participants.tsv"
    path.write_bytes(b"participant_id\tage\nsub-P01\t31\n")

    def full(fd: int, data: object) -> int:
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(os, "write", full)
    with pytest.raises(OSError, match="No space left"):
        replace_file(path, b"participant_id\tage\nsub-P01\t31\nsub-P02\tn/a\n")
    monkeypatch.undo()
    assert path.read_bytes() == b"participant_id\tage\nsub-P01\t31\n"
    assert list(tmp_path.iterdir()) == [path]  # no temporary file left
