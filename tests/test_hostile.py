"""The hostile-input suite of issue 14: every case of the issue, kept as the regression net.

Each case asserts the exit code, a distinctive part of the one-line message, no traceback and,
for outputs, no stale or half-written file.  Commands that must fail before computing run
in-process (`pmp_shoot.cli.main`) under the `no_compute` guard (a flow built, a transcription
solved or an atlas pool started is an internal error, exit 4) and a clock (well under the first
compile); subprocesses only where a process matters (the compiled-module cache).  The runs that
do compute use the small double integrator, whose kernels compile once for the whole file.
"""

from __future__ import annotations

import errno
import json
import os
import shutil
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest

from pmp_shoot.cli import main
from pmp_shoot.errors import GuessError, InputError, OutputError

#: a command refused before any computation takes well under the first compile (20-35 s)
FAST = 10.0

#: a guess of the double integrator close to its extremal (t_f = 2, lambda(0) = (1, 1))
DI_GUESS = {"costate0": [1.2, 0.9], "tf": 2.3}


# ----------------------------------------------------------------------------------------------
# helpers

@pytest.fixture(scope="module", autouse=True)
def vehicle_module():
    """The vehicle's generated module (derived once per code change, then cached; nothing compiled):
    the commands below load it in their input checks, the clocks measure the commands alone."""
    from pmp_shoot.flow.compiled import compiled_module
    from pmp_shoot.models import underwater_vehicle

    return compiled_module(underwater_vehicle.PROBLEM)


@pytest.fixture
def no_compute(monkeypatch):
    """Any flow, transcription or atlas pool started is an AssertionError (exit 4 through main)."""
    from pmp_shoot.cli import atlas as cli_atlas
    from pmp_shoot.cli import transcribe as cli_transcribe
    from pmp_shoot.flow.flow import HamiltonianFlow

    def forbidden(*args, **kwargs):
        raise AssertionError("a computation started for an input that must be refused first")

    monkeypatch.setattr(HamiltonianFlow, "__init__", forbidden)
    monkeypatch.setattr(cli_transcribe, "transcribe", forbidden)
    monkeypatch.setattr(cli_atlas, "LocalExecutor", forbidden)
    monkeypatch.setattr(cli_atlas, "DaskExecutor", forbidden)


def refused(capsys, argv: list[str], message: str, code: int = 2) -> str:
    """Run ``pmp-shoot argv`` in-process: exit ``code``, one line holding ``message``, fast."""
    t0 = time.perf_counter()
    got = main(argv)
    seconds = time.perf_counter() - t0
    cap = capsys.readouterr()
    err = cap.err.strip()
    assert got == code, (got, cap.out, cap.err)
    assert "Traceback" not in cap.err + cap.out
    assert len(err.splitlines()) == 1, err
    assert message in err, err
    assert seconds < FAST, seconds
    return err


def listing(root: Path) -> dict[str, bytes]:
    """Every file under ``root`` with its content (to show that nothing was written or left)."""
    return {str(p.relative_to(root)): p.read_bytes() for p in sorted(root.rglob("*")) if p.is_file()}


def write(path: Path, text: str) -> str:
    path.write_text(text)
    return str(path)


# ----------------------------------------------------------------------------------------------
# 1. output paths: refused before any computation, for every command and every output option

COMMANDS = {
    "solve": ["solve"],
    "transcribe": ["transcribe"],
    "verify": ["verify"],
    "continue": ["continue", "--param", "I", "--from", "2", "--to", "1"],
    "atlas": ["atlas", "--grid", "I=1:2:2"],
}
FILE_OPTIONS = [("solve", "--json", ".json"), ("solve", "--plot", ".png"), ("solve", "--jsonl", ".jsonl"),
                ("transcribe", "--json", ".json"), ("transcribe", "--plot", ".png"), ("verify", "--json", ".json")]
DIR_OPTIONS = [("continue", "--out"), ("atlas", "--out")]

#: (name, path under tmp_path or absolute, message for a file, message for a directory)
BAD_PATHS = [
    ("missing directory", "missing/out{s}", "does not exist", "does not exist"),
    ("directory", "adir{s}", "is a directory, not a file", None),
    ("under a regular file", "afile/out{s}", "afile is not a directory", "afile is not a directory"),
    ("/proc", "/proc/pmp_hostile{s}", "under /proc, a system directory", "under /proc, a system directory"),
    ("/sys", "/sys/pmp_hostile{s}", "under /sys, a system directory", "under /sys, a system directory"),
    ("/dev/full", "/dev/full", "is a character device, not a regular file", "exists and is not a directory"),
]


def _bad_path(tmp_path: Path, pattern: str, suffix: str) -> str:
    (tmp_path / "afile").write_text("a user's file\n")
    p = pattern.format(s=suffix)
    if p.startswith("adir"):
        (tmp_path / p).mkdir()
    return p if p.startswith("/") else str(tmp_path / p)


@pytest.mark.parametrize("command, option, suffix", FILE_OPTIONS)
@pytest.mark.parametrize("name, pattern, file_message, dir_message", BAD_PATHS, ids=[b[0] for b in BAD_PATHS])
def test_file_output_refused_before_computing(command, option, suffix, name, pattern, file_message, dir_message,
                                              tmp_path, capsys, no_compute):
    path = _bad_path(tmp_path, pattern, suffix)
    before = listing(tmp_path)
    message = file_message
    if option == "--plot" and path == "/dev/full":
        message = "has no file extension"        # a figure's extension is checked first
    err = refused(capsys, [*COMMANDS[command], option, path], message)
    assert option in err
    assert listing(tmp_path) == before


@pytest.mark.parametrize("command, option", DIR_OPTIONS)
@pytest.mark.parametrize("name, pattern, file_message, dir_message",
                         [b for b in BAD_PATHS if b[3]] + [("a regular file", "afile", None,
                                                            "exists and is not a directory")],
                         ids=[b[0] for b in BAD_PATHS if b[3]] + ["a regular file"])
def test_directory_output_refused_before_computing(command, option, name, pattern, file_message, dir_message,
                                                   tmp_path, capsys, no_compute):
    path = _bad_path(tmp_path, pattern, "")
    before = listing(tmp_path)
    err = refused(capsys, [*COMMANDS[command], option, path], dir_message)
    assert option in err
    assert listing(tmp_path) == before


@pytest.mark.parametrize("command", ["solve", "transcribe"])
@pytest.mark.parametrize("name, message", [("x.xyz", "is not a figure format"),
                                           ("name", "has no file extension"),
                                           ("name.", "has no file extension")])
