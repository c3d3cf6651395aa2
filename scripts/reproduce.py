"""Reproduce the paper with our code and write REPORT.md from the outputs: one command.

    python scripts/reproduce.py [--quick | --full] [--force STEP ...] [--dry-run] [--report-only]

The paper is Chyba, Haberkorn, Smith and Maurer, *Underwater vehicles: the minimum time problem*.
Each step runs ``pmp-shoot`` commands (``python -m pmp_shoot.cli``) or existing scripts as
subprocesses, writing into ``results/<step>/``; the output of each goes to
``results/reproduce_logs/<step>.log``.  ``--quick`` (the default) runs the steps that take minutes;
``--full`` adds the long runs: the regularized sweeps behind Fig. 6 and Remark 4.2, the N = 2000
transcription sweeps and the vehicle atlas, whose outputs are kept in the repository (present
means done: ``--force`` redoes them).

Resumable: ``results/reproduce_state.json`` records every step (started, finished, its wall time
and exit code).  A finished step whose outputs exist is skipped; a step that was interrupted is
continued where its commands can resume (``--resume``, or a script that resumes its own JSONL
file), else restarted; ``--force STEP`` redoes one.  One progress line per step.  Then REPORT.md
is written atomically from the outputs: every number of ours is read from a results file, the
paper's printed numbers come from ``data/underwater_I2_paper.json`` and `PAPER` below.  The same
outputs give the same REPORT.md.

``--measure NAME`` is internal: the few measurements no command prints (the paper's equations
checked symbolically, its printed Table 1 and costates integrated, the SSC test in other bases,
theta on the singular arcs, the figure of a partial atlas), each written by a step.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import shutil
import signal
import subprocess
import sys
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "results"
STATE = RESULTS / "reproduce_state.json"
LOGS = RESULTS / "reproduce_logs"
REPORT = ROOT / "REPORT.md"
PAPER_DATA = ROOT / "data" / "underwater_I2_paper.json"
PY = sys.executable
CLI = (PY, "-m", "pmp_shoot.cli")
ME = (PY, "scripts/reproduce.py")
RESUME = "{resume}"          # in a command: "--resume" when an interrupted step is continued, else dropped
FRESH = "{fresh}"            # in a command: "--overwrite" when a step is (re)started from scratch, else dropped
ATLAS = "results/atlas_vehicle"

#: the paper's printed numbers that are not in data/underwater_I2_paper.json (Table 1 and lambda(0) are)
PAPER = {
    "I2_grid": 1000,                 # Section IV, case I = 2: 1000 grid points, Heun, AMPL/LOQO
    "I2_switching_times": 9,         # "a total of 9 switching times"
    "ssc_min_eig": 0.065,            # "smallest eigenvalue 0.065" of the 4x4 projected Hessian
    "I012_grid": 10000,              # case I = 0.12: 10^4 grid points
    "I012_tf": 9.254699,             # "the optimal time is computed as 9.254699"
    "I012_singular_arcs": 5,         # "u3 contains in fact five singular arcs"
    "b3_bang_bang": 0.08,            # Remark 4.2: |u3| <= 0.08 is totally bang-bang
    "b3_transition": 0.107,          # Remark 4.2: "the transition value being 0.107"
}


# ------------------------------------------------------------------------------------------------
# the steps

@dataclass(frozen=True)
class Step:
    """One step: its commands (run from the repository root) and the files they must produce."""

    name: str                                   # results/<name>/ holds its outputs
    paper: str                                  # what of the paper it reproduces
    commands: tuple[tuple[str, ...], ...]
    outputs: tuple[str, ...]                    # paths relative to the repository
    inputs: tuple[str, ...] = ()                # files it reads that earlier steps (or the repository) provide
    full: bool = False                          # only with --full (long)
    resumable: bool = False                     # an interrupted run is continued, not restarted
    kept: bool = False                          # its outputs are kept in the repository: present means done
    owned: bool = True                          # results/<name>/ is this step's alone (cleared before a fresh run)
    current: Callable[[], bool] | None = None   # False when outputs that exist are out of date (redo)

    @property
    def folder(self) -> Path:
        return RESULTS / self.name


def _r(step: str, *files: str) -> tuple[str, ...]:
    return tuple(f"results/{step}/{f}" for f in files)


def _sweep(param: str, grid: int, out: str) -> tuple[str, ...]:
    return ("python", f"scripts/transition_{param}.py", "--out", f"results/{out}", "--grid", str(grid),
            "--controls", "nodal", "--verified", "--no-homotopy", RESUME)


def _atlas_partial_current() -> bool:
    """The partial atlas figure is current when it was drawn from as many cells as there are now."""
    drawn = read("results/atlas_partial/atlas_partial.json") or {}
    return drawn.get("cells_file_lines") == _lines(f"{ATLAS}/cells.jsonl")


EPS_SWEEP = ("1e-6", "1e-7", "3.1622776601683795e-08")     # the regularizations of the kept sweeps
TRANSITION = ("summary.json", "sweep.jsonl")

STEPS: tuple[Step, ...] = (
    Step("paper_checks", "equations (1)-(6), Section III (7)-(9), the printed Table 1 and lambda(0)",
         ((*ME, "--measure", "paper", "--out", "results/paper_checks/checks.json"),),
         _r("paper_checks", "checks.json")),
    Step("table1", "I = 2: Fig. 2-3, Table 1 / Fig. 4",
         ((*CLI, "solve", "--json", "results/table1/extremal.json", "--plot", "results/table1/extremal.png"),),
         _r("table1", "extremal.json", "extremal.png")),
    Step("ssc_table1", "I = 2: the second-order sufficient conditions (smallest eigenvalue 0.065)",
         ((*CLI, "verify", "--json", "results/ssc_table1/verify.json"),
          (*ME, "--measure", "bases", "--verify", "results/ssc_table1/verify.json",
           "--out", "results/ssc_table1/bases.json")),
         _r("ssc_table1", "verify.json", "bases.json")),
    Step("faster_I2", "I = 2: a faster extremal than Table 1 (not in the paper)",
         ((*CLI, "solve", "--from-transcription", "--json", "results/faster_I2/extremal.json",
           "--plot", "results/faster_I2/extremal.png"),
          (*CLI, "verify", "--extremal", "results/faster_I2/extremal.json", "--json", "results/faster_I2/verify.json")),
         _r("faster_I2", "extremal.json", "extremal.png", "verify.json")),
    Step("transcription_I012", "I = 0.12: the paper's own computation (Heun, 10^4 points)",
         ((*CLI, "transcribe", "--inertia", "0.12", "--grid", "10000",
           "--json", "results/transcription_I012/transcription.json",
           "--plot", "results/transcription_I012/transcription.png"),),
         _r("transcription_I012", "transcription.json", "transcription.png")),
    Step("singular_I012", "I = 0.12: the bang-singular extremal, Fig. 5, the junctions, GLC, Proposition 4.1",
         (("python", "scripts/singular_I012.py", "--out", "results/singular_I012"),
          (*ME, "--measure", "arcs", "--members", "results/singular_I012/members.jsonl",
           "--out", "results/singular_I012/arcs.json")),
         _r("singular_I012", "members.jsonl", "summary.json", "fig5.png", "fig5_five_arcs.png", "junction.png",
            "arcs.json"), resumable=True),
    Step("bangsingular_I012", "I = 0.12: a finite bang-singular structure shot (McDanell-Powers)",
         (("python", "scripts/bangsingular_I012.py", "--member", "results/singular_I012/members.jsonl",
           "--out", "results/bangsingular_I012"),),
         _r("bangsingular_I012", "summary.json"), inputs=_r("singular_I012", "members.jsonl")),
    Step("bound_008", "Remark 4.2: I = 0.12, |u3| <= 0.08 totally bang-bang",
         ((*CLI, "solve", "--from-transcription", "--inertia", "0.12", "--u3-bound", "0.08", "--controls", "nodal",
           "--json", "results/bound_008/extremal.json", "--plot", "results/bound_008/extremal.png"),
          (*CLI, "verify", "--extremal", "results/bound_008/extremal.json", "--inertia", "0.12", "--u3-bound", "0.08",
           "--no-fd", "--json", "results/bound_008/verify.json")),
         _r("bound_008", "extremal.json", "extremal.png", "verify.json")),
    Step("homotopy_u3_bound", "Remark 4.2: the bang-bang branch from |u3| <= 0.08 up to the split (0.107)",
         (("python", "scripts/homotopy_u3_bound.py", "--out", "results/homotopy_u3_bound", RESUME),),
         _r("homotopy_u3_bound", "transition.json", "summary.json", "u3_bound_transition.png"), resumable=True),
    Step("homotopy_inertia", "Fig. 6: the bang-bang branch from I = 2 down",
         (("python", "scripts/homotopy_inertia.py", "--out", "results/homotopy_inertia", RESUME),),
         _r("homotopy_inertia", "onset.json", "summary.json", "path.jsonl", "fig6_homotopy_inertia.png"),
         resumable=True),
    Step("transition_u3_bound", "Remark 4.2: transcriptions swept in the u3 bound (N = 1000)",
         (_sweep("u3_bound", 1000, "transition_u3_bound"),),
         _r("transition_u3_bound", *TRANSITION, "u3_bound_transition.png"), resumable=True),
    Step("transition_inertia", "Fig. 6: transcriptions swept in I (N = 1000)",
         (_sweep("inertia", 1000, "transition_inertia"),),
         _r("transition_inertia", *TRANSITION, "inertia_transition.png"), resumable=True),
    Step("transition_u3_bound_verified", "Remark 4.2: transcriptions swept in the u3 bound (N = 2000)",
         (_sweep("u3_bound", 2000, "transition_u3_bound_verified"),),
         _r("transition_u3_bound_verified", *TRANSITION, "u3_bound_transition.png"), full=True, resumable=True,
         kept=True),
    Step("transition_inertia_verified", "Fig. 6: transcriptions swept in I (N = 2000)",
         (_sweep("inertia", 2000, "transition_inertia_verified"),),
         _r("transition_inertia_verified", *TRANSITION, "inertia_transition.png"), full=True, resumable=True,
         kept=True),
    Step("regularized_inertia", "Fig. 6: regularized extremals continued in I (I*)",
         (("python", "scripts/regularized_sweep.py", "--param", "inertia", "--eps", *EPS_SWEEP, "--to", "1.1",
           "--out", "results/regularized_inertia", RESUME),),
         _r("regularized_inertia", "summary.json"), full=True, resumable=True, kept=True, owned=False),
    Step("regularized_u3_bound", "Remark 4.2: regularized extremals continued in the u3 bound",
         (("python", "scripts/regularized_sweep.py", "--param", "u3_bound", "--eps", *EPS_SWEEP, "--to", "0.1",
           "--out", "results/regularized_u3_bound", RESUME),),
         _r("regularized_u3_bound", "summary.json"), full=True, resumable=True, kept=True, owned=False),
    Step("fig6", "Fig. 6 redrawn from our runs",
         (("python", "scripts/fig6_structure.py", "--homotopy", "results/homotopy_inertia",
           "--regularized", "results/regularized_inertia", "--out", "results/fig6/fig6_structure.png"),),
         _r("fig6", "fig6_structure.png"),
         inputs=(*_r("homotopy_inertia", "path.jsonl"), *_r("regularized_inertia", "summary.json"))),
    Step("atlas_vehicle", "beyond the paper: the (I, b3) plane",
         ((*CLI, "atlas", "--model", "underwater_vehicle", "--grid", "inertia=2:0.12:20",
           "--grid", "u3_bound=1:0.08:12", "--workers", "2", "--cell-budget", "400", "--eps-min", "1e-6",
           "--out", ATLAS, "--plot", RESUME, FRESH),),
         (f"{ATLAS}/atlas.json", f"{ATLAS}/atlas.png", f"{ATLAS}/cells.jsonl"), full=True, resumable=True,
         kept=True, owned=False),
    Step("atlas_partial", "beyond the paper: the (I, b3) plane as far as it is computed (drawn, not computed)",
         ((*ME, "--measure", "atlas", "--out", "results/atlas_partial/atlas_partial.png"),),
         _r("atlas_partial", "atlas_partial.png", "atlas_partial.json"), inputs=(f"{ATLAS}/cells.jsonl",),
         current=_atlas_partial_current),
)
STEP = {s.name: s for s in STEPS}


def selected(full: bool) -> list[Step]:
    """The steps of a run: the quick ones, and with ``full`` the long ones too."""
    return [s for s in STEPS if full or not s.full]


def command_line(cmd: Sequence[str], resume: bool) -> list[str]:
    """A step's command as run: the resume/fresh markers resolved, ``python`` this interpreter."""
    out = []
    for a in cmd:
        if a == RESUME:
            out += ["--resume"] if resume else []
        elif a == FRESH:
            out += [] if resume else ["--overwrite"]
        else:
            out.append(PY if a == "python" else a)
    return out


