"""The eps homotopy and the parameter homotopies of regularized members on THE continuation engine
(pmp_shoot.singular.pipeline / family), ``pmp-shoot solve --singular`` with its resumable JSON
lines, the kept members that bracket the last singular arcs in b3 and in I, and the bang-singular
extremal from no guess (a transcription) at I = 0.3, every member re-integrated by scipy."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from pmp_shoot.flow import HamiltonianFlow
from pmp_shoot.io import JsonlStore, shipped
from pmp_shoot.models import load_problem
from pmp_shoot.paths.engine import PathOptions, follow
from pmp_shoot.singular.eps_path import eps_continuation
from pmp_shoot.singular.family import RegularizedFamily
from pmp_shoot.singular.members import sweep_record
from pmp_shoot.singular.pipeline import solve_singular
from pmp_shoot.singular.records import load_members, member_parameters, member_shooting, read_member
from pmp_shoot.singular.regularization import solve_member

PAPER_TF = 9.254699          # the paper's I = 0.12 transcription (10^4 points), its stated digits
DATA = Path(__file__).resolve().parent / "data"
M1, M3 = 13.2, 25.6


@pytest.fixture(scope="module")
def vehicle():
    return load_problem("underwater_vehicle")


@pytest.fixture(scope="module")
def start(vehicle):
    m = read_member(shipped("underwater_I012_regularized.json"), vehicle.n)
    fl = HamiltonianFlow(vehicle, member_parameters(m))
    return fl, m


@pytest.fixture(scope="module")
def homotopy(start):
    """eps = 1e-2 ... 1e-4 (4 a decade) on THE engine from the shipped member."""
    fl, m = start
    sh, z = member_shooting(fl, "u3", m)
    return solve_singular(fl, "u3", sh, z, 1e-4, continuation=eps_continuation(), reference_tf=PAPER_TF)


@pytest.mark.slow
def test_eps_homotopy_members_of_the_vehicle(homotopy):
    """Every member: H_eps = 0 and x(t_f) = x_f to 1e-9; the members at eps < 2e-4 with five
    u3-singular arcs and within 1e-4 of the paper's 9.254699; t_f(eps) decreasing (the sandwich
    t_f* <= t_f(eps)) toward an extrapolated limit below every member, within 2e-4 of the paper's
    value (a 10^4-point transcription, itself about 1e-4 above the continuous optimum)."""
    sol = homotopy
    assert sol.converged, sol.reason
    ms = sol.members
    assert [round(math.log10(m["eps"]) * 4) for m in ms] == list(range(-8, -17, -1))
    for m in ms:
        assert m["hamiltonian_drift"] < 1e-9 and m["terminal_error"] < 1e-9 and m["continuity_defect"] < 1e-9
    small = [m for m in ms if m["eps"] < 2e-4]
    assert len(small) == 2 and all(len(m["singular_arcs"]) == 5 and abs(m["tf"] - PAPER_TF) < 1e-4 for m in small)
    tfs = [m["tf"] for m in ms]
    assert all(b < a for a, b in zip(tfs, tfs[1:]))
    assert sol.tf_limit < tfs[-1] and abs(sol.tf_limit - PAPER_TF) < 2e-4
    assert sol.extrapolation["error_estimate"] < tfs[-1] - sol.tf_limit


@pytest.mark.slow
def test_singular_arcs_checks_glc_proposition_41_omega(homotopy):
    """On the five-arc members: the generalized Legendre-Clebsch coefficient (-1)^q B < 0 on every
    arc (strict), u3_sing within the bounds; at eps < 2e-4 Omega nearly constant on the arcs' cores
    (its range there below a tenth of its range over [0, t_f]) and on the central arc, at the u1
    switch (t_f/2), phi2 = lambda5/m3 nearly vanishes too (Proposition 4.1); the rms of u3 - u3_sing
    on the core of the first (long) singular arc improves tenfold from eps = 3.2e-3 to 1e-4."""
    five = [m for m in homotopy.members if len(m["singular_arcs"]) == 5]
    for m in five:
        assert m["bounds_ok"]
        for c in m["singular_checks"]:
            assert c["glc_strict"] and c["glc_range"][1] < -50.0 and c["driven_state"] == "Omega"
            if m["eps"] < 2e-4:
                lo, hi = c["driven_state_core_range"]
                glo, ghi = c["driven_state_global_range"]
                assert hi - lo < 0.1 * (ghi - glo)
        central = m["singular_checks"][2]
        assert central["t0"] < m["tf"] / 2 < central["t1"]
        u1 = [z for z in central["bang_zero_crossings"] if z["name"] == "u1" and z["kind"] == "crossing"]
        assert len(u1) == 1 and abs(u1[0]["t"] - m["tf"] / 2) < 1e-3
        if m["eps"] < 2e-4:      # |phi2| <= 0.08 on [0, t_f]
            assert abs(u1[0]["others"]["phi_2"]) < 1e-4
    first = [m["singular_checks"][0]["rms_u_minus_using_core"] for m in homotopy.members if m["eps"] < 4e-3]
    assert len(first) == 7 and first[-1] < 0.1 * first[0] and first[-1] < 1e-3


@pytest.mark.slow
def test_the_member_lines_resume(tmp_path, start):
    """Members go to a JSON-lines file as they are solved; a run stopped at eps = 5.6e-3 and
    resumed (after a torn last line) to 3.2e-3 gives the lines of an uninterrupted run."""
    fl, m = start
    full, cut = tmp_path / "full.jsonl", tmp_path / "cut.jsonl"
    sh, z = member_shooting(fl, "u3", m)
    solve_singular(fl, "u3", sh, z, 3.1e-3, continuation=eps_continuation(), jsonl=full)
    solve_singular(fl, "u3", sh, z, 5.5e-3, continuation=eps_continuation(), jsonl=cut)
    with open(cut, "a") as fh:
        fh.write('{"eps": 0.003, "tf": 9.2')                   # a torn last line
    sol = solve_singular(fl, "u3", sh, z, 3.1e-3, continuation=eps_continuation(), jsonl=cut)
    a, b = load_members(full), load_members(cut)
    assert len(a) == len(b) == 3 and len(JsonlStore(cut).read()) == 3
    assert [x["eps"] for x in a] == [x["eps"] for x in b]
    assert max(abs(x["tf"] - y["tf"]) for x, y in zip(a, b)) < 1e-12
    assert sol.converged and len(sol.members) == 3


def test_cli_solve_singular(tmp_path):
    """``pmp-shoot solve --inertia 0.12 --singular u3``: the shipped start, the table, the limit,
    the JSON keys of the report."""
    out, lines = tmp_path / "out.json", tmp_path / "m.jsonl"
    cmd = [sys.executable, "-m", "pmp_shoot.cli", "solve", "--inertia", "0.12", "--singular", "u3",
           "--eps-min", "5e-3", "--jsonl", str(lines), "--json", str(out)]
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=900)
    assert r.returncode == 0, r.stderr[-2000:]
    assert "t_f limit (eps -> 0)" in r.stdout and r.stdout.strip().splitlines()[-1].startswith("converged")
    d = json.loads(out.read_text())
    for key in ("schema", "model", "parameters", "converged", "tf", "tf_limit", "tf_limit_error", "costate0", "arcs",
                "switching_times", "regularization", "chattering", "singular_checks", "hamiltonian_drift",
                "terminal_error", "sequence", "extrapolation", "node_fractions", "node_values", "eps"):
        assert key in d, key
    assert d["schema"] == "pmp_shoot.bang_singular/1" and len(d["sequence"]) == 2
    assert all(a["control"] == "u3" and a["order"] == 2 for a in d["arcs"])
    bad = subprocess.run(cmd[:4] + ["--model", "turnpike", "--singular", "v"], capture_output=True, text=True,
                         timeout=300)
    assert bad.returncode == 2 and "no control 'v'" in bad.stderr


@pytest.mark.parametrize("name,has_pieces", [("member_eps1e-06_b30.155.json", True),
                                             ("member_eps1e-06_b30.145.json", False)])
def test_the_last_singular_arcs_in_the_u3_bound(vehicle, name, has_pieces):
    """I = 0.12, eps = 1e-6, the kept members of the homotopy in the u3 bound at b3 = 0.155 and
    0.145 (the last singular arcs vanish in between): re-solved they converge (H = 0 to 1e-9); at
    0.155 u3 follows u3_sing on two pieces symmetric about t_f/2, at 0.145 nowhere -- while u3
    still has interior (regularized fast-switching) intervals there."""
    m = read_member(DATA / name, vehicle.n)
    fl = HamiltonianFlow(vehicle, member_parameters(m))
    sh, z = member_shooting(fl, "u3", m)
    rep = solve_member(sh, z, tol=2e-9)
    assert rep.converged, rep.reason
    r = sweep_record(sh, rep.z)
    assert r["hamiltonian_drift"] < 1e-9 and r["interior_count"] > 0
    assert (r["singular_pieces_count"] > 0) is has_pieces
    if has_pieces:
        (a0, a1), (b0, b1) = r["singular_pieces"]
        assert abs((a0 + b1) - r["tf"]) < 2e-3 and abs((a1 + b0) - r["tf"]) < 2e-3
        assert max(r["max_abs_using_core"]) < 0.155


@pytest.mark.parametrize("name,has_pieces", [("member_eps3e-08_I0.8.json", True),
                                             ("member_eps3e-08_I0.9.json", False)])
def test_the_last_singular_arcs_in_the_inertia(vehicle, name, has_pieces):
    """b3 = 1, eps = 3e-8: the kept members at I = 0.8 (singular pieces) and I = 0.9 (none)
    bracket the inertia where the last u3-singular arcs vanish (I* in [0.80, 0.83])."""
    m = read_member(DATA / name, vehicle.n)
    fl = HamiltonianFlow(vehicle, member_parameters(m))
    sh, z = member_shooting(fl, "u3", m)
    rep = solve_member(sh, z, tol=2e-9)
    assert rep.converged, rep.reason
    r = sweep_record(sh, rep.z)
    assert r["hamiltonian_drift"] < 1e-9 and (r["singular_pieces_count"] > 0) is has_pieces


def test_parameter_homotopy_steps_on_the_engine(start):
    """The regularized family in a problem parameter at fixed eps = 1e-2 on THE engine: I from 0.12
    to 0.13 (t_f grows with I) and b3 from 1 to 0.9 (u3 stays inside the new bound and reaches it,
    t_f grows as the bound shrinks); every point carries the flags the engine bisects."""
    fl, m = start
    sh, z = member_shooting(fl, "u3", m)
    for param, target in (("I", 0.13), ("b3", 0.9)):
        fam = RegularizedFamily(sh.flow, "u3", param, fractions=sh.fractions)
        res = follow(fam, z, fam.flow.values[param], target, PathOptions(method="natural", steps=2, tol=2e-9,
                                                                           corrector="line-search", max_newton=30))
        assert res.completed, res.reason
        last = res.points[-1]
        assert abs(last.value - target) < 1e-12 and set(last.record["flags"]) == {"interior", "singular",
                                                                                  "singular_pieces"}
        assert last.record["tf"] > m["tf"] + 1e-4
        if param == "b3":
            assert last.shoot.flow.hi[2] == 0.9
            t = np.linspace(0.0, last.record["tf"], 801)
            Y = last.shoot.states_at(last.z, t)
            u3 = last.shoot.flow.grid(Y, None, last.shoot.arc.mode)["u"][:, 2]
            assert np.max(np.abs(u3)) <= 0.9 and np.max(np.abs(u3)) > 0.89


def _reintegrate(member: dict, I: float) -> tuple[float, float, float]:
    """A member re-integrated by scipy, segment by segment from its nodes, on the vehicle's
    equations typed in (u1, u2 bang by the signs of lambda4, lambda5 with events; u3 the
    regularized law v/sqrt(1 + v^2), v = lambda6/(2 eps I)): the largest continuity defect, the
    distance of the end to w_f, and max |u3|."""
    eps, a = member["eps"], (M3 - M1) / I

    def u3_of(y):
        v = y[11] / I / (2 * eps)
        return v / math.sqrt(1 + v * v)

    def rhs(t, y, s):
        x, z, th, v1, v3, om, l1, l2, l3, l4, l5, l6 = y
        c, sn = math.cos(th), math.sin(th)
        u3 = u3_of(y)
        return [c * v1 + sn * v3, c * v3 - sn * v1, om, -v3 * om * M3 / M1 + s[0] / M1, v1 * om * M1 / M3 + s[1] / M3,
                a * v1 * v3 + u3 / I, 0.0, 0.0, l1 * (v1 * sn - v3 * c) + l2 * (v1 * c + v3 * sn),
                -l1 * c + l2 * sn - l5 * om * M1 / M3 - l6 * v3 * a,
                -l1 * sn - l2 * c + l4 * om * M3 / M1 - l6 * v1 * a,
                -l3 + l4 * v3 * M3 / M1 - l5 * v1 * M1 / M3]

    def segment(y0, T):
        y, t = np.asarray(y0, float), 0.0
        s = [1.0 if y[9] >= 0 else -1.0, 1.0 if y[10] >= 0 else -1.0]
        umax = abs(u3_of(y))
        for _ in range(50):
            evs = []
            for k in (0, 1):
                def ev(_t, yy, _s, k=k, s0=s[k]):
                    return yy[9 + k] * s0
                ev.terminal, ev.direction = True, -1
                evs.append(ev)
            sol = solve_ivp(rhs, (t, T), y, args=(s,), method="DOP853", rtol=1e-12, atol=1e-12, events=evs)
            umax = max(umax, max(abs(u3_of(sol.y[:, j])) for j in range(sol.y.shape[1])))
            y, t = sol.y[:, -1], sol.t[-1]
            if sol.status != 1:
                return y, umax
            for k in (0, 1):
                if len(sol.t_events[k]):
                    s[k] = -s[k]
        return y, umax

    fr, tf = np.asarray(member["node_fractions"]), member["tf"]
    starts = [np.r_[member["state0"], member["costate0"]]] + [np.asarray(v) for v in member["node_values"]]
    defect, umax = 0.0, 0.0
    for k in range(len(fr) - 1):
        end, um = segment(starts[k], (fr[k + 1] - fr[k]) * tf)
        umax = max(umax, um)
        if k + 1 < len(starts):
            defect = max(defect, float(np.max(np.abs(end - starts[k + 1]))))
    wf = np.array([2.0, 1.0, 0.0, 0.0, 0.0, 0.0])
    return defect, float(np.linalg.norm(end[:6] - wf)), umax


@pytest.mark.slow
def test_bang_singular_extremal_from_no_guess_at_inertia_0_3(tmp_path):
    """``pmp-shoot solve --inertia 0.3 --singular u3 --jsonl M --json OUT`` with no start: the
    2000-point transcription -> its u3-singular arcs -> a regularized start built from it -> the eps
    homotopy: converged, u3-singular arcs in the JSON, the limit t_f* below the transcription's t_f;
    every member of M admissible (|u3| <= 1) and reaching w_f (scipy re-integration)."""
    out, lines = tmp_path / "out.json", tmp_path / "m.jsonl"
    cmd = [sys.executable, "-m", "pmp_shoot.cli", "solve", "--inertia", "0.3", "--singular", "u3", "--grid", "2000",
           "--eps-min", "1e-5", "--jsonl", str(lines), "--json", str(out)]
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=1800)
    assert r.returncode == 0, r.stderr[-3000:]
    d = json.loads(out.read_text())
    assert d["converged"] and d["arcs"] and all(a["control"] == "u3" and a["order"] == 2 for a in d["arcs"])
    assert d["start"]["source"] == "transcription" and d["start"]["grid"] == 2000
    assert d["tf_limit"] < d["start"]["tf"] and d["tf_limit"] < d["tf"]
    members = load_members(lines)
    assert len(members) == len(d["sequence"]) >= 5
    for m in members:
        defect, end, umax = _reintegrate(m, 0.3)
        assert defect < 1e-6 and end < 1e-6 and umax <= 1.0, (m["eps"], defect, end, umax)
