"""Nothing is written through a symbolic link (`quadprobe.nofollow`): in a shared data folder,
a link planted where the next session, an export or a copy writes would otherwise overwrite
whatever file it points to with the experimenter's rights."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from tests.cli_run import DEMO, run

PRECIOUS = b"a file the link points at\n"


def _target(tmp_path: Path) -> Path:
    target = tmp_path / "elsewhere" / "precious.txt"
    target.parent.mkdir()
    target.write_bytes(PRECIOUS)
    return target


def _simulate(out: Path, *extra: str) -> tuple[int, str]:
    code, _, err = run("simulate", str(DEMO), "--participant", "P01", "--out-dir", str(out),
                       "--no-draw", *extra)  # fmt: skip
    return code, err


CSV = "sub-P01_ses-1_task-demo.csv"


def test_a_planted_lock_link_is_refused_and_its_target_untouched(tmp_path: Path) -> None:
    """The lock file was opened through the link and truncated to name its holder."""
    target, out = _target(tmp_path), tmp_path / "data"
    out.mkdir()
    os.symlink(target, out / f"{CSV}.lock")
    code, err = _simulate(out)
    assert code == 2 and f"{CSV}.lock is a symbolic link: quadprobe never writes" in err, err
    assert target.read_bytes() == PRECIOUS and not (out / CSV).exists()


def test_a_planted_sidecar_temporary_link_is_removed_not_written_through(tmp_path: Path) -> None:
    target, out = _target(tmp_path), tmp_path / "data"
    out.mkdir()
    os.symlink(target, out / "sub-P01_ses-1_task-demo.json.tmp")
    code, err = _simulate(out)
    assert code == 0, err
    assert target.read_bytes() == PRECIOUS
    assert not (out / "sub-P01_ses-1_task-demo.json.tmp").exists()  # the link itself is gone
    assert (out / "sub-P01_ses-1_task-demo.json").is_file()


def test_a_session_file_that_is_a_link_is_never_appended_to(tmp_path: Path) -> None:
    out = tmp_path / "data"
    code, err = _simulate(out)
    assert code == 0, err
    real = tmp_path / "real.csv"
    (out / CSV).rename(real)
    os.symlink(real, out / CSV)
    before = real.read_bytes()
    real.write_bytes(before[: before.rfind(b"\n", 0, len(before) - 1) + 1])  # one trial to go
    kept = real.read_bytes()
    code, err = _simulate(out, "--resume")
    assert code == 2 and f"{CSV} is a symbolic link" in err, err
    assert real.read_bytes() == kept


@pytest.mark.parametrize("planted", ["file", "folder"])
def test_export_bids_refuses_links_in_an_existing_dataset(tmp_path: Path, planted: str) -> None:
    out = tmp_path / "data"
    code, err = _simulate(out)
    assert code == 0, err
    bids = tmp_path / "bids"
    code, _, err = run("export-bids", str(out / CSV), "--out", str(bids))
    assert code == 0, err
    target = _target(tmp_path)
    beh = bids / "sub-P01" / "ses-1" / "beh"
    if planted == "file":
        tsv = beh / "sub-P01_ses-1_task-demo_beh.tsv"
        tsv.unlink()
        os.symlink(target, tsv)
        where = tsv.name
    else:
        moved = tmp_path / "elsewhere" / "ses-1"
        (bids / "sub-P01" / "ses-1").rename(moved)
        os.symlink(moved, bids / "sub-P01" / "ses-1")
        where = "sub-P01/ses-1"
    code, _, err = run("export-bids", str(out / CSV), "--out", str(bids))
    assert code == 2 and f"{where} is a symbolic link" in err, err
    assert target.read_bytes() == PRECIOUS


def test_examples_copy_refuses_a_dangling_link(tmp_path: Path) -> None:
    dest = tmp_path / "mine"
    dest.mkdir()
    target = tmp_path / "elsewhere" / "made-by-the-copy.yaml"
    target.parent.mkdir()
    os.symlink(target, dest / "demo.yaml")  # dangling: `exists()` is False
    code, _, err = run("examples", "--copy", str(dest))
    assert code == 2 and "demo.yaml already exist(s); nothing was copied" in err, err
    assert not target.exists() and list(dest.iterdir()) == [dest / "demo.yaml"]
