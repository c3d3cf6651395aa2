"""``pmp-shoot transcribe`` (any --model) and the transcription branch of ``pmp-shoot solve``."""

from __future__ import annotations

import json

import pytest

from pmp_shoot.cli import main


def _cli(argv, capsys):
    code = main(argv)
    out = capsys.readouterr()
    return code, out.out, out.err


@pytest.mark.parametrize("argv,needle", [
    (["transcribe", "--grid", "5"], "grid must be >= 10"),
    (["transcribe", "--grid", "abc"], "expected a whole number"),
    (["transcribe", "--inertia", "two"], "expected a number"),
    (["transcribe", "--u3-bound", "0"], "u3-bound must be > 0"),
    (["transcribe", "--grids", "100,50"], "increasing"),
    (["transcribe", "--tf-max", "-1"], "expected a number > 0"),
    (["transcribe", "--smoothing", "-1"], "smoothing must be a finite number >= 0"),
    (["transcribe", "--grid", "50", "--grids", "20,40"], "disagree on the finest grid"),
    (["transcribe", "--model", "no_such_model"], "unknown model"),
    (["transcribe", "--model", "turnpike", "--inertia", "2"], "option of the underwater vehicle"),
    (["transcribe", "--controls", "stage"], "invalid choice"),
    (["solve", "--from-transcription", "--grid", "3"], "grid needs 10 to 1000000 cells"),
    (["solve", "--from-transcription", "--controls", "x"], "invalid choice"),
])
def test_bad_input_one_line(argv, needle, capsys):
    code, out, err = _cli(argv, capsys)
    assert code == 2, err
    assert needle in err
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err


def test_outputs_checked_before_any_computation(capsys, tmp_path):
    code, out, err = _cli(["transcribe", "--model", "double_integrator", "--json", str(tmp_path / "no" / "x.json")],
                          capsys)
    assert code == 2 and "--json" in err and "grid N" not in err and len(err.strip().splitlines()) == 1
    code, out, err = _cli(["transcribe", "--model", "double_integrator", "--plot", str(tmp_path / "x.txt")], capsys)
    assert code == 2 and "--plot" in err and "grid N" not in err


@pytest.mark.parametrize("name,sequence", [("double_integrator", "+-"), ("lunar_landing", "-+"),
                                           ("turnpike", "-S+"), ("saturated_energy", "~^"),
                                           ("double_integrator_energy", "~")])
def test_transcribe_any_gallery_model_prints_its_structure(name, sequence, capsys):
    code, out, err = _cli(["transcribe", "--model", name, "--grid", "100", "--starts", "2"], capsys)
    assert code == 0, err
    assert f"u: {sequence} " in out and "structure:" in out and "lambda(0) estimate" in out
    assert out.strip().splitlines()[-1].startswith("transcription N = 100 (nodal controls): optimal")


def test_transcribe_plot_of_a_one_state_problem(capsys, tmp_path):
    png = tmp_path / "turnpike.png"
    code, out, err = _cli(["transcribe", "--model", "turnpike", "--grid", "60", "--starts", "1", "--plot", str(png),
                           "--quiet"], capsys)
    assert code == 0, err
    assert png.stat().st_size > 10000 and len(out.strip().splitlines()) == 1


def test_infeasible_request_is_reported(capsys, tmp_path):
    out_json = tmp_path / "inf.json"
    code, out, err = _cli(["transcribe", "--grid", "20", "--starts", "1", "--tf-max", "3", "--json", str(out_json)],
                          capsys)
    assert code == 1
    assert "Traceback" not in err
    assert "FAILED" in out and "Infeasible" in out
    d = json.loads(out_json.read_text())
    assert d["status"] == "Infeasible_Problem_Detected" and d["success"] is False and d["converged"] is False


def test_transcribe_json_and_plot(capsys, tmp_path):
    from pmp_shoot.direct.transcription import from_dict
    from pmp_shoot.models import load_problem

    out_json, out_png = tmp_path / "t.json", tmp_path / "t.png"
    code, out, err = _cli(["transcribe", "--inertia", "2", "--grid", "50", "--starts", "1", "--controls", "cell",
                           "--json", str(out_json), "--arrays", "--plot", str(out_png)], capsys)
    assert code == 0, err
    d = json.loads(out_json.read_text())
    for key in ("tf", "status", "grid", "structure", "costate0", "history", "bang_bang", "switching_times",
                "control_scheme", "hamiltonian_range", "constraint_violation", "cost"):
        assert key in d
    assert d["grid"] == 50 and len(d["costate0"]) == 6 and d["control_scheme"] == "cell"
    for name in ("u1", "u2", "u3"):
        arcs = d["structure"][name]
        assert arcs[0]["t0"] == 0.0 and arcs[-1]["t1"] == pytest.approx(d["tf"])
        assert all(a["kind"] in ("bang+", "bang-", "singular") for a in arcs)
        assert all(a["t1"] >= a["t0"] for a in arcs)
    assert len(d["arrays"]["controls"]["u1"]) == 50 and len(d["arrays"]["costates"]["lambda1"]) == 51
    assert out_png.stat().st_size > 10000
    tr = from_dict(d, load_problem("underwater_vehicle"))
    assert tr.grid == 50 and tr.tf == pytest.approx(d["tf"])


def test_cli_nodal_is_the_default(capsys, tmp_path):
    out_json = tmp_path / "n.json"
    code, out, err = _cli(["transcribe", "--inertia", "2", "--grid", "50", "--starts", "1", "--json", str(out_json),
                           "--arrays"], capsys)
    assert code == 0, err
    assert "(nodal controls)" in out
    d = json.loads(out_json.read_text())
    assert d["control_scheme"] == "nodal" and len(d["arrays"]["controls"]["u1"]) == 51


def test_solve_from_transcription_any_model(tmp_path):
    """``solve --from-transcription`` on a gallery problem: the turnpike's closed form (cost 3/8,
    junctions 1 and 1.5, docs/gallery.md) after the arc-structure shooting."""
    import subprocess
    import sys

    out_json = tmp_path / "e.json"
    # a separate process: the printer of ``solve`` binds sys.stdout when it is imported
    r = subprocess.run([sys.executable, "-m", "pmp_shoot.cli", "solve", "--model", "turnpike", "--from-transcription",
                        "--grid", "100", "--json", str(out_json)], capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr
    assert "arc-structure shooting: converged" in r.stdout
    d = json.loads(out_json.read_text())
    assert d["converged"] and d["cost"] == pytest.approx(3 / 8, abs=1e-9)
    assert [a["t1"] for a in d["arcs"][:-1]] == pytest.approx([1.0, 1.5], abs=1e-9)
    assert d["extra"]["warm_start"]["transcription_grid"] == 100


@pytest.mark.parametrize("flag, value, message", [("--seed", "-1", "seed must be"),
                                                  ("--max-iter", "1000000000000000", "max_iter must be"),
                                                  ("--tf-max", "1e-300", "tf_max must be"),
                                                  ("--starts", "1000000000", "starts must be")])
def test_transcribe_refuses_out_of_range_options_in_one_line(flag, value, message, tmp_path, capsys):
    """Issue 20's hostile inputs: these ended in IPOPT's or numpy's tracebacks, or ran unbounded."""
    from pmp_shoot.cli import main

    out = tmp_path / "t.json"
    assert main(["transcribe", "--model", "double_integrator", flag, value, "--json", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0]
    assert not out.exists()