def test_a_figure_needs_a_figure_extension(command, name, message, tmp_path, capsys, no_compute):
    """Silent choices: no `name.png` written for `--plot name`; the message proposes the fix."""
    err = refused(capsys, [command, "--plot", str(tmp_path / name)], message)
    assert ".png" in err and not list(tmp_path.iterdir())


@pytest.mark.parametrize("command", ["solve", "transcribe"])
def test_the_same_path_for_two_outputs_is_refused(command, tmp_path, capsys, no_compute):
    p = str(tmp_path / "p.png")
    refused(capsys, [command, "--json", p, "--plot", p], "--json and --plot name the same file")
    refused(capsys, [command, "--json", p, "--plot", str(tmp_path / "." / "p.png")], "name the same file")
    assert not list(tmp_path.iterdir())


def test_solve_jsonl_and_json_the_same_file(tmp_path, capsys, no_compute):
    p = str(tmp_path / "e.json")
    refused(capsys, ["solve", "--json", p, "--jsonl", p], "name the same file")


# ----------------------------------------------------------------------------------------------
# 2. parameters, caps and tolerances: refused before any computation

PARAMETER_CASES = [
    (["--param", "m1=1e-300"], "the problem divides by it"),
    (["--param", "m3=1e-300"], "the problem divides by it"),
    (["--inertia", "1e-300"], "the problem divides by it"),
    (["--param", "I=1e300"], "the problem divides by it"),
    (["--param", "I=nan"], "must be finite"),
    (["--param", "I=inf"], "must be finite"),
    (["--param", "I=-inf"], "must be finite"),
    (["--inertia", "nan"], "expected a finite number"),
    (["--inertia", "inf"], "expected a finite number"),
    (["--param", "nope=1"], "unknown parameter 'nope'"),
    (["--param", "I=abc"], "expected a number"),
    (["--param", "I"], "expects NAME=VALUE"),
    (["--param", "I=1", "--inertia", "2"], "given twice with different values"),
    (["--inertia", "0"], "inertia I must be > 0"),
    (["--u3-bound", "-1"], "u3-bound must be > 0"),
]

#: each command with its own spelling of a fixed parameter (continue: --set; its --param is the path's)
PARAMETER_COMMANDS = {
    "solve": (["solve"], "--param"),
    "transcribe": (["transcribe"], "--param"),
    "verify": (["verify"], "--param"),
    "continue": (["continue", "--param", "b3", "--from", "1", "--to", "0.5"], "--set"),
    "atlas": (["atlas", "--grid", "b3=0.5:1:2"], "--param"),
}


@pytest.mark.parametrize("command", sorted(PARAMETER_COMMANDS))
@pytest.mark.parametrize("args, message", PARAMETER_CASES, ids=[" ".join(a) for a, _ in PARAMETER_CASES])
def test_bad_parameters_refused_before_computing(command, args, message, tmp_path, capsys, no_compute):
    base, flag = PARAMETER_COMMANDS[command]
    args = [flag if a == "--param" else a for a in args]
    if flag == "--set":
        message = message.replace("--param", "--set")
    out = ["--out", str(tmp_path / "run")] if command in ("continue", "atlas") else []
    refused(capsys, [*base, *args, *out], message)
    assert not (tmp_path / "run").exists()


def test_the_same_value_twice_is_not_an_error(tmp_path, capsys, no_compute):
    """--param I=2 --inertia 2 agree: accepted (here up to the output check, which fails on purpose)."""
    refused(capsys, ["solve", "--param", "I=2", "--inertia", "2", "--json", str(tmp_path / "no/e.json")],
            "does not exist")


CAPS = [
    (["solve", "--multiple-shooting", "10000"], "at most 200 shooting segments"),
    (["solve", "--multiple-shooting", "1000"], "at most 200 shooting segments"),
    (["solve", "--multiple-shooting", "0"], "whole number >= 1"),
    (["solve", "--tol", "1e10"], "a residual tolerance must lie in (0, 1e-3]"),
    (["solve", "--tol", "0"], "a residual tolerance must lie in (0, 1e-3]"),
    (["solve", "--tol", "nan"], "a residual tolerance must lie in (0, 1e-3]"),
    (["solve", "--grid", "100000000"], "10 to 1000000 cells"),
    (["transcribe", "--grid", "100000000"], "<= 1000000 cells"),
    (["transcribe", "--grids", "1000,100"], "increasing"),
    (["continue", "--param", "I", "--from", "2", "--to", "1", "--nodes", "10000", "--out", "{d}"],
     "at most 200 shooting segments"),
    (["continue", "--param", "I", "--from", "2", "--to", "1", "--steps", "1000000000", "--out", "{d}"],
     "at most 100000 steps"),
    (["continue", "--param", "I", "--from", "2", "--to", "1", "--tol", "1e10", "--out", "{d}"],
     "a residual tolerance must lie in (0, 1e-3]"),
    (["continue", "--param", "I", "--from", "nan", "--to", "1", "--out", "{d}"], "expected a finite number"),
    (["continue", "--param", "I", "--from", "2", "--to", "2", "--out", "{d}"], "nothing to continue"),
    (["continue", "--param", "I", "--from", "2", "--to", "1", "--resume", "--overwrite", "--out", "{d}"],
     "not allowed with argument"),
    (["atlas", "--grid", "I=1:2:100000000", "--out", "{d}"], "at most 100000 cells"),
    (["atlas", "--grid", "I=1:2:1000000000000", "--out", "{d}"], "at most 100000 cells"),
    (["atlas", "--grid", "I=1:2:2", "--nodes", "10000", "--out", "{d}"], "at most 200 shooting segments"),
    (["atlas", "--grid", "I=1:2:2", "--workers", "100000", "--out", "{d}"], "at most 256 local worker processes"),
    (["atlas", "--grid", "I=1:2:2", "--transcription-grid", "100000000000", "--out", "{d}"], "10 to 1000000 cells"),
    (["atlas", "--grid", "I=1:2:2", "--steps", "1000000000", "--out", "{d}"], "at most 100000 steps"),
    (["atlas", "--grid", "I=1:2:2", "--tol", "1e10", "--out", "{d}"], "a residual tolerance must lie in"),
    (["atlas", "--grid", "I=nan:2:2", "--out", "{d}"], "expected a finite number"),
    (["atlas", "--grid", "I=1:2:2", "--param", "I=1", "--out", "{d}"], "is a --grid parameter"),
    (["atlas", "--grid", "I=1:2:2", "--mark", "I=inf", "--out", "{d}"], "expected a finite number"),
]


