"""pmp_shoot.io: atomic writes, checked JSON reads, output-path checks, JSONL stores, run dirs."""

from __future__ import annotations

import ast
import dataclasses
import errno
import hashlib
import json
import math
import os
import stat
from pathlib import Path

import numpy as np
import pytest

from pmp_shoot.errors import GuessError, InputError, OutputError, ResumeError
from pmp_shoot.io import (
    FIGURE_FORMATS,
    RUN_SCHEMA,
    JsonlStore,
    RunDirectory,
    atomic_output,
    canonical_json,
    check_distinct,
    check_output,
    fingerprint_digest,
    jsonable,
    read_json_object,
    read_json_text,
    remove_stale,
    write_json,
    write_text,
)
from pmp_shoot.io import files as io_files
from pmp_shoot.io import store as io_store

IO_DIR = Path(io_files.__file__).parent
IS_ROOT = hasattr(os, "geteuid") and os.geteuid() == 0


def leftovers(directory: Path) -> list[str]:
    """Temporary or probe files left in `directory`."""
    return sorted(p.name for p in directory.iterdir() if ".tmp-" in p.name or "probe" in p.name)


def one_line(exc: BaseException) -> str:
    text = str(exc)
    assert "\n" not in text
    return text


# --------------------------------------------------------------------------------------------
# module hygiene

@pytest.mark.parametrize("module", sorted(p.name for p in IO_DIR.glob("*.py")))
def test_io_imports_only_stdlib_numpy_and_errors(module):
    tree = ast.parse((IO_DIR / module).read_text())
    for node in tree.body:  # module level only: matplotlib must never be imported there
        if isinstance(node, ast.Import):
            for alias in node.names:
                assert alias.name.split(".")[0] not in ("matplotlib", "pmp_shoot", "scipy"), alias.name
        elif isinstance(node, ast.ImportFrom):
            if node.level == 2:
                assert node.module == "errors", node.module
            elif node.level == 0:
                assert node.module.split(".")[0] not in ("matplotlib", "pmp_shoot", "scipy")


# --------------------------------------------------------------------------------------------
# jsonable

@dataclasses.dataclass
class _Point:
    x: float


@pytest.mark.parametrize("value, expected", [
    (np.array([[1.0, 2.0], [3.0, np.nan]]), [[1.0, 2.0], [3.0, None]]),
    (np.float64(1.5), 1.5),
    (np.float32(0.5), 0.5),
    (np.int64(7), 7),
    (np.bool_(True), True),
    (float("nan"), None),
    (float("inf"), None),
    (-math.inf, None),
    ((1, (2, 3)), [1, [2, 3]]),
    ({1: "a", False: "b", None: "c", np.int64(2): "d"}, {"1": "a", "false": "b", "null": "c", "2": "d"}),
    ({"a": {"b": [np.float64(np.inf), np.int32(3)]}}, {"a": {"b": [None, 3]}}),
    ("text", "text"),
    (None, None),
    (np.array(2.5), 2.5),
])
def test_jsonable_converts(value, expected):
    out = jsonable(value)
    assert out == expected
    json.dumps(out, allow_nan=False)  # strict JSON now


def test_jsonable_leaves_other_objects_unchanged():
    p = _Point(1.0)
    assert jsonable(p) is p
    assert jsonable({"p": p})["p"] is p
    with pytest.raises(TypeError):
        write_json(os.devnull, {"p": p})


def test_jsonable_types_are_python():
    out = jsonable({"a": np.arange(3), "b": np.float64(2.0)})
    assert all(type(v) is int for v in out["a"])
    assert type(out["b"]) is float


# --------------------------------------------------------------------------------------------
# atomic writes

def test_write_json_writes_strict_json_with_newline(tmp_path):
    f = tmp_path / "r.json"
    write_json(f, {"a": np.array([1.0, np.nan]), "b": (1, 2)})
    text = f.read_text()
    assert text.endswith("}\n")
    assert json.loads(text) == {"a": [1.0, None], "b": [1, 2]}
    assert "NaN" not in text
    assert leftovers(tmp_path) == []


def test_write_json_indent(tmp_path):
    f = tmp_path / "r.json"
    write_json(f, {"a": 1}, indent=None)
    assert f.read_text() == '{"a": 1}\n'


def test_write_text_replaces_file(tmp_path):
    f = tmp_path / "r.txt"
    f.write_text("old")
    write_text(f, "new é\n")
    assert f.read_bytes() == "new é\n".encode()
    assert leftovers(tmp_path) == []


def _boom(*args, **kwargs):
    raise OSError(errno.ENOSPC, "No space left on device")


@pytest.mark.parametrize("target, exc", [
    ("os.replace", OutputError),
    ("os.fsync", OutputError),
    ("json.dumps", OSError),
])
def test_failed_write_keeps_previous_file(tmp_path, monkeypatch, target, exc):
    f = tmp_path / "r.json"
    f.write_bytes(b'{"previous": true}\n')
    module, name = target.split(".")
    monkeypatch.setattr(getattr(io_files, module), name, _boom)
    with pytest.raises(exc) as info:
        write_json(f, {"new": 1})
    monkeypatch.undo()
    assert f.read_bytes() == b'{"previous": true}\n'
    assert leftovers(tmp_path) == []
    if exc is OutputError:
        assert one_line(info.value) == f"cannot write {f}: No space left on device"


