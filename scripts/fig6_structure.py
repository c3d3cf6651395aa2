"""The paper's Fig. 6 redrawn from our runs: t_f and the u3 structure against I, both branches.

    python scripts/fig6_structure.py [--homotopy results/homotopy_inertia]
        [--regularized results/regularized_inertia] [--out results/fig6_structure.png]

Reads, does not solve: the bang-bang continuation from I = 2 (`scripts/homotopy_inertia.py`:
path.jsonl with every point's switching times, summary.json with the structure changes) and the
regularized extremals continued in I (`scripts/regularized_sweep.py --param inertia`; at each I
the member of the smallest eps available is drawn).  Two layouts of the regularized folder are read:

- the current one (`scripts/regularized_sweep.py` on THE engine): ``<branch>_eps<eps>/path.jsonl``
  (branch ``singular`` or ``bangbang``; the accepted points are the lines of phase ``path``, the
  parameter in ``value``) and ``summary.json`` whose ``per_eps`` entries may lack ``branch`` (then
  the summary's own ``branch`` is theirs);
- the old one (the runs kept in results/regularized_inertia/): ``sweep_eps<eps>.jsonl`` (singular
  branch) and ``sweep_bb_eps<eps>.jsonl`` (bang-bang branch), ``per_eps`` entries with ``branch``.

Where both hold a run at the same eps, the current layout's is drawn.  The I* bracket is the
summary's finest singular entry; without one (a summary written by the bang-bang run only) it is
summarized from the singular runs' points.  The figure is `plot_fig6` (the vehicle's own figure: it
lives here, not in the package).
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from pmp_shoot.paths.store import points, read_path
from pmp_shoot.plots import paths as path_plots
from pmp_shoot.plots.figures import pyplot, save_figure
from pmp_shoot.singular.records import load_members, summarize_sweep

#: the parameter of Fig. 6 (the key of the old sweep rows, which carry neither ``value`` nor ``param``)
PARAMETER = "I"


def point_value(line: Mapping[str, Any]) -> float:
    """The I of a path line or an old sweep row (`pmp_shoot.plots.paths.point_value`)."""
    return path_plots.point_value(line, PARAMETER)

#: the branches of the regularized sweep: (directory prefix of the current layout, file prefix of the old one)
BRANCHES = {"singular": ("singular", "sweep"), "bangbang": ("bangbang", "sweep_bb")}


def _eps_of(name: str) -> float | None:
    """The eps in a run's name (``singular_eps1e-05``, ``sweep_bb_eps1e-05.jsonl``)."""
    try:
        return float(name.rsplit("_eps", 1)[1].removesuffix(".jsonl"))
    except (IndexError, ValueError):
        return None


def branch_runs(folder: Path, branch: str) -> list[tuple[float, int, list[dict]]]:
    """The runs of one branch in either layout: (eps, layout rank (0 current, 1 old), converged
    accepted points)."""
    new_prefix, old_prefix = BRANCHES[branch]
    sources = [(0, d / "path.jsonl") for d in sorted(folder.glob(f"{new_prefix}_eps*")) if d.is_dir()]
    sources += [(1, f) for f in sorted(folder.glob(f"{old_prefix}_eps*.jsonl"))]
    runs = []
    for rank, f in sources:
        if not f.is_file():
            continue
        lines = points(read_path(f)) if rank == 0 else load_members(f)
        rows = [r for r in lines if r.get("converged") and r.get("phase", "path") != "bisection"]
        if rows:
            eps = rows[0].get("eps", _eps_of(f.parent.name if rank == 0 else f.name))
            runs.append((float(eps), rank, rows))
    return runs