@pytest.mark.parametrize("argv, message", CAPS, ids=[" ".join(a[:4]) + " " + a[-3] for a, _ in CAPS])
def test_caps_and_tolerances(argv, message, tmp_path, capsys, no_compute):
    """Sizes are capped with a clear message (no MemoryError, no silent minute-long run); --tol 1e10
    is refused (never "converged" at |S| = 5.9)."""
    d = tmp_path / "run"
    refused(capsys, [a.replace("{d}", str(d)) for a in argv], message)
    assert not d.exists()


# ----------------------------------------------------------------------------------------------
# 3. guess files: a 100000-deep nesting and friends

DEEP = {"arrays": "[" * 100000 + "]" * 100000, "objects": '{"a":' * 100000 + "1" + "}" * 100000}
GUESS_COMMANDS = {
    "solve": ["solve", "--guess"],
    "verify": ["verify", "--extremal"],
    "continue": ["continue", "--param", "I", "--from", "2", "--to", "1", "--out", "{d}", "--guess"],
    "atlas": ["atlas", "--grid", "I=1:2:2", "--out", "{d}", "--guess"],
}


@pytest.mark.parametrize("command", sorted(GUESS_COMMANDS))
@pytest.mark.parametrize("kind", sorted(DEEP))
def test_a_deeply_nested_guess_is_one_line(command, kind, tmp_path, capsys, no_compute):
    g = write(tmp_path / "g.json", DEEP[kind])
    argv = [a.replace("{d}", str(tmp_path / "run")) for a in GUESS_COMMANDS[command]] + [g]
    refused(capsys, argv, "nested deeper than")
    assert not (tmp_path / "run").exists()


@pytest.mark.parametrize("content, message", [
    ("", "invalid JSON"),
    ("\xff\xfe", "invalid JSON"),
    ("[1, 2]", "not a JSON object"),
    ('{"costate0": [1, 2, 3, 4, 5, 6], "tf": 1e400}', "'tf'"),
    ('{"costate0": [1, 2, 3, 4, 5, 6], "tf": ' + "9" * 401 + "}", "'tf' must be a finite number"),
    ('{"costate0": ' + "[" + ", ".join(["1"] * 6) + "], \"tf\": -1}", "'tf' must be > 0"),
])
def test_bad_guess_contents(content, message, tmp_path, capsys, no_compute):
    refused(capsys, ["solve", "--guess", write(tmp_path / "g.json", content)], message)


def test_a_guess_that_is_a_directory_or_a_device(tmp_path, capsys, no_compute):
    refused(capsys, ["solve", "--guess", str(tmp_path)], "not a regular file (a directory)")
    refused(capsys, ["solve", "--guess", "/dev/zero"], "not a regular file (a character device)")


# ----------------------------------------------------------------------------------------------
# 4. bad problem statements through --model FILE

_HEAD = ("import sympy as sp\nfrom pmp_shoot import Control, Problem, free\n"
         "x1, x2, u, a = sp.symbols('x1 x2 u a', real=True)\n")


def _statement(**kw: str) -> str:
    """A minimum-time double integrator with a gain parameter a (continue and atlas follow a), changed by kw."""
    d = dict(name="'hostile'", states="(x1, x2)", controls="(Control(u, -1, 1),)", dynamics="(x2, a * u)",
             lagrange="1", final_time="free", initial="(0, 0)", final="(1, 0)", parameters="{a: 1.0}")
    d.update(kw)
    return _HEAD + "PROBLEM = Problem(" + ", ".join(f"{k}={v}" for k, v in d.items()) + ")\n"


MODELS = {
    "no PROBLEM": (_HEAD + "OTHER = 1\n", "does not define PROBLEM"),
    "syntax error": (_HEAD + "PROBLEM = Problem(\n", "syntax error at line"),
    "raising": (_HEAD + "raise RuntimeError('boom in the model')\n", "RuntimeError: boom in the model"),
    "calling sys.exit": (_HEAD + "import sys\nsys.exit(0)\n", "called sys.exit(0)"),
    "not a Problem": (_HEAD + "PROBLEM = 42\n", "not a pmp_shoot.Problem"),
    "underdetermined": (_statement(initial="(free, 0)", final="(free, 0)", dynamics="(u, u)",
                                   lagrange="1 + u**2", controls="(Control(u),)"), "underdetermined"),
    "bang with a cost in u": (_statement(controls="(Control(u, -1, 1, law='bang'),)", lagrange="1 + u**2"),
                              "declared bang, but the cost L"),
    "lower > upper": (_statement(controls="(Control(u, 1, -1),)"), "lower < upper"),
    "lower = upper": (_statement(controls="(Control(u, 1, 1),)"), "lower < upper"),
    "unknown symbol": (_HEAD + "v = sp.Symbol('v')\n" + _statement(dynamics="(x2, u * v)")[len(_HEAD):],
                       "not a state, control or parameter"),
    "a parameter condition": (_statement(parameters="{a: -1.0}", conditions="[(a > 0, 'the gain a must be > 0')]"),
                              "the gain a must be > 0"),
    "a sign of the state": (_statement(dynamics="(x2, a * u - sp.sign(x1))"), "H is not differentiable in x1"),
}
MODEL_COMMANDS = {
    "solve": ["solve"],
    "solve --guess": ["solve", "--guess", "{g}"],
    "transcribe": ["transcribe"],
    "verify": ["verify"],
    "continue": ["continue", "--param", "a", "--from", "1", "--to", "2", "--out", "{d}"],
    "atlas": ["atlas", "--grid", "a=1:2:2", "--out", "{d}"],
}


@pytest.mark.parametrize("command", sorted(MODEL_COMMANDS))
@pytest.mark.parametrize("model", sorted(MODELS))
def test_bad_problem_statements_refused_before_computing(command, model, tmp_path, capsys, no_compute):
    text, message = MODELS[model]
    path = write(tmp_path / "hostile_model.py", text)
    g = write(tmp_path / "g.json", json.dumps(DI_GUESS))
    argv = [a.replace("{d}", str(tmp_path / "run")).replace("{g}", g) for a in MODEL_COMMANDS[command]]
    refused(capsys, [*argv, "--model", path], message)
    assert not (tmp_path / "run").exists()