def test_failed_write_midway_keeps_previous_file(tmp_path, monkeypatch):
    """The temporary file is being written when the failure happens."""
    f = tmp_path / "r.txt"
    f.write_bytes(b"previous")
    real_fsync = os.fsync

    def fsync(fd):
        real_fsync(fd)
        raise OSError(errno.EIO, "Input/output error")

    monkeypatch.setattr(io_files.os, "fsync", fsync)
    with pytest.raises(OutputError, match="Input/output error"):
        write_text(f, "x" * 100_000)
    monkeypatch.undo()
    assert f.read_bytes() == b"previous"
    assert leftovers(tmp_path) == []


def test_unserializable_keeps_previous_file(tmp_path):
    f = tmp_path / "r.json"
    f.write_bytes(b"{}\n")
    with pytest.raises(TypeError):
        write_json(f, {"x": object()})
    assert f.read_bytes() == b"{}\n"
    assert leftovers(tmp_path) == []


@pytest.mark.parametrize("make", ["missing", "directory"])
def test_write_to_impossible_path_is_output_error(tmp_path, make):
    f = tmp_path / "missing" / "r.json" if make == "missing" else tmp_path
    if make == "directory":
        f = tmp_path / "d"
        f.mkdir()
    with pytest.raises(OutputError, match=r"^cannot write .*: "):
        write_json(f, {})
    assert isinstance(OutputError("x"), OSError)


def test_atomic_output_same_suffix_and_rename(tmp_path):
    f = tmp_path / "fig.pdf"
    f.write_bytes(b"old")
    with atomic_output(f) as tmp:
        assert tmp.parent == tmp_path
        assert tmp.suffix == ".pdf"
        assert tmp != f
        assert not tmp.exists()
        tmp.write_bytes(b"new")
        assert f.read_bytes() == b"old"
    assert f.read_bytes() == b"new"
    assert leftovers(tmp_path) == []


def test_atomic_output_failure_removes_temporary(tmp_path):
    f = tmp_path / "fig.png"
    f.write_bytes(b"old")
    with pytest.raises(RuntimeError, match="plot failed"), atomic_output(f) as tmp:
        tmp.write_bytes(b"partial")
        raise RuntimeError("plot failed")
    assert f.read_bytes() == b"old"
    assert leftovers(tmp_path) == []


def test_atomic_output_oserror_becomes_output_error(tmp_path):
    f = tmp_path / "fig.png"
    with pytest.raises(OutputError, match="cannot write .*fig.png: Read-only file system"), \
            atomic_output(f) as tmp:
        tmp.write_bytes(b"partial")
        raise OSError(errno.EROFS, "Read-only file system")
    assert not f.exists()
    assert leftovers(tmp_path) == []


def test_atomic_output_nothing_written(tmp_path):
    f = tmp_path / "fig.svg"
    with pytest.raises(OutputError, match="nothing was written"), atomic_output(f):
        pass
    assert not f.exists()


def test_atomic_output_with_matplotlib_savefig(tmp_path):
    matplotlib = pytest.importorskip("matplotlib")
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots()
    ax.plot([0, 1], [0, 1])
    f = tmp_path / "fig.svg"
    with atomic_output(f) as tmp:
        fig.savefig(tmp)
    plt.close(fig)
    assert f.read_text().lstrip().startswith("<?xml")
    assert leftovers(tmp_path) == []


# --------------------------------------------------------------------------------------------
# remove_stale

def test_remove_stale(tmp_path):
    f = tmp_path / "r.json"
    f.write_text("{}")
    remove_stale(f)
    assert not f.exists()
    remove_stale(f)  # missing: fine
    remove_stale(tmp_path / "no" / "such" / "file")


def test_remove_stale_leaves_directories_and_fifos(tmp_path):
    d = tmp_path / "d"
    d.mkdir()
    fifo = tmp_path / "fifo"
    os.mkfifo(fifo)
    remove_stale(d)
    remove_stale(fifo)
    assert d.is_dir()
    assert stat.S_ISFIFO(os.lstat(fifo).st_mode)


# --------------------------------------------------------------------------------------------
# read_json_object / read_json_text

def _file(tmp_path: Path, data: bytes | str) -> Path:
    f = tmp_path / "in.json"
    f.write_bytes(data if isinstance(data, bytes) else data.encode())
    return f


def test_read_json_object_valid(tmp_path):
    assert read_json_object(_file(tmp_path, '{"a": [1, 2]}'), "guess file") == {"a": [1, 2]}
    assert read_json_object(_file(tmp_path, '\ufeff{"a": 1}'), "guess file") == {"a": 1}  # BOM


