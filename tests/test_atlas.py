"""The structure atlas (pmp_shoot.atlas, ``pmp-shoot atlas``): cells, chains, the best branch,
nothing lost and nothing twice (kill and resume, torn and corrupt lines, a lost Dask worker), the
boundary table and the figure.

Every number compared comes from outside the atlas: Meditch's closed form of the lunar landing
and the LQ problem's matrix exponential (tests/references.py), a plain ``pmp-shoot solve`` of each
cell from the seed its record names, or the vehicle's published figures.
"""

from __future__ import annotations

import json
import math
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from pmp_shoot.atlas import Atlas, AtlasOptions, CellOptions, Grid, LocalExecutor, boundaries, compute_cell, read_cells
from pmp_shoot.atlas.grid import parse_axis
from pmp_shoot.atlas.records import TIMING_KEYS, CellRecord, structure_class
from pmp_shoot.cli import main
from pmp_shoot.errors import InputError
from pmp_shoot.paths.store import same_lines
from pmp_shoot.solution.structure import ControlArc, ControlStructure, Structure

from . import references as R

#: the lunar landing over (u_max, h0): u_max = 0.8 is below the weight g m0 = 1 (no admissible
#: problem: a failed cell with its reason), 1.6 the first cell of each chain (transcription), 2.4
#: reached by continuation
LUNAR = ["--model", "lunar_landing", "--grid", "u_max=0.8:2.4:3", "--grid", "h0=0.8:1.2:2",
         "--transcription-grid", "200"]


def _cli(*args: str, **kw) -> subprocess.Popen:
    code = "import sys; from pmp_shoot.cli import main; raise SystemExit(main(sys.argv[1:]))"
    return subprocess.Popen([sys.executable, "-c", code, "atlas", *args], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, **kw)


def _started_atlas(out: Path, cells: int, timeout: float = 600.0) -> tuple[subprocess.Popen, Path]:
    """The lunar atlas started on 2 workers into ``out``, once ``cells`` cells are written."""
    p = _cli(*LUNAR, "--workers", "2", "--out", str(out), "--quiet")
    path = out / "cells.jsonl"
    t0 = time.time()
    while time.time() - t0 < timeout and not (path.is_file() and len(read_cells(path)) >= cells):
        time.sleep(0.02)
    return p, path


def _by_key(lines):
    return {ln["key"]: ln for ln in lines}


@pytest.fixture(scope="module")
def lunar(tmp_path_factory):
    """The uninterrupted lunar-landing atlas on 2 local workers, with its figure."""
    out = tmp_path_factory.mktemp("atlas") / "lunar"
    p = _cli(*LUNAR, "--workers", "2", "--out", str(out), "--plot", "--quiet")
    stdout, stderr = p.communicate(timeout=900)
    assert p.returncode == 1, stderr          # complete, with the inadmissible cells failed
    return out, stdout


# ----------------------------------------------------------------------------------------------
# the grid and the classes (no solve)

def test_grid_axes_keys_and_chains():
    ax = parse_axis("inertia=0.12:2:5")
    assert ax.name == "inertia" and len(ax.values) == 5 and ax.values[0] == 0.12 and ax.values[-1] == 2.0
    assert parse_axis("b3=1, 0.5,0.25").values == (1.0, 0.5, 0.25)
    g = Grid.parse(["I=2:1:3", "b3=0.5:1:2"])
    assert g.shape == (3, 2) and g.size == 6 and g.chain_parameter == "I"
    chains = g.chains()
    assert [[c.key for c in ch] for ch in chains] == [["i0-j0", "i1-j0", "i2-j0"], ["i0-j1", "i1-j1", "i2-j1"]]
    assert chains[1][2].parameters == {"I": 1.0, "b3": 1.0}
    assert len(list(g.neighbours())) == 2 * 2 + 3
    pieces = Grid.parse(["I=1:0.7:7"], split=2).chains()
    assert [[c.key for c in ch] for ch in pieces] == [["i0", "i1", "i2"], ["i3", "i4", "i5", "i6"]]
    with pytest.raises(InputError):
        Grid.parse(["I=1:0.7:7"], split=8)
    for bad in ("I", "I=1:2", "I=1:2:0", "I=a:2:3", "I=1:1:3", "I=1,1", "=1:2:3"):
        with pytest.raises(InputError):
            parse_axis(bad)
    with pytest.raises(InputError):
        Grid.parse(["I=1:2:2", "I=1:2:2"])
    with pytest.raises(InputError):
        Grid.parse(["a=1:2:2", "b=1:2:2", "c=1:2:2"])


