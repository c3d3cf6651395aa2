"""``pmp-shoot atlas``: the extremals of a problem over a grid of one or two parameters.

    pmp-shoot atlas --model M --grid NAME=FROM:TO:N [--grid NAME=FROM:TO:N] --out DIR
        [--workers N | --scheduler ADDRESS] [--resume | --overwrite] [--plot] [--param NAME=VALUE ...]
        [--guess FILE] [--explore K] [--branches N] [--cell-budget S] [--eps-min E] ...

Each cell is a task (`pmp_shoot.atlas.cell`): the extremal at that parameter point reached by
continuation from the previous cell of its chain (chains along the first --grid parameter, one
per value of the second, in parallel), by the globalized solve from the start at a chain's
first cell, and by the transcription warm start where a chain cannot go on (the regularized
limit where the transcription shows singular arcs); every extremal met is kept as a branch, the
best marked.  The cells run on a local process pool (``--workers``, default: all cores) or on a
running Dask scheduler (``--scheduler``; ``pip install "pmp_shoot[dask]"``).  DIR gets run.json,
cells.jsonl (one line per finished cell, appended as it finishes), atlas.json, boundaries.json
and boundaries.txt (the structure and branch changes, each bracketed by two cells), and with
--plot atlas.png.  ``--resume`` continues a killed run without recomputing a finished cell.
Exit 0 when every cell has a converged extremal, 1 when some have none (each with its reason),
2 on bad input.
"""

from __future__ import annotations

import argparse
import hashlib
import sys
import time
from collections.abc import Mapping
from pathlib import Path
from typing import Any, TextIO

from ..atlas import (
    BOUNDARIES_TEXT,
    FIGURE_FILE,
    Atlas,
    AtlasOptions,
    AtlasResult,
    CellOptions,
    DaskExecutor,
    Grid,
    LocalExecutor,
    compute_cell,
    progress_line,
    table,
)
from ..atlas.grid import MAX_CELLS
from ..errors import InputError, PmpError
from ..flow import HamiltonianFlow
from ..io import read_json_object, shipped, shipped_guess
from ..problem import Problem
from ..problem.constraints import require_no_path_constraints
from ..shooting.newton import RESIDUAL_TOL
from ..solution.guess import guess_from_dict
from . import COMMAND_HELP
from .exits import EXIT_NOT_CONVERGED, EXIT_OK
from .options import (
    MAX_SEGMENTS,
    CommandModel,
    add_problem_options,
    capped_int,
    check_outputs,
    finite_float,
    given_parameters,
    grid_size,
    positive_float,
    positive_int,
    problem_values,
    segments,
    step_count,
    tolerance,
)

#: local worker processes an atlas may ask for
MAX_WORKERS = 256


def worker_count(text: str) -> int:
    """argparse type: a number of local worker processes in [1, MAX_WORKERS]."""
    return capped_int(text, MAX_WORKERS, "local worker processes")


def check_grid_sizes(texts: list[str]) -> None:
    """InputError for a ``--grid NAME=FROM:TO:N`` whose N exceeds the atlas's cell limit, before its
    values are built (a malformed spec is left to `Grid.parse`, which says why)."""
    for text in texts:
        parts = text.partition("=")[2].split(":")
        if len(parts) != 3:
            continue
        try:
            n = int(parts[2])
        except ValueError:
            continue
        if n > MAX_CELLS:
            raise InputError(f"--grid {text}: {n} values; an atlas has at most {MAX_CELLS} cells")


def default_marks(problem: Problem) -> tuple[list[tuple[str, float, str]], list[tuple[dict, str]]]:
    """The lines and points an atlas figure marks by default: those the problem's model declares
    (``ModelData.marks``, ``ModelData.points``), parameter names made canonical."""
    marks = [(problem.canonical(name), value, label) for name, value, label in problem.data.marks]
    points = [({problem.canonical(k): v for k, v in values.items()}, label) for values, label in problem.data.points]
    return marks, points


