"""pmp_shoot.regularized_homotopy and scripts/regularized_sweep.py: the interval detector, the
edges, one continuation step in I and in b3, the kept members, kill and resume."""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path

import numpy as np

from pmp_shoot import regularized_homotopy as rh
from pmp_shoot.guess import shipped
from pmp_shoot.models import get_model
from pmp_shoot.regularization import RegularizedFlow, RegularizedShooting, sparse_newton, start_from

_SCRIPT = Path(__file__).resolve().parents[1] / "scripts" / "regularized_sweep.py"
_SPEC = importlib.util.spec_from_file_location("regularized_sweep", _SCRIPT)
sweep = importlib.util.module_from_spec(_SPEC)
_SPEC.loader.exec_module(sweep)


def test_runs_below_keeps_long_runs_only():
    t = np.linspace(0.0, 1.0, 101)
    a = np.ones_like(t)
    a[10:31] = 0.2          # 0.10 .. 0.30: kept
    a[50:52] = 0.2          # 0.01 long: dropped
    runs = rh.runs_below(t, a, 0.9, 0.05)
    assert len(runs) == 1
    assert abs(runs[0][0] - 0.10) < 1e-12 and abs(runs[0][1] - 0.30) < 1e-12


def test_one_step_in_inertia_from_the_shipped_member():
    """The shipped eps = 1e-2 member at I = 0.12 re-solved at I = 0.13 (previous point as the
    guess): converges, the flow carries the new I, and t_f grows with I (as in the sweep)."""
    model = get_model("underwater_vehicle")
    member = json.loads(shipped("underwater_I012_regularized.json").read_text())
    flow = RegularizedFlow(model, "u3", {"I": 0.12, "eps": member["parameters"]["eps"]})
    sh, z = start_from(flow, member)
    fl = sh.flow.with_parameters({"I": 0.13})
    assert fl.values["I"] == 0.13 and sh.flow.values["I"] == 0.12
    rep = sparse_newton(RegularizedShooting(fl, sh.fractions), z, tol=1e-9)
    assert rep.converged, rep.reason
    tf = rep.z[fl.n]
    assert member["tf"] + 1e-3 < tf < member["tf"] + 2e-2


def test_one_step_in_the_u3_bound_keeps_u3_inside_the_new_bound():
    """The same member re-solved at b3 = 0.9 (Path1D of --param u3_bound): converges, u3 stays in
    [-0.9, 0.9] and reaches the bound, and t_f grows as the bound shrinks."""
    model = get_model("underwater_vehicle")
    member = json.loads(shipped("underwater_I012_regularized.json").read_text())
    path = sweep.Path1D(model, "u3_bound", member["parameters"]["eps"])
    sh, z = start_from(path.flow, member)
    sh9, rep = path.solve(0.9, sh.fractions, z, 1e-9)
    assert rep.converged, rep.reason
    assert sh9.flow.values["b3"] == 0.9 and sh9.flow.flow.hi[2] == 0.9
    t = np.linspace(0.0, rep.z[sh9.flow.n], 801)
    u3 = np.array([sh9.flow.controls(y)[2] for y in sh9.states_at(rep.z, t)])
    assert np.max(np.abs(u3)) <= 0.9 + 1e-12 and np.max(np.abs(u3)) > 0.89
    assert rep.z[sh9.flow.n] > member["tf"]


def test_value_of_reads_old_and_new_lines():
    assert rh.value_of({"I": 0.5}) == 0.5
    assert rh.value_of({"param": "b3", "value": 0.107, "b3": 0.107}) == 0.107


def test_edge_brackets_the_last_member_with_pieces_toward_the_bang_bang_end():
    """u3 bound: the bang-bang end is the small b3, so the walk goes downward; lengths 0.3, 0.2,
    0.1 at b3 = 0.18, 0.17, 0.16 extrapolate to zero at 0.15, and 0.155 (none) closes the bracket."""
    rows = [{"param": "b3", "value": v, "singular_pieces_count": c, "singular_pieces_length": L}
            for v, c, L in ((0.2, 2, 0.4), (0.18, 2, 0.3), (0.17, 2, 0.2), (0.16, 2, 0.1),
                            (0.155, 0, 0.0), (0.12, 0, 0.0))]
    bracket, zero = rh.edge(rows, -1.0, "singular_pieces_count", "singular_pieces_length")
    assert bracket == [0.16, 0.155]
    assert abs(zero - 0.15) < 1e-9
    # inertia: the bang-bang end is the large I; a growing length has no zero
    rows = [{"I": v, "interior_count": 1, "longest_interior": L} for v, L in ((0.5, 0.1), (0.6, 0.2))]
    assert rh.edge(rows, 1.0, "interior_count", "longest_interior") == ([0.6, None], None)