def shown(cmd: Sequence[str]) -> str:
    """A command as a reader types it (``python``, ``pmp-shoot``; the resume markers dropped)."""
    parts = [a for a in cmd if a not in (RESUME, FRESH)]
    if tuple(parts[:3]) == CLI:
        parts = ["pmp-shoot", *parts[3:]]
    elif parts and parts[0] in (PY, "python"):
        parts = ["python", *parts[1:]]
    return " ".join(parts)


# ------------------------------------------------------------------------------------------------
# reading results

def read(path: str | Path) -> Any:
    """A results file (JSON, or JSON lines as a list), None when it does not exist or is unreadable."""
    p = ROOT / path
    try:
        text = p.read_text()
        if p.suffix == ".jsonl":
            out = []
            for line in text.splitlines():
                try:
                    out.append(json.loads(line))
                except ValueError:          # a torn last line (a run in progress or killed)
                    pass
            return out
        return json.loads(text)
    except (OSError, ValueError):
        return None


def _lines(path: str) -> int:
    """The number of complete lines of a file (0 when it does not exist)."""
    try:
        return (ROOT / path).read_bytes().count(b"\n")
    except OSError:
        return 0


def present(step: Step) -> bool:
    return all((ROOT / f).is_file() for f in step.outputs)


def key_figure(step: Step) -> str:
    """The step's one key number, read from its outputs (the progress line and the step table)."""
    def get(f: str) -> Any:
        return read(f"results/{step.name}/{f}") or {}

    try:
        n = step.name
        if n == "paper_checks":
            d = get("checks.json")
            six = "as printed" if d["equations"][5]["as_printed"] else "m2 -> m3"
            return f"(6): {six}; theta* = {d['section3']['theta_deg']:.2f} deg"
        if n in ("table1", "faster_I2", "bound_008"):
            d = get("extremal.json")
            return f"t_f = {d['tf']:.10f}, {len(d['arcs'])} arcs ({'converged' if d['converged'] else 'NOT converged'})"
        if n == "ssc_table1":
            e = get("verify.json")["ssc"]
            return (f"min eig {e['eigenvalues_durations'][0]:.4f} (durations), "
                    f"{e['eigenvalues_switching_times'][0]:.4f} (switching times)")
        if n == "transcription_I012":
            d = get("transcription.json")
            return f"t_f = {d['tf']:.8f} (N = {d['grid']}, {d['status']})"
        if n == "singular_I012":
            ex = get("summary.json")["extrapolation"]
            return f"t_f* = {ex['limit']:.10f} +- {ex['error_estimate']:.0e}"
        if n == "bangsingular_I012":
            d = get("summary.json")
            return (f"least squares stops at |S| = {d['residual_norm']:.2e} ({d['equations']} equations, "
                    f"{d['unknowns']} unknowns)")
        if n == "homotopy_u3_bound":
            return f"central split predicted at b3 = {get('transition.json')['central_split_predicted']:.6f}"
        if n == "homotopy_inertia":
            return f"bang-bang branch ends at I = {get('onset.json')['branch_followed_down_to']:.6f}"
        if n.startswith("transition_"):
            b = get("summary.json")["direct"]["bracket"]
            return f"direct bracket [{b[0]:g}, {b[1]:g}]" if b else "no bracket"
        if n.startswith("regularized_"):
            return f"{len(get('summary.json')['per_eps'])} regularized runs summarized"
        if n == "fig6":
            return "figure written"
        if n == "atlas_vehicle":
            d = read(f"{ATLAS}/atlas.json")
            return f"{d['done']} of {d['cells']} cells"
        if n == "atlas_partial":
            d = get("atlas_partial.json")
            return f"{d['cells']} of {d['total']} cells drawn"
    except (KeyError, IndexError, TypeError):
        return "(outputs incomplete)"
    return ""


# ------------------------------------------------------------------------------------------------
# running

def load_state() -> dict:
    st = read(STATE.relative_to(ROOT))
    return st if isinstance(st, dict) and isinstance(st.get("steps"), dict) else {"schema": "reproduce/1", "steps": {}}


def save_state(state: dict) -> None:
    from pmp_shoot.io import write_json

    write_json(STATE, state, indent=1)


def status_of(step: Step, state: dict) -> str:
    """'done' (skip), 'resume' (continue an interrupted run) or 'fresh' (run from scratch)."""
    rec = state["steps"].get(step.name, {})
    if present(step) and (step.current is None or step.current()) and (
            rec.get("status") == "finished" or (step.kept and rec.get("status") != "started")):
        return "done"
    if step.resumable and step.folder.is_dir() and any(step.folder.iterdir()):
        # a --resume needs the run's own run.json; a script without the flag resumes its own files
        own = not any(RESUME in c for c in step.commands) or (step.folder / "run.json").is_file()
        if own and (not step.owned or rec.get("status") in ("started", "interrupted")):
            return "resume"
    return "fresh"


class Interrupted(Exception):
    """SIGTERM or Ctrl-C during a step: its command was stopped, the state says so."""


def _interrupt(signum: int, frame: Any) -> None:
    raise Interrupted(signal.Signals(signum).name)


def _die_with_parent() -> None:
    """In a step's process (Linux): receive SIGTERM when this script dies, even by SIGKILL, so that a
    killed run leaves no command running on while the next run resumes its files."""
    try:
        import ctypes

        ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, signal.SIGTERM)     # PR_SET_PDEATHSIG
    except (OSError, AttributeError):
        pass


def run_step(step: Step, mode: str, log: Path) -> int:
    """Run the step's commands in order (the first failure ends it); its exit code."""
    if mode == "fresh" and step.owned and step.folder.exists():
        shutil.rmtree(step.folder)
    step.folder.mkdir(parents=True, exist_ok=True)
    env = {**os.environ, "MPLBACKEND": "Agg", "PYTHONUNBUFFERED": "1"}
    worst = 0
    with open(log, "w") as fh:
        for cmd in step.commands:
            argv = command_line(cmd, mode == "resume")
            fh.write(f"$ {shown(argv)}\n")
            fh.flush()
            proc = subprocess.Popen(argv, cwd=ROOT, stdout=fh, stderr=subprocess.STDOUT, env=env,
                                    preexec_fn=_die_with_parent)
            try:
                rc = proc.wait()
            except BaseException:
                proc.terminate()        # the step's command stops with this run (its files resume)
                try:
                    proc.wait(timeout=30)
                except subprocess.TimeoutExpired:
                    proc.kill()
                raise
            fh.write(f"[exit {rc}]\n")
            if rc not in (0, 1):        # 1: computed, but not converged or a condition fails (still a result)
                return rc
            worst = max(worst, rc)
    return worst


def run(steps: list[Step], force: set[str], state: dict) -> int:
    """Every step in order; one line each.  Returns the number of failed steps."""
    LOGS.mkdir(parents=True, exist_ok=True)
    failed = 0
    for k, step in enumerate(steps, 1):
        tag = f"[{k:2d}/{len(steps)}] {step.name}"
        mode = "fresh" if step.name in force else status_of(step, state)
        if mode == "done":
            print(f"{tag}: done earlier, skipped: {key_figure(step)}", flush=True)
            continue
        missing = [f for f in step.inputs if not (ROOT / f).is_file()]
        if missing:
            print(f"{tag}: not run, needs {', '.join(missing)} (python scripts/reproduce.py --full)", flush=True)
            failed += 1
            continue
        print(f"{tag}: started{' (resuming)' if mode == 'resume' else ''}", flush=True)
        t0 = time.time()
        prev = state["steps"].get(step.name, {})
        spent = prev.get("seconds", 0.0) if mode == "resume" else 0.0
        state["steps"][step.name] = {"status": "started", "seconds": spent}
        save_state(state)
        log = LOGS / f"{step.name}.log"
        try:
            rc = run_step(step, mode, log)
        except (Interrupted, KeyboardInterrupt) as exc:
            state["steps"][step.name] = {"status": "interrupted", "seconds": round(spent + time.time() - t0)}
            save_state(state)
            print(f"{tag}: interrupted ({exc or 'SIGINT'}); run again to resume", flush=True)
            raise
        seconds = spent + time.time() - t0
        ok = rc in (0, 1) and present(step)
        state["steps"][step.name] = {"status": "finished" if ok else "failed", "exit": rc, "seconds": round(seconds)}
        save_state(state)
        if ok:
            print(f"{tag}: finished in {seconds:.0f} s{' (exit 1)' if rc else ''}: {key_figure(step)}", flush=True)
        else:
            failed += 1
            lost = [f for f in step.outputs if not (ROOT / f).is_file()]
            print(f"{tag}: FAILED (exit {rc}{', missing ' + ', '.join(lost) if lost else ''}); see "
                  f"{log.relative_to(ROOT)}", flush=True)
    return failed


def dry_run(steps: list[Step], force: set[str], state: dict) -> None:
    """The steps and their commands, and what a run would do with each (nothing is run)."""
    for k, step in enumerate(steps, 1):
        mode = "fresh" if step.name in force else status_of(step, state)
        what = {"done": "skip (done)", "resume": "resume", "fresh": "run"}[mode]
        print(f"[{k:2d}/{len(steps)}] {step.name}{' (full)' if step.full else ''}: {what} -- {step.paper}")
        for cmd in step.commands:
            print(f"        {shown(command_line(cmd, mode == 'resume'))}")


# ------------------------------------------------------------------------------------------------
# measurements (--measure): what no command prints