def test_an_unknown_parameter_of_a_model_file(tmp_path, capsys, no_compute):
    path = write(tmp_path / "m.py", _statement())
    refused(capsys, ["solve", "--model", path, "--param", "nope=1"], "unknown parameter 'nope' for problem hostile")
    refused(capsys, ["solve", "--model", path, "--inertia", "2"], "--inertia is an option of the underwater vehicle")


@pytest.mark.parametrize("spec, message", [
    ("{d}/missing.py", "no such file"),
    ("{d}", "no such file"),
    ("{d}/g.json", "not a Python file"),
    ("nosuchmodel", "unknown model 'nosuchmodel'"),
    ("pmp_shoot_no_such_module:PROBLEM", "cannot import pmp_shoot_no_such_module"),
    ("json:PROBLEM", "does not define PROBLEM"),
])
def test_bad_model_specs(spec, message, tmp_path, capsys, no_compute):
    write(tmp_path / "g.json", "{}")
    refused(capsys, ["solve", "--model", spec.replace("{d}", str(tmp_path))], message)


# ----------------------------------------------------------------------------------------------
# 5. no stale result: a failed run never leaves an earlier result looking current

OLD = '{"converged": true, "tf": 1.0, "note": "an earlier run"}\n'


def _boom(*args, **kwargs):
    raise RuntimeError("boom in the middle of the run")


def _interrupt(*args, **kwargs):
    raise KeyboardInterrupt


@pytest.mark.parametrize("failure, code, message", [(_boom, 4, "internal error: RuntimeError: boom"),
                                                    (_interrupt, 130, "interrupted")])
@pytest.mark.parametrize("command", ["solve", "transcribe", "verify"])
def test_a_run_that_fails_removes_the_earlier_result(command, failure, code, message, tmp_path, capsys,
                                                      monkeypatch):
    from pmp_shoot.cli import transcribe as cli_transcribe
    from pmp_shoot.flow.flow import HamiltonianFlow

    monkeypatch.setattr(HamiltonianFlow, "__init__", failure)
    monkeypatch.setattr(cli_transcribe, "transcribe", failure)
    old_json, old_png = tmp_path / "e.json", tmp_path / "e.png"
    old_json.write_text(OLD)
    old_png.write_bytes(b"\x89PNG an earlier figure")
    argv = {"solve": ["solve", "--model", "double_integrator", "--guess", write(tmp_path / "g.json",
                                                                                json.dumps(DI_GUESS))],
            "transcribe": ["transcribe", "--model", "double_integrator"],
            "verify": ["verify", "--model", "double_integrator"]}[command]
    outputs = ["--json", str(old_json)] + (["--plot", str(old_png)] if command != "verify" else [])
    err = refused(capsys, [*argv, *outputs], message, code=code)
    assert "Traceback" not in err
    assert not old_json.exists()
    assert command == "verify" or not old_png.exists()
    assert not [p for p in tmp_path.iterdir() if ".tmp-" in p.name]


def test_a_refused_run_leaves_files_alone(tmp_path, capsys, no_compute):
    """Refused input is not a run: the earlier result stays as it was (exit 2, nothing computed)."""
    old = tmp_path / "e.json"
    old.write_text(OLD)
    refused(capsys, ["solve", "--param", "m1=1e-300", "--json", str(old)], "divides by it")
    assert old.read_text() == OLD


def _newton_only() -> list[str]:
    """``--strategy newton`` where solve has the globalized routes (Newton alone otherwise)."""
    from pmp_shoot.cli import build_parser

    solve = next(a for a in build_parser()._actions if a.dest == "command").choices["solve"]
    return ["--strategy", "newton"] if "--strategy" in solve.format_usage() else []


def test_a_non_converged_solve_overwrites_the_earlier_result(tmp_path, capsys, di_compiled):
    """The run's own record, converged false, replaces the earlier converged one (tol 1e-300:
    unreachable on purpose)."""
    old = tmp_path / "e.json"
    old.write_text(OLD)
    g = write(tmp_path / "g.json", json.dumps(DI_GUESS))
    code = main(["solve", "--model", "double_integrator", "--guess", g, "--tol", "1e-300", "--quiet",
                 "--json", str(old), *_newton_only()])
    cap = capsys.readouterr()
    assert code == 1 and "NOT converged" in cap.out and "Traceback" not in cap.err
    d = json.loads(old.read_text())
    assert d["converged"] is False and "note" not in d and d["residual_history"]


def test_the_tolerance_is_honoured_on_every_route(di_compiled):
    """A silent choice: --tol (solve's tol) must hold on every route of the globalized solve."""
    import pmp_shoot
    from pmp_shoot.models import double_integrator

    ext = pmp_shoot.solve(double_integrator.PROBLEM, DI_GUESS, tol=1e-300, strategy="auto")
    assert not ext.converged, [(r["route"], r["reason"]) for r in ext.extra.get("routes", [])]


# ----------------------------------------------------------------------------------------------
# 6. atomic writes: a write cut short leaves the old file intact and no temporary file

def _no_temporaries(directory: Path) -> bool:
    return not [p for p in directory.iterdir() if ".tmp-" in p.name]


@pytest.mark.parametrize("where, exc", [("fsync", OSError(errno.ENOSPC, "No space left on device")),
                                         ("replace", OSError(errno.EIO, "Input/output error")),
                                         ("replace", KeyboardInterrupt())])
@pytest.mark.parametrize("writer", ["write_json", "write_text"])
def test_a_write_cut_short_keeps_the_old_file(writer, where, exc, tmp_path, monkeypatch):
    from pmp_shoot import io
    from pmp_shoot.io import files

    target = tmp_path / "result.json"
    target.write_text(OLD)

    def fail(*args, **kwargs):
        raise exc

    monkeypatch.setattr(files.os, where, fail)
    kind = OutputError if isinstance(exc, OSError) else KeyboardInterrupt
    with pytest.raises(kind) as info:
        getattr(io, writer)(target, {"converged": False} if writer == "write_json" else "half")
    if kind is OutputError:
        assert f"cannot write {target}" in str(info.value) and "\n" not in str(info.value)
    assert target.read_text() == OLD and _no_temporaries(tmp_path)


def test_a_figure_cut_short_keeps_the_old_figure(tmp_path):
    from pmp_shoot.io import atomic_output

    target = tmp_path / "f.png"
    target.write_bytes(b"old figure")
    with pytest.raises(OutputError, match="cannot write"):
        with atomic_output(target) as tmp:
            tmp.write_bytes(b"half a fig")          # the writer dies after half the file
            raise OSError(errno.ENOSPC, "No space left on device")
    assert target.read_bytes() == b"old figure" and _no_temporaries(tmp_path)