_DATA = Path(__file__).resolve().parent / "data"


def _settings(**kw):
    return rh.HomotopyOptions(**kw)


def test_the_last_singular_arcs_in_the_u3_bound_homotopy():
    """I = 0.12, eps = 1e-6, members of `--param u3_bound` kept at b3 = 0.155 and 0.145
    (tests/data): re-solved by multiple shooting they converge to the stored t_f; at 0.155 u3
    follows the singular feedback on two pieces symmetric about t_f/2 (0.052 long each, inside
    |t - t_f/2| < 0.16, |u3_sing| < 0.02 there), at 0.145 nowhere for 0.03 -- while u3 still has
    interior (regularized fast-switching) intervals there."""
    path = sweep.Path1D(get_model("underwater_vehicle"), "u3_bound", 1e-6)
    found = {}
    for b3 in (0.155, 0.145):
        member = json.loads((_DATA / f"member_eps1e-06_b3{b3:g}.json").read_text())
        assert member["parameters"]["b3"] == b3
        sh, z = start_from(path.at(b3), member)
        rep = sparse_newton(sh, z, tol=2e-9)
        assert rep.converged, rep.reason
        tf = float(rep.z[sh.flow.n])
        assert abs(tf - member["tf"]) < 1e-8
        m = rh.measure_member(sh, rep.z, _settings())
        assert m["hamiltonian_drift"] < 1e-9
        found[b3] = (tf, m)
    tf, m = found[0.155]
    assert m["singular_pieces_count"] == 2
    (a0, a1), (b0, b1) = m["singular_pieces"]
    assert abs((a0 + b1) - tf) < 2e-3 and abs((a1 + b0) - tf) < 2e-3      # symmetric about t_f/2
    assert 0.04 < a1 - a0 < 0.065 and b1 < tf / 2 + 0.16
    assert max(m["max_abs_using_core"]) < 0.02
    tf, m = found[0.145]
    assert m["singular_pieces_count"] == 0 and m["interior_count"] > 0


def _run(out: Path, *extra: str, stdout=None):
    import subprocess
    import sys

    cmd = [sys.executable, str(_SCRIPT), "--param", "u3_bound", "--eps", "1e-2", "--to", "0.7",
           "--step", "0.02", "--npoints", "1001", "--bisect", "2", "--no-figure", "--out", str(out),
           *extra]
    return subprocess.Popen(cmd, stdout=stdout or subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                            text=True)


def test_a_killed_sweep_resumes_to_the_same_lines(tmp_path):
    """SIGKILL a sweep (eps = 1e-2, b3 from 1 toward 0.7) after a few lines, tear its last line,
    then --resume: the file ends with exactly the lines of an uninterrupted run (values and t_f),
    nothing lost or repeated."""
    import time

    full = tmp_path / "full"
    assert _run(full).wait(timeout=600) == 0
    want = rh.read_rows(full / "sweep_eps1e-02.jsonl")
    assert len(want) >= 10 and abs(rh.value_of(want[-1]) - 0.7) < 1e-12

    cut = tmp_path / "cut"
    proc = _run(cut)
    lines = cut / "sweep_eps1e-02.jsonl"
    t0 = time.time()
    while time.time() - t0 < 300:
        if lines.is_file() and len(rh.read_rows(lines)) >= 4:
            break
        time.sleep(0.05)
    proc.kill()
    proc.wait()
    got = rh.read_rows(lines)
    assert 4 <= len(got) < len(want), "the run was not interrupted midway"
    with open(lines, "a") as fh:
        fh.write('{"schema": "pmp_shoot.regularized_sw')          # a torn last line
    import subprocess

    resumed = _run(cut, "--resume", stdout=subprocess.PIPE)
    said, _ = resumed.communicate(timeout=600)
    assert resumed.returncode == 0
    assert "resuming at b3 = " in said and "lines)" in said     # went on, did not start over
    got = rh.read_rows(lines)
    assert [r["value"] for r in got] == [r["value"] for r in want]
    assert max(abs(a["tf"] - b["tf"]) for a, b in zip(got, want)) < 1e-9
