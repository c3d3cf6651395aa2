"""Files: JSON conversion, atomic writes, and the one reader of JSON objects.

Writes are atomic: the text goes to a temporary file in the target's directory, is flushed and
fsync'ed, and only then renamed onto the target (`os.replace`), so a reader sees either the
previous file or the complete new one, never a partial file.  A failed write raises
`OutputError` and leaves no temporary file behind.

Reads go through `read_json_object` / `read_json_text`, which check the size, the encoding, the
syntax, the nesting depth (before parsing, without recursion) and the top-level type, and raise
`GuessError` with a one-line message naming what was read.
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import re
import secrets
import stat
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import GuessError, OutputError

__all__ = ["MAX_JSON_BYTES", "MAX_JSON_DEPTH", "atomic_output", "jsonable", "read_json_object",
           "read_json_text", "remove_stale", "write_json", "write_text"]

MAX_JSON_BYTES = 64 * 1024 * 1024
"""Default largest JSON file `read_json_object` reads (64 MiB)."""

MAX_JSON_DEPTH = 64
"""Default deepest nesting of arrays and objects `read_json_object` accepts."""

PathLike = str | os.PathLike[str]


# --------------------------------------------------------------------------------------------
# conversion

def _json_key(key: object) -> str:
    """A dictionary key as `json.dumps` would spell it (``True`` -> ``"true"``, others `str`)."""
    if key is None:
        return "null"
    if isinstance(key, bool | np.bool_):
        return "true" if key else "false"
    if isinstance(key, np.generic):
        key = key.item()
    return key if isinstance(key, str) else str(key)


def jsonable(obj: Any) -> Any:
    """`obj` with every part `json.dumps(allow_nan=False)` cannot take converted.

    Dictionaries become dictionaries with string keys (spelled as `json` spells them), lists and
    tuples become lists, numpy arrays become (nested) lists, numpy scalars and ``bool_`` become
    Python numbers and booleans, and non-finite floats (NaN, +-inf) become ``None``; the
    conversion recurses into every container.  Any other object (a string, ``None``, a
    dataclass instance, ...) is returned unchanged: nothing is converted implicitly, so an
    unsupported object still makes `json.dumps` raise `TypeError`.
    """
    if isinstance(obj, dict):
        return {_json_key(k): jsonable(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return jsonable(obj.tolist())
    if isinstance(obj, np.bool_):
        return bool(obj)
    if isinstance(obj, np.integer):
        return int(obj)
    if isinstance(obj, np.floating):
        obj = float(obj)
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    return obj


# --------------------------------------------------------------------------------------------
# writing

def _reason(exc: OSError) -> str:
    """The one-line reason of an `OSError` (its ``strerror`` when it has one)."""
    text = exc.strerror or str(exc) or type(exc).__name__
    return " ".join(str(text).split())


def _temporary_name(path: Path, suffix: str = "") -> Path:
    """A fresh temporary path next to `path`: ``.{name}.tmp-{pid}-{random}{suffix}``."""
    return path.with_name(f".{path.name}.tmp-{os.getpid()}-{secrets.token_hex(4)}{suffix}")


def _discard(path: Path) -> None:
    """Remove `path` if it exists, ignoring every failure (cleanup of a temporary file)."""
    with contextlib.suppress(OSError):
        os.unlink(path)


def _sync_directory(directory: Path) -> None:
    """fsync `directory` so a rename in it survives a crash (best effort, never raises)."""
    try:
        fd = os.open(directory, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def _through_links(path: PathLike) -> Path:
    """The file a write to ``path`` replaces: ``path`` itself, or where its symbolic link points
    (a chain resolved, a dangling link's target created) -- the rename of an atomic write must
    not replace the link by a file."""
    p = Path(path)
    return Path(os.path.realpath(p)) if p.is_symlink() else p


def _write_bytes(path: PathLike, data: bytes) -> None:
    """Write `data` to `path` atomically (temporary file, fsync, `os.replace`), through a
    symbolic link onto its target."""
    target = _through_links(path)
    tmp = _temporary_name(target)
    try:
        fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666)
        with open(fd, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, target)
    except OSError as exc:
        _discard(tmp)
        raise OutputError(f"cannot write {target}: {_reason(exc)}") from None
    except BaseException:
        _discard(tmp)
        raise
    _sync_directory(target.parent)


def write_text(path: PathLike, text: str) -> None:
    """Replace the file `path` by `text` (UTF-8, written as given) atomically.

    Raises `OutputError` ("cannot write {path}: {reason}") when the file cannot be written; the
    previous file, if any, is then left unchanged and no temporary file remains.
    """
    _write_bytes(path, text.encode("utf-8"))


def write_json(path: PathLike, obj: Any, *, indent: int | None = 2) -> None:
    """Replace the file `path` by the JSON text of `jsonable(obj)` and a newline, atomically.

    The text is strict JSON (``allow_nan=False``; non-finite floats were turned into ``null``
    by `jsonable`).  An object JSON cannot represent raises `TypeError` before any file is
    touched; a failed write raises `OutputError` as `write_text` does.
    """
    text = json.dumps(jsonable(obj), indent=indent, allow_nan=False)
    _write_bytes(path, (text + "\n").encode("utf-8"))


@contextlib.contextmanager
def atomic_output(path: PathLike) -> Iterator[Path]:
    """Context manager for a file written by someone else (e.g. matplotlib's ``savefig``).

    Yields a temporary path in the directory of `path` with the same suffix (so a writer that
    infers the format from the name sees the right one).  When the block exits normally the
    temporary file is fsync'ed and renamed onto `path`; when it raises, the temporary file is
    removed and the exception propagates (an `OSError` as `OutputError`), leaving any previous
    `path` unchanged.  A block that writes nothing raises `OutputError`.
    """
    target = _through_links(path)
    tmp = _temporary_name(target, target.suffix)
    try:
        yield tmp
        if not tmp.is_file():
            raise OutputError(f"cannot write {target}: nothing was written")
        with open(tmp, "rb+") as fh:
            os.fsync(fh.fileno())
        os.replace(tmp, target)
    except OutputError:
        _discard(tmp)
        raise
    except OSError as exc:
        _discard(tmp)
        raise OutputError(f"cannot write {target}: {_reason(exc)}") from None
    except BaseException:
        _discard(tmp)
        raise
    _sync_directory(target.parent)


def remove_stale(path: PathLike) -> None:
    """Remove the result file `path` left by an earlier run, if there is one.

    Used when a run fails, so that no earlier result remains looking current.  A missing path
    is fine; only a regular file or a symbolic link is removed (never a directory or a device
    such as ``/dev/null``).  Raises `OutputError` when the file exists but cannot be removed.
    """
    target = Path(path)
    try:
        mode = os.lstat(target).st_mode
    except FileNotFoundError:
        return
    except OSError as exc:
        raise OutputError(f"cannot remove the stale result {target}: {_reason(exc)}") from None
    if not (stat.S_ISREG(mode) or stat.S_ISLNK(mode)):
        return
    try:
        os.unlink(target)
    except FileNotFoundError:
        return
    except OSError as exc:
        raise OutputError(f"cannot remove the stale result {target}: {_reason(exc)}") from None


# --------------------------------------------------------------------------------------------
# reading

class JsonProblem(ValueError):
    """Why a text is not a usable JSON object (internal; the public readers wrap it).

    ``reason`` is a one-line noun phrase ("invalid JSON (...)"); ``syntax`` is true when the
    text is not JSON at all (invalid, not UTF-8, too deep) and false when it is JSON of the
    wrong type (a JSONL reader tells a torn write from a corrupt line by it).
    """

    def __init__(self, reason: str, *, syntax: bool = True) -> None:
        super().__init__(reason)
        self.reason = reason
        self.syntax = syntax


# A JSON string (with its escapes, possibly unterminated) or one bracket.  Strings are matched
# whole so brackets inside them are skipped; everything else (numbers, literals, blanks) never
# matches and is skipped by `finditer` at C speed.
_TOKENS = re.compile(r'"[^"\\]*(?:\\.[^"\\]*)*"?|[\[\]{}]', re.DOTALL)

_TYPE_NAMES = {list: "an array", str: "a string", int: "a number", float: "a number",
               bool: "a boolean", type(None): "null"}


def _kind(value: object) -> str:
    """How a parsed JSON value is called in messages ("an array", "a number", ...)."""
    return _TYPE_NAMES.get(type(value), type(value).__name__)


def json_depth_exceeds(text: str, max_depth: int) -> bool:
    """Whether arrays/objects in `text` nest deeper than `max_depth` (iterative scan).

    The scan counts brackets outside strings without recursion or parsing, so it is safe (and
    fast) on any input, including text `json.loads` could not parse without a `RecursionError`.
    """
    depth = 0
    for match in _TOKENS.finditer(text):
        token = match.group()
        if token in "[{":
            depth += 1
            if depth > max_depth:
                return True
        elif token in "]}":
            depth -= 1
        # a string token: skipped
    return False


def parse_object(text: str, *, max_depth: int = MAX_JSON_DEPTH) -> dict[str, Any]:
    """The JSON object `text` holds; raises `JsonProblem` with a one-line reason otherwise."""
    if json_depth_exceeds(text, max_depth):
        raise JsonProblem(f"arrays/objects nested deeper than {max_depth} levels")
    try:
        value = json.loads(text)
    except json.JSONDecodeError as exc:
        raise JsonProblem(f"invalid JSON ({exc.msg}: line {exc.lineno} column {exc.colno})") \
            from None
    except (ValueError, RecursionError) as exc:  # e.g. an integer too long to convert
        raise JsonProblem(f"invalid JSON ({' '.join(str(exc).split())})") from None
    if not isinstance(value, dict):
        raise JsonProblem(f"{_kind(value)}, not a JSON object", syntax=False)
    return value


def decode_utf8(data: bytes) -> str:
    """`data` decoded as UTF-8 (a leading byte-order mark dropped); `JsonProblem` if it is not."""
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise JsonProblem(f"not UTF-8 text (byte 0x{data[exc.start]:02x} at offset {exc.start})") \
            from None


_FILE_TYPES = ((stat.S_ISDIR, "a directory"), (stat.S_ISCHR, "a character device"),
               (stat.S_ISBLK, "a block device"), (stat.S_ISFIFO, "a FIFO"),
               (stat.S_ISSOCK, "a socket"))


def file_type(mode: int) -> str:
    """What a non-regular file of `st_mode` `mode` is, for messages ("a directory", ...)."""
    for test, name in _FILE_TYPES:
        if test(mode):
            return name
    return "not a regular file"


def _size_text(n: int) -> str:
    """`n` bytes in words ("64 MiB", "1000 bytes")."""
    for unit, size in (("GiB", 1 << 30), ("MiB", 1 << 20), ("KiB", 1 << 10)):
        if n >= size and n % size == 0:
            return f"{n // size} {unit}"
    return f"{n} bytes"


def load_object(path: PathLike, *, max_bytes: int = MAX_JSON_BYTES,
                max_depth: int = MAX_JSON_DEPTH) -> dict[str, Any]:
    """The JSON object in the file `path`; raises `JsonProblem` with a one-line reason otherwise."""
    try:
        st = os.stat(path)
    except FileNotFoundError:
        raise JsonProblem("no such file") from None
    except NotADirectoryError:
        raise JsonProblem("no such file (a part of the path is a file)") from None
    except OSError as exc:
        raise JsonProblem(f"cannot be read ({_reason(exc)})") from None
    if not stat.S_ISREG(st.st_mode):
        raise JsonProblem(f"not a regular file ({file_type(st.st_mode)})")
    too_large = f"larger than {_size_text(max_bytes)}"
    if st.st_size > max_bytes:
        raise JsonProblem(f"{too_large} ({st.st_size} bytes)")
    try:
        with open(path, "rb") as fh:
            data = fh.read(max_bytes + 1)
    except OSError as exc:
        raise JsonProblem(f"cannot be read ({_reason(exc)})") from None
    if len(data) > max_bytes:  # grew since the stat
        raise JsonProblem(too_large)
    return parse_object(decode_utf8(data), max_depth=max_depth)


def read_json_object(path: PathLike, what: str, *, max_bytes: int = MAX_JSON_BYTES,
                     max_depth: int = MAX_JSON_DEPTH) -> dict[str, Any]:
    """The JSON object stored in the file `path` (`what` names it in messages, e.g. "guess file").

    Raises `GuessError` ("{what} {path}: {reason}") when the file is missing, is not a regular
    file (a directory, a device, a FIFO: never opened), is larger than `max_bytes`, is not
    UTF-8, is not valid JSON (the message gives line and column), nests arrays/objects deeper
    than `max_depth` (checked before parsing, so a pathological file cannot exhaust the
    recursion limit), or holds JSON that is not an object.  NaN and Infinity literals are
    accepted, as `json.loads` accepts them.
    """
    try:
        return load_object(path, max_bytes=max_bytes, max_depth=max_depth)
    except JsonProblem as exc:
        raise GuessError(f"{what} {path}: {exc.reason}") from None


def read_json_text(text: str, what: str, *, max_bytes: int = MAX_JSON_BYTES,
                   max_depth: int = MAX_JSON_DEPTH) -> dict[str, Any]:
    """The JSON object the string `text` holds (`what` names it, e.g. "points.jsonl line 3").

    The same checks as `read_json_object` (size counted in UTF-8 bytes, depth, syntax, type);
    raises `GuessError` ("{what}: {reason}").
    """
    # a character takes at most 4 UTF-8 bytes: encode only when the text may be too large
    size = len(text.encode("utf-8", "surrogatepass")) if len(text) * 4 > max_bytes else len(text)
    if size > max_bytes:
        raise GuessError(f"{what}: larger than {_size_text(max_bytes)} ({size} bytes)")
    try:
        return parse_object(text, max_depth=max_depth)
    except JsonProblem as exc:
        raise GuessError(f"{what}: {exc.reason}") from None
