"""Stores of long runs: append-only JSONL files and run directories that can be resumed.

`JsonlStore` holds one JSON object per line, appended one complete line at a time.  Its reader
applies the one rule of pmp_shoot for damaged lines:

- a *last* line that does not end with a newline and does not parse is **torn** (a write
  interrupted by a crash): it is dropped, and ``read(repair=True)`` truncates the file to the end
  of the last complete line;
- any other line that is not a JSON object (a middle line, or a complete last line) is
  **corrupt**: `ResumeError`, never a silent loss of that line or of the lines after it.

`RunDirectory` applies the rules for the output directory of a long run (continuation paths,
atlases): a new run needs a new or empty directory (or ``--overwrite``, which removes only the
run's own files); ``--resume`` needs the ``run.json`` of a run made with the same settings.
"""

from __future__ import annotations

import hashlib
import json
import os
import re
import stat
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

from ..errors import InputError, OutputError, ResumeError
from .files import JsonProblem, PathLike, _reason, jsonable, load_object, parse_object, write_json

__all__ = ["RUN_FILE", "RUN_SCHEMA", "JsonlStore", "RunDirectory", "canonical_json",
           "fingerprint_digest"]

RUN_FILE = "run.json"
"""The name of the file that identifies a run in its directory."""

RUN_SCHEMA = "pmp_shoot.run/1"
"""The ``schema`` of ``run.json``."""


# --------------------------------------------------------------------------------------------
# JSONL

def _write_line(fd: int, data: bytes, size: int) -> None:
    """Write `data` to the append-mode `fd` in one ``write()`` and fsync it.

    A short write (a full disk, a signal) is continued; on failure the file is cut back to its
    previous `size` when possible, and the `OSError` propagates.
    """
    try:
        written = os.write(fd, data)
        while written < len(data):
            written += os.write(fd, data[written:])
        os.fsync(fd)
    except OSError:
        try:
            os.ftruncate(fd, size)
        except OSError:
            pass
        raise