def _st(*controls):
    return Structure([ControlStructure(name, [ControlArc(k, t0, t1, feedback_rms=rms) for k, t0, t1, rms in arcs],
                                       feedback_tol=tol) for name, arcs, tol in controls], tf=3.0)


def test_structure_classes():
    bb = _st(("u", [("bang+", 0, 1, None), ("bang-", 1, 2, None), ("bang+", 2, 3, None)], None))
    c = structure_class(bb)
    assert (c["class"], c["switches"], c["label"]) == ("bang-bang", 2, "bang-bang, 2 switches")
    bs = _st(("u", [("bang+", 0, 1, None), ("singular", 1, 2, 0.01), ("bang-", 2, 3, None)], 0.05),
             ("v", [("bang-", 0, 3, None)], None))
    c = structure_class(bs)
    assert c["class"] == "bang-singular" and c["singular_arcs"] == 1 and c["kinds"] == {"u": ["bang", "singular"],
                                                                                       "v": ["bang"]}
    fast = _st(("u", [("bang+", 0, 1, None), ("singular", 1, 2, 0.4), ("bang-", 2, 3, None)], 0.05))
    assert structure_class(fast)["class"] == "chattering"          # interior, but not u_sing
    assert structure_class(_st(("u", [("smooth", 0, 3, None)], None)))["class"] == "smooth"
    assert structure_class(_st(("u", [("smooth", 0, 1, None), ("saturated+", 1, 3, None)], None)))["class"] \
        == "saturated"
    assert structure_class(None, accumulating=True)["class"] == "chattering"


def _record(key, index, p, branches):
    return CellRecord.of(key=key, index=index, parameters=p, values=p, branches=branches, routes=[]).to_dict()


def _branch(id_, cost, sig, cls="bang-bang", switches=2, route="continuation", converged=True):
    return {"id": id_, "route": route, "kind": "shooting", "converged": converged, "reason": "", "tf": cost,
            "cost": cost, "costate0": [0.0], "signature": sig, "class": cls, "switches": switches,
            "singular_arcs": 0, "label": f"{cls}, {switches} switches"}


def test_best_branch_and_boundaries():
    """The best branch is the lowest; an exchange of optimality and a structure change are both
    bracketed between the cells where they happen."""
    g = Grid.parse(["p=0:2:3"])
    s1, s2 = {"u": "+-+"}, {"u": "+-+-+"}
    recs = {"i0": _record("i0", [0], {"p": 0.0}, [_branch("i0/a", 9.0, s1), _branch("i0/b", 9.5, s2, switches=4)]),
            "i1": _record("i1", [1], {"p": 1.0}, [_branch("i0/a", 9.2, s1), _branch("i0/b", 9.1, s2, switches=4)]),
            "i2": _record("i2", [2], {"p": 2.0}, [_branch("i0/b", 9.0, s2, switches=4)])}
    assert recs["i0"]["branch"] == "i0/a" and recs["i1"]["branch"] == "i0/b" and recs["i1"]["tf"] == 9.1
    assert [b["best"] for b in recs["i1"]["branches"]] == [False, True]
    found = boundaries(g, recs)
    kinds = [(e["kind"], e["bracket"], e.get("change")) for e in found]
    assert kinds == [("structure", [0.0, 1.0], None), ("branch", [0.0, 1.0], "exchange")]
    assert found[1]["costs"] == {"continued": 9.2, "best": 9.1}
    # twins are merged (the same signature and cost): one branch, the second route listed
    rec = _record("i0", [0], {"p": 0.0}, [_branch("x", 9.0, s1), _branch("y", 9.0 + 1e-12, s1, route="solve")])
    assert len(rec["branches"]) == 1 and rec["branches"][0]["also"] == ["solve"]


