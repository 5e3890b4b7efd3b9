"""Mission files on disk: read and write the files a user names, with one-line errors.

Only regular files are read or written: a FIFO, a directory or a device named as a mission file is refused
at once (opening a FIFO for reading blocks until a writer appears, and a device such as ``/dev/zero`` never
ends). The file is opened without blocking and checked with ``fstat`` on the open descriptor, so nothing
can be swapped in between the check and the read. Files above :data:`MAX_BYTES` are refused: no mission
file is that large.
"""

from __future__ import annotations

import os
import stat
from pathlib import Path

from .errors import MissionFileError

#: The largest mission file read (a 65535-item WPL file is about 6 MB).
MAX_BYTES = 64 * 2**20


def _kind(mode: int) -> str:
    if stat.S_ISDIR(mode):
        return "a directory"
    if stat.S_ISFIFO(mode):
        return "a FIFO"
    if stat.S_ISCHR(mode) or stat.S_ISBLK(mode):
        return "a device"
    if stat.S_ISSOCK(mode):
        return "a socket"
    return "not a regular file"


def read_text_file(path: str | Path, what: str) -> str:
    """The UTF-8 text of the regular file ``path``; anything else is a MissionFileError naming ``what`` it
    should have been (e.g. "plan file")."""
    path = Path(path)
    try:
        fd = os.open(path, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0))
    except OSError as exc:
        raise MissionFileError(f"{path}: cannot read {what} ({exc.strerror or exc})") from None
    try:
        info = os.fstat(fd)
        if not stat.S_ISREG(info.st_mode):
            raise MissionFileError(f"{path}: cannot read {what} (it is {_kind(info.st_mode)}, not a regular file)")
        with os.fdopen(fd, "rb") as stream:
            fd = -1  # the stream owns it now
            data = stream.read(MAX_BYTES + 1)
        if len(data) > MAX_BYTES:
            raise MissionFileError(f"{path}: cannot read {what} (larger than {MAX_BYTES // 2**20} MB)")
    except OSError as exc:
        raise MissionFileError(f"{path}: cannot read {what} ({exc.strerror or exc})") from None
    finally:
        if fd >= 0:
            os.close(fd)
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise MissionFileError(f"{path}: cannot read {what} (not UTF-8 text: byte {exc.start})") from None


def write_text_file(path: str | Path, text: str, what: str) -> Path:
    """Write a mission file; an existing path that is not a regular file, or an OS error, is a one-line
    MissionFileError naming ``what`` it was."""
    path = Path(path)
    try:
        mode = path.stat().st_mode
    except OSError:
        mode = None
    if mode is not None and not stat.S_ISREG(mode):
        raise MissionFileError(f"{path}: cannot write {what} (it is {_kind(mode)}, not a regular file)")
    try:
        path.write_text(text, encoding="utf-8")
    except OSError as exc:
        raise MissionFileError(f"{path}: cannot write {what} ({exc.strerror or exc})") from None
    return path
