"""The command line: the main job, JSON output, exit codes and one-line errors on bad input."""

import json
import subprocess
import sys

import pytest

from pmp_shoot.cli import main


def run(*args):
    return subprocess.run([sys.executable, "-m", "pmp_shoot.cli", *args], capture_output=True,
                          text=True, timeout=600)


def test_solve_default_case(tmp_path, capsys):
    out = tmp_path / "e.json"
    png = tmp_path / "e.png"
    code = main(["solve", "--json", str(out), "--plot", str(png)])
    text = capsys.readouterr().out
    assert code == 0
    assert "converged" in text and "t_f = 9.636218" in text
    d = json.loads(out.read_text())
    assert d["converged"] and len(d["costate0"]) == 6 and abs(d["tf"] - 9.6362182) < 1e-6
    assert png.stat().st_size > 10000


def _guess(tmp_path, text):
    p = tmp_path / "g.json"
    p.write_text(text)
    return str(p)


@pytest.mark.parametrize("args, message", [
    (["--inertia", "0"], "inertia I must be > 0"),
    (["--inertia", "-1"], "inertia I must be > 0"),
    (["--param", "m1=25.6"], "m1 = m3"),
    (["--u3-bound", "0"], "u3-bound must be > 0"),
    (["--u3-bound", "abc"], "invalid float value"),
    (["--guess", "/nonexistent/guess.json"], "guess file not found"),
    (["--multiple-shooting", "0"], "whole number >= 1"),
])
def test_bad_input_one_line_exit_2(args, message, capsys):
    code = main(["solve", *args])
    err = capsys.readouterr().err
    assert code == 2
    assert message in err
    assert len(err.strip().splitlines()) == 1
    assert "Traceback" not in err


@pytest.mark.parametrize("content, message", [
    ("{not json", "not valid JSON"),
    ('{"tf": 9.6}', "has no 'costate0'"),
    ('{"costate0": [1, 2, 3], "tf": 9.6}', "has 3 components"),
    ('{"costate0": [1, 2, 3, 4, 5, NaN], "tf": 9.6}', "NaN"),
    ('{"costate0": [1, 2, 3, 4, 5, 6], "tf": 0}', "'tf' must be > 0"),
    ('{"costate0": [1, 2, 3, 4, 5, 6], "tf": -2}', "'tf' must be > 0"),
    ('{"costate0": [1, 2, 3, 4, 5, "a"], "tf": 9}', "list of numbers"),
    ('{"costate0": [1, 2, 3, 4, 5, 6], "tf": 9, "arcs": [{"t0": 0}]}', "'arcs' must be a list"),
])
def test_bad_guess_files(tmp_path, content, message, capsys):
    code = main(["solve", "--guess", _guess(tmp_path, content)])
    err = capsys.readouterr().err
    assert code == 2 and message in err and len(err.strip().splitlines()) == 1


def test_not_converged_exit_1(tmp_path, capsys):
    g = _guess(tmp_path, '{"costate0": [1, 1, 1, 1, 1, 1], "tf": 3.0}')
    code = main(["solve", "--guess", g, "--multiple-shooting", "1", "--quiet"])
    out = capsys.readouterr().out
    assert code == 1
    assert "NOT converged" in out


def test_console_entry_point_process():
    r = run("solve", "--inertia", "nan")
    assert r.returncode == 2 and "must be finite" in r.stderr and "Traceback" not in r.stderr


def test_second_process_loads_compiled_kernels_from_disk(tmp_path):
    """numba's on-disk cache of the generated module is used by a later process (no recompile)."""
    import os

    env = dict(os.environ, PMP_SHOOT_CACHE=str(tmp_path / "cache"), NUMBA_DEBUG_CACHE="1")
    code = ("from pmp_shoot.models import DOUBLE_INTEGRATOR as M\n"
            "from pmp_shoot.integrate import HamiltonianFlow\n"
            "r = HamiltonianFlow(M)([-1.0, 0.0, 1.0, 1.0], 0.0, 2.0)\n"
            "assert len(r.switches) == 1\n")
    first = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True,
                           timeout=600)
    assert first.returncode == 0, first.stderr
    assert "data saved" in first.stdout
    second = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True,
                            timeout=600)
    assert second.returncode == 0, second.stderr
    assert "data loaded" in second.stdout and "data saved" not in second.stdout