def test_a_cell_that_cannot_be_computed_is_a_record_with_its_reason():
    base = {"model": "lunar_landing", "key": "i0", "index": [0], "parameters": {"u_max": 0.5},
            "values": {"u_max": 0.5}, "chain": {"parameter": "u_max", "previous": None}, "seeds": [], "options": {}}
    rec = compute_cell(base)
    assert rec["converged"] is False and "u_max must exceed the weight" in rec["reason"]
    assert rec["schema"] == "pmp_shoot.atlas_cell/1" and rec["worker"]
    rec = compute_cell({**base, "model": "no_such_model"})
    assert rec["converged"] is False and "unknown model" in rec["reason"]


# ----------------------------------------------------------------------------------------------
# the lunar landing: cells against Meditch's closed form and against plain solves

def test_lunar_cells_against_the_closed_form(lunar):
    out, stdout = lunar
    lines = read_cells(out / "cells.jsonl")
    cells = _by_key(lines)
    assert len(lines) == len(cells) == 6
    for rec in lines:
        p = rec["parameters"]
        if p["u_max"] < 1.0:
            assert rec["converged"] is False and "u_max must exceed the weight" in rec["reason"]
            continue
        ref = R.lunar_landing(u_max=p["u_max"], h0=p["h0"])
        assert rec["converged"], rec["reason"]
        assert rec["tf"] == pytest.approx(ref["tf"], abs=1e-8)
        assert rec["cost"] == pytest.approx(ref["cost"], abs=1e-8)
        assert rec["costate0"] == pytest.approx(ref["costate0"], abs=1e-6)
        assert rec["label"] == "bang-bang, 1 switch" and rec["kinds"] == {"u": ["bang"]}
        assert rec["checks"]["hamiltonian_drift"] < 1e-8 and rec["checks"]["maximum_condition"] < 1e-8
    # the chains: the first admissible cell from the transcription, the next by continuation
    assert cells["i1-j0"]["route"] == "transcription warm start" and cells["i2-j0"]["route"] == "continuation"
    assert cells["i2-j1"]["seed"]["origin"] == {"from": "continuation", "cell": "i1-j1",
                                                "branch": "i1-j1/transcription"}
    summary = json.loads((out / "atlas.json").read_text())
    assert summary["done"] == 6 and summary["failed"] == 2 and summary["classes"] == {"bang-bang": 4, "failed": 2}
    assert "2 without a converged extremal" in stdout and "u_max must exceed the weight" in stdout
    assert (out / "atlas.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert json.loads((out / "boundaries.json").read_text())["boundaries"] == []


def test_each_cell_equals_a_plain_solve_from_its_seed(lunar, tmp_path, capsys):
    out, _ = lunar
    for rec in read_cells(out / "cells.jsonl"):
        if not rec["converged"]:
            continue
        seed = tmp_path / f"{rec['key']}.json"
        seed.write_text(json.dumps({k: v for k, v in rec["seed"].items() if v is not None}))
        got = tmp_path / f"{rec['key']}_solved.json"
        args = ["solve", "--model", "lunar_landing", "--guess", str(seed), "--json", str(got), "--quiet"]
        for k, v in rec["parameters"].items():
            args += ["--param", f"{k}={v!r}"]
        assert main(args) == 0, capsys.readouterr().out
        solved = json.loads(got.read_text())
        assert solved["tf"] == pytest.approx(rec["tf"], abs=1e-8) and solved["cost"] == pytest.approx(rec["cost"],
                                                                                                      abs=1e-8)


# ----------------------------------------------------------------------------------------------
# nothing lost, nothing twice

def test_kill_and_resume_gives_the_same_lines(lunar, tmp_path):
    ref = read_cells(lunar[0] / "cells.jsonl")
    run = tmp_path / "run"
    p = _cli(*LUNAR, "--workers", "1", "--out", str(run), "--quiet", start_new_session=True)
    cells = run / "cells.jsonl"
    t0 = time.time()
    while time.time() - t0 < 600:
        if cells.is_file() and len(read_cells(cells)) >= 3:
            break
        time.sleep(0.05)
    os.killpg(p.pid, signal.SIGKILL)          # the atlas and its workers, as a crash would
    p.communicate()
    n = len(read_cells(cells))
    assert 3 <= n < len(ref)
    with cells.open("a") as fh:
        fh.write('{"schema": "pmp_shoot.atlas_cell/1", "key": "i2')       # a torn last line
    p = _cli(*LUNAR, "--workers", "2", "--out", str(run), "--resume", "--quiet")
    stdout, stderr = p.communicate(timeout=900)
    assert p.returncode == 1, stderr
    got = read_cells(cells)
    assert len(got) == len(ref) and len(_by_key(got)) == len(got)            # no cell twice
    a, b = _by_key(ref), _by_key(got)
    assert same_lines([a[k] for k in sorted(a)], [b[k] for k in sorted(b)], ignore=TIMING_KEYS)
    assert f"{n} resumed" in stdout
    # a corrupt middle line refuses the resume in one line, the file untouched
    lines = cells.read_text().splitlines(keepends=True)
    lines[1] = '{"key": "i0-j1", "oops\n'
    cells.write_text("".join(lines))
    before = cells.read_bytes()
    p = _cli(*LUNAR, "--out", str(run), "--resume")
    stdout, stderr = p.communicate(timeout=300)
    assert p.returncode == 2 and "line 2 is corrupt" in stderr and stderr.count("\n") == 1
    assert cells.read_bytes() == before
    # another grid cannot resume this run
    p = _cli("--model", "lunar_landing", "--grid", "u_max=0.8:2.4:4", "--grid", "h0=0.8:1.2:2", "--out", str(run),
             "--resume")
    stdout, stderr = p.communicate(timeout=300)
    assert p.returncode == 2 and "grid" in stderr and stderr.count("\n") == 1


def test_a_local_worker_killed_mid_run_is_retried(lunar, tmp_path):
    """SIGKILL of a pool worker while it computes a cell: the pool is replaced, the cells in
    flight are computed again, the atlas completes with every cell once and the same numbers."""
    out = tmp_path / "killed"
    p, cells = _started_atlas(out, cells=2)
    pids = {int(r["worker"].rsplit(":", 1)[1]) for r in read_cells(cells)}
    time.sleep(0.5)                           # the first admissible cells are being computed
    os.kill(sorted(pids)[0], signal.SIGKILL)
    stdout, stderr = p.communicate(timeout=900)
    assert p.returncode == 1, stderr
    got = read_cells(cells)
    assert len(got) == len(_by_key(got)) == 6
    summary = json.loads((out / "atlas.json").read_text())
    assert summary["lost"] >= 1 and summary["retried"] >= 1
    ref = _by_key(read_cells(lunar[0]))
    for rec in got:
        assert rec["converged"] == ref[rec["key"]]["converged"]
        if rec["converged"]:
            assert rec["tf"] == pytest.approx(ref[rec["key"]]["tf"], abs=1e-8)
    assert any(rec["attempt"] > 1 for rec in got)


def test_resuming_a_finished_atlas_computes_nothing(lunar, tmp_path, capsys):
    run = tmp_path / "copy"
    shutil.copytree(lunar[0], run)
    before = (run / "cells.jsonl").read_bytes()
    code = main(["atlas", *LUNAR, "--workers", "1", "--out", str(run), "--resume", "--quiet"])
    cap = capsys.readouterr()
    assert code == 1 and "6 resumed" in cap.out, cap.err
    assert (run / "cells.jsonl").read_bytes() == before


@pytest.mark.parametrize("args, message", [
    (["--grid", "u_max=1:2"], "FROM:TO:N"),
    (["--grid", "u_max=1.5:2:2", "--param", "u_max=2"], "is a --grid parameter"),
    (["--grid", "nope=1:2:2"], "unknown parameter"),
    (["--grid", "u_max=1.5:2:2", "--grid", "h0=1:2:2", "--grid", "k=1:2:2"], "one or two --grid"),
    (["--grid", "u_max=1.5:2:2", "--explore", "-1"], "--explore"),
    (["--grid", "u_max=1.5:2:2", "--singular-control", "w"], "not a control"),
    (["--grid", "u_max=1.5:2:2", "--resume"], "nothing to resume"),
])
def test_bad_input_is_one_line_and_exit_2(args, message, tmp_path, capsys):
    out = tmp_path / "never"
    code = main(["atlas", "--model", "lunar_landing", *args, "--out", str(out)])
    err = capsys.readouterr().err
    assert code == 2 and message in err and err.count("\n") == 1, err
    assert not out.exists()


# ----------------------------------------------------------------------------------------------
# a smooth problem with a fixed final time: the LQ regulator over (w, tf)

def test_lq_terminal_atlas_against_the_matrix_exponential(tmp_path):
    grid = Grid.parse(["w=0.5:2:3", "tf=1:2:2"])
    atlas = Atlas("lq_terminal", grid, tmp_path / "lq", options=AtlasOptions(cell=CellOptions(transcription_grid=100)))
    ex = LocalExecutor(compute_cell, 2)
    try:
        res = atlas.run(ex)
    finally:
        ex.close()
    assert res.converged and res.done == 6 and res.classes == {"smooth": 6}, res.reason
    for rec in res.records.values():
        ref = R.lq_terminal(**rec["parameters"])
        assert rec["cost"] == pytest.approx(ref["cost"], abs=1e-9)
        assert rec["costate0"] == pytest.approx(ref["costate0"], abs=1e-8)
        assert rec["tf"] == pytest.approx(rec["parameters"]["tf"], abs=1e-14)
    assert {r["route"] for r in res.records.values()} == {"transcription warm start", "continuation"}
    assert boundaries(grid, res.records) == []


# ----------------------------------------------------------------------------------------------
# a Dask cluster of two worker processes started here, one of them killed mid-run

@pytest.mark.slow
def test_dask_cluster_gives_the_same_cells_and_survives_a_killed_worker(lunar, tmp_path):
    distributed = pytest.importorskip("distributed")
    cluster = distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None)
    client = distributed.Client(cluster)
    try:
        out = tmp_path / "dask"
        p = _cli(*LUNAR, "--scheduler", cluster.scheduler_address, "--out", str(out), "--quiet")
        killed = None
        t0 = time.time()
        while killed is None and time.time() - t0 < 300 and p.poll() is None:
            busy = {w: ts for w, ts in client.processing().items() if ts}
            if busy and all(any("i1-" in t for t in ts) for ts in busy.values()):
                address = sorted(busy)[0]
                pid = client.run(os.getpid, workers=[address])[address]
                os.kill(pid, signal.SIGKILL)
                killed = address
            time.sleep(0.05)
        stdout, stderr = p.communicate(timeout=900)
        assert killed is not None, "no task was seen running"
        assert p.returncode == 1, stderr
    finally:
        client.close()
        cluster.close()
    got = read_cells(out / "cells.jsonl")
    ref = _by_key(read_cells(lunar[0] / "cells.jsonl"))
    assert len(got) == len(_by_key(got)) == len(ref)                           # complete, no cell twice
    for rec in got:
        r = ref[rec["key"]]
        assert rec["converged"] == r["converged"] and rec["worker"].startswith("dask:")
        if r["converged"]:
            assert rec["tf"] == pytest.approx(r["tf"], abs=1e-8) and rec["cost"] == pytest.approx(r["cost"], abs=1e-8)
    assert not any(rec["worker"] == f"dask:{killed}" for rec in got if rec["key"].startswith("i1-"))