def finest_rows(folder: Path, branch: str) -> list[dict]:
    """The converged points of one branch (`branch_runs`, either layout), each I taken from the
    finest run (smallest eps, the current layout first) whose I-range covers it: a coarser run
    contributes only outside the finer runs' ranges."""
    out, covered = {}, []
    for _, _, rows in sorted(branch_runs(folder, branch), key=lambda q: (q[0], q[1])):
        x = [point_value(r) for r in rows]
        for r, v in zip(rows, x):
            if not any(a - 1e-12 <= v <= b + 1e-12 for a, b in covered):
                out[round(v, 9)] = r
        covered.append((min(x), max(x)))
    return [out[k] for k in sorted(out)]


def finest_singular_entry(folder: Path) -> dict | None:
    """The I* bracket of the finest eps of the singular branch: from ``summary.json`` (either
    layout), else summarized from the singular runs' points (`summarize_sweep`)."""
    f = folder / "summary.json"
    summ = json.loads(f.read_text()) if f.is_file() else {}
    entries = [{"branch": summ.get("branch", "singular"), **e} for e in summ.get("per_eps", [])]
    runs = [e for e in entries if e["branch"] == "singular" and (e.get("singular_pieces_bracket") or [None])[0]
            is not None]
    if not runs:
        for eps, _, rows in branch_runs(folder, "singular"):
            e = {"eps": eps, "branch": "singular", **summarize_sweep(rows, 1.0, PARAMETER)}
            if e["singular_pieces_bracket"][0] is not None:
                runs.append(e)
    return min(runs, key=lambda e: e["eps"]) if runs else None


