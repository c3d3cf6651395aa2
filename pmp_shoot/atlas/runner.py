"""The atlas run: chains of cell tasks on an executor, one JSON line per finished cell, resumable.

A run directory holds

- ``run.json``: the fingerprint (the model spec and the problem's fingerprint, the grid, the
  fixed parameters, the start, the cell options) -- `pmp_shoot.io.RunDirectory`: a new run needs
  a new or empty directory (or ``overwrite``), ``resume`` needs the same fingerprint;
- ``cells.jsonl``: one line per finished cell (`pmp_shoot.atlas.records.CellRecord`), appended
  by this process only (the workers return records) through `pmp_shoot.io.JsonlStore`: a torn
  last line (a kill) is repaired, a corrupt line refuses the resume with its line number;
- ``atlas.json`` (the summary), ``boundaries.json`` and ``boundaries.txt``
  (`pmp_shoot.atlas.boundaries`), written atomically at the end.

Scheduling: every chain (`pmp_shoot.atlas.grid.Grid.chains`) is a sequence of tasks; a chain's
next cell is submitted when its previous cell's record is written, with the previous cell's
converged shooting branches as seeds (taken from the record as JSON stores it, so that a resumed
run computes exactly what the uninterrupted one would have); the chains run in parallel.  Tasks
are idempotent by cell key: a resumed run skips the cells already recorded and no cell is
written twice.  A task that raises gives a failed record with the reason; a task whose worker
died (a broken local pool, a Dask ``KilledWorker``) is resubmitted up to ``retries`` times, then
recorded as failed -- the atlas never stops for one cell.
"""

from __future__ import annotations

import json
import math
import time
import uuid
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ..errors import InputError
from ..io import JsonlStore, RunDirectory, fingerprint_digest, write_json, write_text
from ..models import load_problem
from ..problem.constraints import require_no_path_constraints
from ..results import Result
from .boundaries import SCHEMA as BOUNDARIES_SCHEMA
from .boundaries import boundaries, table
from .cell import CellOptions, needs_transcription, seeds_of
from .grid import Cell, Grid
from .records import CLASSES, CellRecord

CELLS_FILE = "cells.jsonl"
SUMMARY_FILE = "atlas.json"
BOUNDARIES_FILE = "boundaries.json"
BOUNDARIES_TEXT = "boundaries.txt"
FIGURE_FILE = "atlas.png"
RUN_FILES = (CELLS_FILE, SUMMARY_FILE, BOUNDARIES_FILE, BOUNDARIES_TEXT, FIGURE_FILE)


@dataclass(frozen=True)
class AtlasOptions:
    """How the atlas is computed: the cells' options, the exploration period, the retries."""

    cell: CellOptions = field(default_factory=CellOptions)
    explore: int = 0          # the transcription route also at every explore-th cell of a chain (0: never)
    retries: int = 2          # resubmissions of a task whose worker died

    def fingerprint(self) -> dict[str, Any]:
        return {**self.cell.to_dict(), "explore": int(self.explore)}


@dataclass(kw_only=True)
class AtlasResult(Result):
    """How an atlas run ended: its cells (done, failed, resumed), the boundaries, the time."""

    SCHEMA = "pmp_shoot.atlas/1"

    model: str
    problem: str
    grid: list
    fixed: dict
    cells: int
    done: int
    failed: int
    resumed: int
    retried: int
    lost: int
    classes: dict
    boundaries: list
    executor: str
    seconds: float
    cell_seconds: float
    directory: str
    records: dict = field(default_factory=dict, metadata={"json": False})


Progress = Callable[[Mapping[str, Any]], None]