class JsonlStore:
    """A file of JSON objects, one a line, appended atomically line by line.

    ``torn`` tells whether the last `read` found (and dropped) a torn last line.
    """

    def __init__(self, path: PathLike) -> None:
        self.path = Path(path)
        self.torn = False

    def __repr__(self) -> str:
        return f"JsonlStore({os.fspath(self.path)!r})"

    def append(self, record: Mapping[str, Any]) -> None:
        """Append `record` as one line (`jsonable`, strict JSON), then fsync the file.

        The whole line, newline included, goes to the file in a single ``write()`` on a file
        opened for appending, so a crash leaves at most a torn last line (which `read` drops).
        Raises `ResumeError` if the file ends with an incomplete line (``read(repair=True)``
        first) and `OutputError` if the line cannot be written; a failed write is truncated
        away as far as the system lets it.
        """
        if not isinstance(record, Mapping):
            raise TypeError(f"a JSONL record must be a mapping, not {type(record).__name__}")
        data = (json.dumps(jsonable(dict(record)), allow_nan=False) + "\n").encode("utf-8")
        try:
            fd = os.open(self.path, os.O_RDWR | os.O_APPEND | os.O_CREAT, 0o666)
        except OSError as exc:
            raise OutputError(f"cannot write {self.path}: {_reason(exc)}") from None
        try:
            size = os.fstat(fd).st_size
            open_end = size > 0 and os.pread(fd, 1, size - 1) != b"\n"
            if not open_end:
                _write_line(fd, data, size)
        except OSError as exc:
            raise OutputError(f"cannot write {self.path}: {_reason(exc)}") from None
        finally:
            os.close(fd)
        if open_end:
            raise ResumeError(f"{self.path} ends with an incomplete line; "
                              f"read it with repair=True before appending")

    def read(self, *, repair: bool = False) -> list[dict[str, Any]]:
        """The records of the file, in order (``[]`` for a missing or empty file).

        A torn last line (no final newline, does not parse) is dropped and sets ``torn``; with
        `repair` the file is also truncated to the end of the last complete line.  A last line
        that parses but lacks its newline is kept (with `repair` the newline is added).  Any
        other line that is not a JSON object raises `ResumeError` ("{path} line {k} is corrupt:
        {reason}; the run cannot continue from it").
        """
        self.torn = False
        try:
            mode = os.stat(self.path).st_mode
        except FileNotFoundError:
            return []
        except OSError as exc:
            raise ResumeError(f"cannot read {self.path}: {_reason(exc)}") from None
        if not stat.S_ISREG(mode):      # a device (/dev/zero: endless), a pipe, a directory: never read
            raise ResumeError(f"cannot read {self.path}: not a regular file")
        try:
            data = self.path.read_bytes()
        except FileNotFoundError:
            return []
        except OSError as exc:
            raise ResumeError(f"cannot read {self.path}: {_reason(exc)}") from None
        records: list[dict[str, Any]] = []
        start, k = 0, 0
        while start < len(data):
            k += 1
            end = data.find(b"\n", start)
            complete = end >= 0
            stop = end if complete else len(data)
            try:
                try:
                    text = data[start:stop].decode("utf-8")
                except UnicodeDecodeError as exc:
                    raise JsonProblem(f"not UTF-8 text (byte at offset {exc.start} of the line)") \
                        from None
                records.append(parse_object(text))
            except JsonProblem as exc:
                if not complete and exc.syntax:
                    self.torn = True
                    if repair:
                        self._truncate(start)
                    break
                raise ResumeError(f"{self.path} line {k} is corrupt: {exc.reason}; "
                                  f"the run cannot continue from it") from None
            if not complete and repair:
                self._complete_last_line()
            start = stop + 1
        return records

    def _truncate(self, size: int) -> None:
        """Cut the file to its first `size` bytes (and fsync it)."""
        try:
            with open(self.path, "r+b") as fh:
                fh.truncate(size)
                fh.flush()
                os.fsync(fh.fileno())
        except OSError as exc:
            raise OutputError(f"cannot repair {self.path}: {_reason(exc)}") from None

    def _complete_last_line(self) -> None:
        """Add the missing newline after a complete last record (and fsync the file)."""
        try:
            with open(self.path, "ab") as fh:
                fh.write(b"\n")
                fh.flush()
                os.fsync(fh.fileno())
        except OSError as exc:
            raise OutputError(f"cannot repair {self.path}: {_reason(exc)}") from None


# --------------------------------------------------------------------------------------------
# run directories

def canonical_json(obj: Any) -> str:
    """The canonical JSON text of `jsonable(obj)`: sorted keys, no blanks, strict (no NaN)."""
    return json.dumps(jsonable(obj), sort_keys=True, separators=(",", ":"), allow_nan=False)


def fingerprint_digest(fingerprint: Mapping[str, Any]) -> str:
    """The SHA-256 hex digest of the canonical JSON of `fingerprint` (as ``run.json`` stores it)."""
    return hashlib.sha256(canonical_json(fingerprint).encode("utf-8")).hexdigest()


def _shown(value: Any, limit: int = 60) -> str:
    """A JSON value as a message shows it (JSON text, long ones shortened)."""
    text = json.dumps(value, sort_keys=True)
    return text if len(text) <= limit else text[: limit - 3] + "..."


def _names(names: list[str], limit: int = 3) -> str:
    """A few file names for a message ("a, b, c and 2 more")."""
    names = sorted(names)
    if len(names) <= limit:
        return ", ".join(names)
    return f"{', '.join(names[:limit])} and {len(names) - limit} more"


#: the run directories this process holds the lock of (their real paths -> the open descriptor)
_HELD: dict[str, int] = {}


def _lock(directory: Path) -> None:
    """Hold the lock of the run directory for the rest of the process: an exclusive advisory
    lock (``flock``) on the directory itself, so that two runs (two ``--resume`` of one run, a
    resume and an ``--overwrite``) never write one directory at once; ResumeError if another
    process holds it.  No file is created; the lock goes with the process.  Where ``fcntl`` is
    missing (not POSIX) nothing is locked."""
    try:
        import fcntl
    except ImportError:  # pragma: no cover - not POSIX
        return
    key = os.path.realpath(directory)
    if key in _HELD:
        return
    try:
        fd = os.open(directory, os.O_RDONLY)
    except OSError as exc:
        raise OutputError(f"cannot open {directory} to lock it: {_reason(exc)}") from None
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        os.close(fd)
        raise ResumeError(f"{directory} is in use by another pmp-shoot run (it holds the directory's lock); "
                          "wait for it to finish or stop it") from None
    _HELD[key] = fd