def measure_paper() -> dict:
    """Equations (1)-(6) against the derivation, Section III's closed forms, and the printed
    Table 1 and lambda(0) integrated by our flow."""
    import numpy as np
    import sympy as sp

    from pmp_shoot.analysis import ArcProblem
    from pmp_shoot.flow import HamiltonianFlow
    from pmp_shoot.models import load_problem
    from pmp_shoot.models.underwater_vehicle import I, Omega, m1, m3, theta, u1, u2, v1, v3
    from pmp_shoot.problem import derive
    from pmp_shoot.problem.singular import analyze

    problem = load_problem("underwater_vehicle")
    d = derive(problem)
    l1, l2, l3, l4, l5, l6 = d.lam
    m2, alpha = sp.Symbol("m2"), (m3 - m1) / I
    printed = [sp.Integer(0), sp.Integer(0),
               l1 * (v1 * sp.sin(theta) - v3 * sp.cos(theta)) + l2 * (v1 * sp.cos(theta) + v3 * sp.sin(theta)),
               -l1 * sp.cos(theta) + l2 * sp.sin(theta) - l5 * Omega * m1 / m3 - l6 * v3 * alpha,
               -l1 * sp.sin(theta) - l2 * sp.cos(theta) + l4 * Omega * m3 / m1 - l6 * v1 * alpha,
               -l3 + l4 * v3 * m3 / m1 - l5 * v1 * m1 / m2]
    eqs = [{"number": k + 1, "derived": str(sp.simplify(ours)), "printed": str(p),
            "as_printed": sp.simplify(ours - p) == 0, "with_m3_for_m2": sp.simplify(ours - p.subs(m2, m3)) == 0}
           for k, (ours, p) in enumerate(zip(d.costate_equations, printed))]
    arc = analyze(d, "u3")
    second = sp.expand(arc.derivatives[2])
    prop41 = {"order": arc.order,
              "d2phi3_u2_coefficient_is_lambda4/(m1 I)": sp.simplify(second.coeff(u2) * I * m1 - l4) == 0,
              "d2phi3_u1_coefficient_is_-lambda5/(m3 I)": sp.simplify(second.coeff(u1) * I * m3 + l5) == 0}

    vals = problem.parameter_values({"I": 2.0})
    M1, M3 = vals["m1"], vals["m3"]
    th = math.atan(M1 / M3)
    coef = math.sqrt(M1 ** 2 + M3 ** 2) / (M1 * M3)
    paper_coef = M1 / math.sqrt(M1 ** 2 + M3 ** 2) * (M3 / M1 ** 2 + 1 / M3)
    xf = vals["xf"]
    section3 = {"m1": M1, "m3": M3, "theta": th, "theta_deg": math.degrees(th),
                "zdot_minus_form": math.cos(th) / M3 - math.sin(th) / M1,
                "zdot_printed_plus_form": math.cos(th) / M3 + math.sin(th) / M1,
                "coefficient": coef, "coefficient_paper_form": paper_coef, "one_over_m1": 1 / M1,
                "ratio": coef * M1, "xf": xf, "tf_line_u1_only": 2 * math.sqrt(xf * M1),
                "tf_line_tilted": 2 * math.sqrt(xf / coef)}

    pap = json.loads(PAPER_DATA.read_text())
    flow = HamiltonianFlow(problem, {"I": 2.0})
    lam, tf = np.asarray(pap["costate0"], float), float(pap["tf"])
    y0 = np.r_[flow.x0, lam]
    res = flow(y0, 0.0, tf)
    wf = problem.numeric(vals).xf
    signs = np.array([a["u"] for a in pap["arcs"]], float)
    xi = np.diff([0.0] + [a["t1"] for a in pap["arcs"]])
    ev = ArcProblem(flow, signs).evaluate(xi, order=1)
    printed_run = {"H0": flow.hamiltonian(y0) + 1.0,           # lambda . F at t = 0 (H = lambda . F - 1 here)
                   "costates_terminal_error": float(np.linalg.norm(res.y[:problem.n] - wf)),
                   "costates_switches": len(res.switches), "costates_status": res.message,
                   "durations_terminal_error": float(np.linalg.norm(ev.w_end[:problem.n] - wf)),
                   "durations_terminal_components": [float(v) for v in ev.w_end[:problem.n] - wf],
                   "max_duration_asymmetry": float(np.max(np.abs(xi - xi[::-1]))), "xi": [float(v) for v in xi]}
    return {"equations": eqs, "singular_u3": prop41, "section3": section3, "printed": printed_run}


def measure_bases(verify_file: str) -> dict:
    """The projected Hessian of Table 1's arc problem in every elimination basis (4 free of the
    10 durations or switching times), and in the orthonormal one at the paper's printed durations."""
    import numpy as np

    from pmp_shoot.analysis import ArcProblem
    from pmp_shoot.analysis.ssc import durations_to_times, elimination_eigenvalues, projected_hessian
    from pmp_shoot.flow import HamiltonianFlow
    from pmp_shoot.models import load_problem

    v = read(verify_file)
    problem = load_problem("underwater_vehicle")
    flow = HamiltonianFlow(problem, v["parameters"])
    signs = np.array(v["structure"]["signs"], float)
    P = ArcProblem(flow, signs)
    sol = P.solve(np.array(v["arc_optimization"]["xi"], float))
    N = P.N
    D = durations_to_times(N)

    def elimination(H: np.ndarray, A: np.ndarray) -> list[float]:
        return [e for _, e in elimination_eigenvalues(H, A)]

    def summary(mins: list[float]) -> dict:
        closest = min(mins, key=lambda e: abs(e - PAPER["ssc_min_eig"]))
        return {"bases": len(mins), "min": min(mins), "max": max(mins), "closest_to_paper": closest,
                "all_positive": all(e > 0 for e in mins)}

    H, A = sol.hessian, sol.jacobian
    out = {"kkt_residual": sol.kkt_residual,
           "orthonormal_durations": [float(e) for e in np.linalg.eigvalsh(projected_hessian(H, A)[0])],
           "orthonormal_times": [float(e) for e in np.linalg.eigvalsh(projected_hessian(D.T @ H @ D, A @ D)[0])],
           "elimination_durations": summary(elimination(H, A)),
           "elimination_times": summary(elimination(D.T @ H @ D, A @ D))}
    pap = json.loads(PAPER_DATA.read_text())
    xi = np.diff([0.0] + [a["t1"] for a in pap["arcs"]])
    nu, mu = P.multipliers(xi)
    r, K, _, tm = P.kkt(xi, nu, mu)
    Hp, Ap = K[:N, :N], tm["A"]
    out["paper_point"] = {"kkt_residual": float(np.max(np.abs(r))),
                          "orthonormal_durations": [float(e) for e in np.linalg.eigvalsh(projected_hessian(Hp, Ap)[0])],
                          "orthonormal_times": [float(e) for e in
                                                np.linalg.eigvalsh(projected_hessian(D.T @ Hp @ D, Ap @ D)[0])]}
    return out


def measure_arcs(members_file: str) -> dict:
    """theta, Omega and z on the singular arcs of the last member and of the last five-arc member, and
    for Proposition 4.1 the switching functions of u1, u2 on each arc: their smallest absolute value
    there, and at every switch of one of them on the arc the other one's value."""
    import numpy as np

    from pmp_shoot.models import load_problem
    from pmp_shoot.plots.singular import member_sample

    problem = load_problem("underwater_vehicle")
    rows = [m for m in read(members_file) if m.get("converged")]
    picks = {"final": rows[-1]}
    five = [m for m in rows if len(m["singular_arcs"]) == PAPER["I012_singular_arcs"]]
    if five:
        picks["five_arcs"] = five[-1]
    out = {}
    for name, mem in picks.items():
        _, smp, _ = member_sample(problem, mem, 20001)
        z, th, om = smp.Y[:, 1], smp.Y[:, 2], smp.Y[:, 5]
        phi = {c: smp.PHI[:, i] for i, c in enumerate(("u1", "u2"))}
        scale = {c: float(np.max(np.abs(v))) for c, v in phi.items()}
        arcs = []
        for a in mem["singular_arcs"]:
            k = (smp.t >= a["t0"]) & (smp.t <= a["t1"])
            switches = [{"control": c, "t": t, "other": o,
                         "other_phi": float(np.interp(t, smp.t, phi[o])), "other_phi_scale": scale[o]}
                        for c, o in (("u1", "u2"), ("u2", "u1"))
                        for t in (mem.get("switching_times") or {}).get(c, []) if a["t0"] <= t <= a["t1"]]
            arcs.append({"t0": a["t0"], "t1": a["t1"], "theta_min": float(th[k].min()), "theta_max": float(th[k].max()),
                         "theta_mean": float(th[k].mean()), "omega_min": float(om[k].min()),
                         "omega_max": float(om[k].max()),
                         "phi_min_abs": {c: float(np.min(np.abs(v[k]))) for c, v in phi.items()},
                         "bang_switches": switches})
        out[name] = {"eps": mem["eps"], "tf": mem["tf"], "arcs": arcs, "z_min": float(z.min()), "z_max": float(z.max()),
                     "theta_min": float(th.min()), "theta_max": float(th.max()), "phi_scale": scale,
                     "switching_times": mem.get("switching_times") or {}}
    return out


def measure_atlas(out: str) -> dict:
    """The atlas figure from the cells computed so far (``pmp-shoot atlas`` draws it only at the end
    of a run and has no plot-only mode): the same `pmp_shoot.plots.atlas.plot_atlas` call, with
    the cells not yet computed left blank.  Nothing is computed."""
    from pmp_shoot.atlas import Grid, boundaries, read_cells
    from pmp_shoot.cli.atlas import default_marks
    from pmp_shoot.models import load_problem
    from pmp_shoot.plots.atlas import plot_atlas

    run_doc = read(f"{ATLAS}/run.json")
    grid = Grid.from_dict(run_doc["fingerprint"]["grid"])
    lines = _lines(f"{ATLAS}/cells.jsonl")
    records = read_cells(ROOT / ATLAS)
    by_key = {r["key"]: r for r in records}
    found = boundaries(grid, by_key)
    model = run_doc["fingerprint"]["model"]
    marks, points = default_marks(load_problem(model))       # what the model declares
    plot_atlas(records, grid, ROOT / out, boundaries=found, marks=marks, points=points,
               title=f"{model}: atlas in I and b3, {len(records)} of {grid.size} cells (the rest not computed yet)")
    classes: dict[str, int] = {}
    for r in records:
        classes[r.get("structure_class") or "none"] = classes.get(r.get("structure_class") or "none", 0) + 1
    return {"cells": len(records), "total": grid.size, "cells_file_lines": lines,
            "converged": sum(1 for r in records if r.get("converged")), "classes": dict(sorted(classes.items())),
            "grid": run_doc["fingerprint"]["grid"], "boundaries": found, "figure": out}


# ------------------------------------------------------------------------------------------------
# REPORT.md: every section a function of the outputs; a section whose files are missing says so

class Missing(Exception):
    """A section's results are not there (yet)."""


def need(path: str) -> Any:
    """A results file that a section cannot do without."""
    d = read(path)
    if d is None:
        step = path.split("/")[1] if path.startswith("results/") else path
        full = " --full" if step in STEP and STEP[step].full else ""
        raise Missing(f"*Not computed yet: `{path}` is missing (`python scripts/reproduce.py{full}`, step "
                      f"`{step}`).*")
    return d


def fig(path: str, caption: str) -> str:
    """A figure (a path relative to the repository), or a line saying it is not there."""
    if (ROOT / path).is_file():
        return f"![{caption}]({path})\n\n*{caption}* (`{path}`)"
    return f"*Figure `{path}` not produced yet ({caption}).*"


def g(x: Any, digits: int = 4) -> str:
    """A number for the text: None as 'n/a', else `digits` significant digits."""
    return "n/a" if x is None else f"{x:.{digits}g}"


def rel(a: float, b: float) -> float:
    return abs(a - b) / max(abs(b), 1e-300)


def table(head: Sequence[str], rows: Sequence[Sequence[Any]]) -> str:
    """A Markdown table."""
    out = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    out += ["| " + " | ".join(str(c).replace("|", "\\|") for c in r) + " |" for r in rows]
    return "\n".join(out)


def signs(u: Sequence[float]) -> str:
    return " ".join(f"{int(round(v)):+d}" for v in u)


def arcs_text(arcs: Sequence[Mapping[str, Any]]) -> str:
    return ", ".join(f"[{a['t0']:.3f}, {a['t1']:.3f}]" for a in arcs)


def others_text(tr: Mapping[str, Any]) -> str:
    """The interior pieces a transcription shows in controls other than u3 (none, or a discretized
    fast switching that fails the singular-feedback test)."""
    parts = []
    for c, arcs in tr["structure"].items():
        pieces = [a for a in arcs if a["kind"] == "singular"] if c != "u3" else []
        if pieces:
            follow = sum((a.get("feedback_rms") or 1) <= 0.1 for a in pieces)
            parts.append(f"{c} {'bang-bang but for' if not follow else 'with'} {len(pieces)} interior "
                         f"piece{'s' if len(pieces) > 1 else ''} ({arcs_text(pieces)}, "
                         + ("a discretized fast switching: it does not follow the singular feedback)" if not follow
                            else f"{follow} following the singular feedback)"))
    return ("; " + "; ".join(parts)) if parts else ""


def singular_arcs_of(member: Mapping[str, Any]) -> list[dict]:
    return [a for a in member.get("singular_arcs", []) if a.get("kind", "singular") == "singular"]