def plot_fig6(path: Sequence[Mapping[str, Any]], changes: Sequence[Mapping[str, Any]],
              sing: Sequence[Mapping[str, Any]], bb16: Sequence[Mapping[str, Any]],
              finest: Mapping[str, Any] | None, out: str | Path) -> Path:
    """The paper's Fig. 6 from our runs (`scripts/fig6_structure.py`): left, t_f(I) of the
    bang-bang branch (``path``: points of the continuation from I = 2) and of the regularized
    branches (``sing``: from I = 0.12, ``bb16``: from the 16-arc extremal), and their differences;
    right, the structure of u3 -- switching times of the bang-bang branch, the singular pieces and
    interior intervals of the regularized branch, the structure changes (``changes``) and the I*
    bracket of the finest eps run (``finest``)."""
    plt = pyplot()
    path = [r for r in path if r.get("phase", "path") == "path"]
    value_of = point_value
    fig = plt.figure(figsize=(16, 6.2))
    gs = fig.add_gridspec(2, 2, width_ratios=[1, 1.45], height_ratios=[1, 1])
    ax_tf, ax_d, ax_s = fig.add_subplot(gs[0, 0]), fig.add_subplot(gs[1, 0]), fig.add_subplot(gs[:, 1])
    I_bb = np.array([point_value(r) for r in path])
    tf_bb = np.array([r["tf"] for r in path])
    x_s = np.array([value_of(r) for r in sing])
    tf_s = np.array([r["tf"] for r in sing])
    ax_tf.plot(I_bb, tf_bb, "-", color="C0", lw=2, label="bang-bang branch from Table 1 (continuation)")
    ax_tf.plot(x_s, tf_s, "--", color="C1", lw=1.5, label="regularized branch from $I$ = 0.12")

    def ref(v):
        return np.interp(v, x_s, tf_s)

    ax_d.plot(I_bb, tf_bb - ref(I_bb), "-", color="C0", lw=2)
    ax_d.axhline(0.0, color="C1", ls="--", lw=1.2)
    if bb16:
        x16 = np.array([value_of(r) for r in bb16])
        tf16 = np.array([r["tf"] for r in bb16])
        ax_tf.plot(x16, tf16, ":", color="C2", lw=1.5,
                   label="regularized branch from the 16-arc $I$ = 2 extremal")
        ax_d.plot(x16, tf16 - ref(x16), ":", color="C2", lw=1.5)
    ax_tf.set_ylabel("$t_f$")
    ax_tf.legend(fontsize=7, loc="lower right")
    ax_tf.set_title("minimum time against the inertia ($|u_i| \\leq 1$)", fontsize=10)
    ax_d.set_ylabel("$t_f - t_f$(branch from $I$ = 0.12)")
    ax_d.set_ylim(-1.2e-2, 2e-3)
    ax_d.set_xlabel("$I$")
    for axis in (ax_tf, ax_d):
        axis.grid(alpha=0.3)
        axis.set_xlim(0.1, 2.02)
    ax = [None, ax_s]

    # right: u3 structure
    for r in path:
        v = point_value(r)
        ts = r["switching_times"].get("u3", [])
        ax[1].plot([v] * len(ts), ts, ".", color="C0", ms=1.6)
    for r in sing:
        v = value_of(r)
        for t0, t1 in r.get("interior", []):
            ax[1].plot([v, v], [t0, t1], "-", color="0.6", lw=0.8)
        for t0, t1 in r.get("singular_pieces", []):
            ax[1].plot([v, v], [t0, t1], "-", color="C3", lw=2.2)
    ax[1].plot([], [], ".", color="C0", label="$u_3$ switching times, bang-bang branch")
    ax[1].plot([], [], "-", color="C3", lw=2.2,
               label="$u_3$ singular pieces ($u_3 = u_{3,\\mathrm{sing}}$), regularized")
    ax[1].plot([], [], "-", color="0.6", lw=0.8, label="$u_3$ interior, fast switching only, regularized")
    for c in changes:
        if c.get("transient"):
            continue
        ax[1].axvline(c["value"], color="C0", ls=":", lw=0.8)
        ax[1].text(c["value"], 0.99, f" {c['kind']} {c['value']:.4f}", rotation=90, fontsize=7,
                   va="top", ha="right", color="C0", transform=ax[1].get_xaxis_transform())
    if finest:
        lo = finest["singular_pieces_bracket"][0]
        hi = finest.get("singular_pieces_length_zero_linear") or lo
        ax[1].axvspan(min(lo, hi), max(lo, hi), color="C3", alpha=0.12,
                      label=f"$I^*$: last singular pieces {lo:.4f}, length $\\to$ 0 at {hi:.4f} "
                            f"($\\varepsilon$ = {finest['eps']:.1e})")
    ax[1].set_xlabel("$I$")
    ax[1].set_ylabel("$t$")
    ax[1].set_xlim(0.1, 2.02)
    ax[1].grid(alpha=0.3)
    ax[1].legend(fontsize=7, loc="lower right")
    ax[1].set_title("structure of $u_3$ against $I$", fontsize=10)
    fig.suptitle("The paper's Fig. 6 from our runs: the homotopy in $I$, bang-bang and bang-singular")
    Path(out).parent.mkdir(parents=True, exist_ok=True)
    return save_figure(fig, out, dpi=110)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--homotopy", default="results/homotopy_inertia")
    ap.add_argument("--regularized", default="results/regularized_inertia")
    ap.add_argument("--out", default="results/fig6_structure.png")
    a = ap.parse_args(argv)
    hom, reg = Path(a.homotopy), Path(a.regularized)
    if not (hom / "path.jsonl").is_file() or not reg.is_dir():
        print(f"error: needs {hom}/path.jsonl (scripts/homotopy_inertia.py) and {reg} "
              "(scripts/regularized_sweep.py --param inertia)", file=sys.stderr)
        return 2
    summary = json.loads((hom / "summary.json").read_text()) if (hom / "summary.json").is_file() else {}
    changes = [e for e in summary.get("events", summary.get("changes", [])) if e.get("kind") != "fold"]
    sing = finest_rows(reg, "singular")
    if not sing:
        print(f"error: no converged regularized points in {reg} (neither singular_eps*/path.jsonl nor "
              "sweep_eps*.jsonl)", file=sys.stderr)
        return 2
    png = plot_fig6(read_path(hom / "path.jsonl"), changes, sing, finest_rows(reg, "bangbang"),
                    finest_singular_entry(reg), a.out)
    print(f"figure: {png}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
