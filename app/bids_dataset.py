"""A BIDS dataset that `export-bids` adds sessions to, and the dataset's own metadata.

An export into a folder that already holds a BIDS dataset merges into it and never loses what
is there:

- `dataset_description.json` keeps every key it has (a lab's `Authors`, `License`, `Funding`,
  its `Name`); only quadprobe's `GeneratedBy` entry is brought up to date, and the keys given
  by `--dataset-meta` or the options are set (each replaced value is named in a note).
- A `README` (any of BIDS's README, README.md, README.rst, README.txt) is kept as it is.
- `participants.tsv` keeps its rows and every column (a lab's `age`, `sex`); a participant new
  to the dataset is appended, its other columns `n/a`. `participants.json` keeps its entries.
- A participant label is refused when the dataset's files under `sub-<label>/` record another
  participant id (two ids that lose different characters can become one label).
- A session's `_beh.tsv` that is already there is replaced only by the same session grown (the
  same participant, session number and experiment sha256, its rows the first rows of the new
  file); anything else is refused, naming the file. Keys a lab added to its `_beh.json` stay.
- Every check is made before the first file is written, so a refusal leaves the dataset as it
  was; each file is written beside its place and renamed into it, so a full disk leaves the old
  file whole.

The dataset's own metadata, which only the lab can give and which the validator asks for, come
from a small YAML (or JSON) file of BIDS keys (`--dataset-meta`) and from options that override
it: `Name`, `Authors`, `License`, `Acknowledgements`, `HowToAcknowledge`, `Funding`,
`EthicsApprovals`, `ReferencesAndLinks` and `DatasetDOI` go into `dataset_description.json`;
`InstitutionName`, `InstitutionAddress` and `InstitutionalDepartmentName` into every `_beh.json`
written.
"""

from __future__ import annotations

import csv
import io
import json
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

#: dataset_description.json's keys that hold one text, and those that hold a list of texts.
TEXT_KEYS = ("Name", "License", "Acknowledgements", "HowToAcknowledge", "DatasetDOI")
LIST_KEYS = ("Authors", "Funding", "EthicsApprovals", "ReferencesAndLinks")
#: The institution's keys of a `_beh.json`.
INSTITUTION_KEYS = ("InstitutionName", "InstitutionAddress", "InstitutionalDepartmentName")
#: The names BIDS allows for the dataset's README.
READMES = ("README", "README.md", "README.rst", "README.txt")
#: The start of the Name this exporter gives a dataset (followed by the experiments' names).
GENERATED_NAME = "quadprobe sessions: "
#: A metadata file larger than this is refused before it is read.
MAX_META_BYTES = 256 * 1024


class DatasetError(ValueError):
    """The dataset or the metadata cannot be used; the message says which file and why."""


@dataclass(frozen=True)
class DatasetMeta:
    """The lab's metadata: keys of dataset_description.json and of each _beh.json."""

    description: dict[str, Any] = field(default_factory=dict)
    institution: dict[str, str] = field(default_factory=dict)

    def updated(self, other: DatasetMeta) -> DatasetMeta:
        """Return these metadata with `other`'s keys set over them."""
        return DatasetMeta({**self.description, **other.description},
                           {**self.institution, **other.institution})  # fmt: skip


def check_meta(data: object, where: str) -> DatasetMeta:
    """Return the metadata of a mapping of BIDS keys, or raise DatasetError naming each problem."""
    if not isinstance(data, dict):
        raise DatasetError(f"{where}: must be a mapping of BIDS keys (Authors: [...], License: "
                           f"..., InstitutionName: ...), not {type(data).__name__}")  # fmt: skip
    problems: list[str] = []
    description: dict[str, Any] = {}
    institution: dict[str, str] = {}
    known = (*TEXT_KEYS, *LIST_KEYS, *INSTITUTION_KEYS)
    for key, value in data.items():
        if key not in known:
            problems.append(f"{where}: {key!r} is not one of the keys it may set: "
                            f"{', '.join(known)}")  # fmt: skip
        elif key in LIST_KEYS:
            if isinstance(value, str):
                value = [value]
            if not (isinstance(value, list) and value and all(_text(v) for v in value)):
                problems.append(f"{where}: {key} must be a non-empty list of non-empty texts")
            else:
                description[key] = [v.strip() for v in value]
        elif not _text(value):
            problems.append(f"{where}: {key} must be a non-empty text")
        elif key in INSTITUTION_KEYS:
            institution[key] = value.strip()
        else:
            description[key] = value.strip()
    if problems:
        raise DatasetError("\n".join(problems))
    return DatasetMeta(description, institution)


def _text(value: object) -> bool:
    return isinstance(value, str) and bool(value.strip()) and "\x00" not in value