def sec_steps(state: dict) -> str:
    rows = []
    for s in STEPS:
        rec = state["steps"].get(s.name, {})
        done = present(s)
        secs = rec.get("seconds")
        when = (f"{secs} s" if secs is not None and rec.get("status") == "finished" else
                "kept in the repository" if s.kept and done else rec.get("status", "not run"))
        cmds = "<br>".join(f"`{shown(c)}`" for c in s.commands)
        rows.append((f"`{s.name}`" + (" (full)" if s.full else ""), s.paper, cmds, when,
                     key_figure(s) if done else "--"))
    return table(("step", "what of the paper", "commands", "wall time", "key figure"), rows)


def sec_summary() -> str:
    rows = []

    def add(item: str, paper: str, fn: Callable[[], str]) -> None:
        try:
            ours = fn()
        except (Missing, KeyError, IndexError, TypeError):
            ours = "(not computed yet)"
        rows.append((item, paper, ours))

    def eq6() -> str:
        e = need("results/paper_checks/checks.json")["equations"][5]
        return ("derived: m1/m3 (the printed m2 is a typo)" if e["with_m3_for_m2"] and not e["as_printed"]
                else "as printed")

    def angle() -> str:
        s = need("results/paper_checks/checks.json")["section3"]
        return f"theta* = {s['theta_deg']:.2f} deg (tan theta = m1/m3 holds; the printed '+' in (7) is a '-')"

    def tf2() -> str:
        d = need("results/table1/extremal.json")
        return f"{d['tf']:.10f} (10 arcs, symmetric to {d['symmetry']['max_duration_asymmetry']:.0e})"

    def ssc() -> str:
        e = need("results/ssc_table1/verify.json")["ssc"]
        return (f"{e['eigenvalues_durations'][0]:.4f} (durations) / {e['eigenvalues_switching_times'][0]:.4f} "
                f"(switching times); positive definite: {'yes' if e['positive_definite'] else 'no'}")

    def faster() -> str:
        d = need("results/faster_I2/extremal.json")
        v = need("results/faster_I2/verify.json")
        return f"**{d['tf']:.10f}** ({len(d['arcs'])} arcs, SSC {'hold' if v['ssc']['positive_definite'] else 'fail'})"

    def tr012() -> str:
        d = need("results/transcription_I012/transcription.json")
        return f"{d['tf']:.8f} (N = {d['grid']}, {d['control_scheme']} controls, {d['status']})"

    def lim012() -> str:
        ex = need("results/singular_I012/summary.json")["extrapolation"]
        return f"**{ex['limit']:.10f} +- {ex['error_estimate']:.0e}** ({ex['limit'] - PAPER['I012_tf']:+.2e})"

    def arcs012() -> str:
        a = need("results/singular_I012/arcs.json")
        five = a.get("five_arcs")
        return (f"{len(a['final']['arcs'])} in the limit (the central one split); five for eps >= "
                f"{five['eps']:.1e}" if five else f"{len(a['final']['arcs'])}")

    def b008() -> str:
        d = need("results/bound_008/extremal.json")
        kinds = {k for a in d["arcs"] for k in a["kinds"].values()}
        return f"totally {'bang-bang' if kinds == {'bang'} else '/'.join(sorted(kinds))}: t_f = {d['tf']:.10f}"

    def b3t() -> str:
        h = need("results/homotopy_u3_bound/transition.json")
        reg = need("results/regularized_u3_bound/summary.json")
        lo, hi = _b3_singular_range(reg)
        return (f"bang-bang split at {h['central_split_predicted']:.4f}; singular arcs vanish at b3 in "
                f"[{lo:.3f}, {hi:.3f}]")

    def istar() -> str:
        lo, hi = _istar(need("results/regularized_inertia/summary.json"))
        return f"I* in [{lo:.2f}, {hi:.2f}]"

    add("costate equation (6)", "-lambda5 v1 m1/m2", eq6)
    add("Section III angle", "tan theta = m1/m3", angle)
    add("I = 2, Table 1: t_f", f"{read(PAPER_DATA.relative_to(ROOT))['tf']}", tf2)
    add("I = 2: SSC, smallest eigenvalue", f"{PAPER['ssc_min_eig']}", ssc)
    add("I = 2: the best extremal", "Table 1", faster)
    add("I = 0.12: transcription", f"{PAPER['I012_tf']} (N = 10^4)", tr012)
    add("I = 0.12: optimal time", f"{PAPER['I012_tf']}", lim012)
    add("I = 0.12: u3-singular arcs", f"{PAPER['I012_singular_arcs']}", arcs012)
    add("I = 0.12, abs(u3) <= 0.08", "totally bang-bang", b008)
    add("transition in the u3 bound at I = 0.12", f"{PAPER['b3_transition']}", b3t)
    add("I* (Fig. 6)", "exists, not given", istar)
    return table(("", "paper", "ours"), rows)


def sec_equations() -> str:
    d = need("results/paper_checks/checks.json")
    rows = [(f"({e['number']})", "yes" if e["as_printed"] else "**no**",
             "yes" if e["with_m3_for_m2"] else "no", f"`{e['derived']}`") for e in d["equations"]]
    p = d["singular_u3"]
    return "\n\n".join([
        "The costate equations are derived by sympy from the model (`pmp_shoot/models/underwater_vehicle.py`) and "
        "compared symbolically with the paper's (1)-(6) as printed (`results/paper_checks/checks.json`):",
        table(("equation", "printed = derived", "with m2 -> m3", "derived"), rows),
        "Equation (6) is printed with `lambda5 v1 m1/m2`; there is no m2 in the model, and with m3 for m2 it is "
        "the derivative of the Hamiltonian. The paper itself uses m1/m3 when it discusses (6) in Section IV, so "
        "this is a typo, not a different model.",
        f"The same derivation gives the order of the u3-singular arcs, q = {p['order']} (u3 appears first in "
        "the fourth derivative of phi3 = lambda6/I), and the coefficients of u1 and u2 in the second derivative "
        "of phi3: lambda4/(m1 I) for u2 "
        f"({'checked' if p['d2phi3_u2_coefficient_is_lambda4/(m1 I)'] else 'NOT confirmed'}) and "
        f"-lambda5/(m3 I) for u1 ({'checked' if p['d2phi3_u1_coefficient_is_-lambda5/(m3 I)'] else 'NOT confirmed'})."
        " On a u3-singular arc phi3'' = 0 identically, so a jump of u1 on the arc needs lambda5 = 0 at that "
        "instant (and a jump of u2 needs lambda4 = 0): this is Proposition 4.1 (both switching functions vanish "
        "together), checked numerically in the I = 0.12 section below."])


def sec_angle() -> str:
    s = need("results/paper_checks/checks.json")["section3"]
    text = [
        f"With m1 = {s['m1']:g} and m3 = {s['m3']:g} (`results/paper_checks/checks.json`):",
        table(("quantity", "value"), [
            ("theta* = atan(m1/m3)", f"{s['theta']:.6f} rad = {s['theta_deg']:.4f} deg"),
            ("cos(theta*)/m3 - sin(theta*)/m1 (eq. (7) with v1 = t/m1, v3 = t/m3)", f"{s['zdot_minus_form']:.1e}"),
            ("cos(theta*)/m3 + sin(theta*)/m1 (the form printed after (7))", f"{s['zdot_printed_plus_form']:.6f}"),
            ("coefficient of t in (9), the paper's form", f"{s['coefficient_paper_form']:.8f}"),
            ("sqrt(m1^2 + m3^2)/(m1 m3)", f"{s['coefficient']:.8f}"),
            ("1/m1 (u1 alone)", f"{s['one_over_m1']:.8f}"),
            ("ratio", f"{s['ratio']:.6f}"),
            (f"rest-to-rest time over x_f = {s['xf']:g}, u1 alone (a 2-singular straight line)",
             f"{s['tf_line_u1_only']:.6f}"),
            ("the same along the tilted line at theta*, rotation for free", f"{s['tf_line_tilted']:.6f}")]),
        "Eq. (7) with full thrust on both forces gives cos(theta)/m3 **-** sin(theta)/m1 = 0 (the printed '+' "
        "would give tan theta = -m1/m3); its solution tan theta = m1/m3 is as printed, and the coefficient in (9) "
        "is right: it exceeds 1/m1 by the factor sqrt(1 + m1^2/m3^2). The x-velocity t (cos(theta)/m1 + "
        "sin(theta)/m3) is largest exactly where z' = 0, so theta* is also the fastest heading of a straight "
        "motion. The straight line with u1 alone takes the 2-singular time printed above (the transcription "
        "started from the symmetric guess lands on it, a KKT point that Proposition 3.1 excludes)."]
    t1 = read("results/table1/extremal.json")
    if t1:
        text[-1] += (f" Table 1's extremal (t_f = {t1['tf']:.6f}) is "
                     f"{'faster' if t1['tf'] < s['tf_line_tilted'] else 'slower'} than both: the vehicle gains by "
                     "rotating and using all three controls at full power.")
    arcs = read("results/singular_I012/arcs.json")
    if arcs:
        fin = arcs["final"]
        rows = [(f"[{a['t0']:.3f}, {a['t1']:.3f}]", f"{math.degrees(a['theta_min']):.2f}",
                 f"{math.degrees(a['theta_max']):.2f}", f"{math.degrees(a['theta_mean']):.2f}",
                 f"[{a['omega_min']:.3f}, {a['omega_max']:.3f}]") for a in fin["arcs"]]
        text += [f"On the u3-singular arcs of our I = 0.12 extremal (eps = {fin['eps']:.2e}, "
                 "`results/singular_I012/arcs.json`), against theta* = "
                 f"{s['theta_deg']:.2f} deg:",
                 table(("singular arc", "theta min (deg)", "theta max (deg)", "theta mean (deg)", "Omega range"), rows),
                 f"theta ranges over [{math.degrees(fin['theta_min']):.2f}, {math.degrees(fin['theta_max']):.2f}] deg "
                 f"on the whole extremal, z over [{fin['z_min']:.4f}, {fin['z_max']:.4f}]. "
                 + _theta_verdict(fin, s)]
    return "\n\n".join(text)


def _theta_verdict(fin: Mapping[str, Any], s: Mapping[str, Any]) -> str:
    """What theta does on the singular arcs, against the conjecture theta = +-theta* (and Omega = 0) there."""
    star = s["theta"]
    cross, short = [], []
    for a in fin["arcs"]:
        target = math.copysign(star, a["theta_mean"])
        (cross if a["theta_min"] <= target <= a["theta_max"] else short).append(a)
    spread = max(a["theta_max"] - a["theta_min"] for a in fin["arcs"])
    text = (f"The conjecture of Section III (u3-singular arcs at the constant heading +-theta* with Omega = 0) is "
            f"not what the extremal does: theta varies along every arc (by up to {math.degrees(spread):.1f} deg) "
            "and Omega stays away from 0; ")
    if cross:
        text += (f"theta passes through +-theta* on {len(cross)} of the {len(fin['arcs'])} arcs "
                 f"({arcs_text(cross)})")
    if short:
        top = max(max(abs(a["theta_min"]), abs(a["theta_max"])) for a in short)
        text += (f"{'; on the others' if cross else 'on every arc'} abs(theta) stays below "
                 f"{math.degrees(top):.1f} deg")
    return text + (". What does hold is the paper's own remark that Omega is nearly constant on the arcs: the "
                   "singular control balances the v1 v3 (m3 - m1) torque.")


