"""Writing files without following symbolic links.

In a data folder that others can write to, a link planted where quadprobe is about to write
(the next session's lock or sidecar, a file of an existing BIDS dataset, an example's name)
would make quadprobe overwrite whatever the link points to, with the experimenter's rights.
Every file quadprobe writes is opened with `O_NOFOLLOW` (a link at the last component is
refused by the kernel, with no window between a check and the open), and a new file with
`O_EXCL` as well. Folders inside an output tree that quadprobe creates are checked not to be
links before anything is written into them.
"""

from __future__ import annotations

import errno
import os
import shutil
from pathlib import Path


class LinkRefusedError(OSError):
    """A path quadprobe was to write is a symbolic link; the message names it."""


def _refused(path: Path) -> LinkRefusedError:
    return LinkRefusedError(
        errno.ELOOP,
        f"{path} is a symbolic link: quadprobe never writes through one (it could point at any "
        "file you can write); remove the link and try again",
    )


def open_fd(path: Path, flags: int, mode: int = 0o644) -> int:
    """Return `os.open(path, flags | O_NOFOLLOW)`; a link at `path` raises LinkRefusedError."""
    try:
        return os.open(path, flags | os.O_NOFOLLOW, mode)
    except OSError as exc:
        if exc.errno == errno.ELOOP:
            raise _refused(path) from None
        raise


def write_file(path: Path, data: bytes, *, new: bool = False) -> None:
    """Write `data` to `path`, replacing a regular file's contents (or, with `new`, only
    creating one); never through a link."""
    flags = os.O_WRONLY | os.O_CREAT | (os.O_EXCL if new else os.O_TRUNC)
    _write_and_close(open_fd(path, flags), data)


def _write_and_close(fd: int, data: bytes) -> None:
    """Write all of `data` to an open file, then close it (also when a write fails)."""
    try:
        view = memoryview(data)
        while view:
            view = view[os.write(fd, view) :]
    finally:
        os.close(fd)


def copy_file(source: Path, dest: Path, *, new: bool = False) -> Path:
    """Copy a file's bytes and times to `dest` (never through a link); return `dest`."""
    write_file(dest, source.read_bytes(), new=new)
    shutil.copystat(source, dest, follow_symlinks=False)
    return dest


def make_folders(root: Path, folder: Path) -> None:
    """Create `folder` under `root`, refusing any link on the way (from `root` down)."""
    current = root  # the root is the user's choice (given on the command line): it may be a link
    for part in folder.relative_to(root).parts:
        current = current / part
        if current.is_symlink():
            raise _refused(current)
        current.mkdir(exist_ok=True)


def refuse_links(root: Path, path: Path) -> None:
    """Raise LinkRefusedError if `path` or a folder between `root` and it is a link."""
    current = root
    for part in path.relative_to(root).parts:
        current = current / part
        if current.is_symlink():
            raise _refused(current)


def replace_file(path: Path, data: bytes) -> None:
    """Write `data` beside `path` (a new file, never through a link), then rename it into place.

    A failure (a full disk) leaves the old file at `path` whole and no temporary file behind; a
    link at `path` is refused, not replaced.
    """
    if path.is_symlink():
        raise _refused(path)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    fd = open_fd(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL)
    try:
        _write_and_close(fd, data)
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
