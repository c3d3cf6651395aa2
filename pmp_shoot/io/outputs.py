"""Output paths checked before any computation.

A command validates each of its output options with `check_output` (and all of them together
with `check_distinct`) before it starts computing, so that a run of minutes does not end with a
result that cannot be written.  Every failure is an `InputError` with one line naming the option.
"""

from __future__ import annotations

import os
import secrets
import stat
from collections.abc import Mapping
from pathlib import Path
from typing import Literal

from ..errors import InputError
from .files import PathLike, _discard, _reason, file_type

__all__ = ["FIGURE_FORMATS", "OutputKind", "check_distinct", "check_output"]

FIGURE_FORMATS = ("png", "pdf", "svg", "eps", "ps", "jpg", "jpeg", "tif", "tiff", "webp", "pgf")
"""The file extensions a figure may have (formats matplotlib writes without extra packages)."""

OutputKind = Literal["file", "json", "figure", "directory"]

_SYSTEM_DIRECTORIES = ("proc", "sys", "dev")


def _stat(path: Path, what: str, shown: str) -> os.stat_result | None:
    """`os.stat(path)`, or None when nothing is there; other failures as `InputError`."""
    try:
        return os.stat(path)
    except (FileNotFoundError, NotADirectoryError):
        return None
    except OSError as exc:
        raise InputError(f"{what} {shown}: cannot be examined ({_reason(exc)})") from None


def _cannot_create_in(directory: Path) -> str | None:
    """Why no file can be created in `directory` (None if one can).

    Tested by creating and removing a small temporary file: `os.access` is not enough (it
    answers yes to root on a read-only file system, and knows nothing of quotas or ACLs).
    """
    probe = directory / f".pmp_shoot-probe-{os.getpid()}-{secrets.token_hex(4)}"
    try:
        fd = os.open(probe, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
    except OSError as exc:
        return _reason(exc)
    os.close(fd)
    _discard(probe)
    return None


def _check_figure_suffix(path: Path, what: str, shown: str) -> None:
    """`InputError` unless `path` ends with an extension in `FIGURE_FORMATS`."""
    formats = ", ".join(FIGURE_FORMATS)
    suffix = path.suffix
    if not suffix or suffix == ".":
        raise InputError(f"{what} {shown} has no file extension; a figure needs one of {formats} "
                         f"(e.g. {shown.rstrip('.')}.png)")
    if suffix[1:].lower() not in FIGURE_FORMATS:
        raise InputError(f"{what} {shown}: {suffix} is not a figure format; use one of {formats} "
                         f"(e.g. {path.with_suffix('.png')})")


def _check_parent(parent: Path, what: str, shown: str) -> None:
    """`InputError` unless `parent` is an existing directory."""
    try:
        st = os.stat(parent)
    except FileNotFoundError:
        raise InputError(f"{what} {shown}: the directory {parent} does not exist") from None
    except NotADirectoryError:
        raise InputError(f"{what} {shown}: the directory {parent} does not exist "
                         f"(a part of it is a file)") from None
    except OSError as exc:
        raise InputError(f"{what} {shown}: cannot examine {parent} ({_reason(exc)})") from None
    if not stat.S_ISDIR(st.st_mode):
        raise InputError(f"{what} {shown}: {parent} is not a directory")


def check_output(path: PathLike, what: str, *, kind: OutputKind = "file") -> Path:
    """The resolved path of the output `path` of option `what` (e.g. "--json"), checked.

    Checks, for every `kind`, that the path is not under ``/proc``, ``/sys`` or ``/dev``, that
    its parent exists and is a directory, and that a file can really be created there (by
    creating and removing one).  For a file (`kind` "file", "json" or "figure") the target must
    not exist or be a regular file (not a directory, a device such as ``/dev/null``, a FIFO);
    a figure also needs an extension in `FIGURE_FORMATS` (compared in lower case).  For
    "directory" the target may not exist yet (it is created later) or must be a directory, in
    which files must be creatable.  A file path may not be ``-`` (standard output is not
    written) nor end with a separator.  Symbolic links are followed: the returned path is the one to
    write.  Raises `InputError` with one line naming `what` when a check fails.
    """
    if kind not in ("file", "json", "figure", "directory"):
        raise ValueError(f"unknown output kind {kind!r}")
    shown = os.fspath(path)
    if not shown:
        raise InputError(f"{what}: the path is empty")
    if kind != "directory" and shown == "-":
        raise InputError(f"{what} -: give a file path (writing to standard output is not supported)")
    if kind != "directory" and shown.endswith(("/", os.sep)):
        raise InputError(f"{what} {shown}: a file path ends with a name, not with '/'")
    try:
        target = Path(path).resolve()
    except (OSError, RuntimeError) as exc:  # a symbolic-link loop
        raise InputError(f"{what} {shown}: cannot be resolved ({exc})") from None
    if kind == "figure":
        _check_figure_suffix(Path(shown), what, shown)

    st = _stat(target, what, shown)
    if st is not None:
        if kind == "directory":
            if not stat.S_ISDIR(st.st_mode):
                raise InputError(f"{what} {shown} exists and is not a directory")
        elif stat.S_ISDIR(st.st_mode):
            raise InputError(f"{what} {shown} is a directory, not a file")
        elif not stat.S_ISREG(st.st_mode):
            raise InputError(f"{what} {shown} is {file_type(st.st_mode)}, not a regular file")

    if len(target.parts) > 1 and target.parts[1] in _SYSTEM_DIRECTORIES:
        raise InputError(f"{what} {shown} is under /{target.parts[1]}, a system directory; "
                         f"choose a path in a regular directory")

    if kind == "directory" and st is not None:
        where = target
    else:
        where = target.parent
        _check_parent(where, what, shown)
    reason = _cannot_create_in(where)
    if reason is not None:
        raise InputError(f"{what} {shown}: cannot create files in {where} ({reason})")
    return target


def check_distinct(outputs: Mapping[str, PathLike | None]) -> None:
    """`InputError` if two options of `outputs` (option name -> path) name the same file.

    Paths are compared resolved (so ``x.json``, ``./x.json`` and a symbolic link to it are the
    same); options whose path is None (not given) are ignored.  The message names both options,
    e.g. "--json and --plot name the same file x.json".
    """
    seen: dict[Path, tuple[str, PathLike]] = {}
    for option, path in outputs.items():
        if path is None:
            continue
        try:
            key = Path(path).resolve()
        except (OSError, RuntimeError):
            key = Path(os.path.abspath(path))
        if key in seen:
            first, given = seen[key]
            raise InputError(f"{first} and {option} name the same file {os.fspath(given)}")
        seen[key] = (option, path)