class RunDirectory:
    """The output directory of a long run, identified by a fingerprint of its settings.

    `fingerprint` maps setting names to JSON-able values (the settings a continued run must
    share); `files` are the names of the files the run writes in the directory (besides
    ``run.json``); `resume` and `overwrite` are the ``--resume`` and ``--overwrite`` options.
    Nothing happens on disk until `prepare`.
    """

    def __init__(self, directory: PathLike, fingerprint: Mapping[str, Any], *,
                 files: Iterable[str], resume: bool, overwrite: bool) -> None:
        if resume and overwrite:
            raise InputError("--resume and --overwrite cannot be given together")
        if not isinstance(fingerprint, Mapping):
            raise TypeError(f"a fingerprint must be a mapping, not {type(fingerprint).__name__}")
        names = tuple(files)
        for name in names:
            if not name or name in (".", "..") or "/" in name or os.sep in name:
                raise ValueError(f"a run file must be a plain file name, not {name!r}")
        self.directory = Path(directory)
        # the fingerprint as JSON stores it (tuples -> lists, numpy -> Python, NaN -> null),
        # keys in the caller's order
        self.fingerprint: dict[str, Any] = json.loads(
            json.dumps(jsonable(dict(fingerprint)), allow_nan=False))
        self.files: tuple[str, ...] = tuple(dict.fromkeys(n for n in names if n != RUN_FILE))
        self.resume = resume
        self.overwrite = overwrite
        own = "|".join(re.escape(n) for n in (RUN_FILE, *self.files))
        self._temporary = re.compile(rf"\.(?:{own})\.tmp-\d+-[0-9a-f]+.*\Z", re.DOTALL)

    @property
    def run_file(self) -> Path:
        """The path of ``run.json``."""
        return self.directory / RUN_FILE

    def path(self, name: str) -> Path:
        """The path of the run file `name` in the directory."""
        return self.directory / name

    def record(self) -> dict[str, Any]:
        """The content of ``run.json`` for this run (schema, fingerprint, its SHA-256)."""
        return {"schema": RUN_SCHEMA, "fingerprint": self.fingerprint,
                "sha256": fingerprint_digest(self.fingerprint)}

    def prepare(self) -> Path:
        """Make the directory ready for the run and return it.

        A new run (no `resume`): a missing directory is created, an empty one is used; one
        that is not empty raises `ResumeError` unless `overwrite`, which removes ``run.json``
        and the run's `files` (never other files); then ``run.json`` is written atomically.
        A resumed run: ``run.json`` must exist, be intact (schema, SHA-256 of its fingerprint)
        and record the same value for every key of the new fingerprint (compared as JSON
        stores them), else `ResumeError`; nothing in the directory is modified.  Either way the
        process then holds the directory's lock (`_lock`): a second run on it is refused.
        """
        if self.resume:
            self._check_resume()
        else:
            self._prepare_new()
        return self.directory

    # -- a new run ----------------------------------------------------------------------------

    def _is_own(self, name: str) -> bool:
        """Whether `name` is a file of the run (or a temporary file left by writing one)."""
        return name == RUN_FILE or name in self.files or bool(self._temporary.match(name))

    def _prepare_new(self) -> None:
        d = self.directory
        try:
            st = os.stat(d)
        except FileNotFoundError:
            st = None
        except OSError as exc:
            raise ResumeError(f"cannot examine {d}: {_reason(exc)}") from None
        if st is None:
            try:
                d.mkdir()
            except OSError as exc:
                raise OutputError(f"cannot create the directory {d}: {_reason(exc)}") from None
            _lock(d)
        elif not stat.S_ISDIR(st.st_mode):
            raise ResumeError(f"{d} exists and is not a directory")
        else:
            _lock(d)                   # before looking into it (another run may be writing it)
            try:
                entries = os.listdir(d)
            except OSError as exc:
                raise ResumeError(f"cannot list {d}: {_reason(exc)}") from None
            own = [n for n in entries if self._is_own(n)]
            other = [n for n in entries if not self._is_own(n)]
            if entries and not self.overwrite:
                if own:
                    holds = f"run files: {_names(own)}"
                    if other:
                        holds += f"; other files: {_names(other)}"
                    raise ResumeError(f"{d} is not empty (it holds {holds}); use --resume to "
                                      f"continue the run in it or --overwrite to replace it")
                raise ResumeError(f"{d} is not empty (it holds other files: {_names(other)}); "
                                  f"choose a new or empty directory, or use --overwrite to write "
                                  f"the run into it (other files are kept)")
            self._remove_own(own)
        write_json(self.run_file, self.record())

    def _remove_own(self, own: list[str]) -> None:
        """Remove the run's files `own` (``run.json`` first); others are never touched."""
        d = self.directory
        for name in own:
            mode = os.lstat(d / name).st_mode
            if not (stat.S_ISREG(mode) or stat.S_ISLNK(mode)):
                raise ResumeError(f"cannot replace the run in {d}: {name} is not a regular file")
        for name in sorted(own, key=lambda n: n != RUN_FILE):
            try:
                os.unlink(d / name)
            except FileNotFoundError:
                pass
            except OSError as exc:
                raise OutputError(f"cannot remove {d / name}: {_reason(exc)}") from None

    # -- a resumed run ------------------------------------------------------------------------

    def _check_resume(self) -> None:
        d = self.directory
        if not d.exists():
            raise ResumeError(f"nothing to resume in {d}: it does not exist")
        if not d.is_dir():
            raise ResumeError(f"nothing to resume in {d}: it is not a directory")
        _lock(d)                       # before reading it: one run writes a directory at a time
        run_file = self.run_file
        if not run_file.exists() and not run_file.is_symlink():
            raise ResumeError(f"nothing to resume in {d}: no {RUN_FILE}")

        def corrupt(reason: str) -> ResumeError:
            return ResumeError(f"--resume: {run_file} is corrupt ({reason}); "
                               f"the run cannot be resumed")

        try:
            stored = load_object(run_file)
        except JsonProblem as exc:
            raise corrupt(exc.reason) from None
        schema = stored.get("schema")
        if schema != RUN_SCHEMA:
            if isinstance(schema, str) and schema.startswith("pmp_shoot.run/"):
                raise ResumeError(f"--resume: {run_file} was written by another version of "
                                  f"pmp_shoot (schema {schema}, not {RUN_SCHEMA}); "
                                  f"the run cannot be resumed")
            raise corrupt(f"schema {_shown(schema)}, not {RUN_SCHEMA}")
        old = stored.get("fingerprint")
        digest = stored.get("sha256")
        if not isinstance(old, dict):
            raise corrupt("no fingerprint object")
        if not isinstance(digest, str):
            raise corrupt("no sha256 string")
        try:  # `old` is parsed JSON already: canonical text without `jsonable`
            text = json.dumps(old, sort_keys=True, separators=(",", ":"), allow_nan=False)
        except ValueError:  # NaN or Infinity literals: never written by pmp_shoot
            text = None
        actual = None if text is None else hashlib.sha256(text.encode("utf-8")).hexdigest()
        if actual != digest.lower():
            raise corrupt("its sha256 does not match its fingerprint")

        differences = []
        for key, value in self.fingerprint.items():
            if key not in old:
                differences.append(f"no {key}, not {key} = {_shown(value)}")
            elif canonical_json(old[key]) != canonical_json(value):
                differences.append(f"{key} = {_shown(old[key])}, not {_shown(value)}")
        if differences:
            message = f"--resume: the run in {d} was made with {differences[0]}"
            if len(differences) > 1:
                message += f" (and {'; '.join(differences[1:])})"
            raise ResumeError(message)