@pytest.mark.parametrize("content, kwargs, message", [
    (b"\xff\xfe{}", {}, "not UTF-8 text (byte 0xff at offset 0)"),
    (b'{"a": 1,\n "b": }', {}, "invalid JSON (Expecting value: line 2 column 7)"),
    (b"", {}, "invalid JSON (Expecting value: line 1 column 1)"),
    (b"[1, 2]", {}, "an array, not a JSON object"),
    (b'"text"', {}, "a string, not a JSON object"),
    (b"3", {}, "a number, not a JSON object"),
    (b"null", {}, "null, not a JSON object"),
    (b'{"a": [[[1]]]}', {"max_depth": 3}, "nested deeper than 3 levels"),
    (b'{"a": 12345678901}', {"max_bytes": 10}, "larger than 10 bytes (18 bytes)"),
    (b"[" * 100_000 + b"]" * 100_000, {}, "nested deeper than 64 levels"),
    (b'{"a": ' + b"[" * 100_000, {}, "nested deeper than 64 levels"),
])
def test_read_json_object_rejects(tmp_path, content, kwargs, message):
    f = _file(tmp_path, content)
    with pytest.raises(GuessError) as info:
        read_json_object(f, "guess file", **kwargs)
    assert one_line(info.value).startswith(f"guess file {f}: ")
    assert message in str(info.value)


def test_read_json_object_deep_nesting_is_not_recursion_error(tmp_path):
    f = _file(tmp_path, '{"x": ' + "[" * 100_000 + "]" * 100_000 + "}")
    with pytest.raises(GuessError, match="nested deeper than 64 levels"):
        read_json_object(f, "extremal file")
    # the limit can be raised; json.loads itself would then be reached (and be fine at 200)
    g = _file(tmp_path, '{"x": ' + "[" * 200 + "]" * 200 + "}")
    assert read_json_object(g, "extremal file", max_depth=300)["x"]


def test_read_json_object_brackets_in_strings_do_not_count(tmp_path):
    f = _file(tmp_path, json.dumps({"s": "[[[[{{{{\\\"[[[[", "t": ["]]]]"]}))
    assert read_json_object(f, "guess file", max_depth=2)["t"] == ["]]]]"]


@pytest.mark.parametrize("make, message", [
    ("missing", "no such file"),
    ("directory", "not a regular file (a directory)"),
    ("fifo", "not a regular file (a FIFO)"),
    ("devnull", "not a regular file (a character device)"),
    ("under_file", "no such file (a part of the path is a file)"),
])
def test_read_json_object_bad_paths(tmp_path, make, message):
    path = {"missing": tmp_path / "missing.json", "directory": tmp_path,
            "fifo": tmp_path / "fifo", "devnull": Path(os.devnull),
            "under_file": tmp_path / "in.json" / "x.json"}[make]
    if make == "fifo":
        os.mkfifo(path)  # must not block: never opened
    if make == "under_file":
        _file(tmp_path, "{}")
    with pytest.raises(GuessError) as info:
        read_json_object(path, "--guess")
    assert one_line(info.value) == f"--guess {path}: {message}"


@pytest.mark.skipif(IS_ROOT, reason="root reads files whatever their mode")
def test_read_json_object_unreadable(tmp_path):
    f = _file(tmp_path, "{}")
    f.chmod(0)
    with pytest.raises(GuessError, match="cannot be read"):
        read_json_object(f, "guess file")


@pytest.mark.parametrize("text, message", [
    ("[" * 100_000, "nested deeper than 64 levels"),
    ('{"a": }', "invalid JSON (Expecting value: line 1 column 7)"),
    ("[]", "an array, not a JSON object"),
    ('{"a": "' + "é" * 10 + '"}', "larger than 16 bytes"),
])
def test_read_json_text_rejects(text, message):
    kwargs = {"max_bytes": 16} if "larger" in message else {}
    with pytest.raises(GuessError) as info:
        read_json_text(text, "points.jsonl line 3", **kwargs)
    assert one_line(info.value).startswith("points.jsonl line 3: ")
    assert message in str(info.value)


def test_read_json_text_valid():
    assert read_json_text('{"a": [1, {"b": null}]}', "line") == {"a": [1, {"b": None}]}


def test_guess_error_is_input_error():
    assert issubclass(GuessError, InputError) and issubclass(ResumeError, InputError)


# --------------------------------------------------------------------------------------------
# check_output / check_distinct

@pytest.mark.parametrize("path, kind, message", [
    ("/proc/x.json", "json", "is under /proc, a system directory"),
    ("/sys/x.json", "json", "is under /sys, a system directory"),
    ("/dev/x.json", "file", "is under /dev, a system directory"),
    ("/proc/pmp_run", "directory", "is under /proc, a system directory"),
    ("/dev/full", "json", "/dev/full is a character device, not a regular file"),
    ("/dev/null", "file", "/dev/null is a character device, not a regular file"),
])
def test_check_output_system_paths(path, kind, message):
    with pytest.raises(InputError) as info:
        check_output(path, "--json", kind=kind)
    assert one_line(info.value).startswith(f"--json {path}")
    assert message in str(info.value)


