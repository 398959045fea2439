"""`quadprobe export-web` and `quadprobe serve`: an experiment for the participant's browser,
and the server that records each participant's session (`quadprobe.online`)."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import TextIO

from quadprobe.cli.commands import UsageError


def cmd_export_web(args: argparse.Namespace, out: TextIO, err: TextIO) -> int:
    """Write the static study (or, with --jatos, the JATOS study archive); list its files."""
    from quadprobe.online.bundle import ExportError, export_bundle

    if args.jatos:
        return _export_jatos(args, out)
    if args.participants is not None:
        raise UsageError("--participants goes with --jatos (quadprobe serve takes its own)")
    try:
        files = export_bundle(Path(args.experiment), Path(args.out))
    except ExportError as exc:
        raise UsageError(f"{args.experiment}: a browser cannot run it: {exc}") from None
    for name, sha in files.items():
        print(f"{Path(args.out) / name}  sha256 {sha}", file=out)
    print(f"serve it with: quadprobe serve {args.experiment} --bundle {args.out} "
          "--participants ID[,ID...] --out-dir DATA", file=out)  # fmt: skip
    return 0


def _export_jatos(args: argparse.Namespace, out: TextIO) -> int:
    import hashlib

    from quadprobe.online.bundle import ExportError
    from quadprobe.online.jatos import export_jatos

    participants = [p for p in (args.participants or "").split(",") if p]
    try:
        path = export_jatos(Path(args.experiment), Path(args.out), participants, args.session)
    except ExportError as exc:
        raise UsageError(f"{args.experiment}: {exc}") from None
    sha = hashlib.sha256(path.read_bytes()).hexdigest()
    print(f"{path}  sha256 {sha}", file=out)
    print(f"import it in JATOS (Import study), then give participant ID the study link with "
          f"?participant=ID ({len(participants)} participants, session {args.session}); "
          f"afterwards: quadprobe import-jatos RESULTS.zip --experiment {args.experiment} "
          "--out-dir DATA", file=out)  # fmt: skip
    return 0


def cmd_import_jatos(args: argparse.Namespace, out: TextIO, err: TextIO) -> int:
    """Record the sessions in JATOS's results; say what each held. Exit 1 when a line was
    refused or a trial sent twice with other content (both listed)."""
    from quadprobe.online.jatos import ResultsError, import_results
    from quadprobe.session.runner import SessionSetupError

    try:
        summary = import_results(Path(args.results), Path(args.experiment), Path(args.out_dir))
    except (ResultsError, SessionSetupError) as exc:
        raise UsageError(str(exc)) from None
    for key, c in summary.sessions.items():
        participant, session = key.split("/")
        print(f"{participant} session {session}: {c['recorded']} trials recorded, "
              f"{c['duplicate']} repeats ignored, {c['reports']} page reports "
              f"({c['lines']} lines)", file=out)  # fmt: skip
    if summary.skipped_lines:
        print(f"{summary.skipped_lines} lines were not JSON (left out)", file=err)
    if summary.other_lines:
        print(f"{summary.other_lines} lines were not quadprobe's (left out)", file=err)
    for key, said in summary.unstarted.items():
        participant, session = key.split("/")
        print(f"{participant} session {session}: no trial; the page reported: "
              f"{' | '.join(said)}", file=err)  # fmt: skip
    for line in summary.refused:
        print(f"refused: {line}", file=err)
    for line in summary.conflicts:
        print(f"conflict: {line}", file=err)
    if not summary.sessions:
        print("no quadprobe session in these results", file=err)
        return 1
    return 1 if summary.refused or summary.conflicts else 0


def cmd_serve(args: argparse.Namespace, out: TextIO, err: TextIO) -> int:
    """Serve the bundle; print each participant's link; record their sessions until stopped."""
    from quadprobe.online.server import BUNDLE_FILES, Study, make_app, read_links

    bundle = Path(args.bundle)
    missing = [n for n in BUNDLE_FILES if not (bundle / n).is_file()]
    if missing:
        raise UsageError(f"--bundle {bundle}: not an exported study ({', '.join(missing)} "
                         "missing): run quadprobe export-web first")  # fmt: skip
    participants = [p for p in args.participants.split(",") if p]
    if not participants:
        raise UsageError("--participants: give at least one participant id")
    try:
        links = read_links(Path(args.out_dir), participants, args.session)
    except ValueError as exc:
        raise UsageError(f"--participants: {exc}") from None
    import uvicorn

    study = Study(bundle, Path(args.experiment), Path(args.out_dir), links)
    base = f"http://{args.host}:{args.port}"
    for token, link in links.items():
        if link["participant"] in participants and link["session"] == args.session:
            print(f"{link['participant']} session {link['session']}: {base}/p/{token}/", file=out,
                  flush=True)  # fmt: skip
    print(f"recording into {args.out_dir}; stop with Ctrl-C", file=err, flush=True)
    uvicorn.run(make_app(study), host=args.host, port=args.port, log_level="warning")
    return 0