def add_parser(sub, model: CommandModel | None = None) -> None:
    p = sub.add_parser("atlas", help=COMMAND_HELP["atlas"],
                       description="The extremals of a problem over a grid of one or two parameters: each cell "
                                   "reached by continuation from its neighbour along the first parameter (the "
                                   "transcription warm start where a chain cannot go on), every extremal met "
                                   "kept, the best marked; one JSON line per finished cell in DIR/cells.jsonl.")
    add_problem_options(p, model)
    p.add_argument("--grid", action="append", required=True, metavar="NAME=FROM:TO:N",
                   help="a grid parameter: N values from FROM to TO (or NAME=V1,V2,...); once or twice, the "
                        "first is the chain parameter")
    p.add_argument("--out", required=True, metavar="DIR", help="output directory")
    w = p.add_mutually_exclusive_group()
    w.add_argument("--workers", type=worker_count, default=None, metavar="N",
                   help=f"local worker processes (default: all cores; at most {MAX_WORKERS})")
    w.add_argument("--scheduler", metavar="ADDRESS",
                   help="a running Dask distributed scheduler, e.g. tcp://host:8786 (needs dask, distributed)")
    g = p.add_mutually_exclusive_group()
    g.add_argument("--resume", action="store_true", help="continue the run in DIR (finished cells are kept)")
    g.add_argument("--overwrite", action="store_true", help="replace the run in DIR (its files only)")
    p.add_argument("--plot", action="store_true", help="write DIR/atlas.png")
    p.add_argument("--guess", metavar="FILE",
                   help="the start of each chain's first cell, any Extremal JSON (default: the shipped start, "
                        "else the transcription warm start)")
    p.add_argument("--quiet", action="store_true", help="no progress")
    c = p.add_argument_group("cells")
    c.add_argument("--nodes", type=segments, default=5, metavar="N",
                   help=f"multiple-shooting segments of the continuation (default 5, at most {MAX_SEGMENTS})")
    c.add_argument("--tol", type=tolerance, default=RESIDUAL_TOL, help=f"residual tolerance (default {RESIDUAL_TOL:g})")
    c.add_argument("--steps", type=step_count, default=10, metavar="N",
                   help="continuation steps per grid step at most (default 10)")
    c.add_argument("--branches", type=positive_int, default=2, metavar="N",
                   help="branches continued from cell to cell (default 2)")
    c.add_argument("--split", type=positive_int, default=1, metavar="K",
                   help="cut every chain into K chains started on their own (more tasks in parallel; "
                        "default 1)")
    c.add_argument("--explore", type=int, default=0, metavar="K",
                   help="also run the transcription route at every K-th cell of a chain (default 0: only at "
                        "its first cell and where the chain cannot go on)")
    c.add_argument("--transcription-grid", type=grid_size, default=1000, metavar="N",
                   help="cells of the transcription (10 to 1000000; default 1000)")
    c.add_argument("--transcription-starts", type=positive_int, default=4, metavar="N",
                   help="generic starts of the transcription's coarse grid (default 4)")
    c.add_argument("--eps-min", type=positive_float, default=1e-5, metavar="EPS",
                   help="smallest eps of the regularized homotopy at cells with singular arcs (default 1e-5)")
    c.add_argument("--no-singular", action="store_true", help="no regularized homotopy at cells with singular arcs")
    c.add_argument("--singular-control", metavar="NAME",
                   help="the control to regularize (default: the one with the longest verified singular arcs)")
    c.add_argument("--cell-budget", type=positive_float, default=None, metavar="S",
                   help="seconds per cell, checked between routes (default: none)")
    c.add_argument("--retries", type=int, default=2, metavar="N",
                   help="resubmissions of a cell whose worker died (default 2)")
    f = p.add_argument_group("figure")
    f.add_argument("--mark", action="append", default=[], metavar="NAME=VALUE[:LABEL]",
                   help="a line to mark on the figure (repeatable; default: the lines the model declares)")
    p.set_defaults(run=run)