@pytest.mark.parametrize("make, kind, message", [
    ("directory", "json", "is a directory, not a file"),
    ("directory", "figure", "is a directory, not a file"),
    ("missing_dir", "json", "the directory {tmp}/nope does not exist"),
    ("missing_dir", "directory", "the directory {tmp}/nope does not exist"),
    ("under_file", "json", "{tmp}/plain.txt is not a directory"),
    ("under_file_deep", "json", "does not exist (a part of it is a file)"),
    ("fifo", "file", "is a FIFO, not a regular file"),
    ("file_as_dir", "directory", "exists and is not a directory"),
])
def test_check_output_bad_paths(tmp_path, make, kind, message):
    (tmp_path / "plain.txt").write_text("x")
    (tmp_path / "out.png").mkdir()
    os.mkfifo(tmp_path / "fifo")
    path = {"directory": tmp_path / "out.png", "missing_dir": tmp_path / "nope" / "x.png",
            "under_file": tmp_path / "plain.txt" / "x.png",
            "under_file_deep": tmp_path / "plain.txt" / "a" / "x.png",
            "fifo": tmp_path / "fifo", "file_as_dir": tmp_path / "plain.txt"}[make]
    if make == "missing_dir" and kind == "directory":
        path = tmp_path / "nope" / "run"
    with pytest.raises(InputError) as info:
        check_output(path, "--plot", kind=kind)
    assert one_line(info.value).startswith(f"--plot {path}")
    assert message.format(tmp=tmp_path) in str(info.value)
    assert leftovers(tmp_path) == []


@pytest.mark.parametrize("name, message", [
    ("figure", "has no file extension; a figure needs one of png, pdf, svg"),
    ("figure.", "has no file extension"),
    ("figure.xyz", ".xyz is not a figure format; use one of png, pdf"),
    ("figure.json", ".json is not a figure format"),
])
def test_check_output_figure_suffix(tmp_path, name, message):
    with pytest.raises(InputError) as info:
        check_output(tmp_path / name, "--plot", kind="figure")
    assert message in one_line(info.value)
    assert "png" in str(info.value) and "(e.g. " in str(info.value)


@pytest.mark.parametrize("suffix", [*FIGURE_FORMATS, "PNG", "Pdf", "JPEG"])
def test_check_output_figure_formats_accepted(tmp_path, suffix):
    assert check_output(tmp_path / f"fig.{suffix}", "--plot", kind="figure") == \
        (tmp_path / f"fig.{suffix}").resolve()


def test_figure_formats_exactly():
    assert set(FIGURE_FORMATS) == {"png", "pdf", "svg", "eps", "ps", "jpg", "jpeg", "tif", "tiff",
                                   "webp", "pgf"}


@pytest.mark.parametrize("kind", ["file", "json", "figure"])
def test_check_output_good_file(tmp_path, monkeypatch, kind):
    monkeypatch.chdir(tmp_path)
    assert check_output("x.png", "--out", kind=kind) == tmp_path.resolve() / "x.png"
    (tmp_path / "x.png").write_text("old")  # an existing regular file may be replaced
    assert check_output("./x.png", "--out", kind=kind) == tmp_path.resolve() / "x.png"
    assert (tmp_path / "x.png").read_text() == "old"
    assert leftovers(tmp_path) == []


def test_check_output_follows_symlinks(tmp_path):
    (tmp_path / "real.json").write_text("{}")
    (tmp_path / "link.json").symlink_to(tmp_path / "real.json")
    assert check_output(tmp_path / "link.json", "--json") == (tmp_path / "real.json").resolve()
    os.symlink("/dev/full", tmp_path / "full.json")
    with pytest.raises(InputError, match="is a character device"):
        check_output(tmp_path / "full.json", "--json")


@pytest.mark.parametrize("make", ["missing", "empty"])
def test_check_output_good_directory(tmp_path, make):
    d = tmp_path / "run"
    if make == "empty":
        d.mkdir()
    assert check_output(d, "--out", kind="directory") == d.resolve()
    assert leftovers(tmp_path) == [] and (make == "missing") != d.exists()


def test_check_output_read_only_directory_probe(tmp_path, monkeypatch):
    """Works as root: the probe file cannot be created (a read-only file system)."""
    real_open = os.open

    def read_only_open(path, flags, *args):
        if Path(path).parent == tmp_path and flags & os.O_CREAT:
            raise OSError(errno.EROFS, "Read-only file system")
        return real_open(path, flags, *args)

    monkeypatch.setattr(os, "open", read_only_open)
    for kind, path in (("json", tmp_path / "x.json"), ("directory", tmp_path)):
        with pytest.raises(InputError) as info:
            check_output(path, "--json", kind=kind)
        assert one_line(info.value) == \
            f"--json {path}: cannot create files in {tmp_path} (Read-only file system)"