def read_meta_file(path: Path) -> DatasetMeta:
    """Return the metadata of a YAML or JSON file of BIDS keys (module docstring)."""
    from quadprobe.config.yaml_input import YamlInputError, load_text

    try:
        size = path.stat().st_size
        if path.is_dir():
            raise DatasetError(f"--dataset-meta {path}: is a folder, not a file")
        if size > MAX_META_BYTES:
            raise DatasetError(f"--dataset-meta {path}: {size} bytes; a metadata file is at "
                               f"most {MAX_META_BYTES} bytes")  # fmt: skip
        text = path.read_bytes()[: MAX_META_BYTES + 1].decode("utf-8")
    except FileNotFoundError:
        raise DatasetError(f"--dataset-meta {path}: no such file") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise DatasetError(f"--dataset-meta {path}: cannot read: {exc}") from None
    try:
        data, _ = load_text(text, str(path))
    except YamlInputError as exc:
        raise DatasetError(str(exc)) from None
    if data is None:
        raise DatasetError(f"--dataset-meta {path}: the file is empty; give BIDS keys such as "
                           "Authors, License and InstitutionName")  # fmt: skip
    return check_meta(data, f"--dataset-meta {path}")


def read_json(path: Path) -> dict[str, Any]:
    """Return a JSON object of the dataset, or raise DatasetError (not JSON, not an object)."""
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise DatasetError(f"{path}: cannot be read as JSON ({exc}); fix it or export into a "
                           "new folder: nothing was written") from None  # fmt: skip
    if not isinstance(data, dict):
        raise DatasetError(f"{path}: holds a JSON {type(data).__name__}, not an object; fix it "
                           "or export into a new folder: nothing was written")  # fmt: skip
    return data


def read_tsv(path: Path, limit: int | None = None) -> list[list[str]]:
    """Return a TSV's rows (its header first), up to `limit` rows; raise DatasetError if bad."""
    try:
        with path.open(encoding="utf-8", newline="") as f:
            reader = csv.reader(f, delimiter="\t")
            rows = []
            for row in reader:
                rows.append(row)
                if limit is not None and len(rows) >= limit:
                    break
    except (OSError, UnicodeDecodeError, csv.Error) as exc:
        raise DatasetError(f"{path}: cannot be read as a TSV ({exc}); nothing was "
                           "written") from None  # fmt: skip
    return rows


def tsv_bytes(rows: Iterable[Sequence[str]]) -> bytes:
    """Return rows as BIDS TSV text (tab-separated, one line each)."""
    table = io.StringIO(newline="")
    csv.writer(table, delimiter="\t", lineterminator="\n").writerows(rows)
    return table.getvalue().encode("utf-8")


@dataclass
class Dataset:
    """What an existing dataset holds of what an export writes (None: not there)."""

    root: Path
    description: dict[str, Any] | None = None
    has_readme: bool = False
    participants: list[list[str]] | None = None  # header first
    participants_json: dict[str, Any] | None = None

    @property
    def existed(self) -> bool:
        return self.description is not None


def open_dataset(root: Path) -> Dataset:
    """Return the dataset at `root` (an empty or new folder gives an empty one).

    Raises DatasetError for a non-empty folder that is not a BIDS dataset, and for a dataset
    file that cannot be merged (not JSON, a participants.tsv without participant_id first, or
    with rows of another length than its header).
    """
    dataset = Dataset(root)
    if not root.exists() or not any(root.iterdir()):
        return dataset
    description = root / "dataset_description.json"
    if not description.is_file():
        raise DatasetError(f"{root}: exists and is not a BIDS dataset (no "
                           "dataset_description.json); give an empty or new folder, or a BIDS "
                           "dataset to add the sessions to")  # fmt: skip
    dataset.description = read_json(description)
    dataset.has_readme = any((root / name).is_file() for name in READMES)
    ptsv = root / "participants.tsv"
    if ptsv.is_file():
        rows = read_tsv(ptsv)
        if not rows or not rows[0] or rows[0][0] != "participant_id":
            raise DatasetError(f"{ptsv}: its first column must be participant_id (BIDS); fix it "
                               "or export into a new folder: nothing was written")  # fmt: skip
        for n, row in enumerate(rows[1:], start=2):
            if len(row) != len(rows[0]):
                raise DatasetError(f"{ptsv}:{n}: {len(row)} cells under a header of "
                                   f"{len(rows[0])}; fix it or export into a new folder: "
                                   "nothing was written")  # fmt: skip
        dataset.participants = rows
    pjson = root / "participants.json"
    if pjson.is_file():
        dataset.participants_json = read_json(pjson)
    return dataset


