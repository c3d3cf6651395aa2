"""The command line's solve: the main job against the paper, any problem by name or by file,
JSON and figure output, exit codes and one-line errors."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys

import numpy as np
import pytest

from pmp_shoot.cli import main

from . import references as R

# Table 1 of the paper (t_f printed to 8 digits, 4.6e-7 above ours; durations good to ~1e-3)
TABLE1_TF = 9.63621866
TABLE1_XI = [0.71011826, 0.31894166, 2.34499990, 0.37987736, 1.06396020,
             1.06638530, 0.37894378, 2.34425230, 0.31793702, 0.71080287]


def run(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "pmp_shoot.cli", *args], capture_output=True, text=True,
                          timeout=900)


def test_solve_default_case_is_table_1(tmp_path, capsys):
    out, png = tmp_path / "e.json", tmp_path / "e.png"
    code = main(["solve", "--json", str(out), "--plot", str(png)])
    text = capsys.readouterr().out
    assert code == 0 and "converged" in text and f"wrote {out}" in text and f"wrote {png}" in text
    d = json.loads(out.read_text())
    assert d["schema"] == "pmp_shoot.extremal/2" and d["converged"]
    assert abs(d["tf"] - TABLE1_TF) < 1e-6 and d["cost"] == d["tf"] and d["tf_free"] is True
    xi = np.array([a["t1"] - a["t0"] for a in d["arcs"]])
    assert len(xi) == 10 and np.max(np.abs(xi - TABLE1_XI)) < 2e-3
    assert d["hamiltonian_drift"] < 1e-10 and d["terminal_error"] < 1e-10 and d["maximum_condition"] < 1e-12
    assert all(a["kinds"] == {"u1": "bang", "u2": "bang", "u3": "bang"} for a in d["arcs"])
    for key in ("converged", "tf", "costate0", "switching_times", "arcs", "residual_norm", "hamiltonian_drift",
                "parameters", "switches", "symmetry", "extra"):
        assert key in d
    assert png.stat().st_size > 10000


GALLERY_GUESSES = {
    "double_integrator_energy": {"costate0": [10.0, 5.0]},
    "double_integrator_free_speed": {"costate0": [0.8, 1.1], "tf": 1.3},
    "double_integrator": {"costate0": [1.2, 0.9], "tf": 2.3},
    "lunar_landing": {"costate0": [-0.1, 0.1, 0.3], "tf": 1.2},
    "lq_terminal": {"costate0": [2.0, 2.0]},
    "saturated_energy": {"costate0": [0.3]},
    "harmonic_lq": {"costate0": [-1.0]},
}


@pytest.mark.parametrize("name", sorted(GALLERY_GUESSES))
def test_gallery_from_a_rough_guess_matches_its_reference(name, tmp_path, capsys):
    guess, out = tmp_path / "g.json", tmp_path / "e.json"
    guess.write_text(json.dumps(GALLERY_GUESSES[name]))
    code = main(["solve", "--model", name, "--guess", str(guess), "--json", str(out), "--quiet"])
    capsys.readouterr()
    assert code == 0
    d = json.loads(out.read_text())
    ref = R.ALL[name]()
    assert abs(d["tf"] - ref["tf"]) < 1e-8
    assert abs(d["cost"] - ref["cost"]) < 1e-8
    assert np.max(np.abs(np.array(d["costate0"]) - ref["costate0"])) < 1e-8
    assert d["checks"]["transversality"] < 1e-9
    assert d["tf_free"] is (name in ("double_integrator_free_speed", "double_integrator", "lunar_landing"))


def test_a_gallery_file_loaded_by_its_path(tmp_path, capsys):
    import pmp_shoot.models.lunar_landing as mod

    copy = tmp_path / "my_landing.py"
    shutil.copy(mod.__file__, copy)
    guess = tmp_path / "g.json"
    guess.write_text(json.dumps(GALLERY_GUESSES["lunar_landing"]))
    out = tmp_path / "e.json"
    assert main(["solve", "--model", str(copy), "--guess", str(guess), "--json", str(out), "--quiet"]) == 0
    d = json.loads(out.read_text())
    ref = R.lunar_landing()
    assert abs(d["tf"] - ref["tf"]) < 1e-8 and abs(d["cost"] - ref["cost"]) < 1e-8
    capsys.readouterr()


def _guess(tmp_path, text: str) -> str:
    p = tmp_path / "g.json"
    p.write_text(text)
    return str(p)


@pytest.mark.parametrize("args, message", [
    (["--inertia", "0"], "inertia I must be > 0"),
    (["--inertia", "-1"], "inertia I must be > 0"),
    (["--inertia", "1e-300"], "divides by it"),
    (["--param", "m1=25.6"], "m1 = m3"),
    (["--param", "m1=1e-300"], "divides by it"),
    (["--param", "I=1", "--inertia", "2"], "given twice"),
    (["--param", "nope=1"], "unknown parameter 'nope'"),
    (["--u3-bound", "0"], "u3-bound must be > 0"),
    (["--u3-bound", "abc"], "expected a number"),
    (["--guess", "/nonexistent/guess.json"], "no such file"),
    (["--multiple-shooting", "0"], "whole number >= 1"),
    (["--multiple-shooting", "10000"], "at most 200"),
    (["--tol", "1e10"], "must lie in (0, 1e-3]"),
    (["--model", "nope"], "unknown model 'nope'"),
    (["--model", "/nonexistent/model.py"], "no such file"),
    (["--model", "double_integrator", "--inertia", "2"], "--inertia is an option of the underwater vehicle"),
    (["--json", "/nonexistent/dir/e.json"], "--json"),
    (["--plot", "/tmp/x.xyz"], "--plot"),
])
def test_bad_input_one_line_exit_2(args, message, capsys):
    code = main(["solve", *args])
    err = capsys.readouterr().err
    assert code == 2 and message in err and len(err.strip().splitlines()) == 1 and "Traceback" not in err


@pytest.mark.parametrize("content, message", [
    ("{not json", "invalid JSON"),
    ('{"tf": 9.6}', "has no 'costate0'"),
    ('{"costate0": [1, 2, 3], "tf": 9.6}', "has 3 components"),
    ('{"costate0": [1, 2, 3, 4, 5, NaN], "tf": 9.6}', "finite numbers"),
    ('{"costate0": [1, 2, 3, 4, 5, 6], "tf": 0}', "'tf' must be > 0"),
    ('{"costate0": [1, 2, 3, 4, 5, 6]}', "has no 'tf'"),
    ('{"costate0": [1, 2, 3, 4, 5, "a"], "tf": 9}', "finite numbers"),
    ('{"costate0": [1, 2, 3, 4, 5, 6], "tf": 9, "arcs": [{"t0": 0}]}', "'arcs' must be a list"),
    ("[" * 100000 + "]" * 100000, "nest"),
])
def test_bad_guess_files(tmp_path, content, message, capsys):
    code = main(["solve", "--guess", _guess(tmp_path, content)])
    err = capsys.readouterr().err
    assert code == 2 and message in err and len(err.strip().splitlines()) == 1


def test_not_converged_exit_1_and_no_stale_result(tmp_path, capsys):
    out = tmp_path / "e.json"
    out.write_text('{"converged": true}')           # an earlier run's result
    g = _guess(tmp_path, '{"costate0": [1, 1, 1, 1, 1, 1], "tf": 3.0}')
    code = main(["solve", "--guess", g, "--strategy", "newton", "--multiple-shooting", "1", "--quiet", "--json",
                 str(out)])
    assert code == 1 and "NOT converged" in capsys.readouterr().out
    d = json.loads(out.read_text())
    assert d["converged"] is False and d["residual_history"]


def test_console_entry_point_process():
    r = run("solve", "--inertia", "nan")
    assert r.returncode == 2 and "finite" in r.stderr and "Traceback" not in r.stderr


def test_the_catalogue_is_named_only_where_a_model_declares_one(tmp_path, capsys):
    """The double integrator declares no known extremals: its branch line names no catalogue."""
    from pmp_shoot.cli import main

    assert main(["solve", "--model", "double_integrator", "--json", str(tmp_path / "e.json")]) == 0
    line = next(s for s in capsys.readouterr().out.splitlines() if s.startswith("branch:"))
    assert line.strip() == "branch: u: +-"


@pytest.mark.parametrize("flags", [["--jsonl", "m.jsonl"], ["--bang-singular"],
                                   ["--jsonl", "m.jsonl", "--bang-singular"]])
def test_homotopy_options_without_singular_are_refused(flags, tmp_path, capsys):
    """--jsonl and --bang-singular belong to --singular: alone they were silently ignored (issue 20)."""
    from pmp_shoot.cli import main

    argv = ["solve", "--model", "double_integrator"] + [str(tmp_path / f) if f.endswith(".jsonl") else f for f in flags]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert "--singular CONTROL" in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "m.jsonl").exists()


@pytest.mark.parametrize("value", ["", ",", "I,,b3", "I,inertia"])
def test_verify_refuses_malformed_sensitivity_lists(value, capsys):
    """Issue 20: an empty name in --sensitivity was dropped silently (an empty list, no sensitivity at
    all); a name given twice (here through its alias) is refused too."""
    from pmp_shoot.cli import main

    assert main(["verify", "--sensitivity", value]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--sensitivity" in err[0]


@pytest.mark.parametrize("repeat", [["--param", "b"], ["--from", "2"], ["--to", "4"]])
def test_continue_refuses_a_repeated_option(repeat, tmp_path, capsys):
    """Issue 20: a repeated --param or --from silently kept the last value."""
    from pmp_shoot.cli import main

    out = tmp_path / "run"
    argv = ["continue", "--model", "double_integrator", "--param", "b", "--from", "1", "--to", "3",
            "--out", str(out)] + repeat
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "given twice" in err[0]
    assert not out.exists()