@pytest.mark.skipif(IS_ROOT, reason="root writes in a directory whatever its mode")
def test_check_output_read_only_directory_chmod(tmp_path):
    d = tmp_path / "ro"
    d.mkdir()
    d.chmod(0o500)
    try:
        with pytest.raises(InputError, match="cannot create files in"):
            check_output(d / "x.json", "--json")
    finally:
        d.chmod(0o700)


def test_check_output_empty_path_and_bad_kind(tmp_path):
    with pytest.raises(InputError, match="--json: the path is empty"):
        check_output("", "--json")
    with pytest.raises(ValueError, match="unknown output kind"):
        check_output(tmp_path / "x", "--json", kind="table")  # type: ignore[arg-type]


@pytest.mark.parametrize("outputs, message", [
    ({"--json": "x.json", "--plot": "x.json"}, "--json and --plot name the same file x.json"),
    ({"--json": "x.json", "--csv": "y.csv", "--plot": "./x.json"},
     "--json and --plot name the same file x.json"),
    ({"--json": "sub/../x.json", "--plot": "x.json"},
     "--json and --plot name the same file sub/../x.json"),
])
def test_check_distinct_rejects(tmp_path, monkeypatch, outputs, message):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "sub").mkdir()
    with pytest.raises(InputError) as info:
        check_distinct(outputs)
    assert one_line(info.value) == message