def recorded_participants(root: Path, label: str) -> dict[str, Path]:
    """Return the participant ids that quadprobe's files under `sub-<label>/` record, each with
    a file that records it (the first row of every `_beh.tsv` with a `participant` column)."""
    found: dict[str, Path] = {}
    folder = root / f"sub-{label}"
    if not folder.is_dir() or folder.is_symlink():
        return found
    for tsv in sorted(folder.glob("ses-*/beh/*_beh.tsv")):
        rows = read_tsv(tsv, limit=2)
        if len(rows) == 2 and "participant" in rows[0] and len(rows[1]) == len(rows[0]):
            found.setdefault(rows[1][rows[0].index("participant")], tsv)
    return found


def identity(header: Sequence[str], row: Sequence[str]) -> tuple[str, str, str] | None:
    """Return a session row's (participant, session, config_sha256), or None without them."""
    try:
        return tuple(row[header.index(k)] for k in ("participant", "session", "config_sha256"))  # type: ignore[return-value]
    except (ValueError, IndexError):
        return None


def check_replace(tsv: Path, new: bytes, header: Sequence[str], row: Sequence[str]) -> str | None:
    """Check that the `_beh.tsv` at `tsv` may become `new` (the same session, grown).

    Returns None where no file is there, else a note (unchanged, or how many trials it gains);
    raises DatasetError where the file is another session's, or holds rows the new one lacks.
    """
    if not tsv.is_file():  # a link there is refused before (`nofollow.refuse_links`)
        return None
    old = read_tsv(tsv, limit=2)
    mine = identity(header, row)
    theirs = identity(old[0], old[1]) if len(old) > 1 else None
    if theirs is None:
        raise DatasetError(f"{tsv}: is there and is not a quadprobe session's trial table; move "
                           "it, or export into another folder: nothing was written")  # fmt: skip
    if theirs != mine:
        p, s, sha = theirs
        raise DatasetError(f"{tsv}: holds another session (participant {p!r}, session {s}, "
                           f"experiment sha256 {sha[:12]}...) than {mine and mine[0]!r}'s; give "
                           "one of them another session number or participant id: nothing was "
                           "written")  # fmt: skip
    old_bytes = tsv.read_bytes()
    if not new.startswith(old_bytes):
        raise DatasetError(f"{tsv}: holds rows this session's file does not (it was edited after "
                           "the export, or the session given is an older copy): nothing was "
                           "written")  # fmt: skip
    gained = new.count(b"\n") - old_bytes.count(b"\n")
    return f"{tsv.name}: already in the dataset" + (f", {gained} trial(s) added" if gained else
                                                      ", unchanged")  # fmt: skip


def merged_description(
    dataset: Dataset, tasks: Sequence[str], meta: DatasetMeta, version: str, bids_version: str
) -> tuple[dict[str, Any], list[str]]:
    """Return the dataset_description.json to write and the notes on what changed in it."""
    notes: list[str] = []
    old = dict(dataset.description or {})
    out: dict[str, Any] = {"Name": None, "BIDSVersion": bids_version, "DatasetType": "raw", **old}
    name = old.get("Name")
    if not isinstance(name, str) or name.startswith(GENERATED_NAME) or not name.strip():
        before = name[len(GENERATED_NAME) :].split(", ") if isinstance(name, str) else []
        names = sorted({*(n for n in before if n), *tasks})
        out["Name"] = GENERATED_NAME + ", ".join(names)
    for key, value in meta.description.items():
        if key in old and old[key] != value:
            notes.append(f"dataset_description.json: {key} {old[key]!r} replaced by {value!r}")
        out[key] = value
    mine = {"Name": "quadprobe", "Version": version, "Description": "quadprobe export-bids"}
    generated = old.get("GeneratedBy")
    if not isinstance(generated, list):
        generated = []
    kept = [g for g in generated if not (isinstance(g, dict) and g.get("Name") == "quadprobe")]
    out["GeneratedBy"] = [*kept, mine]
    return out, notes


def merged_participants(dataset: Dataset, labels: Sequence[str]) -> tuple[bytes | None, list[str]]:
    """Return participants.tsv's new text (None: unchanged) and the labels it gains."""
    rows = dataset.participants or [["participant_id"]]
    have = {r[0] for r in rows[1:]}
    new = [f"sub-{p}" for p in labels if f"sub-{p}" not in have]
    if dataset.participants is not None and not new:
        return None, []
    width = len(rows[0])
    return tsv_bytes([*rows, *([p, *["n/a"] * (width - 1)] for p in new)]), new


def merged_participants_json(dataset: Dataset) -> dict[str, Any] | None:
    """Return participants.json to write (None: leave it as it is)."""
    label = "participant label (quadprobe's participant id, letters and digits)"
    old = dataset.participants_json
    if old is not None and "participant_id" in old:
        return None
    return {"participant_id": {"Description": label}, **(old or {})}