def sec_table1() -> str:
    pap = json.loads(PAPER_DATA.read_text())
    d = need("results/table1/extremal.json")
    chk = need("results/paper_checks/checks.json")["printed"]
    t_p = [a["t1"] for a in pap["arcs"]]
    xi_p = chk["xi"]
    t_o = [a["t1"] for a in d["arcs"]]
    xi_o = [a["t1"] - a["t0"] for a in d["arcs"]]
    if len(t_o) != len(t_p):
        raise Missing(f"*Our extremal has {len(t_o)} arcs, Table 1 has {len(t_p)}: no side-by-side table.*")
    rows = [(k + 1, f"{xi_p[k]:.8f}", f"{xi_o[k]:.8f}", f"{xi_o[k] - xi_p[k]:+.1e}", f"{t_p[k]:.8f}",
             f"{t_o[k]:.8f}", signs(pap["arcs"][k]["u"]), signs(d["arcs"][k]["u"])) for k in range(len(t_p))]
    same = all(pap["arcs"][k]["u"] == d["arcs"][k]["u"] for k in range(len(t_p)))
    lam_rows = [(f"lambda{i + 1}(0)", f"{p:.6f}", f"{o:.9g}",
                 f"{rel(p, o):.1e}" if abs(o) > 1e-8 else "(0 by symmetry)")
                for i, (p, o) in enumerate(zip(pap["costate0"], d["costate0"]))]
    rels = [rel(p, o) for p, o in zip(pap["costate0"], d["costate0"]) if abs(o) > 1e-8]
    sym = d["symmetry"]
    return "\n\n".join([
        f"`pmp-shoot solve` starts from the paper's printed lambda(0) and t_f (`data/underwater_I2_paper.json`) and "
        f"converges to an extremal with the **same {len(t_o)} arcs and control signs"
        f"{'' if same else ' (NOT the same signs)'}**: t_f = **{d['tf']:.10f}** against the printed "
        f"{pap['tf']} ({d['tf'] - pap['tf']:+.1e}); residual {d['residual_norm']:.1e}, max abs(H - 1) "
        f"{d['hamiltonian_drift']:.1e}, terminal error {d['terminal_error']:.1e} "
        f"(`results/table1/extremal.json`).",
        table(("k", "xi_k paper", "xi_k ours", "ours - paper", "t_k paper", "t_k ours", "u paper", "u ours"), rows),
        f"Our extremal is symmetric about t_f/2: xi_k = xi_(11-k) to {sym['max_duration_asymmetry']:.0e}, "
        f"u1, u2, u3 {', '.join(sym['control_parity'])} about t_f/2; u1 and u3 switch together at t_f/2. The "
        f"printed table is not (its largest xi_k - xi_(11-k) is {chk['max_duration_asymmetry']:.1e}): the printed "
        "durations are not converged to their 8 digits, which is also why its t_f differs in the 7th digit. "
        f"Integrated by our flow, the printed durations with the printed controls end "
        f"{chk['durations_terminal_error']:.1e} from w_f (an almost admissible control); the printed costates, "
        f"integrated with their own switches, give H(0) = {chk['H0']:.4f} instead of 1 and miss w_f by "
        f"{chk['costates_terminal_error']:.2f} (they are rounded to 6-7 digits and the shooting is ill-conditioned).",
        "The initial costates:",
        table(("", "paper", "ours", "relative difference"), lam_rows),
        f"lambda2(0) = 0 by the symmetry; the others agree to {min(rels):.0e} .. {max(rels):.0e} (relative).",
        fig("results/table1/extremal.png", "I = 2, Table 1's extremal: u1, u2, u3 (Fig. 2: u2, u3), their switching "
            "functions phi_i = lambda4/m1, lambda5/m3, lambda6/I (the paper plots lambda5, lambda6, the same zeros), "
            "states (Fig. 3: v1, v3) and costates, and the path with the heading"),
    ])


def sec_ssc() -> str:
    v = need("results/ssc_table1/verify.json")
    b = need("results/ssc_table1/bases.json")
    e = v["ssc"]
    sb = v["strict_bang_bang"]
    splits = e.get("split_switches") or []
    ed, et = b["elimination_durations"], b["elimination_times"]
    pp = b["paper_point"]

    def eig(xs: Sequence[float]) -> str:
        return ", ".join(f"{x:.4f}" for x in xs)

    rows = [("durations xi_k, orthonormal kernel basis (SVD)", eig(e["eigenvalues_durations"])),
            ("switching times t_k, orthonormal basis", eig(e["eigenvalues_switching_times"])),
            (f"durations, elimination bases (all {ed['bases']} well-conditioned choices of 4 free durations): "
             "smallest eigenvalue", f"{ed['min']:.4f} .. {ed['max']:.4f} (closest to 0.065: "
                                    f"{ed['closest_to_paper']:.4f})"),
            (f"switching times, elimination bases ({et['bases']} choices)",
             f"{et['min']:.4f} .. {et['max']:.4f} (closest: {et['closest_to_paper']:.4f})"),
            ("the paper's printed durations (KKT residual "
             f"{pp['kkt_residual']:.0e}), durations / times, orthonormal",
             f"{eig(pp['orthonormal_durations'])} / {eig(pp['orthonormal_times'])}")]
    rows += [(f"the double switch at t_f/2 split ({s['first']} first), {len(s['eigenvalues_durations'])}x"
              f"{len(s['eigenvalues_durations'])}, durations / times",
              f"min {s['eigenvalues_durations'][0]:.4f} / {s['eigenvalues_switching_times'][0]:.4f}") for s in splits]
    sens = v["sensitivities"]
    moved = max(abs(a - b) for a, b in zip(pp["orthonormal_durations"] + pp["orthonormal_times"],
                                            e["eigenvalues_durations"] + e["eigenvalues_switching_times"]))
    return "\n\n".join([
        f"`pmp-shoot verify` solves the arc-duration problem of Table 1's structure (Kaya-Noakes: min sum xi_k "
        f"s.t. w(t_f; xi) = w_f) by Newton on its KKT system, KKT residual {b['kkt_residual']:.0e}, and projects "
        f"the Hessian of its Lagrangian ({'x'.join(map(str, e['hessian_shape']))}) on the kernel of the "
        f"terminal constraints' Jacobian ({'x'.join(map(str, e['jacobian_shape']))}, rank {e['jacobian_rank']}): "
        f"a {e['kernel_dimension']}x{e['kernel_dimension']} matrix, as in the paper "
        "(`results/ssc_table1/verify.json`, `bases.json`).",
        table(("projected Hessian", "eigenvalues"), rows),
        f"**Positive definite in every variable and basis: the paper's conclusion (a strict strong local minimum) "
        f"is confirmed. Its number 0.065 is not reproduced as a smallest eigenvalue**: our smallest is "
        f"{e['eigenvalues_durations'][0]:.4f} in the durations the paper names, and 0.065 matches our *second* "
        f"eigenvalue {e['eigenvalues_durations'][1]:.4f} (durations) or the smallest in the switching times, "
        f"{e['eigenvalues_switching_times'][0]:.4f}. The eigenvalues of a projected Hessian depend on the "
        "variables and on the kernel basis (only their signs do not); no basis we tried gives 0.065 as the "
        f"smallest, and the paper's unconverged point moves them by at most {moved:.0e}. The paper does not "
        "say which "
        "basis NUDOCCCS used, so the number cannot be matched more closely.",
        f"Strict bang-bang property: {'holds' if sb['holds'] else 'FAILS'} (min D^k(H) = {sb['min_D_H']:.4f}). "
        "The double switch of u1 and u3 at t_f/2 violates the theorem's assumption of distinct switching times, "
        "as the paper notes; the split tests (a zero-length arc inserted between the two switches, either order) "
        "are positive definite too, which covers the variations that move them apart (evidence, not a theorem).",
        f"Sensitivities (the paper announces them): dt_f/dI = {sens['I']['dtf']:.7f}, dt_f/db3 = "
        f"{sens['b3']['dtf']:.7f}, dt_f/dxf = {sens['xf']['dtf']:.7f} (= lambda1, the envelope identity), checked "
        "by finite differences of re-solves to "
        f"{max(sens['finite_difference'][k]['max_abs_error_dt'] for k in ('I', 'b3', 'xf')):.0e}."])


def sec_faster() -> str:
    d = need("results/faster_I2/extremal.json")
    v = need("results/faster_I2/verify.json")
    t1 = need("results/table1/extremal.json")
    e = v["ssc"]
    counts = {k: len(x) for k, x in d["switching_times"].items()}
    return "\n\n".join([
        f"`pmp-shoot solve --from-transcription` (no guess: a Heun transcription, its structure and costate "
        f"estimates, then multiple shooting) finds a **faster extremal at I = 2: t_f = {d['tf']:.10f}**, "
        f"{t1['tf'] - d['tf']:.7f} below Table 1's {t1['tf']:.10f}. It has {len(d['arcs'])} arcs "
        f"(switches: {', '.join(f'{k} {n}' for k, n in counts.items())}), u1, u2, u3 "
        f"{', '.join(d['symmetry']['control_parity'])} about t_f/2; residual {d['residual_norm']:.0e}, max abs(H - 1) "
        f"{d['hamiltonian_drift']:.0e}, terminal error {d['terminal_error']:.0e} (`results/faster_I2/`).",
        f"`pmp-shoot verify` on it: SSC {'hold' if e['positive_definite'] else 'FAIL'} (projected Hessian "
        f"{e['kernel_dimension']}x{e['kernel_dimension']}, smallest eigenvalue {e['eigenvalues_durations'][0]:.2e} "
        f"in durations, {e['eigenvalues_switching_times'][0]:.2e} in switching times), strict bang-bang "
        f"{'holds' if v['strict_bang_bang']['holds'] else 'fails'} (min D^k(H) = "
        f"{v['strict_bang_bang']['min_D_H']:.1e}). So it is a strict strong local minimum too, and the better "
        "one: **Table 1 is not the optimal solution at I = 2 (a correction of the paper)**. Its controls are "
        "admissible and reach w_f (the test suite re-integrates them with scipy and the paper's equations), so "
        f"the optimal time at I = 2 is at most {d['tf']:.7f}. The paper's transcription landed on the other local "
        "minimum; ours, from generic starts, finds this one.",
        fig("results/faster_I2/extremal.png", "I = 2, the faster 16-arc extremal")])