class Atlas:
    """One atlas run (module docstring).

    Args:
        model: the problem's spec (what ``--model`` takes; the workers load it by this string).
        grid: the `Grid`.
        directory: the run directory.
        fixed: the other parameters' values (overrides of the problem's defaults).
        options: `AtlasOptions`.
        start: a guess record for the first cell of each chain (costate0, tf, ...), or None.
        start_source: how the start was found (part of the fingerprint).
        resume, overwrite: ``--resume`` / ``--overwrite``.
    """

    def __init__(self, model: str, grid: Grid, directory: str | Path, *, fixed: Mapping[str, float] | None = None,
                 options: AtlasOptions | None = None, start: Mapping[str, Any] | None = None,
                 start_source: str = "", resume: bool = False, overwrite: bool = False) -> None:
        self.model = str(model)
        self.problem = load_problem(self.model)
        require_no_path_constraints(self.problem, "the atlas")
        self.grid = Grid(tuple(type(a)(self.problem.canonical(a.name), a.values) for a in grid.axes), grid.split)
        self.fixed = {self.problem.canonical(k): float(v) for k, v in (fixed or {}).items()}
        clash = set(self.fixed) & set(self.grid.names)
        if clash:
            raise InputError(f"{', '.join(sorted(clash))} is a --grid parameter: do not also fix it")
        self.problem.parameter_values(self.fixed)
        self.options = options or AtlasOptions()
        self.start = dict(start) if start else None
        self.start_source = start_source
        self.directory = Path(directory)
        self.run_dir = RunDirectory(directory, self.fingerprint(), files=RUN_FILES, resume=resume, overwrite=overwrite)
        self.store = JsonlStore(self.run_dir.path(CELLS_FILE))
        self.resume = resume

    def fingerprint(self) -> dict[str, Any]:
        fp = {"command": "atlas", "model": self.model, "problem": self.problem.fingerprint(),
              "grid": self.grid.to_dict(), "fixed": self.fixed, "start": self.start_source,
              "options": self.options.fingerprint()}
        if self.grid.split > 1:
            fp["split"] = self.grid.split
        return fp

    def path(self, name: str) -> Path:
        return self.run_dir.path(name)

    # -- records --------------------------------------------------------------------------------
    def prepare(self) -> dict[str, dict[str, Any]]:
        """Check the directory and the fingerprint, then the records already written (resume)."""
        self.run_dir.prepare()
        records: dict[str, dict[str, Any]] = {}
        if self.resume:
            for rec in self.store.read(repair=True):
                records.setdefault(str(rec.get("key")), rec)
        return records

    def task(self, cell: Cell, chain: Sequence[Cell], records: Mapping[str, Mapping[str, Any]], run: str,
             executor: str, attempt: int = 1) -> dict[str, Any]:
        """The JSON-able task of ``cell`` (`pmp_shoot.atlas.cell.compute_cell`)."""
        pos = next(k for k, c in enumerate(chain) if c.key == cell.key)
        prev_cell = chain[pos - 1] if pos > 0 else None
        prev = records.get(prev_cell.key) if prev_cell is not None else None
        prev = json.loads(json.dumps(prev)) if prev is not None else None     # as JSON stores it
        seeds = seeds_of(prev, self.options.cell.branches) if prev is not None else []
        values = {**self.fixed, **cell.parameters}
        return {"model": self.model, "run": run, "key": cell.key, "index": list(cell.index),
                "parameters": dict(cell.parameters), "values": values,
                "chain": {"parameter": self.grid.chain_parameter,
                          "previous": ({"key": prev_cell.key, "value": prev_cell.parameters[self.grid.chain_parameter]}
                                       if prev_cell is not None else None)},
                "seeds": seeds, "start": self.start if pos == 0 else None,
                "transcribe": needs_transcription(pos, prev, self.options.explore),
                "options": self.options.cell.to_dict(), "executor": executor, "attempt": attempt}

    def failed_record(self, cell: Cell, reason: str, attempt: int) -> dict[str, Any]:
        rec = CellRecord(converged=False, reason=reason, key=cell.key, index=list(cell.index),
                         parameters=dict(cell.parameters), values={**self.fixed, **cell.parameters}, attempt=attempt)
        return rec.to_dict()

    # -- the run --------------------------------------------------------------------------------
    def run(self, executor: Any, progress: Progress | None = None, poll: float = 0.5,
            records: Mapping[str, Mapping[str, Any]] | None = None) -> AtlasResult:
        """Compute every cell not recorded yet on ``executor`` (`pmp_shoot.atlas.executors`);
        ``records``: what `prepare` returned, when the caller prepared the directory already."""
        t_start = time.monotonic()
        records = dict(self.prepare() if records is None else records)
        resumed = len(records)
        run_id = f"{fingerprint_digest(self.fingerprint())[:8]}-{uuid.uuid4().hex[:8]}"
        chains = self.grid.chains()
        state = [next((k for k, c in enumerate(chain) if c.key not in records), len(chain)) for chain in chains]
        inflight: dict[Any, tuple[int, Cell, int, int]] = {}
        counts = {"done": 0, "failed": 0, "retried": 0, "lost": 0}
        total = self.grid.size

        def submit(c: int, attempt: int = 1) -> None:
            chain = chains[c]
            while state[c] < len(chain) and chain[state[c]].key in records and attempt == 1:
                state[c] += 1                    # recorded already (a resumed run): never computed twice
            if state[c] >= len(chain):
                return
            cell = chain[state[c]]
            task = self.task(cell, chain, records, run_id, executor.kind, attempt)
            inflight[executor.submit(task)] = (c, cell, attempt, executor.restarts)

        def report(last: Mapping[str, Any] | None = None) -> None:
            if progress is None:
                return
            finished = counts["done"] + counts["failed"]
            elapsed = time.monotonic() - t_start
            rate = finished / elapsed if elapsed > 0 else 0.0
            left = total - resumed - finished
            progress({"converged": sum(1 for r in records.values() if r.get("converged")),
                      "failed": sum(1 for r in records.values() if not r.get("converged")),
                      "finished": len(records), "total": total, "resumed": resumed,
                      "running": min(len(inflight), executor.workers), "queued": len(inflight),
                      "rate": rate, "eta": left / rate if rate > 0 else math.inf, "elapsed": elapsed,
                      "last": last})

        for c in range(len(chains)):
            submit(c)
        report()
        try:
            while inflight:
                done, _ = executor.wait(list(inflight), poll)
                if not done:
                    report()
                    continue
                for handle in done:
                    c, cell, attempt, generation = inflight.pop(handle)
                    rec, exc, lost = executor.outcome(handle)
                    if lost:
                        counts["lost"] += 1
                        if generation == executor.restarts and executor.kind == "local":
                            executor.restart()
                        if attempt <= self.options.retries:
                            counts["retried"] += 1
                            submit(c, attempt + 1)
                            continue
                        rec = self.failed_record(cell, f"the worker computing the cell died {attempt} times "
                                                       f"({type(exc).__name__}: {exc})", attempt)
                    elif exc is not None:
                        rec = self.failed_record(cell, f"the task raised {type(exc).__name__}: {exc}", attempt)
                    if rec.get("key") != cell.key:
                        rec = self.failed_record(cell, f"the task returned the record of {rec.get('key')!r}", attempt)
                    if cell.key not in records:          # idempotent by key: never twice in the file
                        self.store.append(rec)
                        records[cell.key] = json.loads(json.dumps(rec))
                        counts["done" if rec.get("converged") else "failed"] += 1
                    state[c] += 1
                    submit(c)
                    report(records[cell.key])
        finally:
            if inflight:
                executor.close(wait=False)
        return self.finish(records, resumed, counts, executor, time.monotonic() - t_start)

    def finish(self, records: Mapping[str, Mapping[str, Any]], resumed: int, counts: Mapping[str, int],
               executor: Any, seconds: float) -> AtlasResult:
        """The summary and the boundaries, written atomically."""
        found = boundaries(self.grid, records)
        write_json(self.path(BOUNDARIES_FILE), {"schema": BOUNDARIES_SCHEMA, "grid": self.grid.to_dict(),
                                                "boundaries": found})
        write_text(self.path(BOUNDARIES_TEXT), table(found))
        failed = sum(1 for r in records.values() if not r.get("converged"))
        classes = {k: sum(1 for r in records.values() if r.get("structure_class") == k) for k in CLASSES}
        complete = len(records) == self.grid.size
        reason = f"{len(records)} of {self.grid.size} cells" + (
            f", {failed} without a converged extremal (each with its reason)" if failed else ", all converged")
        res = AtlasResult(converged=complete and failed == 0, reason=reason, model=self.model,
                          problem=self.problem.name, grid=self.grid.to_dict(), fixed=self.fixed, cells=self.grid.size,
                          done=len(records), failed=failed, resumed=resumed, retried=int(counts.get("retried", 0)),
                          lost=int(counts.get("lost", 0)), classes={k: v for k, v in classes.items() if v},
                          boundaries=found, executor=executor.describe(), seconds=seconds,
                          cell_seconds=float(sum(float(r.get("seconds") or 0.0) for r in records.values())),
                          directory=str(self.directory), records=dict(records))
        write_json(self.path(SUMMARY_FILE), res.to_dict())
        return res


def read_cells(path: str | Path) -> list[dict[str, Any]]:
    """The records of an atlas (its directory or its cells.jsonl; a torn last line dropped, a
    corrupt one: ResumeError)."""
    path = Path(path)
    return JsonlStore(path / CELLS_FILE if path.is_dir() else path).read()


def progress_line(s: Mapping[str, Any]) -> str:
    """``cells 7/12 (5 converged, 2 failed, 2 running)  0.31 cells/s  ETA 16 s``."""
    eta = s.get("eta", math.inf)
    eta_text = "-" if not math.isfinite(eta) else (f"{eta:.0f} s" if eta < 120 else f"{eta / 60:.1f} min"
                                                   if eta < 7200 else f"{eta / 3600:.1f} h")
    text = (f"cells {s['finished']}/{s['total']} ({s['converged']} converged, {s['failed']} failed, "
            f"{s['running']} running)  {s['rate'] * 60:.2f} cells/min  ETA {eta_text}")
    last = s.get("last")
    if last:
        text += f"  last: {last.get('key')} {last.get('label', '')}"
    return text
