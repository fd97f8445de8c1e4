"""Limits on untrusted zip archives (SSP files, FMUs): a member whose name would land outside
the extraction folder, or whose uncompressed size, or the whole archive's, is beyond the
limit, is refused before anything is written, and members are streamed to disk in chunks,
never read whole into memory.

The limit is :data:`LIMIT` bytes per member and for the whole archive (default 512 MiB:
the project's FMUs are a few MB); set the environment variable ``COSIM_ARCHIVE_LIMIT``
(bytes, or with a suffix k, M or G: ``2G``) or assign ``cosim.formats.archives.LIMIT`` to
change it. A zip's sizes are its own declaration, so extraction also counts what it
writes and stops at the declared size (Python's zipfile stops there too).
"""
from __future__ import annotations

import os
import posixpath
import re
import shutil
import zipfile
from pathlib import Path
from typing import Callable, Optional

__all__ = ["LIMIT", "limit", "check", "member_name_problem", "file_problem", "stream",
           "extract_all"]

_DEFAULT = 512 * 2 ** 20
LIMIT: Optional[int] = None  # None: COSIM_ARCHIVE_LIMIT, or 512 MiB
_CHUNK = 2 ** 20


def limit() -> int:
    """The limit in bytes: LIMIT if set, else $COSIM_ARCHIVE_LIMIT, else 512 MiB. A bad
    environment value raises ValueError naming it."""
    if LIMIT is not None:
        return int(LIMIT)
    text = os.environ.get("COSIM_ARCHIVE_LIMIT", "").strip()
    if not text:
        return _DEFAULT
    m = re.fullmatch(r"(\d+(?:\.\d+)?)\s*([kKmMgG]?)[bB]?", text)
    if not m:
        raise ValueError(f"COSIM_ARCHIVE_LIMIT={text!r}: expected a number of bytes, "
                         f"optionally with k, M or G (e.g. 2G)")
    scale = {"": 1, "k": 2 ** 10, "m": 2 ** 20, "g": 2 ** 30}[m.group(2).lower()]
    return int(float(m.group(1)) * scale)


def _mb(n: int) -> str:
    return f"{n / 2 ** 20:.4g} MiB"


def member_name_problem(name: str) -> Optional[str]:
    """Why a member name cannot be extracted safely (None if it can)."""
    if "\\" in name:
        return "has a backslash (a Windows path), which the zip format does not allow"
    if name.startswith("/") or re.match(r"^[A-Za-z]:", name):
        return "is an absolute path"
    if ".." in posixpath.normpath(name).split("/"):
        return "points outside the archive's folder (..)"
    if "\0" in name:
        return "has a NUL character"
    return None


def file_problem(path) -> Optional[str]:
    """Why `path` cannot be opened as an archive (None if it can): missing, or there but no
    regular file; /dev/zero or a FIFO would be read forever, a folder is no zip."""
    import stat
    try:
        mode = os.stat(path).st_mode
    except FileNotFoundError:
        return "not found"
    except OSError as exc:
        return f"cannot be read: {exc.strerror or exc}"
    if stat.S_ISREG(mode):
        return None
    kind = ("a folder" if stat.S_ISDIR(mode) else "a FIFO" if stat.S_ISFIFO(mode)
            else "a character device" if stat.S_ISCHR(mode)
            else "a block device" if stat.S_ISBLK(mode)
            else "a socket" if stat.S_ISSOCK(mode) else "a special file")
    return f"not a regular file ({kind})"


def check(zf: zipfile.ZipFile, fail: Callable[[str, str], Exception]) -> None:
    """Raise ``fail(member, message)`` for the first member beyond the limit, and for an
    archive whose members together are; nothing is read or written."""
    try:
        cap = limit()
    except ValueError as exc:
        raise fail("COSIM_ARCHIVE_LIMIT", str(exc)) from None
    total = 0
    for info in zf.infolist():
        if info.file_size > cap:
            raise fail(info.filename, f"{_mb(info.file_size)} uncompressed, beyond the limit "
                       f"of {_mb(cap)} per member (COSIM_ARCHIVE_LIMIT)")
        total += info.file_size
    if total > cap:
        raise fail("the archive", f"{_mb(total)} uncompressed in all, beyond the limit of "
                   f"{_mb(cap)} (COSIM_ARCHIVE_LIMIT)")


def stream(zf: zipfile.ZipFile, info: zipfile.ZipInfo, target: Path,
           digest=None) -> int:
    """Copy one member to `target` in chunks (feeding `digest`, a hashlib object, if given);
    return the bytes written. Raise ValueError if the member yields more than it declares."""
    n = 0
    with zf.open(info) as src, open(target, "wb") as dst:
        while True:
            chunk = src.read(_CHUNK)
            if not chunk:
                break
            n += len(chunk)
            if n > info.file_size:
                raise ValueError(f"{info.filename}: more data than its declared size")
            if digest is not None:
                digest.update(chunk)
            dst.write(chunk)
    return n


def extract_all(zf: zipfile.ZipFile, into: Path, fail: Callable[[str, str], Exception]) -> Path:
    """Every member of `zf` into the folder `into` after :func:`check` and a check of every
    name; on any failure the folder's contents are removed before ``fail`` is raised."""
    check(zf, fail)
    for info in zf.infolist():
        problem = member_name_problem(info.filename)
        if problem:
            raise fail(info.filename, f"the member name {problem}")
    into = Path(into)
    try:
        for info in zf.infolist():
            target = into / info.filename
            if info.is_dir():
                target.mkdir(parents=True, exist_ok=True)
                continue
            target.parent.mkdir(parents=True, exist_ok=True)
            stream(zf, info, target)
    except (OSError, ValueError, zipfile.BadZipFile, EOFError) as exc:
        for child in list(into.iterdir()) if into.is_dir() else []:
            shutil.rmtree(child, ignore_errors=True) if child.is_dir() else child.unlink()
        text = exc.strerror if isinstance(exc, OSError) and exc.strerror else str(exc)
        raise fail(getattr(exc, "filename", None) or "the archive",
                   f"cannot extract: {text}") from None
    return into