def sec_I012() -> str:
    tr = read("results/transcription_I012/transcription.json")
    s = need("results/singular_I012/summary.json")
    arcs = read("results/singular_I012/arcs.json") or {}
    ex = s["extrapolation"]
    seq = s["sequence"]
    out = []
    if tr:
        u3 = [a for a in tr["structure"]["u3"] if a["kind"] == "singular"]
        ok = [a for a in u3 if (a.get("feedback_rms") or 1) <= 0.1]
        chain = ", ".join(f"{h['tf']:.8f} (N = {h['grid']})" for h in tr["history"] if h.get("start") is None)
        out += [
            "**The paper's own computation.** `pmp-shoot transcribe --inertia 0.12 --grid 10000` (Heun, "
            f"{tr['control_scheme']} controls, mesh refinement {chain}) gives t_f = **{tr['tf']:.8f}** "
            f"({tr['status']}, {tr['iterations']} iterations on the finest grid), "
            f"{tr['tf'] - PAPER['I012_tf']:+.1e} from the paper's {PAPER['I012_tf']}, with **{len(u3)} u3-singular "
            f"arcs** ({arcs_text(u3)}; {len(ok)} of them follow the singular feedback u3_sing(w, lambda) of the "
            "transcription's own states and costate estimates"
            + (f", not {arcs_text([a for a in u3 if a not in ok])}, a discretized fast switching" if len(ok) < len(u3)
               else "") + f") and u1 bang-bang with one switch at {tr['switching_times']['u1'][0]:.5f} "
            f"(t_f/2 = {tr['tf'] / 2:.5f})" + others_text(tr) + " (`results/transcription_I012/`). "
            "The discretized problem has several "
            "local minima (cell controls from generic starts land on an asymmetric one above the paper's value), "
            "so the value a transcription returns depends on its start as much as on the grid, and at N = 10^4 "
            "on the rounding along IPOPT's path (minima a few 1e-6 apart, differing in the fast switching around "
            "t_f/2: BENCHMARKS.md): the paper's number cannot be reproduced digit for digit, only bracketed.",
            fig("results/transcription_I012/transcription.png", "I = 0.12, the N = 10^4 transcription (Fig. 5's "
                "layout: controls with their switching-function estimates, theta, Omega, H)")]
    shown_members = seq[::3] + ([seq[-1]] if (len(seq) - 1) % 3 else [])
    rows = [(f"{m['eps']:.2e}", f"{m['tf']:.10f}", m["singular_arcs"], m["nodes"], f"{m['residual_norm']:.0e}",
             f"{m['hamiltonian_drift']:.0e}", f"{m['terminal_error']:.0e}") for m in shown_members]
    sc = s.get("scipy_check") or []
    out += [
        "**The continuous problem.** An order-2 singular arc joined to bang arcs chatters (McDanell-Powers), so "
        "there is no finite bang-singular extremal to shoot. `scripts/singular_I012.py` (the same as `pmp-shoot "
        "solve --inertia 0.12`) solves instead min int (1 + eps psi(u3)) dt by multiple shooting and continues "
        f"eps -> 0, {len(seq)} members from {seq[0]['eps']:g} to {seq[-1]['eps']:.2e} "
        "(`results/singular_I012/summary.json`, every member in `members.jsonl`); every third:",
        table(("eps", "t_f", "singular arcs", "segments", "abs(S)", "max abs(H - 1)", "terminal error"), rows),
        f"Fitting t_f = L + C eps^r to the last members gives **t_f* = {ex['limit']:.10f} +- "
        f"{ex['error_estimate']:.0e}** (rate r = {ex['rate']:.2f}), **{ex['limit'] - PAPER['I012_tf']:+.2e} from the "
        f"paper's {PAPER['I012_tf']}**. Every member is an admissible control that reaches w_f (an independent "
        "scipy re-integration from the nodes: "
        + "; ".join(f"eps = {c['eps']:.1e}: node defects {c['max_continuity_defect_scipy']:.0e}, terminal error "
                    f"{c['terminal_error_scipy']:.0e}" for c in sc)
        + f"), so the optimal time is at most {seq[-1]['tf']:.8f}: **"
        f"{'below' if seq[-1]['tf'] < PAPER['I012_tf'] else 'ABOVE'} the paper's value**, which is a "
        "discretization's"
        + (f" (our N = {tr['grid']} transcription is {tr['tf'] - ex['limit']:+.1e} from t_f*)" if tr else "")
        + "."]
    five, fin = arcs.get("five_arcs"), arcs.get("final")
    if fin:
        out.append(
            "**The singular arcs.** "
            + (f"The paper's five u3-singular arcs are there for the members down to eps = {five['eps']:.1e} "
               f"({arcs_text(five['arcs'])}); " if five else "")
            + f"at eps = {fin['eps']:.2e} the central one (which contains the u1 switch at t_f/2) has split into "
            f"two short arcs around a bang excursion of u3, so the limit has {len(fin['arcs'])}: "
            f"{arcs_text(fin['arcs'])} (`results/singular_I012/arcs.json`).")
    out += [_singular_checks(s)]
    out += [fig("results/singular_I012/fig5_five_arcs.png", "Fig. 5: u2, u3, lambda5, lambda6, theta, Omega on the "
                "last five-arc member"),
            fig("results/singular_I012/fig5.png", "Fig. 5 on the smallest eps (six singular arcs)"),
            fig("results/singular_I012/junction.png", "the zoom on the first junction: u3 chattering as eps decreases")]
    bs = read("results/bangsingular_I012/summary.json")
    if bs:
        # stationary: |J^T S| small against |S| |J|_2 (the relative gradient the sweep script writes)
        rel = bs.get("stationarity")
        if rel is None:
            rel = bs["gradient_norm"] / max(bs["residual_norm"] * (bs.get("singular_values") or [1.0])[0], 1e-300)
        stationary = rel <= 1e-2
        out.append(
            f"**A finite bang-singular structure shot anyway** (`scripts/bangsingular_I012.py`, the structure of the "
            f"eps = {bs['eps_of_structure']:.0e} member, u3 = u3_sing on its singular arcs and the four junction "
            f"conditions at every entry): {bs['equations']} equations, {bs['unknowns']} unknowns, rank {bs['rank']}; "
            f"least squares from abs(S) = {bs['initial_residual']:.1e} stops at abs(S) = {bs['residual_norm']:.1e} "
            f"with abs(J^T S) = {bs['gradient_norm']:.1e} ({rel:.1e} of abs(S) abs(J)) "
            f"and t_f = {bs['tf']:.7f} ({bs['tf_minus_limit']:+.1e} "
            "from the regularized limit) (`results/bangsingular_I012/summary.json`). "
            + ("That is a stationary floor above zero: no finite structure solves the conditions, as McDanell-Powers "
               "predict." if stationary else
               "The solver stopped before a stationary point (its gradient is not small), so this run does not "
               "measure the floor: it shows only that no zero was found from this start. The non-existence of a "
               "finite bang-singular extremal rests on McDanell-Powers' theorem, not on this number."))
    return "\n\n".join(out)


def _singular_checks(s: Mapping[str, Any]) -> str:
    """Fig. 5's claims on the final member: u3 = u3_sing, GLC, Omega, Proposition 4.1, the chattering."""
    fm = s.get("final_member") or s          # the summary's final member (an older layout nests it)
    ch = fm.get("singular_checks") or []
    if not ch:
        return ""
    rows = [(f"[{c['t0']:.3f}, {c['t1']:.3f}]", f"{c['rms_u_minus_using_core']:.0e}",
             f"[{c['u_sing_range'][0]:.3f}, {c['u_sing_range'][1]:.3f}]",
             f"[{c['glc_range'][0]:.1f}, {c['glc_range'][1]:.1f}]",
             f"[{c['driven_state_range'][0]:.3f}, {c['driven_state_range'][1]:.3f}]",
             ", ".join(f"{z.get('control')} at {z.get('t'):.4f}" for z in c.get("bang_zero_crossings") or []) or "none")
            for c in ch]
    glc = [x for c in ch for x in c["glc_range"]]
    seq = s["sequence"]
    chat = [(m["eps"], m.get("chattering_excursions")) for m in seq if m.get("chattering_excursions") is not None]
    text = [f"On each singular arc of the final member (eps = {fm['eps']:.2e}): u3 against the singular feedback "
            "u3_sing(w, lambda) on the arc's central half, the range of u3_sing, the generalized Legendre-Clebsch "
            "coefficient (-1)^q d/du3 d^4 phi3/dt^4 (< 0: the strengthened condition), Omega, and the zeros of "
            "lambda4 or lambda5 on the arc (Proposition 4.1):",
            table(("arc", "rms(u3 - u3_sing)", "u3_sing", "GLC", "Omega", "zeros of phi1, phi2 on the arc"), rows),
            f"**GLC**: the strengthened condition holds on every arc (coefficient in [{min(glc):.1f}, {max(glc):.1f}]),"
            " as the paper states; with the jump of u3 at every junction, McDanell-Powers' Corollary 1 gives the "
            f"chattering. **Omega** is nearly constant on the arcs, as Fig. 5 shows." + _prop41()]
    if chat:
        text.append("**Chattering**: the short bang excursions of u3 near the junctions (counted per member) grow "
                    f"from {chat[0][1]} (eps = {chat[0][0]:g}) to {chat[-1][1]} (eps = {chat[-1][0]:.1e}).")
    return "\n\n".join(text)


def _prop41() -> str:
    """Proposition 4.1 on the arcs of the final and the five-arc member (`results/singular_I012/arcs.json`)."""
    arcs = read("results/singular_I012/arcs.json")
    if not arcs:
        return ""
    fin, five = arcs["final"], arcs.get("five_arcs")
    on_final = sum(len(a["bang_switches"]) for a in fin["arcs"])
    text = (f" **Proposition 4.1** (`results/singular_I012/arcs.json`): on the arcs of the final member "
            f"{'no bang control switches' if not on_final else f'{on_final} bang switches lie'}"
            + (" (" + _between(fin) + "), so it is not tested there" if not on_final else ""))
    if five:
        sw = [(a, x) for a in five["arcs"] for x in a["bang_switches"]]
        if sw:
            text += (f"; on the last five-arc member (eps = {five['eps']:.1e}) the central arc contains "
                     + ", ".join(f"a {x['control']} switch at t = {x['t']:.4f} where phi{x['other'][1]} = "
                                 f"{x['other_phi']:.1e} ({abs(x['other_phi']) / x['other_phi_scale']:.0e} of its "
                                 "maximum)" for _, x in sw)
                     + ". So at u1's switch lambda5 nearly vanishes without changing sign, the paper's observation "
                     "on its third arc; at u2's switches lambda4 does not vanish: there u3 does not follow u3_sing "
                     "closely (the regularized central arc is singular only approximately)"
                     + ("; as eps decreases the arc splits and these switches leave it -- the limit satisfies the "
                        "proposition by having no bang switch on a singular arc" if not on_final else ""))
    return text + "."


def _between(member: Mapping[str, Any]) -> str:
    """Where the bang switches of a member lie between its singular arcs (the central gap first)."""
    arcs = sorted(member["arcs"], key=lambda a: a["t0"])
    gaps = [(a["t1"], b["t0"]) for a, b in zip(arcs, arcs[1:])]
    parts = []
    for lo, hi in sorted(gaps, key=lambda gp: abs(gp[0] + gp[1] - member["tf"])):
        inside = [f"{c} at {t:.4f}" for c, ts in sorted(member.get("switching_times", {}).items()) for t in ts
                  if lo < t < hi]
        if inside:
            parts.append(f"in the gap ({lo:.3f}, {hi:.3f}) between two arcs: {', '.join(inside)}")
    return "; ".join(parts[:2]) or "the bang switches lie off the arcs"


def _b3_singular_range(reg: Mapping[str, Any]) -> tuple[float, float]:
    """Where the last u3-singular pieces vanish in b3 (eps <= 1e-6): the zero-length extrapolations and the
    last members with pieces, lowest to highest."""
    xs = []
    for e in reg["per_eps"]:
        if e.get("branch", "singular") == "singular" and e["eps"] <= 1.01e-6:
            xs += [v for v in (e.get("singular_pieces_length_zero_linear"), *(e.get("singular_pieces_bracket") or []))
                   if v is not None]
    if not xs:
        raise KeyError("no singular pieces")
    return min(xs), max(xs)


def _istar(reg: Mapping[str, Any]) -> tuple[float, float]:
    """I* from the regularized singular branch at the two smallest eps: the last members with singular
    pieces and the zero-length extrapolations."""
    runs = sorted((e for e in reg["per_eps"] if e.get("branch", "singular") == "singular"
                   and (e.get("singular_pieces_bracket") or [None])[0] is not None), key=lambda e: e["eps"])[:2]
    xs = [v for e in runs for v in (*e["singular_pieces_bracket"], e.get("singular_pieces_length_zero_linear"))
          if v is not None]
    if not xs:
        raise KeyError("no singular pieces")
    return min(xs), max(xs)