# ----------------------------------------------------------------------------------------------
# the underwater vehicle: the issue's 12 cells

@pytest.mark.slow
def test_vehicle_atlas_of_the_issue(tmp_path, capsys):
    out = tmp_path / "uv"
    p = _cli("--model", "underwater_vehicle", "--grid", "inertia=0.5:2:4", "--grid", "u3_bound=0.3:1:3",
             "--workers", "2", "--out", str(out), "--plot", "--quiet")
    stdout, stderr = p.communicate(timeout=3600)
    assert p.returncode in (0, 1), stderr
    lines = read_cells(out / "cells.jsonl")
    assert len(lines) == len(_by_key(lines)) == 12
    assert (out / "atlas.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    for rec in lines:
        assert rec["converged"] or rec["reason"]
        if rec["parameters"] == {"I": 2.0, "b3": 1.0}:        # the faster I = 2 extremal of the brief
            assert rec["converged"] and rec["tf"] == pytest.approx(9.6275238968, abs=1e-9)
    shooting = [r for r in lines
                if r["converged"] and next(b for b in r["branches"] if b["best"])["kind"] == "shooting"]
    reproduced = 0
    for rec in shooting:
        seed = tmp_path / f"{rec['key']}.json"
        seed.write_text(json.dumps({k: v for k, v in rec["seed"].items() if v is not None}))
        got = tmp_path / f"{rec['key']}_solved.json"
        I, b3 = rec["parameters"]["I"], rec["parameters"]["b3"]
        # the atlas's own check is the solve's first route, plain Newton from the seed (the globalized
        # solve's later routes may reach an extremal the check did not)
        code = main(["solve", "--inertia", repr(I), "--u3-bound", repr(b3), "--guess", str(seed), "--json", str(got),
                     "--strategy", "newton", "--quiet"])
        capsys.readouterr()
        tf = json.loads(got.read_text())["tf"]
        same = next(b for b in rec["branches"] if b["best"])["solve_check"]["same"]
        if same:        # the cell is what pmp-shoot solve gives from its seed
            assert code == 0 and tf == pytest.approx(rec["tf"], abs=1e-8), rec["key"]
            reproduced += 1
        else:           # the record says the solve does not reach it (a newborn arc pair): so it is
            assert code != 0 or abs(tf - rec["tf"]) > 1e-8, rec["key"]
    assert reproduced >= 0.75 * len(shooting) and reproduced >= 6
    for rec in lines:
        if rec["structure_class"] == "bang-singular":
            best = next(b for b in rec["branches"] if b["best"])
            assert best["kind"] == "regularized" and best["regularization"]["members"] >= 2
            assert math.isfinite(rec["tf"])


@pytest.mark.parametrize("grid, message", [("I=1:2:1", "N = 1 takes one value"), ("I=1,,2", "an empty value"),
                                           ("I=1e308:-1e308:3", "overflows")])
def test_grids_that_cannot_be_computed_are_refused_before_anything(grid, message, tmp_path, capsys):
    """Issue 20: N = 1 with FROM != TO and an empty list item were taken; an overflowing span was a
    traceback.  (Cells whose parameters are not admissible stay a reported result: failed cells.)"""
    from pmp_shoot.cli import main

    out = tmp_path / "atlas"
    assert main(["atlas", "--grid", grid, "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0]
    assert not out.exists()


def _descendants(pid: int) -> set[int]:
    """Every process below ``pid`` (from /proc: the forkserver and the pool's workers)."""
    children: dict[int, list[int]] = {}
    for d in Path("/proc").iterdir():
        if d.name.isdigit():
            try:
                ppid = int((d / "stat").read_text().rsplit(")", 1)[1].split()[1])
            except (OSError, ValueError, IndexError):
                continue
            children.setdefault(ppid, []).append(int(d.name))
    out, todo = set(), [pid]
    while todo:
        for c in children.get(todo.pop(), []):
            if c not in out:
                out.add(c)
                todo.append(c)
    return out


def _alive(pid: int) -> bool:
    try:
        state = (Path("/proc") / str(pid) / "stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"


@pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="needs /proc")
def test_sigterm_stops_the_atlas_and_its_workers(lunar, tmp_path):
    """SIGTERM to the atlas's own process (not its group) used to leave the workers, the
    forkserver and the resource tracker running; now it unwinds as Ctrl-C does: exit 143, every
    process below it gone, the cells written so far intact, and the run resumes to the same lines."""
    ref = read_cells(lunar[0] / "cells.jsonl")
    run = tmp_path / "run"
    p, cells = _started_atlas(run, cells=2)
    below = _descendants(p.pid)
    assert below                                   # the workers are running
    p.send_signal(signal.SIGTERM)
    _, stderr = p.communicate(timeout=60)
    assert p.returncode == 143 and "terminated" in stderr and "Traceback" not in stderr
    t0 = time.time()
    while time.time() - t0 < 10 and any(_alive(c) for c in below):
        time.sleep(0.1)
    assert not [c for c in below if _alive(c)]
    n = len(read_cells(cells))
    assert 2 <= n <= len(ref)
    p = _cli(*LUNAR, "--workers", "2", "--out", str(run), "--resume", "--quiet")
    p.communicate(timeout=900)
    got = read_cells(cells)
    assert len(got) == len(ref) and len(_by_key(got)) == len(got)
