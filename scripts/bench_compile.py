"""Benchmark: what a user waits for before the first answer (issue 21), old tree against new.

    python scripts/bench_compile.py [--old DIR] [--skip-vehicle] [--profile]

Every figure is the wall time of a fresh ``pmp-shoot`` process, as a user runs it, on the tree in
the current directory (``new``) and, with ``--old DIR``, on another checkout (``old``: run with
``PYTHONPATH=DIR``), interleaved in one run:

- ``pmp-shoot --help``;
- a first-ever run: an empty integrator cache and an empty problem cache (``PMP_SHOOT_CORE_CACHE``,
  ``PMP_SHOOT_CACHE``; the old tree has no separate integrator cache);
- with the integrator compiled: a new 2-state model solved cold (a structure never compiled), then
  warm (the same command again); a renamed copy of it; the same model with a literal initial value
  edited;
- the first ``verify`` ever (the bang-bang double integrator: the integrator's arc sweep is compiled
  then, once per installation), against its warm run;
- the vehicle: its first ``pmp-shoot solve`` in a fresh problem cache, warm; then its first
  ``verify`` and ``solve --singular u3 --inertia 0.12 --eps-min 1e-3`` (the regularization homotopy
  from the shipped member, stopped early: its compile is what is measured) after that solve, each
  against its warm run.

With ``--profile``, first the split of one cold solve of the new 2-state model (each tree, fresh
caches, in one process): import, sympy derivation, code generation, loading the generated module,
and the numba compile time of each function compiled at the top level (the integrator's and the
problem's own kernels apart).

The new 2-state model is the minimum-energy double integrator with a spring written with literal
boundary values (x1' = x2, x2' = -k x1 + u, min 1/2 int u^2, t_f = 1, (-1, 0) -> (0, 0)).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

MODEL = '''"""A spring-mass double integrator with literal boundary values (bench_compile.py)."""
import sympy as sp
from pmp_shoot import Problem
x1, x2, u, k = sp.symbols("x1 x2 u k", real=True)
PROBLEM = Problem(name="{name}", states=(x1, x2), controls=(u,), dynamics=(x2, -k * x1 + u),
                  lagrange=u ** 2 / 2, final_time=1.0, initial=({x10}, 0.0), final=(0.0, 0.0),
                  parameters={{k: 0.5}})
'''
GUESS = {"costate0": [12.0, 6.0], "tf": 1.0}


def run(tree: str | None, args: list[str], env: dict[str, str]) -> tuple[float, int]:
    """Wall time and exit code of one ``pmp-shoot`` process on ``tree`` (None: this checkout)."""
    e = dict(os.environ, **env)
    if tree:
        e["PYTHONPATH"] = tree
    else:
        e["PYTHONPATH"] = str(Path.cwd())
    t = time.perf_counter()
    p = subprocess.run([sys.executable, "-m", "pmp_shoot.cli", *args], env=e, capture_output=True, text=True,
                       cwd=tree or None)
    wall = time.perf_counter() - t
    if p.returncode not in (0, 1):
        raise SystemExit(f"{args} failed ({p.returncode}): {p.stderr.strip()[-500:]}")
    return wall, p.returncode


def best(tree: str | None, args: list[str], env: dict[str, str], n: int = 3) -> float:
    return min(run(tree, args, env)[0] for _ in range(n))


def measure(tree: str | None, work: Path, vehicle: bool) -> dict[str, float]:
    """The figures of one tree (see the module docstring)."""
    out: dict[str, float] = {}
    core, cache = work / "core", work / "cache"
    env = {"PMP_SHOOT_CORE_CACHE": str(core), "PMP_SHOOT_CACHE": str(cache)}
    guess = work / "g.json"
    guess.write_text(json.dumps(GUESS))

    def model(name: str, x10: str = "-1.0") -> Path:
        path = work / f"{name}.py"
        path.write_text(MODEL.format(name=name, x10=x10))
        return path

    solve = ["solve", "--quiet", "--guess", str(guess), "--model"]
    out["help"] = best(tree, ["--help"], env, 5)
    out["first_ever"] = run(tree, [*solve, str(model("spring_a"))], env)[0]
    env["PMP_SHOOT_CACHE"] = str(work / "cache2")            # integrator compiled, problem cache empty
    out["new_model_cold"] = run(tree, [*solve, str(model("spring_b"))], env)[0]
    out["new_model_warm"] = best(tree, [*solve, str(model("spring_b"))], env)
    out["renamed_copy"] = run(tree, [*solve, str(model("spring_c"))], env)[0]
    out["edited_initial_value"] = run(tree, [*solve, str(model("spring_b", "-2.0"))], env)[0]
    if vehicle:
        # the integrator's arc sweep (verify of a bang-bang extremal) is compiled once per
        # installation too, on the first verify ever: paid here on another problem, measured apart
        di = work / "di.json"
        run(tree, ["solve", "--quiet", "--model", "double_integrator", "--json", str(di)], env)
        out["first_verify_ever"] = run(tree, ["verify", "--quiet", "--model", "double_integrator",
                                              "--extremal", str(di)], env)[0]
        out["first_verify_ever_warm"] = best(tree, ["verify", "--quiet", "--model", "double_integrator",
                                                    "--extremal", str(di)], env)
        env["PMP_SHOOT_CACHE"] = str(work / "cache3")
        out["vehicle_solve_cold"] = run(tree, ["solve", "--quiet"], env)[0]
        out["vehicle_solve_warm"] = best(tree, ["solve", "--quiet"], env)
        ext = work / "vehicle.json"
        run(tree, ["solve", "--quiet", "--json", str(ext)], env)
        out["vehicle_verify_first"] = run(tree, ["verify", "--quiet", "--extremal", str(ext)], env)[0]
        out["vehicle_verify_warm"] = best(tree, ["verify", "--quiet", "--extremal", str(ext)], env)
        sing = ["solve", "--quiet", "--singular", "u3", "--inertia", "0.12", "--eps-min", "1e-3"]
        out["vehicle_singular_first"] = run(tree, sing, env)[0]
        out["vehicle_singular_warm"] = best(tree, sing, env, 2)
    return out


_PROFILE = r'''
import collections, importlib.util, json, sys, time
t0 = time.perf_counter()
import pmp_shoot
from pmp_shoot import api
from numba.core import dispatcher
t1 = time.perf_counter()
spent = collections.Counter()
depth = [0]
original = dispatcher.Dispatcher.compile
def timed(self, sig):
    t = time.perf_counter(); depth[0] += 1
    try:
        return original(self, sig)
    finally:
        depth[0] -= 1
        if depth[0] == 0:
            mod = self.py_func.__module__
            kind = "integrator" if "_core_" in mod else "kernels" if "_gen_" in mod else mod
            spent[kind + "." + self.py_func.__name__] += time.perf_counter() - t
dispatcher.Dispatcher.compile = timed
spec = importlib.util.spec_from_file_location("m", sys.argv[1])
m = importlib.util.module_from_spec(spec); spec.loader.exec_module(m)
from pmp_shoot.problem import codegen, derive
from pmp_shoot.flow.compiled import compiled_module
from pmp_shoot.solution.guess import Guess
t2 = time.perf_counter(); d = derive(m.PROBLEM)
t3 = time.perf_counter(); codegen.kernel_source(d)
t4 = time.perf_counter(); compiled_module(m.PROBLEM)
t5 = time.perf_counter(); ext = api.solve(m.PROBLEM, Guess(costate0=[12.0, 6.0], tf=1.0))
t6 = time.perf_counter()
print(json.dumps({"import": t1 - t0, "derivation": t3 - t2, "code generation": t4 - t3, "module load": t5 - t4,
                  "solve (numba compiles inside)": t6 - t5, "converged": ext.converged,
                  "compile": dict(spent.most_common())}))
'''


def profile(tree: str | None, work: Path) -> dict:
    """The split of one cold solve of the new 2-state model in one process (fresh caches)."""
    path = work / "spring_profile.py"
    path.write_text(MODEL.format(name="spring_profile", x10="-1.0"))
    env = dict(os.environ, PMP_SHOOT_CORE_CACHE=str(work / "core"), PMP_SHOOT_CACHE=str(work / "cache"),
               PYTHONPATH=tree or str(Path.cwd()))
    p = subprocess.run([sys.executable, "-c", _PROFILE, str(path)], env=env, capture_output=True, text=True,
                       cwd=tree or None, check=True)
    return json.loads(p.stdout.strip().splitlines()[-1])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--old", help="another checkout to measure in the same run (PYTHONPATH=OLD)")
    ap.add_argument("--skip-vehicle", action="store_true")
    ap.add_argument("--profile", action="store_true", help="first, the split of one cold solve per tree")
    args = ap.parse_args()
    print(f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cores, python "
          f"{platform.python_version()}, {time.strftime('%Y-%m-%d %H:%M')}", flush=True)
    trees = [("new", None)] + ([("old", str(Path(args.old).resolve()))] if args.old else [])
    if args.profile:
        for label, tree in trees:
            with tempfile.TemporaryDirectory(prefix=f"bench_profile_{label}_") as d:
                prof = profile(tree, Path(d))
            compile_ = prof.pop("compile")
            print(label, "cold solve split (s):", json.dumps({k: round(v, 2) if isinstance(v, float) else v
                                                             for k, v in prof.items()}))
            top = {k: round(v, 2) for k, v in list(compile_.items())[:8]}
            print(f"  numba compile at top level: {sum(compile_.values()):.2f} s, largest {top}", flush=True)
    results = {}
    for label, tree in trees:
        with tempfile.TemporaryDirectory(prefix=f"bench_compile_{label}_") as d:
            results[label] = measure(tree, Path(d), not args.skip_vehicle)
        print(label, json.dumps({k: round(v, 2) for k, v in results[label].items()}), flush=True)
    keys = list(results["new"])
    print(f"\n{'wall time (s)':32s}" + "".join(f"{lab:>10s}" for lab, _ in trees))
    for k in keys:
        print(f"{k:32s}" + "".join(f"{results[lab][k]:10.2f}" for lab, _ in trees))
    r = results["new"]
    print(f"\nnew: new model cold / warm = {r['new_model_cold'] / r['new_model_warm']:.2f}, "
          f"edited value / warm = {r['edited_initial_value'] / r['new_model_warm']:.2f}")
    if "vehicle_solve_cold" in r:
        print(f"new: vehicle solve cold / warm = {r['vehicle_solve_cold'] / r['vehicle_solve_warm']:.2f}, "
              f"verify first - warm = {r['vehicle_verify_first'] - r['vehicle_verify_warm']:.1f} s, "
              f"singular first - warm = {r['vehicle_singular_first'] - r['vehicle_singular_warm']:.1f} s")


if __name__ == "__main__":
    main()