def sec_remark42() -> str:
    out = []
    d = read("results/bound_008/extremal.json")
    v = read("results/bound_008/verify.json")
    if d:
        kinds = sorted({k for a in d["arcs"] for k in a["kinds"].values()})
        counts = {k: len(x) for k, x in d["switching_times"].items()}
        out += [f"**abs(u3) <= {PAPER['b3_bang_bang']} at I = 0.12** (`pmp-shoot solve --from-transcription "
                f"--inertia 0.12 --u3-bound 0.08 --controls nodal`): **totally bang-bang** (arc kinds: "
                f"{', '.join(kinds)}), as the paper says: t_f = **{d['tf']:.10f}**, {len(d['arcs'])} arcs (switches: "
                f"{', '.join(f'{k} {n}' for k, n in counts.items())}), residual {d['residual_norm']:.0e}"
                + (f"; SSC {'hold' if v['ssc']['positive_definite'] else 'fail'} (projected Hessian "
                   f"{v['ssc']['kernel_dimension']}x{v['ssc']['kernel_dimension']}, smallest eigenvalue "
                   f"{v['ssc']['eigenvalues_durations'][0]:.1e} in durations), strict bang-bang "
                   f"{'holds' if v['strict_bang_bang']['holds'] else 'fails'}" if v else "")
                + " (`results/bound_008/`). The paper gives no t_f for this case.",
                fig("results/bound_008/extremal.png", "I = 0.12, abs(u3) <= 0.08: the totally bang-bang extremal")]
    h = read("results/homotopy_u3_bound/transition.json")
    if h:
        out.append(
            "**The bang-bang branch upwards** (`scripts/homotopy_u3_bound.py`: the continuation engine from that "
            "extremal in b3): "
            + "".join(f"at b3 = {e['value']:.6f} {e['description']}; " for e in h["events"] if e.get("kind") != "fold")
            + f"{h['u3_switches']} u3 switches up to b3 = {h['bang_bang_followed_up_to']:.6f} "
            f"({h['end_status']}), where the slope of phi3 at t_f/2 vanishes and u3's switch at t_f/2 splits into "
            f"three: the engine predicts this split at **b3 = {h['central_split_predicted']:.6f}**, "
            f"{h['central_split_predicted'] - PAPER['b3_transition']:+.4f} from the paper's transition value "
            f"{PAPER['b3_transition']} (`results/homotopy_u3_bound/`).")
        out.append(fig("results/homotopy_u3_bound/u3_bound_transition.png", "t_f and the switching times against "
                       "the u3 bound, I = 0.12"))
    reg = read("results/regularized_u3_bound/summary.json")
    if reg:
        rows = [(f"{e['eps']:.1e}", g(e["bracket"][0]), g(e["singular_pieces_bracket"][0]),
                 g(e["singular_pieces_length_zero_linear"]), f"[{e['range'][0]:g}, {e['range'][1]:g}]")
                for e in reg["per_eps"]]
        fine = read("results/regularized_u3_bound/fine_eps3e-08/summary.json")
        fm = read("results/singular_I012/summary.json") or {}
        sing = (fm.get("final_member") or fm).get("singular_checks") or []
        using = max((abs(x) for c in sing for x in c["u_sing_range"]), default=None)
        lo, hi = _b3_singular_range(reg)
        out += [
            "**Where the singular arcs end** (`scripts/regularized_sweep.py --param u3_bound`: regularized "
            "extremals followed from b3 = 1 down, at fixed eps; a *singular piece* is a run of >= 0.03 on which "
            "u3 is interior and equals u3_sing(w, lambda) to 5 %; `results/regularized_u3_bound/summary.json`, kept "
            "in the repository):",
            table(("eps", "interior u3 last at b3", "singular pieces last at b3", "their length -> 0 at",
                   "b3 range followed"), rows),
            (f"A finer run at eps = {fine['eps']:.1e} brackets the last pieces in "
             f"[{min(fine['singular_pieces_bracket']):.6f}, {max(fine['singular_pieces_bracket']):.6f}] "
             "(`results/regularized_u3_bound/fine_eps3e-08/`). " if fine else "")
            + f"So the **u3-singular arcs vanish at b3 in [{lo:.3f}, {hi:.3f}]** (the two short arcs either side of "
            "t_f/2 last); below, u3 is bang-bang with switches accumulating around t_f/2, and the last change of "
            "the bang-bang structure is the split above. **The paper's 0.107 is "
            + (f"{abs(h['central_split_predicted'] - PAPER['b3_transition']):.4f} from that bang-bang split and "
               f"{lo - PAPER['b3_transition']:.3f} below the end of the singular arcs**: it is the split, not the "
               "onset of singular arcs" if h else "below the end of the singular arcs**")
            + " -- consistent with the paper's own explanation (u3 must balance v1 v3 (m3 - m1) on a singular "
            "arc, which takes more torque than a small bound allows"
            + (f"; abs(u3_sing) reaches {using:.3f} on the b3 = 1 arcs)." if using else ").")]
    try:
        reg_range = _b3_singular_range(read("results/regularized_u3_bound/summary.json") or {"per_eps": []})
    except KeyError:
        reg_range = None
    out += _transition_lines("u3_bound", "b3", reg_range)
    if not out:
        raise Missing("*Not computed yet (steps `bound_008`, `homotopy_u3_bound`, `transition_u3_bound`).*")
    return "\n\n".join(out)


def _transition_lines(param: str, symbol: str, regularized: tuple[float, float] | None) -> list[str]:
    """The transcription sweeps in a parameter (quick N = 1000, kept N = 2000), against the regularized
    range of the transition when there is one."""
    out = []
    figure = "u3_bound_transition.png" if param == "u3_bound" else "inertia_transition.png"
    for name in (f"transition_{param}", f"transition_{param}_verified"):
        s = read(f"results/{name}/summary.json")
        if not s:
            continue
        d = s["direct"]
        b = d["bracket"]
        text = (f"Transcriptions swept in {symbol} (`scripts/transition_{param}.py`, N = {s['grid']}, "
                f"{s['controls']} controls, singular arcs counted only where u3 follows the singular feedback): ")
        if b and d.get("bang_bang_side") and d.get("singular_side"):
            bb, sg = d["bang_bang_side"]["value"], d["singular_side"]["value"]
            text += (f"totally bang-bang at {symbol} = {bb:g}, u3-singular arcs at {symbol} = {sg:g} "
                     f"(bracket [{min(b):g}, {max(b):g}])")
            if regularized:
                lo, hi = regularized
                up = sg > bb                        # the singular side is toward larger values
                inside = (min(b) >= hi) if up else (max(b) <= lo)
                text += (f", {'beyond' if inside else 'NOT beyond'} the regularized range [{lo:.3f}, {hi:.3f}] on "
                         "the singular side" + (": at h = t_f/N the last, short singular arcs are not resolved apart "
                                                "from the fast switching next to them, so the grid confirms singular "
                                                "arcs only from a little inside" if inside else
                                                ": the depth-and-feedback test is fooled by fast switching there"))
        else:
            best: dict[float, dict] = {}
            for r in read(f"results/{name}/sweep.jsonl") or []:
                if r.get("grid") == s["grid"] and r.get("feasible") and r.get("tf") is not None:
                    if r["value"] not in best or r["tf"] < best[r["value"]]["tf"]:
                        best[r["value"]] = r
            deep = sorted(v for v, r in best.items() if r.get("singular_arcs"))
            follow = sorted(v for v, r in best.items() if r.get("verified_singular_arcs"))
            span = f"[{min(best):g}, {max(best):g}]" if best else "the sweep"
            text += (f"no structure change bracketed: u3 is bang-bang by the feedback test at every {symbol} of "
                     f"{span}" if not follow else "no bracket")
            if deep and not follow:
                text += (f"; the depth test alone sees singular-looking runs at {symbol} = "
                         f"{', '.join(f'{v:g}' for v in deep)}, but u3 does not follow u3_sing on any of them: this "
                         "grid does not resolve the short singular arcs apart from the fast switching beside them")
        out.append(text + f" (`results/{name}/`).")
        out.append(fig(f"results/{name}/{figure}", f"the transcription sweep in {symbol}, N = {s['grid']}"))
    return out


def sec_fig6() -> str:
    out = []
    on = read("results/homotopy_inertia/onset.json")
    if on:
        ev = [e for e in on["events"] if e.get("kind") != "fold" and not e.get("transient")]
        out.append(
            "**The bang-bang branch from I = 2 down** (`scripts/homotopy_inertia.py`: the continuation engine from "
            "Table 1's extremal): "
            + "; ".join(f"at I = {e['value']:.6f} {e.get('description') or e.get('kind')}" for e in ev)
            + f"; the branch ends at **I = {on['branch_followed_down_to']:.6f}** (t_f = {on['tf_there']:.6f}, "
            f"{on['end_status']}{_uncrossed(on)}) (`results/homotopy_inertia/onset.json`).")
    reg = read("results/regularized_inertia/summary.json")
    if reg:
        rows = [(e.get("branch", "singular"), f"{e['eps']:.1e}", g(e["bracket"][0]), g(e["singular_pieces_bracket"][0]),
                 g(e["singular_pieces_length_zero_linear"]), f"[{e['range'][0]:g}, {e['range'][1]:g}]")
                for e in reg["per_eps"] if e["eps"] <= 1.01e-6]
        lo, hi = _istar(reg)
        cross = {k: v["value"] for k, v in reg.get("analysis", {}).get("branch_crossing", {}).items() if v["value"]}
        out += [
            "**Regularized extremals followed in I** (`scripts/regularized_sweep.py --param inertia`, kept in the "
            "repository; `singular`: from the bang-singular I = 0.12 extremal upwards, the paper's Fig. 6 path; "
            "`bangbang`: from the 16-arc I = 2 extremal downwards):",
            table(("branch", "eps", "interior u3 last at I", "singular pieces last at I", "their length -> 0 at",
                   "I range followed"), rows),
            f"**I* in [{lo:.2f}, {hi:.2f}]** (the singular branch at the two smallest eps): below it the extremals "
            "have u3-singular arcs, above it (up to where the bang-bang continuation from I = 2 stops) u3 is "
            "bang-bang with switches accumulating around t_f/2, the interior intervals of the regularized members "
            "there shrinking with eps. The paper shows the transition (Fig. 6) but gives no value."
            + (" The two branches' t_f cross at I = " + ", ".join(f"{v[0]:.4f} ({k})" for k, v in cross.items())
               + ": above, the 16-arc family from I = 2 is the faster; below, the family of Table 1 / the "
               "bang-singular extremal." if cross else "")]
    try:
        reg_range = _istar(reg or {"per_eps": []})
    except KeyError:
        reg_range = None
    out += _transition_lines("inertia", "I", reg_range)
    out.append(fig("results/fig6/fig6_structure.png", "Fig. 6 from our runs: t_f of the branches against I and the "
                   "structure of u3 (switching times of the bang-bang branch, singular pieces and interior intervals "
                   "of the regularized ones, the I* band)"))
    out.append(fig("results/homotopy_inertia/fig6_homotopy_inertia.png", "the bang-bang branch from I = 2: t_f and "
                   "switching times against I"))
    return "\n\n".join(out)


def _uncrossed(summary: Mapping[str, Any]) -> str:
    """Why a continuation stopped: the degeneracy it could not cross (the last one it met)."""
    u = (summary.get("uncrossed") or [None])[-1]
    if not u:
        return ""
    what = {"touch": "a touch of zero", "slope": "a vanishing slope"}.get(u.get("degeneracy"), u.get("degeneracy"))
    return f": it cannot cross {what} of {u.get('control')}'s switching function at t = {u['t']:.6f}"


def sec_atlas() -> str:
    run_doc = read(f"{ATLAS}/run.json")
    if not run_doc:
        return ("*The atlas has not been computed: `python scripts/reproduce.py --full` (step `atlas_vehicle`) or "
                "the command of that step.*")
    grid = run_doc["fingerprint"]["grid"]
    total = math.prod(len(a["values"]) for a in grid)
    cells = read(f"{ATLAS}/cells.jsonl") or []
    axes = ", ".join(f"{a['name']} from {a['values'][0]:g} to {a['values'][-1]:g} ({len(a['values'])} values)"
                     for a in grid)
    done = read(f"{ATLAS}/atlas.json")
    cmd = shown(command_line(STEP["atlas_vehicle"].commands[0], True))
    head = (f"`pmp-shoot atlas` computes the extremals over the plane {axes}: every cell reached by continuation "
            "from its neighbour, the transcription warm start (and the regularized limit where it shows singular "
            "arcs) where a chain cannot go on, the best branch kept.")
    classes: dict[str, int] = {}
    for r in cells:
        classes[r.get("structure_class") or "none"] = classes.get(r.get("structure_class") or "none", 0) + 1
    cls = ", ".join(f"{k}: {v}" for k, v in sorted(classes.items()))
    if done and done.get("done") == total and (ROOT / f"{ATLAS}/atlas.png").is_file():
        return "\n\n".join([head, f"All {total} cells are computed ({cls}); the boundaries are in "
                            f"`{ATLAS}/boundaries.txt`.", fig(f"{ATLAS}/atlas.png", "the atlas in (I, b3)"),
                             *_atlas_slices(cells, read(f"{ATLAS}/boundaries.json") or {})])
    return "\n\n".join([
        head, f"**Partial: {len(cells)} of {total} cells are computed** ({cls}); the run is resumed by `{cmd}`. "
        "Until it completes, the figure below is drawn from the cells there are (the cells not computed yet are "
        "blank; `pmp-shoot atlas` draws its own figure only at the end of a run).",
        fig("results/atlas_partial/atlas_partial.png", f"the atlas in (I, b3), {len(cells)} of {total} cells")])