def test_a_jsonl_line_cut_short_is_cut_back(tmp_path, monkeypatch):
    from pmp_shoot.io import JsonlStore
    from pmp_shoot.io import store as store_module

    store = JsonlStore(tmp_path / "path.jsonl")
    store.append({"k": 1})
    before = store.path.read_bytes()
    real_write = os.write

    def half(fd, data):
        real_write(fd, data[: len(data) // 2])
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(store_module.os, "write", half)
    with pytest.raises(OutputError, match="cannot write"):
        store.append({"k": 2, "payload": "x" * 100})
    monkeypatch.undo()
    assert store.path.read_bytes() == before and store.read() == [{"k": 1}]


def test_solve_whose_json_cannot_be_written_exits_3(tmp_path, capsys, monkeypatch, di_compiled):
    from pmp_shoot.io import files

    def full(*args, **kwargs):
        raise OSError(errno.ENOSPC, "No space left on device")

    g = write(tmp_path / "g.json", json.dumps(DI_GUESS))
    monkeypatch.setattr(files.os, "fsync", full)
    out = tmp_path / "e.json"
    code = main(["solve", "--model", "double_integrator", "--guess", g, "--quiet", "--json", str(out)])
    cap = capsys.readouterr()
    assert code == 3 and "Traceback" not in cap.err
    assert cap.err.strip().splitlines() == [f"pmp-shoot: failed: cannot write {out}: No space left on device"]
    assert not out.exists() and _no_temporaries(tmp_path)


# ----------------------------------------------------------------------------------------------
# 7. resume: everything that defines a run is checked before any file is touched

CONTINUE = ["continue", "--model", "double_integrator", "--param", "b", "--from", "1", "--to", "1.5",
            "--steps", "4", "--nodes", "1", "--quiet"]


@pytest.fixture(scope="module")
def di_compiled(tmp_path_factory):
    """The double integrator's kernels, compiled once for the file (a real solve)."""
    from pmp_shoot.flow import HamiltonianFlow
    from pmp_shoot.models import double_integrator
    from pmp_shoot.shooting.solve import shoot

    ext = shoot(HamiltonianFlow(double_integrator.PROBLEM), DI_GUESS["costate0"], DI_GUESS["tf"], nodes=1)
    assert ext.converged, ext.reason
    return ext


@pytest.fixture(scope="module")
def di_run(tmp_path_factory, di_compiled):
    """A finished continuation run of the double integrator in b (its directory and guess)."""
    root = tmp_path_factory.mktemp("di_run")
    g = write(root / "g.json", json.dumps(DI_GUESS))
    out = root / "run"
    assert main([*CONTINUE, "--guess", g, "--out", str(out)]) == 0
    assert sorted(p.name for p in out.iterdir()) == ["path.jsonl", "run.json", "summary.json"]
    assert len((out / "path.jsonl").read_text().splitlines()) >= 3
    return out, g


def _copy_run(di_run, tmp_path: Path) -> tuple[Path, str]:
    out, g = di_run
    dest = tmp_path / "run"
    shutil.copytree(out, dest)
    return dest, g


def _with(argv: list[str], **changes: str) -> list[str]:
    argv = list(argv)
    for flag, value in changes.items():
        flag = "--" + flag.replace("_", "-")
        if flag in argv:
            argv[argv.index(flag) + 1] = value
        else:
            argv += [flag, value]
    return argv


@pytest.mark.parametrize("changes, message", [
    ({"param": "x10", "from": "-1", "to": "-1.5"}, 'param = "b", not "x10"'),
    ({"nodes": "2"}, "nodes = 1, not 2"),
    ({"steps": "5"}, "steps = 4, not 5"),
    ({"to": "2"}, "to = 1.5, not 2.0"),
    ({"from": "1.1"}, "from = 1.0, not 1.1"),
    ({"set": "x10=-2"}, "fixed"),
    ({"tol": "1e-9"}, "tol"),
    ({"method": "natural"}, "method"),
    ({"model": "lunar_landing", "param": "u_max", "from": "2", "to": "2.5", "guess": "{lunar}"},
     'model = "double_integrator", not "lunar_landing"'),
])
def test_resume_with_other_settings_is_refused_untouched(changes, message, di_run, tmp_path, capsys):
    run, g = _copy_run(di_run, tmp_path)
    before = listing(run)
    lunar = write(tmp_path / "lunar.json", json.dumps({"costate0": [-0.1, 0.1, 0.3], "tf": 1.2}))
    argv = _with([*CONTINUE, "--guess", g, "--out", str(run), "--resume"],
                 **{k: v.replace("{lunar}", lunar) for k, v in changes.items()})
    err = refused(capsys, argv, message)
    assert "--resume" in err
    assert listing(run) == before


def test_resume_with_another_guess_file_is_refused(di_run, tmp_path, capsys):
    run, _ = _copy_run(di_run, tmp_path)
    other = write(tmp_path / "other.json", json.dumps({"costate0": [1.1, 0.95], "tf": 2.1}))
    before = listing(run)
    refused(capsys, [*CONTINUE, "--guess", other, "--out", str(run), "--resume"], "start")
    assert listing(run) == before


@pytest.mark.parametrize("make, message", [
    ("missing", "it does not exist"),
    ("empty", "no run.json"),
    ("only path.jsonl", "no run.json"),
    ("a file", "exists and is not a directory"),
])
def test_resume_without_a_run(make, message, di_run, tmp_path, capsys):
    _, g = di_run
    run = tmp_path / "run"
    if make == "empty":
        run.mkdir()
    elif make == "only path.jsonl":
        shutil.copytree(di_run[0], run)
        (run / "run.json").unlink()
    elif make == "a file":
        run.write_text("x")
    before = listing(tmp_path)
    refused(capsys, [*CONTINUE, "--guess", g, "--out", str(run), "--resume"], message)
    assert listing(tmp_path) == before


@pytest.mark.parametrize("damage, message", [
    (lambda t: t[: len(t) // 2], "is corrupt"),
    (lambda t: "", "is corrupt"),
    (lambda t: t.replace('"nodes": 1', '"nodes": 2'), "is corrupt"),
    (lambda t: "[1, 2]\n", "is corrupt"),
    (lambda t: t.replace("pmp_shoot.run/1", "pmp_shoot.run/99"), "another version"),
])
def test_resume_with_a_corrupt_run_json(damage, message, di_run, tmp_path, capsys):
    run, g = _copy_run(di_run, tmp_path)
    (run / "run.json").write_text(damage((run / "run.json").read_text()))
    before = listing(run)
    refused(capsys, [*CONTINUE, "--guess", g, "--out", str(run), "--resume"], message)
    assert listing(run) == before


@pytest.mark.parametrize("line, text", [(2, "{not json"), (2, "[1, 2, 3]"), (1, "\x00\x01"),
                                        ("last", '{"complete but": "no point"')])
def test_resume_with_a_corrupt_line(line, text, di_run, tmp_path, capsys):
    run, g = _copy_run(di_run, tmp_path)
    path = run / "path.jsonl"
    lines = path.read_text().splitlines(keepends=True)
    k = len(lines) - 1 if line == "last" else line
    lines[k] = text + "\n"
    path.write_text("".join(lines))
    before = listing(run)
    refused(capsys, [*CONTINUE, "--guess", g, "--out", str(run), "--resume"], f"line {k + 1} is corrupt")
    assert listing(run) == before


def test_resume_after_a_torn_last_line_completes(di_run, tmp_path, capsys):
    run, g = _copy_run(di_run, tmp_path)
    path = run / "path.jsonl"
    lines = path.read_text().splitlines(keepends=True)
    path.write_text("".join(lines[:2]) + lines[2][: len(lines[2]) // 2])      # a kill mid-line
    code = main([*CONTINUE, "--guess", g, "--out", str(run), "--resume"])
    cap = capsys.readouterr()
    assert code == 0 and "resumed after 2 lines" in cap.out and "Traceback" not in cap.err
    got = [json.loads(ln) for ln in path.read_text().splitlines()]
    assert got[-1]["value"] == 1.5 and len(got) == len(lines)


def test_resuming_a_finished_run_computes_nothing(di_run, tmp_path, capsys):
    """A finished run resumed again stays as it is (it once stepped past its end forever)."""
    run, g = _copy_run(di_run, tmp_path)
    before = (run / "path.jsonl").read_bytes()
    t0 = time.perf_counter()
    code = main([*CONTINUE, "--guess", g, "--out", str(run), "--resume"])
    cap = capsys.readouterr()
    assert code == 0 and "completed: reached b = 1.5" in cap.out, cap.out
    assert (run / "path.jsonl").read_bytes() == before and time.perf_counter() - t0 < FAST


def test_a_new_run_into_the_directory_of_another_run(di_run, tmp_path, capsys):
    run, g = _copy_run(di_run, tmp_path)
    (run / "notes.txt").write_text("the user's notes")
    before = listing(run)
    err = refused(capsys, [*CONTINUE, "--guess", g, "--out", str(run)], "is not empty")
    assert "--resume" in err and "--overwrite" in err
    refused(capsys, _with([*CONTINUE, "--guess", g, "--out", str(run)], to="2"), "is not empty")
    refused(capsys, ["atlas", "--model", "double_integrator", "--grid", "b=1:2:2", "--out", str(run)], "is not empty")
    assert listing(run) == before
    # --overwrite replaces the run's own files and keeps the user's
    code = main([*_with(CONTINUE, to="1.2", steps="2"), "--guess", g, "--out", str(run), "--overwrite"])
    capsys.readouterr()
    assert code == 0 and (run / "notes.txt").read_text() == "the user's notes"
    assert json.loads((run / "summary.json").read_text())["reached"] == 1.2


@pytest.mark.parametrize("names", [["path.jsonl"], ["summary.json"], ["path.jsonl", "summary.json", "mine.txt"],
                                   ["mine.txt"]])
def test_user_files_in_the_output_directory(names, di_compiled, tmp_path, capsys):
    run = tmp_path / "run"
    run.mkdir()
    for n in names:
        (run / n).write_text(f"the user's {n}\n")
    g = write(tmp_path / "g.json", json.dumps(DI_GUESS))
    before = listing(run)
    err = refused(capsys, [*CONTINUE, "--guess", g, "--out", str(run)], "is not empty")
    assert "--overwrite" in err and listing(run) == before
    refused(capsys, [*CONTINUE, "--guess", g, "--out", str(run), "--resume"], "no run.json")
    code = main([*CONTINUE, "--guess", g, "--out", str(run), "--overwrite"])
    capsys.readouterr()
    assert code == 0
    for n in names:
        if n not in ("path.jsonl", "summary.json"):
            assert (run / n).read_text() == f"the user's {n}\n"
    assert json.loads((run / "summary.json").read_text())["reached"] == 1.5


def test_atlas_resume_without_a_run(tmp_path, capsys, no_compute):
    refused(capsys, ["atlas", "--model", "double_integrator", "--grid", "b=1:2:2", "--out", str(tmp_path / "x"),
                     "--resume"], "nothing to resume")
    refused(capsys, ["atlas", "--model", "double_integrator", "--grid", "b=1:2:2", "--out", str(tmp_path),
                     "--resume"], "no run.json")


# ----------------------------------------------------------------------------------------------
# 8. the Python API: arguments checked, never status ok for work not done

@pytest.fixture(scope="module")
def di_flow(di_compiled):
    from pmp_shoot.flow import HamiltonianFlow
    from pmp_shoot.models import double_integrator

    return HamiltonianFlow(double_integrator.PROBLEM)


Y0 = np.array([-1.0, 0.0, 1.0, 1.0])
FLOW_CALLS = [
    ("backward", lambda fl: fl(Y0, 0.0, -5.0), "integrates forward in time: t1 = -5 < t0 = 0"),
    ("t1 < t0", lambda fl: fl(Y0, 3.0, 1.0), "integrates forward in time: t1 = 1 < t0 = 3"),
    ("NaN t1", lambda fl: fl(Y0, 0.0, float("nan")), "must be finite"),
    ("inf t1", lambda fl: fl(Y0, 0.0, float("inf")), "must be finite"),
    ("NaN t0", lambda fl: fl(Y0, float("nan"), 1.0), "must be finite"),
    ("text t1", lambda fl: fl(Y0, 0.0, "soon"), "integration times must be numbers"),
    ("None t1", lambda fl: fl(Y0, 0.0, None), "integration times must be numbers"),
    ("t_eval after t1", lambda fl: fl(Y0, 0.0, 1.0, t_eval=[0.5, 2.0]), "lie in [t0, t1] = [0, 1]"),
    ("t_eval before t0", lambda fl: fl(Y0, 0.5, 1.0, t_eval=[0.0]), "lie in [t0, t1]"),
    ("t_eval unsorted", lambda fl: fl(Y0, 0.0, 1.0, t_eval=[0.7, 0.5]), "sorted"),
    ("t_eval NaN", lambda fl: fl(Y0, 0.0, 1.0, t_eval=[np.nan]), "finite times"),
    ("short y0", lambda fl: fl(Y0[:3], 0.0, 1.0), "must have shape (4,) for problem double_integrator, got shape (3,)"),
    ("long y0", lambda fl: fl(np.r_[Y0, 1.0], 0.0, 1.0), "got shape (5,)"),
    ("2-d y0", lambda fl: fl(Y0.reshape(2, 2), 0.0, 1.0), "got shape (2, 2)"),
    ("None y0", lambda fl: fl(None, 0.0, 1.0), "got shape ()"),
    ("text y0", lambda fl: fl(["a"] * 4, 0.0, 1.0), "must be 4 numbers"),
    ("jacobian shape", lambda fl: fl(Y0, 0.0, 1.0, jacobian=np.eye(3)), "4 x k array, got shape (3, 3)"),
    ("jacobian NaN", lambda fl: fl(Y0, 0.0, 1.0, jacobian=np.full((4, 2), np.nan)), "non-finite entries"),
    ("sigma0", lambda fl: fl(Y0, 0.0, 1.0, sigma0=[1, 1, 1]), "branch signs"),
    ("events shape", lambda fl: fl.events(Y0[:3]), "got shape (3,)"),
    ("hamiltonian shape", lambda fl: fl.hamiltonian(np.zeros((4, 1))), "got shape (4, 1)"),
]


@pytest.mark.parametrize("name, call, message", FLOW_CALLS, ids=[c[0] for c in FLOW_CALLS])
def test_flow_arguments(name, call, message, di_flow):
    with pytest.raises(InputError) as info:
        call(di_flow)
    assert message in str(info.value) and "\n" not in str(info.value)


@pytest.mark.parametrize("where, value", [(2, np.nan), (0, np.inf), (3, -np.inf)])
def test_non_finite_states_are_not_ok(where, value, di_flow):
    y = Y0.copy()
    y[where] = value
    r = di_flow(y, 0.0, 1.0)
    assert not r.converged and r.status != 0 and "non-finite" in r.reason


def test_a_good_call_is_ok(di_flow):
    r = di_flow(Y0, 0.0, 2.0, t_eval=[0.0, 1.0, 2.0])
    assert r.converged and abs(r.switches[0].t - 1.0) < 1e-10 and np.all(np.isfinite(r.y_eval))


def _multiple(fl):
    from pmp_shoot.shooting.formulations import MultipleShooting

    sh = MultipleShooting(fl, (0.0, 0.5, 1.0))
    return sh, sh.initial_vector(Y0, 2.0)


def _switching(fl):
    from pmp_shoot.shooting.formulations import SwitchingTimeShooting

    sh = SwitchingTimeShooting(fl, [1], [0])
    return sh, sh.vector(Y0, [1.0], 2.0)


@pytest.mark.parametrize("make", [_multiple, _switching], ids=["MultipleShooting", "SwitchingTimeShooting"])
@pytest.mark.parametrize("change", ["extra", "short", "empty", "2-d"])
@pytest.mark.parametrize("jacobian", [False, True])
def test_shooting_with_a_wrong_length_unknown_vector_is_refused(make, change, jacobian, di_flow):
    sh, z = make(di_flow)
    assert np.all(np.isfinite(sh(z)))
    bad = {"extra": np.r_[z, 1.0], "short": z[:-1], "empty": np.zeros(0), "2-d": np.vstack([z, z])}[change]
    with pytest.raises(InputError) as info:
        sh(bad, jacobian=jacobian)
    assert f"must have shape ({sh.unknowns},)" in str(info.value) and f"got shape {bad.shape}" in str(info.value)
    with pytest.raises(InputError, match="got shape"):
        sh.segments(bad)


def test_shooting_layouts_refuse_bad_pieces(di_flow):
    from pmp_shoot.shooting.formulations import MultipleShooting, SwitchingTimeShooting

    with pytest.raises(InputError, match="node fractions"):
        MultipleShooting(di_flow, (0.0, float("nan"), 1.0))
    with pytest.raises(InputError, match="node fractions"):
        MultipleShooting(di_flow, (0.0, 0.7, 0.5, 1.0))
    with pytest.raises(InputError, match="1 switching times needed, got shape"):
        SwitchingTimeShooting(di_flow, [1], [0]).vector(Y0, [1.0, 1.5], 2.0)
    with pytest.raises(InputError, match="sigma0"):
        SwitchingTimeShooting(di_flow, [1, 1], [0])
    with pytest.raises(InputError, match="at most 1000 shooting segments .*got 10000"):
        MultipleShooting(di_flow, np.linspace(0.0, 1.0, 10001))       # a 115 GB Jacobian for the vehicle


def test_the_api_refuses_a_segment_count_it_cannot_hold(di_compiled):
    import pmp_shoot
    from pmp_shoot.models import double_integrator

    with pytest.raises(InputError, match="at most 1000 shooting segments"):
        pmp_shoot.solve(double_integrator.PROBLEM, DI_GUESS, nodes=10000, fallback_nodes=None)
    with pytest.raises(InputError, match="at most 1000 shooting segments"):
        pmp_shoot.continuation(double_integrator.PROBLEM, "b", di_compiled, 2.0, nodes=5000)


def test_the_api_entry_points_check_their_arguments(di_flow, di_compiled):
    import pmp_shoot
    from pmp_shoot.models import double_integrator

    pr = double_integrator.PROBLEM
    with pytest.raises(InputError, match="a guess is a Guess"):
        pmp_shoot.solve(pr, 3)
    with pytest.raises(GuessError, match="has 1 components"):
        pmp_shoot.solve(pr, {"costate0": [1.0], "tf": 2.0})
    with pytest.raises(InputError, match="must be finite"):
        pmp_shoot.solve(pr, DI_GUESS, parameters={"b": float("nan")})
    with pytest.raises(InputError, match="unknown parameter 'zz'"):
        pmp_shoot.solve(pr, DI_GUESS, parameters={"zz": 1.0})
    with pytest.raises(InputError, match="expected an Extremal"):
        pmp_shoot.verify(None)
    with pytest.raises(InputError, match="unknown parameter 'nope'"):
        pmp_shoot.continuation(pr, "nope", di_compiled, 2.0)
    with pytest.raises(InputError, match="must be finite"):
        pmp_shoot.continuation(pr, "b", di_compiled, float("nan"))
    with pytest.raises(InputError, match="nothing to follow"):
        pmp_shoot.continuation(pr, "b", di_compiled, 1.0)


def test_an_undefined_singular_control_is_nan_not_a_crash():
    """u_sing = -A/B where B = 0 (e.g. at the zero costates of a failed transcription): NaN."""
    from pmp_shoot.flow import HamiltonianFlow
    from pmp_shoot.models import underwater_vehicle

    fl = HamiltonianFlow(underwater_vehicle.PROBLEM)
    u = np.zeros(fl.m)
    assert np.isnan(fl.singular(2, "control", np.zeros(fl.ny), u))
    assert np.all(np.isnan(fl.singular(2, "control_grad", np.zeros(fl.ny), u)))


def test_a_singular_arc_through_an_undefined_feedback_is_a_status_not_a_crash():
    """Integrating in singular mode where u_sing = -A/B has B = 0 (zero costates): a flow result
    with its own status and reason (it was a ZeroDivisionError out of the compiled integrator,
    exit 4 on the command line); an unknown mode name is an InputError (it was a KeyError)."""
    from pmp_shoot.flow import HamiltonianFlow
    from pmp_shoot.models import underwater_vehicle

    fl = HamiltonianFlow(underwater_vehicle.PROBLEM)
    y = np.zeros(fl.ny)
    y[1] = 1.0
    r = fl(y, 0.0, 1.0, mode=("standard", "standard", "singular"))
    assert not r.converged and r.status == 5 and "divides by zero" in r.reason
    with pytest.raises(InputError, match="modes must be 3 of"):
        fl(y, 0.0, 1.0, mode=("bang", "bang", "singular"))


# ----------------------------------------------------------------------------------------------
# 9. the compiled-module cache: unusable or damaged, one warning and a recompile elsewhere

_SCRIPT = textwrap.dedent("""
    from pmp_shoot.flow import HamiltonianFlow
    from pmp_shoot.models import double_integrator
    fl = HamiltonianFlow(double_integrator.PROBLEM)
    print("E", fl.events([-1.0, 0.0, 2.0, 1.0]))
""")


def _process(cache: str | Path) -> subprocess.CompletedProcess:
    """A fresh process that builds the double integrator's flow and calls one small kernel (compiled
    lazily, so a recompile costs about a second)."""
    env = dict(os.environ, PMP_SHOOT_CACHE=str(cache))
    return subprocess.run([sys.executable, "-c", _SCRIPT], capture_output=True, text=True, env=env, timeout=300)


def _ok(r: subprocess.CompletedProcess, warning: str | None) -> None:
    assert r.returncode == 0, r.stderr
    assert "E [1.]" in r.stdout and "Traceback" not in r.stderr
    warnings = [ln for ln in r.stderr.splitlines() if "warning" in ln]
    if warning is None:
        assert not warnings, r.stderr
    else:
        assert len(warnings) == 1 and warning in warnings[0], r.stderr


@pytest.fixture(scope="module")
def seeded_cache(tmp_path_factory):
    """A cache with the double integrator's module and the numba cache of its event kernel."""
    cache = tmp_path_factory.mktemp("cache") / "seed"
    _ok(_process(cache), None)
    return cache


def _private_folder(stderr: str) -> Path:
    return Path(stderr.split("compiling in ", 1)[1].split(" (set PMP_SHOOT_CACHE)", 1)[0])


@pytest.mark.parametrize("make, why", [
    ("a file", "is not a directory"),
    ("under a file", "cannot be created"),
    ("under /proc", "cannot be created"),
    ("read-only", "is not writable"),
])
def test_an_unusable_cache_folder_falls_back_to_a_private_one(make, why, tmp_path):
    if make == "a file":
        cache = tmp_path / "a_file"
        cache.write_text("not a folder")
    elif make == "under a file":
        (tmp_path / "a_file").write_text("not a folder")
        cache = tmp_path / "a_file" / "cache"
    elif make == "under /proc":
        cache = Path("/proc/pmp_shoot_hostile_cache")
    else:
        if os.geteuid() == 0:
            pytest.skip("root writes into a read-only folder (the /proc case covers an unwritable place)")
        cache = tmp_path / "ro"
        cache.mkdir()
        cache.chmod(0o500)
    r = _process(cache)
    _ok(r, "cache folder unusable")
    assert why in r.stderr
    assert not _private_folder(r.stderr).exists()       # removed with the process


def test_a_truncated_cached_module_is_regenerated(seeded_cache, tmp_path):
    cache = tmp_path / "cache"
    shutil.copytree(seeded_cache, cache)
    module = next(cache.glob("pmp_shoot_gen_*.py"))
    module.write_text(module.read_text()[:3000])
    _ok(_process(cache), "damaged cached module")
    _ok(_process(cache), None)                           # repaired for the next process


@pytest.mark.parametrize("suffix", [".nbi", ".nbc"])
def test_a_truncated_numba_cache_file_is_recompiled(suffix, seeded_cache, tmp_path):
    cache = tmp_path / "cache"
    shutil.copytree(seeded_cache, cache)
    damaged = next((cache / "__pycache__").glob(f"*.events_ptr-*{suffix}"))
    damaged.write_bytes(damaged.read_bytes()[:10])
    _ok(_process(cache), "damaged numba cache")
    _ok(_process(cache), None)


def test_a_guess_from_a_newer_pmp_shoot_is_refused(tmp_path, capsys):
    g = write(tmp_path / "g.json", json.dumps({"schema": "pmp_shoot.extremal/99", "costate0": [1.0, 1.0], "tf": 2.0}))
    refused(capsys, ["solve", "--model", "double_integrator", "--guess", g], "newer pmp_shoot")


@pytest.mark.parametrize("grid, message", [
    ("I=-1:-0.5:3", "no cell is inside the problem (e.g. inertia I must be > 0"),
    ("b3=-0.5,-0.2", "no cell is inside the problem"),
])
def test_an_atlas_with_no_cell_inside_the_problem_is_refused_before_computing(grid, message, tmp_path, capsys,
                                                                             no_compute):
    """As --param I=-1 is refused, so is a grid that has no admissible cell (it used to be computed,
    every cell failing); a grid with some inadmissible cells maps them as failed cells."""
    refused(capsys, ["atlas", "--grid", grid, "--out", str(tmp_path / "run")], message)
    assert not (tmp_path / "run").exists()