class Progress:
    """The progress on stderr: a bar updated in place on a terminal, else one line per cell."""

    def __init__(self, enabled: bool) -> None:
        self.enabled = enabled
        self.tty = enabled and sys.stderr.isatty()
        self.last = 0.0

    def __call__(self, state: Mapping[str, Any]) -> None:
        if not self.enabled:
            return
        now = time.monotonic()
        if self.tty:
            if now - self.last < 0.2 and not state.get("last"):
                return
            frac = state["finished"] / max(1, state["total"])
            bar = "#" * int(24 * frac) + "-" * (24 - int(24 * frac))
            sys.stderr.write(f"\r[{bar}] {progress_line({**state, 'last': None})}\033[K")
        elif state.get("last"):
            sys.stderr.write(progress_line(state) + "\n")
        else:
            return
        self.last = now
        sys.stderr.flush()

    def close(self) -> None:
        if self.enabled and self.tty:
            sys.stderr.write("\n")


def _marks(args: argparse.Namespace, problem: Problem) -> tuple[list[tuple[str, float, str]], list]:
    """The lines (and points) the figure marks: --mark, else those the model declares."""
    if not args.mark:
        return default_marks(problem)
    out = []
    for item in args.mark:
        if "=" not in item:
            raise InputError(f"--mark expects NAME=VALUE[:LABEL], got '{item}'")
        name, _, rest = item.partition("=")
        value, _, label = rest.partition(":")
        try:
            v = finite_float(value.strip())
        except argparse.ArgumentTypeError as exc:
            raise InputError(f"--mark {item}: {exc}") from None
        out.append((problem.canonical(name.strip()), v, label.strip()))
    return out, []


def _start(args: argparse.Namespace, problem: Problem) -> tuple[dict | None, str]:
    """The start guess of the chains' first cells: --guess, else the shipped start, else none."""
    name = shipped_guess(problem)
    path = args.guess or (shipped(name) if name else None)
    if path is None:
        return None, "transcription"
    d = read_json_object(path, "guess file")
    g = guess_from_dict(d, problem, f"guess file {path}")
    if g.model and g.model != problem.name:
        raise InputError(f"guess is for model '{g.model}', not '{problem.name}'")
    start = {"costate0": g.costate0, "tf": g.tf, "state0": g.state0, "multipliers": g.multipliers,
             "parameters": g.parameters, "arcs": g.arcs, "source": str(path)}
    if args.guess:      # the file's content is part of the run's fingerprint (a shipped start is versioned)
        return start, f"--guess {args.guess} ({hashlib.sha256(Path(path).read_bytes()).hexdigest()[:16]})"
    return start, f"shipped {name}"


def _atlas(args: argparse.Namespace) -> tuple[Problem, Atlas]:
    """The problem and the atlas the options describe (every input checked, nothing computed)."""
    check_outputs(out_dir=args.out)
    check_grid_sizes(args.grid)
    problem, values = problem_values(args)
    require_no_path_constraints(problem, "pmp-shoot atlas")
    grid = Grid.parse(args.grid, args.split)
    names = [problem.canonical(a.name) for a in grid.axes]
    fixed = {}
    given = given_parameters(args, problem)
    clash = given & set(names)
    if clash:
        raise InputError(f"{', '.join(sorted(clash))} is a --grid parameter: do not also fix it")
    fixed = {k: v for k, v in values.items() if k in given}
    outside = []                         # cells outside the problem's conditions fail as cells of the map,
    for c in grid.cells():               # but a grid with no admissible cell is refused before any work
        try:
            problem.check_values({**values, **{problem.canonical(k): v for k, v in c.parameters.items()}})
        except PmpError as exc:
            outside.append(str(exc))
    if outside and len(outside) == grid.size:
        raise InputError(f"--grid: no cell is inside the problem (e.g. {outside[0]})")
    if args.explore < 0:
        raise InputError(f"--explore must be >= 0, got {args.explore}")
    if args.retries < 0:
        raise InputError(f"--retries must be >= 0, got {args.retries}")
    if args.singular_control is not None and args.singular_control not in problem.control_names:
        raise InputError(f"--singular-control {args.singular_control}: not a control of {problem.name} "
                         f"(controls: {', '.join(problem.control_names)})")
    cell = CellOptions(nodes=args.nodes, tol=args.tol, steps=args.steps, branches=args.branches,
                       transcription_grid=args.transcription_grid, transcription_starts=args.transcription_starts,
                       eps_min=args.eps_min, singular=not args.no_singular, singular_control=args.singular_control,
                       budget=args.cell_budget)
    start, source = _start(args, problem)
    atlas = Atlas(args.model, grid, args.out, fixed=fixed, options=AtlasOptions(cell=cell, explore=args.explore,
                                                                                retries=args.retries),
                  start=start, start_source=source, resume=args.resume, overwrite=args.overwrite)
    return problem, atlas