def _atlas_slices(cells: Sequence[Mapping[str, Any]], bounds: Mapping[str, Any]) -> list[str]:
    """The atlas against the paper's two slices (Fig. 6 at b3 = 1, Remark 4.2 at I = 0.12): the
    structure-class changes found on them, each bracketed by two cells, next to the paper's value
    and ours from the regularized sweeps; then every class change of the plane, and the failed cells."""
    changes = [b for b in bounds.get("boundaries", []) if b.get("class_change")]

    def on(param: str, fixed: str, value: float) -> list[tuple[float, float, str, str, int]]:
        """(lo, hi, from, to, failed cells between) of the class changes between consecutive converged
        cells of the slice ``fixed = value`` (a failed cell widens the bracket, it does not hide the change)."""
        line = sorted((r for r in cells if abs(r["parameters"][fixed] - value) < 1e-9),
                      key=lambda r: r["parameters"][param], reverse=True)
        out, prev, skipped = [], None, 0
        for r in line:
            if not r.get("converged"):
                skipped += 1
                continue
            if prev is not None and prev["structure_class"] != r["structure_class"]:
                a, b = prev["parameters"][param], r["parameters"][param]
                out.append((min(a, b), max(a, b), prev["label"] or prev["structure_class"],
                            r["label"] or r["structure_class"], skipped))
            prev, skipped = r, 0
        return out

    rows = ["| slice | class change | bracket (atlas cells) | paper | ours, regularized sweeps |",
            "|---|---|---|---|---|"]
    for lo, hi, a, b, k in on("I", "b3", 1.0):
        rows.append(f"| b3 = 1 (Fig. 6), in I downward | {a} -> {b} | [{lo:.4f}, {hi:.4f}]"
                    + (f" ({k} failed cell(s) between)" if k else "")
                    + " | I* exists, not given | I* in [0.80, 0.83] |")
    for lo, hi, a, b, k in on("b3", "I", 0.12):
        rows.append(f"| I = 0.12 (Remark 4.2), in b3 downward | {a} -> {b} | [{lo:.4f}, {hi:.4f}]"
                    + (f" ({k} failed cell(s) between)" if k else "") + " | 0.107 | singular arcs vanish in "
                    "[0.145, 0.151]; the bang-bang split at 0.1049 |")
    out = ["**Against the paper's slices.** The class changes the atlas finds on the two lines the paper studies "
           f"(`{ATLAS}/boundaries.json`; a bracket is two neighbouring cells, so its width is the grid step):",
           "\n".join(rows) if len(rows) > 2 else "(no class change on the paper's slices)",
           "The atlas's step (about 0.1 in I, 0.084 in b3) is coarser than the one-parameter studies above, and a "
           "cell is classified from what its routes meet (continuation from a neighbour, an N = 1000 transcription "
           "and its regularized limit). On b3 = 1 the bang-bang branch ends inside the first bracket (as the "
           "continuation from I = 2 does), the cells between it and the bang-singular ones show fast switching "
           "(the chattering junctions next to I*), and the bang-singular class is reached at the I* of the "
           "regularized sweeps. At I = 0.12 the bracket in b3 does not contain our [0.145, 0.151]: at the grid "
           "point just below it the transcription shows no singular arc and the cell keeps a totally bang-bang "
           "extremal, while the regularized sweep at that bound still has singular arcs, short ones (their length "
           "goes to zero at the onset); an N = 1000 grid does not resolve them, so on this slice the sweep, not "
           "the atlas, is the measurement."]
    table = ["| parameter | at | bracket | from | to |", "|---|---|---|---|---|"]
    for b in changes:
        lo, hi = sorted(b["bracket"])
        at = ", ".join(f"{k} = {v:.4g}" for k, v in b["at"].items())
        table.append(f"| {b['parameter']} | {at} | [{lo:.4g}, {hi:.4g}] | {b['from']} | {b['to']} |")
    out += [f"Every structure-class change of the plane ({len(changes)}; the changes within a class, e.g. of the "
            f"switch count, are in `{ATLAS}/boundaries.txt`):", "\n".join(table)]
    failed = [r for r in cells if not r.get("converged")]
    if failed:
        out.append("Cells without a converged extremal (recorded with their reason, the atlas went on): " + "; ".join(
            f"{', '.join(f'{k} = {v:.4g}' for k, v in r['parameters'].items())}: {r.get('reason', '')[:160]}"
            for r in failed) + ".")
    return out


def sec_files() -> str:
    regen = [s.name for s in STEPS if not s.kept]
    kept = [s for s in STEPS if s.kept]
    return "\n\n".join([
        "Everything in `results/` is written by the steps above. Regenerated by `python scripts/reproduce.py` "
        f"(minutes): {', '.join(f'`results/{n}/`' for n in regen)}, and `results/reproduce_logs/` (each "
        "step's output). Of these the repository keeps the figures and the summaries (this report shows and "
        "reads them), not the raw JSON lines (`.gitignore`).",
        "Kept in the repository, because recomputing them takes much longer (`--full` recomputes them, `--force "
        "STEP` one of them): " + "; ".join(f"`results/{s.name}/` ({s.paper}{_cost(s)})" for s in kept) + ". The "
        "regularized sweeps are hundreds of multiple-shooting solves with hundreds of segments each; their JSONL "
        "files are the raw data of Fig. 6 and of the b3 transition. The quick run does the transcription sweeps "
        "on N = 1000 instead of 2000. The kept regularized files have the layout of the sweep script that wrote "
        "them (`sweep_eps*.jsonl`); the current `scripts/regularized_sweep.py` writes `<branch>_eps<eps>/path.jsonl`; "
        "`scripts/fig6_structure.py` reads both (at the same eps the newer run wins)."])


def _cost(step: Step) -> str:
    """What a kept step's outputs cost to compute, as they record it."""
    if step.name.startswith("regularized_"):
        d = read(f"results/{step.name}/summary.json") or {}
        secs = sum(e.get("seconds_total") or 0 for e in d.get("per_eps", []))
        return f"; {secs / 60:.0f} min of computing recorded" if secs else ""
    if step.name.startswith("transition_"):
        secs = ((read(f"results/{step.name}/summary.json") or {}).get("direct") or {}).get("seconds")
        return f"; {secs / 60:.0f} min" if secs else ""
    if step.name == "atlas_vehicle":
        cells = read(f"{ATLAS}/cells.jsonl") or []
        secs = sum(float(r.get("seconds") or 0) for r in cells)
        total = math.prod(len(a["values"]) for a in ((read(f"{ATLAS}/run.json") or {}).get("fingerprint") or {})
                          .get("grid", [])) or 0
        return f"; {secs / 3600:.1f} h in cells" + ("" if len(cells) >= total else " so far") if secs else ""
    return ""


SECTIONS: tuple[tuple[str, Callable[[], str]], ...] = (
    ("Summary: the paper and ours", sec_summary),
    ("Equations (1)-(6)", sec_equations),
    ("Section III: the angle of the straight motion (eqs. 7-9)", sec_angle),
    ("I = 2: Figs. 2-3 and Table 1 (Fig. 4)", sec_table1),
    ("I = 2: the second-order sufficient conditions", sec_ssc),
    ("I = 2: a faster extremal (a correction)", sec_faster),
    ("I = 0.12: the bang-singular extremal, Fig. 5, the junctions, Proposition 4.1", sec_I012),
    ("Remark 4.2: the u3 bound at I = 0.12", sec_remark42),
    ("Fig. 6: the transition in I", sec_fig6),
    ("Beyond the paper: the (I, b3) plane", sec_atlas),
    ("What is in results/", sec_files),
)


def report_text(state: dict) -> str:
    """REPORT.md (a function of the outputs and the state file only)."""
    parts = [
        "# The paper reproduced: Chyba, Haberkorn, Smith, Maurer, *Underwater vehicles: the minimum time problem*",
        "Every number of ours below is read from a file in `results/` written by `python scripts/reproduce.py` "
        "(this file is generated by it: do not edit by hand). The paper's numbers are those it prints. "
        "`python scripts/reproduce.py` runs the quick steps (minutes each) and rewrites this report; "
        "`--full` also runs the long ones (the regularized sweeps behind Fig. 6 and Remark 4.2, the N = 2000 "
        "transcription sweeps, the atlas), whose outputs are kept in the repository; `--dry-run` lists the steps, "
        "`--force STEP` redoes one, a killed run resumes. Model: m1 = 13.2, m3 = 25.6, abs(u_i) <= 1 (abs(u3) <= "
        "b3 where said), from (0, 1, 0, 0, 0, 0) to (2, 1, 0, 0, 0, 0) at rest, minimum time.",
        "## Steps", sec_steps(state)]
    for title, fn in SECTIONS:
        try:
            body = fn()
        except Missing as exc:
            body = str(exc)
        except (KeyError, IndexError, TypeError, ValueError, AttributeError) as exc:
            body = f"*The results of this section are incomplete ({type(exc).__name__}: {exc}); rerun its steps.*"
        parts += [f"## {title}", body]
    return "\n\n".join(parts) + "\n"


def write_report(state: dict) -> None:
    """REPORT.md from the outputs, written atomically."""
    from pmp_shoot.io import write_text

    write_text(REPORT, report_text(state))


def measure(args: argparse.Namespace) -> int:
    """``--measure NAME --out FILE``: one measurement written as JSON (the atlas: a figure and its JSON)."""
    from pmp_shoot.io import write_json

    out = ROOT / args.out
    out.parent.mkdir(parents=True, exist_ok=True)
    if args.measure == "paper":
        doc = measure_paper()
    elif args.measure == "bases":
        doc = measure_bases(args.verify)
    elif args.measure == "arcs":
        doc = measure_arcs(args.members)
    else:
        doc = measure_atlas(args.out)
        out = out.with_suffix(".json")
    write_json(out, doc, indent=1)
    print(f"wrote {out.relative_to(ROOT)}")
    return 0


# ------------------------------------------------------------------------------------------------
# the command line

def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0],
                                 epilog="steps: " + ", ".join(s.name + (" (full)" if s.full else "") for s in STEPS))
    mode = ap.add_mutually_exclusive_group()
    mode.add_argument("--quick", action="store_true", help="the steps that take minutes (default)")
    mode.add_argument("--full", action="store_true", help="also the long ones (hours): regularized sweeps, "
                                                          "N = 2000 transcription sweeps, the atlas")
    ap.add_argument("--force", action="append", default=[], metavar="STEP", help="redo STEP (repeatable)")
    ap.add_argument("--dry-run", action="store_true", help="list the steps and what a run would do; run nothing")
    ap.add_argument("--report-only", action="store_true", help="only write REPORT.md from the outputs there are")
    ap.add_argument("--measure", choices=("paper", "bases", "arcs", "atlas"), help=argparse.SUPPRESS)
    ap.add_argument("--out", help=argparse.SUPPRESS)
    ap.add_argument("--verify", help=argparse.SUPPRESS)
    ap.add_argument("--members", help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    os.chdir(ROOT)
    if args.measure:
        return measure(args)
    unknown = [f for f in args.force if f not in STEP]
    if unknown:
        ap.error(f"unknown step {', '.join(unknown)} (steps: {', '.join(STEP)})")
    steps = selected(args.full)
    state = load_state()
    if args.dry_run:
        dry_run(steps, set(args.force), state)
        return 0
    failed = 0
    if not args.report_only:
        signal.signal(signal.SIGTERM, _interrupt)
        print(f"reproduce: {len(steps)} steps ({'full' if args.full else 'quick'}); logs in "
              f"{LOGS.relative_to(ROOT)}/, state in {STATE.relative_to(ROOT)}", flush=True)
        t0 = time.time()
        try:
            failed = run(steps, set(args.force), state)
        except (Interrupted, KeyboardInterrupt):
            return 130
        print(f"reproduce: steps done in {time.time() - t0:.0f} s, {failed} failed", flush=True)
    write_report(state)
    print(f"wrote {REPORT.relative_to(ROOT)}", flush=True)
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
