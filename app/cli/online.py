"""`quadprobe export-web` and `quadprobe serve`: an experiment for the participant's browser,
and the server that records each participant's session (`quadprobe.online`)."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import TextIO

from quadprobe.cli.commands import UsageError


def cmd_export_web(args: argparse.Namespace, out: TextIO, err: TextIO) -> int:
    """Write the static study; list its files."""
    from quadprobe.online.bundle import ExportError, export_bundle

    try:
        files = export_bundle(Path(args.experiment), Path(args.out))
    except ExportError as exc:
        raise UsageError(f"{args.experiment}: a browser cannot run it: {exc}") from None
    for name, sha in files.items():
        print(f"{Path(args.out) / name}  sha256 {sha}", file=out)
    print(f"serve it with: quadprobe serve {args.experiment} --bundle {args.out} "
          "--participants ID[,ID...] --out-dir DATA", file=out)  # fmt: skip
    return 0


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