def _executor(args: argparse.Namespace) -> LocalExecutor | DaskExecutor:
    """--scheduler: a Dask executor; else the local pool of --workers processes."""
    if args.scheduler:
        try:
            return DaskExecutor(compute_cell, args.scheduler)
        except InputError:
            raise
        except PmpError as exc:
            raise PmpError(f"{exc} (the run directory is ready: run again with --resume)") from None
    return LocalExecutor(compute_cell, args.workers)


def report(res: AtlasResult, atlas: Atlas, out: TextIO | None = None) -> None:
    """The classes, the boundary table, the files, the time."""
    out = out or sys.stdout
    print(f"{res.model}: {res.reason} ({res.executor}; {res.seconds:.1f} s wall, {res.cell_seconds:.1f} s in cells"
          + (f", {res.resumed} resumed" if res.resumed else "") + (f", {res.retried} retried" if res.retried else "")
          + ")", file=out)
    for k, v in res.classes.items():
        print(f"  {k}: {v} cell{'s' if v != 1 else ''}", file=out)
    failed = [r for r in res.records.values() if not r.get("converged")]
    for r in sorted(failed, key=lambda r: r["index"])[:20]:
        where = ", ".join(f"{k} = {v:.6g}" for k, v in r["parameters"].items())
        print(f"  no extremal at {r['key']} ({where}): {r['reason']}", file=out)
    if len(failed) > 20:
        print(f"  ... and {len(failed) - 20} more (cells.jsonl)", file=out)
    major = [e for e in res.boundaries if (e["kind"] == "structure" and e["class_change"])
            or (e["kind"] == "branch" and e["change"] == "exchange")]
    if len(res.boundaries) <= 12:
        print(atlas.path(BOUNDARIES_TEXT).read_text(), end="", file=out)
    else:
        print("changes of the structure class and exchanges of optimality:", file=out)
        print(table(major), end="", file=out)
        print(f"(and {len(res.boundaries) - len(major)} more structure changes within a class or branches not "
              f"continued: {atlas.path(BOUNDARIES_TEXT)})", file=out)
    print(f"wrote {atlas.directory}/cells.jsonl, atlas.json, boundaries.json, boundaries.txt", file=out)


def run(args: argparse.Namespace) -> int:
    """``pmp-shoot atlas`` (module docstring); the exit code."""
    problem, atlas = _atlas(args)
    marks, points = _marks(args, problem)
    records = atlas.prepare()              # the directory and the fingerprint, before any worker starts
    HamiltonianFlow(problem).warm_up()     # compiled here once: the workers load it from the cache
    executor = _executor(args)
    progress = Progress(not args.quiet)
    if not args.quiet:
        print(f"atlas of {problem.name}: {' x '.join(str(n) for n in atlas.grid.shape)} cells "
              f"({', '.join(a.name for a in atlas.grid.axes)}) on {executor.describe()}", file=sys.stderr)
    try:
        res = atlas.run(executor, progress=progress, records=records)
    except KeyboardInterrupt:              # Ctrl-C or SIGTERM: no worker is left running
        progress.close()
        executor.abort()
        raise
    progress.close()
    executor.close()
    report(res, atlas)
    if args.plot:
        from ..plots.atlas import plot_atlas  # matplotlib: imported only when a figure is asked for

        png = plot_atlas(list(res.records.values()), atlas.grid, atlas.path(FIGURE_FILE), boundaries=res.boundaries,
                         marks=marks, points=points, title=_title(problem, atlas),
                         tf_free=problem.tf_free)
        print(f"figure: {png}")
    return EXIT_OK if res.converged else EXIT_NOT_CONVERGED


def _title(problem: Problem, atlas: Atlas) -> str:
    fixed = ", ".join(f"{k} = {v:g}" for k, v in atlas.fixed.items())
    return f"{problem.name}: atlas in {' and '.join(atlas.grid.names)}" + (f" ({fixed})" if fixed else "")