def test_check_distinct_accepts(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    check_distinct({"--json": "x.json", "--plot": "x.png", "--csv": None, "--other": None})
    check_distinct({})


def test_check_distinct_symlink(tmp_path):
    (tmp_path / "a.json").write_text("{}")
    (tmp_path / "b.json").symlink_to(tmp_path / "a.json")
    with pytest.raises(InputError, match="--json and --out name the same file"):
        check_distinct({"--json": tmp_path / "a.json", "--out": tmp_path / "b.json"})


# --------------------------------------------------------------------------------------------
# JsonlStore

def test_jsonl_roundtrip(tmp_path):
    s = JsonlStore(tmp_path / "p.jsonl")
    assert s.read() == [] and not s.torn  # missing
    s.append({"k": 0, "x": np.array([1.0, np.nan])})
    s.append({"k": 1, "text": "a\nb"})
    assert s.read() == [{"k": 0, "x": [1.0, None]}, {"k": 1, "text": "a\nb"}]
    assert (tmp_path / "p.jsonl").read_text().count("\n") == 2
    (tmp_path / "e.jsonl").write_bytes(b"")
    assert JsonlStore(tmp_path / "e.jsonl").read() == []


def test_jsonl_append_is_one_write(tmp_path, monkeypatch):
    s = JsonlStore(tmp_path / "p.jsonl")
    calls = []
    real_write = os.write

    def write(fd, data):
        calls.append(bytes(data))
        return real_write(fd, data)

    monkeypatch.setattr(io_store.os, "write", write)
    s.append({"a": list(range(5000))})
    assert len(calls) == 1 and calls[0].endswith(b"]}\n") and calls[0].count(b"\n") == 1


def test_jsonl_append_failure_cuts_back(tmp_path, monkeypatch):
    f = tmp_path / "p.jsonl"
    s = JsonlStore(f)
    s.append({"k": 0})
    before = f.read_bytes()
    real_write = os.write

    def short_then_fail(fd, data):
        if len(data) > 5:
            return real_write(fd, data[:5])
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(io_store.os, "write", short_then_fail)
    with pytest.raises(OutputError, match=r"cannot write .*p.jsonl: No space left on device"):
        s.append({"k": 1, "long": "x" * 100})
    monkeypatch.undo()
    assert f.read_bytes() == before


def test_jsonl_append_rejects_non_mapping(tmp_path):
    with pytest.raises(TypeError):
        JsonlStore(tmp_path / "p.jsonl").append([1, 2])  # type: ignore[arg-type]


@pytest.mark.parametrize("tail", [b'{"k": 2, "x": [1.0, 2', b"{", b'{"k": "\xc3', b"   "])
def test_jsonl_torn_last_line(tmp_path, tail):
    f = tmp_path / "p.jsonl"
    good = b'{"k": 0}\n{"k": 1}\n'
    f.write_bytes(good + tail)
    s = JsonlStore(f)
    assert s.read() == [{"k": 0}, {"k": 1}] and s.torn
    assert f.read_bytes() == good + tail  # not repaired without repair=True
    with pytest.raises(ResumeError, match="ends with an incomplete line"):
        s.append({"k": 2})
    assert f.read_bytes() == good + tail
    assert s.read(repair=True) == [{"k": 0}, {"k": 1}] and s.torn
    assert f.read_bytes() == good
    assert s.read() == [{"k": 0}, {"k": 1}] and not s.torn
    s.append({"k": 2})
    assert [r["k"] for r in s.read()] == [0, 1, 2]


def test_jsonl_torn_only_line(tmp_path):
    f = tmp_path / "p.jsonl"
    f.write_bytes(b'{"k": 0')
    s = JsonlStore(f)
    assert s.read(repair=True) == [] and s.torn
    assert f.read_bytes() == b""


def test_jsonl_complete_record_without_newline_is_kept(tmp_path):
    f = tmp_path / "p.jsonl"
    f.write_bytes(b'{"k": 0}\n{"k": 1}')
    s = JsonlStore(f)
    assert s.read() == [{"k": 0}, {"k": 1}] and not s.torn
    assert s.read(repair=True) == [{"k": 0}, {"k": 1}]
    assert f.read_bytes() == b'{"k": 0}\n{"k": 1}\n'


@pytest.mark.parametrize("content, line, reason", [
    (b'{"k": 0}\n{"k": 1,,}\n{"k": 2}\n', 2, "invalid JSON (Expecting property name"),
    (b'{"k": 0}\n{"k": 1\n{"k": 2}\n', 2, "invalid JSON"),
    (b'{"k": 0}\n\n{"k": 2}\n', 2, "invalid JSON (Expecting value: line 1 column 1)"),
    (b'{"k": 0}\n[1, 2]\n{"k": 2}\n', 2, "an array, not a JSON object"),
    (b'{"k": 0}\n{"k": "\xff"}\n{"k": 2}\n', 2, "not UTF-8 text"),
    (b'{"k": 0}\n{"k": 1}\n{"k": 2,\n', 3, "invalid JSON"),  # a complete last line
    (b'{"k": 0}\n{"k": 1}\n7', 3, "a number, not a JSON object"),  # parses, not an object
    (b'{"k": 0}\n{"k": 1 x}\n{"k": 2', 2, "invalid JSON"),  # corrupt middle before a torn end
])
def test_jsonl_corrupt_line(tmp_path, content, line, reason):
    f = tmp_path / "p.jsonl"
    f.write_bytes(content)
    for repair in (False, True):
        with pytest.raises(ResumeError) as info:
            JsonlStore(f).read(repair=repair)
        message = one_line(info.value)
        assert message.startswith(f"{f} line {line} is corrupt: ")
        assert reason in message
        assert message.endswith("; the run cannot continue from it")
        assert f.read_bytes() == content  # later lines not lost, nothing truncated


# --------------------------------------------------------------------------------------------
# RunDirectory

FP = {"model": "vehicle", "nodes": 10, "steps": 50, "tol": 1e-10, "grid": (0.0, 0.5, 1.0)}
FILES = ("path.jsonl", "summary.json")


def run_dir(d: Path, fp: dict | None = None, *, resume: bool = False,
            overwrite: bool = False) -> RunDirectory:
    return RunDirectory(d, FP if fp is None else fp, files=FILES, resume=resume,
                        overwrite=overwrite)


def snapshot(d: Path) -> dict[str, bytes]:
    return {p.name: b"<dir>" if p.is_dir() else p.read_bytes() for p in sorted(d.iterdir())}


def test_run_directory_new_missing(tmp_path):
    d = tmp_path / "run"
    assert run_dir(d).prepare() == d
    stored = json.loads((d / "run.json").read_text())
    assert stored["schema"] == RUN_SCHEMA == "pmp_shoot.run/1"
    assert stored["fingerprint"] == {**FP, "grid": [0.0, 0.5, 1.0]}
    canonical = json.dumps(stored["fingerprint"], sort_keys=True, separators=(",", ":"))
    assert stored["sha256"] == hashlib.sha256(canonical.encode()).hexdigest() == \
        fingerprint_digest(FP)
    assert canonical == canonical_json(FP)
    assert sorted(os.listdir(d)) == ["run.json"]


def test_run_directory_new_empty(tmp_path):
    d = tmp_path / "run"
    d.mkdir()
    run_dir(d).prepare()
    assert sorted(os.listdir(d)) == ["run.json"]


@pytest.mark.parametrize("names, message", [
    (["run.json", "path.jsonl"],
     "is not empty (it holds run files: path.jsonl, run.json); use --resume to continue the run "
     "in it or --overwrite to replace it"),
    (["run.json", "notes.txt"],
     "is not empty (it holds run files: run.json; other files: notes.txt); use --resume"),
    (["notes.txt", ".hidden"],
     "is not empty (it holds other files: .hidden, notes.txt); choose a new or empty directory, "
     "or use --overwrite"),
])
def test_run_directory_new_not_empty(tmp_path, names, message):
    d = tmp_path / "run"
    d.mkdir()
    for name in names:
        (d / name).write_text("x")
    before = snapshot(d)
    with pytest.raises(ResumeError) as info:
        run_dir(d).prepare()
    assert one_line(info.value).startswith(f"{d} ")
    assert message in str(info.value)
    assert snapshot(d) == before


def test_run_directory_overwrite_keeps_user_files(tmp_path):
    d = tmp_path / "run"
    d.mkdir()
    for name in ("run.json", "path.jsonl", "summary.json", "notes.txt", "plot.png",
                 ".run.json.tmp-12-abcd1234"):
        (d / name).write_text("old")
    run_dir(d, {"nodes": 3}, overwrite=True).prepare()
    assert sorted(os.listdir(d)) == ["notes.txt", "plot.png", "run.json"]
    assert (d / "notes.txt").read_text() == "old"
    assert json.loads((d / "run.json").read_text())["fingerprint"] == {"nodes": 3}


def test_run_directory_overwrite_refuses_a_directory_run_file(tmp_path):
    d = tmp_path / "run"
    d.mkdir()
    (d / "run.json").write_text("{}")
    (d / "path.jsonl").mkdir()
    with pytest.raises(ResumeError, match="path.jsonl is not a regular file"):
        run_dir(d, overwrite=True).prepare()
    assert (d / "run.json").read_text() == "{}"


def test_run_directory_new_on_a_file(tmp_path):
    f = tmp_path / "run"
    f.write_text("x")
    with pytest.raises(ResumeError, match="exists and is not a directory"):
        run_dir(f).prepare()


def test_run_directory_new_parent_missing(tmp_path):
    with pytest.raises(OutputError, match="cannot create the directory"):
        run_dir(tmp_path / "a" / "b").prepare()


def test_run_directory_resume_and_overwrite(tmp_path):
    with pytest.raises(InputError, match="--resume and --overwrite cannot be given together"):
        run_dir(tmp_path, resume=True, overwrite=True)


def test_run_directory_resume_same(tmp_path):
    d = tmp_path / "run"
    run_dir(d).prepare()
    (d / "path.jsonl").write_text('{"k": 0}\n')
    before = snapshot(d)
    # equal as JSON stores it: a list for the tuple, numpy numbers for Python ones
    same = {**FP, "grid": [0.0, 0.5, 1.0], "nodes": np.int64(10), "tol": np.float64(1e-10)}
    r = run_dir(d, same, resume=True)
    assert r.prepare() == d
    assert snapshot(d) == before
    # keys stored but not in the new fingerprint are not compared
    run_dir(d, {"nodes": 10}, resume=True).prepare()


@pytest.mark.parametrize("make, message", [
    ("no_run_json", "nothing to resume in {d}: no run.json"),
    ("missing_dir", "nothing to resume in {d}: it does not exist"),
    ("invalid_json", "--resume: {d}/run.json is corrupt (invalid JSON (Unterminated string"),
    ("not_object", "--resume: {d}/run.json is corrupt (an array, not a JSON object)"),
    ("no_schema", "--resume: {d}/run.json is corrupt (schema null, not pmp_shoot.run/1)"),
    ("other_version", "was written by another version of pmp_shoot (schema pmp_shoot.run/9"),
    ("tampered", "--resume: {d}/run.json is corrupt (its sha256 does not match its fingerprint)"),
    ("bad_digest", "is corrupt (its sha256 does not match its fingerprint)"),
    ("no_digest", "is corrupt (no sha256 string)"),
    ("no_fingerprint", "is corrupt (no fingerprint object)"),
    ("nan_fingerprint", "is corrupt (its sha256 does not match its fingerprint)"),
    ("run_json_dir", "is corrupt (not a regular file (a directory))"),
])
def test_run_directory_resume_refused(tmp_path, make, message):
    d = tmp_path / "run"
    if make != "missing_dir":
        run_dir(d).prepare()
        (d / "path.jsonl").write_text('{"k": 0}\n')
        run_file = d / "run.json"
        stored = json.loads(run_file.read_text())
        if make == "no_run_json":
            run_file.unlink()
        elif make == "invalid_json":
            run_file.write_text(run_file.read_text()[:-10])
        elif make == "not_object":
            run_file.write_text("[]")
        elif make == "run_json_dir":
            run_file.unlink()
            run_file.mkdir()
        else:
            if make == "no_schema":
                del stored["schema"]
            elif make == "other_version":
                stored["schema"] = "pmp_shoot.run/9"
            elif make == "tampered":
                stored["fingerprint"]["nodes"] = 20
            elif make == "bad_digest":
                stored["sha256"] = "0" * 64
            elif make == "no_digest":
                del stored["sha256"]
            elif make == "no_fingerprint":
                stored["fingerprint"] = [1]
            elif make == "nan_fingerprint":
                stored["fingerprint"]["tol"] = float("nan")
            run_file.write_text(json.dumps(stored))
        before = snapshot(d)
    with pytest.raises(ResumeError) as info:
        run_dir(d, resume=True).prepare()
    assert message.format(d=d) in one_line(info.value)
    if make != "missing_dir":
        assert snapshot(d) == before  # nothing modified


@pytest.mark.parametrize("changes, message", [
    ({"nodes": 20}, "--resume: the run in {d} was made with nodes = 10, not 20"),
    ({"nodes": 20, "steps": 60},
     "--resume: the run in {d} was made with nodes = 10, not 20 (and steps = 50, not 60)"),
    ({"nodes": 20, "steps": 60, "model": "zermelo"},
     '--resume: the run in {d} was made with model = "vehicle", not "zermelo" '
     "(and nodes = 10, not 20; steps = 50, not 60)"),
    ({"tol": 1.000000000000001e-10},
     "--resume: the run in {d} was made with tol = 1e-10, not 1.000000000000001e-10"),
    ({"nodes": 10.0}, "--resume: the run in {d} was made with nodes = 10, not 10.0"),
    ({"grid": (0.0, 1.0)}, "was made with grid = [0.0, 0.5, 1.0], not [0.0, 1.0]"),
    ({"seed": 3}, "--resume: the run in {d} was made with no seed, not seed = 3"),
])
def test_run_directory_resume_different_values(tmp_path, changes, message):
    d = tmp_path / "run"
    run_dir(d).prepare()
    before = snapshot(d)
    with pytest.raises(ResumeError) as info:
        run_dir(d, {**FP, **changes}, resume=True).prepare()
    expected = message.format(d=d)
    assert one_line(info.value) == expected if expected.startswith("--") else expected in str(info.value)
    assert snapshot(d) == before


def test_run_directory_rejects_bad_file_names(tmp_path):
    for name in ("a/b", "..", ""):
        with pytest.raises(ValueError, match="plain file name"):
            RunDirectory(tmp_path, {}, files=(name,), resume=False, overwrite=False)


@pytest.mark.parametrize("path, message", [("-", "standard output"), ("out/x.json/", "ends with a name")])
def test_file_outputs_refuse_dash_and_a_trailing_separator(path, message, tmp_path, monkeypatch):
    """Issue 20: `--json -` wrote a file named '-'; `--json DIR/x.json/` was accepted."""
    from pmp_shoot.errors import InputError
    from pmp_shoot.io.outputs import check_output

    monkeypatch.chdir(tmp_path)
    (tmp_path / "out").mkdir()
    with pytest.raises(InputError, match=message):
        check_output(path, "--json", kind="json")


def test_an_atomic_write_goes_through_a_symbolic_link(tmp_path):
    """--json onto a symlink used to replace the link by a file; now the link stays and its target
    is replaced (a chain of links resolved, a dangling link's target created)."""
    target = tmp_path / "real" / "out.json"
    target.parent.mkdir()
    target.write_text("old\n")
    link, chain, dangling = tmp_path / "link.json", tmp_path / "chain.json", tmp_path / "dangling.json"
    link.symlink_to(target)
    chain.symlink_to(link)
    dangling.symlink_to(tmp_path / "real" / "new.json")
    io_files.write_json(chain, {"a": 1})
    assert chain.is_symlink() and link.is_symlink() and json.loads(target.read_text()) == {"a": 1}
    with io_files.atomic_output(link) as tmp:
        tmp.write_text("figure")
    assert link.is_symlink() and target.read_text() == "figure"
    io_files.write_text(dangling, "made\n")
    assert dangling.is_symlink() and (tmp_path / "real" / "new.json").read_text() == "made\n"
    assert sorted(p.name for p in (tmp_path / "real").iterdir()) == ["new.json", "out.json"]   # no temporaries


def test_two_runs_never_write_one_directory_at_once(tmp_path):
    """Two ``continue --resume`` at once used to double every point; now the second is refused
    while the first holds the directory's lock, and accepted once it is gone."""
    import subprocess
    import sys
    import textwrap

    from pmp_shoot.io import RunDirectory

    d = tmp_path / "run"        # made and held by another process (a process holds what it prepared until it exits)
    holder = subprocess.Popen([sys.executable, "-c", textwrap.dedent(f"""
        import sys, time
        from pmp_shoot.io import RunDirectory
        RunDirectory({str(d)!r}, {{"a": 1}}, files=("path.jsonl",), resume=False, overwrite=False).prepare()
        print("holding", flush=True)
        time.sleep(60)
    """)], stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline().strip() == "holding"
        for resume, overwrite in ((True, False), (False, True)):
            with pytest.raises(ResumeError, match="in use by another pmp-shoot run"):
                RunDirectory(d, {"a": 1}, files=("path.jsonl",), resume=resume, overwrite=overwrite).prepare()
    finally:
        holder.kill()
        holder.wait()
    assert RunDirectory(d, {"a": 1}, files=("path.jsonl",), resume=True, overwrite=False).prepare() == d
    assert sorted(p.name for p in d.iterdir()) == ["run.json"]          # the lock leaves no file


def test_a_run_file_that_is_a_device_is_not_read(tmp_path):
    """path.jsonl linked to /dev/zero made a resume read past 4 GB; now it is refused in one line."""
    link = tmp_path / "path.jsonl"
    link.symlink_to("/dev/zero")
    with pytest.raises(ResumeError, match="not a regular file"):
        JsonlStore(link).read()
    (tmp_path / "dir.jsonl").mkdir()
    with pytest.raises(ResumeError, match="not a regular file"):
        JsonlStore(tmp_path / "dir.jsonl").read()
    assert JsonlStore(tmp_path / "missing.jsonl").read() == []
