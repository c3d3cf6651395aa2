"""Regularized extremals continued in I or in the u3 bound: where u3-singular arcs appear.

    python scripts/regularized_sweep.py [--param inertia|u3_bound] [--eps 1e-5 1e-4]
        [--branch singular|bangbang] [--to VALUE] [--step 0.02] [--out DIR] [--resume]
        [--report-only]

The indirect estimate of the paper's transitions between totally bang-bang and bang-singular
extremals: I* (Fig. 6, |u| <= 1) with --param inertia, and the u3 bound b3* at I = 0.12 (Remark 4.2:
0.107) with --param u3_bound.  For each eps, at that fixed eps, a regularized extremal
(`pmp_shoot.regularization`) is continued in the parameter by multiple shooting (natural-parameter
continuation, secant predictor when the node fractions did not change, node fractions re-adapted to
the interior arcs every --adapt-every steps and before halving a failed step; step halving down to
--min-step):
  --branch singular (default): from the bang-singular end -- I = 0.12, b3 = 1 -- starting from the
    shipped eps = 1e-2 member (data/underwater_I012_regularized.json) continued down to eps
    (`regularization.reach_eps`), toward I = 2 (inertia) or toward b3 = 0.08 (u3_bound);
  --branch bangbang: from the bang-bang end, next to a shipped bang-bang extremal (its nodes as the
    guess): I = 2 (data/underwater_I2_best.json) downward, or b3 = 0.08 at I = 0.12
    (data/underwater_I012_b008_best.json) upward.
At each value the member is sampled (--npoints times): "interior" intervals, |u3| < --depth * b3 for
longer than --min-length, and among them "singular" ones, where u3 follows the singular feedback
u3_sing(w, lambda) (rms |u3 - u3_sing| < --agree * b3 on the central half; a slow switch of a
bang-bang u3 fails this).  Where the presence of interior (or of singular) intervals changes between
two accepted steps the step is bisected (--bisect times).  summary.json["analysis"]: per run the
brackets where singular and interior intervals appear / vanish, per eps the value where the two
branches' t_f cross, and a table on a common grid (linear interpolation).

Writes OUT/sweep_eps<eps>.jsonl (sweep_bb_... for --branch bangbang; one line per accepted value;
keys: schema, param (the model parameter: "I" or "b3"), value, and the same value under the
parameter's own name ("I" / "b3"), eps, converged, reason, tf, costate0, residual_norm,
hamiltonian_drift, nodes, interior (list of [t0, t1] of the |u3| < depth b3 runs longer than
min-length), interior_count, interior_length, longest_interior, interior_05_count /
interior_05_length (the same with |u3| < 0.5 b3), min_abs_u3_interior (relative to b3),
u3_minus_using_rms (per interval, on its central half, relative to b3), max_abs_using_core (per
interval: the largest |u3_sing| on its central half, absolute), singular / singular_count /
singular_length (the intervals with u3_minus_using_rms < --agree: the regularized singular arcs; the
others are slow switches of a bang-bang u3 or regularized chattering), singular_pieces /
singular_pieces_count / singular_pieces_length / longest_singular_piece (pointwise: the runs longer
than min-length where |u3| < depth b3 and |u3 - u3_sing| < agree b3), phase ("sweep" / "bisection"), seconds),
OUT/state_eps<eps>.json (the last accepted shooting unknowns, for --resume), OUT/start_eps<eps>.json
(the starting member at eps), OUT/summary.json (per run: bracket of the last interior interval, and
the analysis above) and OUT/regularized_<param>.png.  (In results/regularized_inertia/ the
eps = 1e-4 files and the bang-bang eps = 1e-5 file were written before the u3_sing test existed:
no singular_* keys; lines written before --param existed have no param / value keys and are read
by their "I".)
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

from pmp_shoot.guess import shipped
from pmp_shoot.models import get_model
from pmp_shoot.plotting import pyplot, save_figure
from pmp_shoot.regularization import (
    RegularizedShooting,
    adapted_fractions,
    default_nodes,
    reach_eps,
    sparse_newton,
    start_from,
)
from pmp_shoot.regularized_homotopy import (
    SCHEMA,
    HomotopyOptions,
    RegularizedPath,
    follow,
    member_json,
    read_rows,
    summarize,
    value_of,
)

# The two homotopies of the paper: the model parameter, its bang-singular and bang-bang ends (the
# singular member at I = 0.12, b3 = 1 is the start of both singular branches), the shipped
# bang-bang extremal at the bang-bang end, the default output directory and the analysis grid.
PATHS = {
    "inertia": {"symbol": "I", "singular_end": 0.12, "bangbang_end": 2.0,
                "bangbang_file": "underwater_I2_best.json", "out": "results/regularized_inertia",
                "grid_step": 0.02, "label": "I (|u_i| <= 1)", "marks": (), "zoom": None},
    "u3_bound": {"symbol": "b3", "singular_end": 1.0, "bangbang_end": 0.08,
                 "bangbang_file": "underwater_I012_b008_best.json",
                 "out": "results/regularized_u3_bound", "grid_step": 0.005,
                 "label": "u3 bound b3 (I = 0.12)", "zoom": (0.08, 0.4),
                 # the paper's value, and the bang-bang structure change found by shooting and
                 # continuation (scripts/transition_u3_bound.py, README)
                 "marks": ((0.107, "paper's transition 0.107", "r"),
                           (0.1049, "shooting: u3's switch at t_f/2 splits in three (0.1049)", "k"))},
}
BASE = {"I": 0.12, "b3": 1.0}        # the bang-singular member's parameters


class Path1D(RegularizedPath):
    """One of the paper's homotopies (`PATHS`) at ``eps``, from the bang-singular parameters."""

    def __init__(self, model, param: str, eps: float) -> None:
        self.spec = PATHS[param]
        self.symbol = self.spec["symbol"]
        super().__init__(RegularizedPath.build(model, "u3", self.symbol, {**BASE, "eps": eps}).flow,
                         self.symbol)


def options(args) -> HomotopyOptions:
    return HomotopyOptions(step=args.step, min_step=args.min_step, tol=args.tol, depth=args.depth,
                           min_length=args.min_length, agree=args.agree, npoints=args.npoints,
                           adapt_every=args.adapt_every, bisect=args.bisect,
                           profiles=tuple(args.profiles))


def start_member(path: Path1D, out: Path, say) -> tuple[RegularizedShooting, np.ndarray]:
    """The member at I = 0.12, b3 = 1 and ``eps`` (continued down from the shipped eps = 1e-2
    member)."""
    eps, flow = path.eps, path.flow
    f = out / f"start_eps{eps:.0e}.json"
    if f.is_file():
        return start_from(flow, json.loads(f.read_text()))
    ship = json.loads(shipped("underwater_I012_regularized.json").read_text())
    sh, z = reach_eps(*start_from(flow, ship), eps, log=say)      # RuntimeError: reported
    f.write_text(member_json(sh, z, eps, dict(BASE)))
    return sh, z


def start_bangbang(path: Path1D, out: Path, say) -> tuple[RegularizedShooting, np.ndarray]:
    """The regularized member at the bang-bang end next to the shipped bang-bang extremal (its
    multiple-shooting nodes as the guess, then nodes refined)."""
    eps, spec = path.eps, path.spec
    f = out / f"start_bb_eps{eps:.0e}.json"
    fl = path.at(spec["bangbang_end"])
    if f.is_file():
        return start_from(fl, json.loads(f.read_text()))
    best = json.loads(shipped(spec["bangbang_file"]).read_text())
    sh = RegularizedShooting(fl, np.asarray(best["extra"]["node_fractions"], float))
    z = sh.vector(best["costate0"], best["tf"], [np.asarray(v, float) for v in best["extra"]["node_values"]])
    sh, z = sh.refined(z, adapted_fractions(sh, z, default_nodes(eps), eps=eps))
    rep = sparse_newton(sh, z, tol=2e-9)
    say(f"bang-bang start at {path.symbol} = {spec['bangbang_end']:g}: {rep.reason}, "
        f"t_f = {rep.z[fl.n]:.10f} (shooting extremal {best['tf']:.10f}), nodes = {sh.nodes}")
    if not rep.converged:
        raise RuntimeError(f"the regularized member next to the bang-bang extremal of "
                           f"{spec['bangbang_file']} did not converge")
    f.write_text(member_json(sh, rep.z, eps, {**BASE, path.symbol: spec["bangbang_end"]}))
    return sh, rep.z


def sweep(model, eps: float, args, out: Path) -> dict:
    t_start = time.perf_counter()

    def say(s: str) -> None:
        print(f"[eps {eps:.0e} {time.perf_counter() - t_start:7.1f} s] {s}", flush=True)

    path = Path1D(model, args.param, eps)
    spec = path.spec
    bb = args.branch == "bangbang"
    tag = "_bb" if bb else ""
    v_first = spec["bangbang_end"] if bb else spec["singular_end"]
    v_last = args.to if args.to is not None else (spec["singular_end"] if bb else spec["bangbang_end"])
    jsonl = out / f"sweep{tag}_eps{eps:.0e}.jsonl"
    state = out / f"state{tag}_eps{eps:.0e}.json"
    resume = bool(args.resume and state.is_file() and jsonl.is_file())
    start = None if resume else (start_bangbang if bb else start_member)(path, out, say)
    rows = follow(path, start, v_first, v_last, jsonl, state, opts=options(args), resume=resume,
                  say=say, member_dir=out, member_tag=tag, fixed=BASE)
    return summarize_eps(eps, rows, args.branch)


def summarize_eps(eps: float, rows: list[dict], branch: str = "singular") -> dict:
    """Per run (`regularized_homotopy.summarize`, walking toward the bang-bang end)."""
    param = rows[0].get("param", "I") if rows else "I"
    spec = PATHS[_param_name(param)]
    toward = 1.0 if spec["bangbang_end"] > spec["singular_end"] else -1.0
    return {"eps": eps, "branch": branch, **summarize(rows, toward)}


def _param_name(symbol: str) -> str:
    return next(k for k, v in PATHS.items() if v["symbol"] == symbol)


def load_runs(out: Path) -> dict[tuple[str, float], list[dict]]:
    """All sweep files in ``out``: (branch, eps) -> converged rows sorted by the parameter (one
    per value)."""
    runs = {}
    for f in sorted(out.glob("sweep*_eps*.jsonl")):
        branch = "bangbang" if f.name.startswith("sweep_bb") else "singular"
        rows = {round(value_of(r), 9): r for r in read_rows(f) if r["converged"]}
        if rows:
            runs[(branch, float(next(iter(rows.values()))["eps"]))] = [rows[k] for k in sorted(rows)]
    return runs


def analysis(out: Path, grid: np.ndarray) -> dict:
    """On a common grid of the parameter (linear interpolation between accepted members of each
    run): t_f, the total interior length and the singular length per (branch, eps); per eps the
    value where the two branches' t_f cross (t_f(singular branch) - t_f(bang-bang branch) changes
    sign); per run the brackets where singular arcs (u3 ~ u3_sing) and where interior intervals
    appear or vanish (in increasing parameter)."""
    runs = load_runs(out)
    table, crossing, onsets, interior, piece_changes = [], {}, {}, {}, {}
    for (branch, eps), rows in sorted(runs.items()):
        x = np.array([value_of(r) for r in rows])
        key = f"{branch}_eps{eps:.0e}"
        g = grid[(grid >= x.min() - 1e-9) & (grid <= x.max() + 1e-9)]
        for col in ("tf", "interior_length", "singular_length", "singular_pieces_length"):
            y = np.array([r.get(col, np.nan) for r in rows], float)
            for v, val in zip(g, np.interp(g, x, y)):
                table.append({"run": key, rows[0].get("param", "I"): float(v), "quantity": col,
                              "value": float(val)})
        inn = [r["interior_count"] > 0 for r in rows]
        interior[key] = [[value_of(rows[k]), value_of(rows[k + 1]), "vanish" if inn[k] else "appear"]
                         for k in range(len(rows) - 1) if inn[k] != inn[k + 1]]
        has = [r.get("singular_count", 0) > 0 for r in rows]
        onsets[key] = [[value_of(rows[k]), value_of(rows[k + 1]), "vanish" if has[k] else "appear"]
                       for k in range(len(rows) - 1) if has[k] != has[k + 1]]
        if "singular_pieces_count" in rows[0]:
            pc = [r["singular_pieces_count"] > 0 for r in rows]
            piece_changes[key] = [[value_of(rows[k]), value_of(rows[k + 1]),
                                   "vanish" if pc[k] else "appear"]
                                  for k in range(len(rows) - 1) if pc[k] != pc[k + 1]]
    for eps in sorted({e for _, e in runs}):
        if ("singular", eps) in runs and ("bangbang", eps) in runs:
            a, b = runs[("singular", eps)], runs[("bangbang", eps)]
            xa, xb = np.array([value_of(r) for r in a]), np.array([value_of(r) for r in b])
            lo, hi = max(xa.min(), xb.min()), min(xa.max(), xb.max())
            if not lo < hi:
                continue
            xs = np.linspace(lo, hi, 4001)
            d = np.interp(xs, xa, [r["tf"] for r in a]) - np.interp(xs, xb, [r["tf"] for r in b])
            k = np.flatnonzero(np.sign(d[1:]) != np.sign(d[:-1]))
            crossing[f"eps{eps:.0e}"] = {
                "value": [float(xs[j] - d[j] * (xs[j + 1] - xs[j]) / (d[j + 1] - d[j])) for j in k],
                "tf_singular_minus_bangbang_at": {f"{v:g}": float(np.interp(v, xs, d))
                                                  for v in grid[::10] if lo <= v <= hi}}
    return {"grid_table": table, "branch_crossing": crossing, "singular_arc_changes": onsets,
            "interior_changes": interior, "singular_piece_changes": piece_changes}


def _same_run(a: dict, b: dict) -> bool:
    return abs(a["eps"] / b["eps"] - 1.0) <= 1e-9 and a.get("branch", "singular") == b["branch"]


def _old_entry(entries: list[dict], entry: dict) -> dict:
    return next((e for e in entries if _same_run(e, entry)), {})


def merge_summary(path: Path, entry: dict, old: list[dict] | None = None) -> list[dict]:
    """The per-eps summaries already in ``path`` (other runs; or ``old``), with this run
    replaced."""
    if old is None:
        old = json.loads(path.read_text()).get("per_eps", []) if path.is_file() else []
    keep = [e for e in old if not _same_run(e, entry)]
    return sorted(keep + [entry], key=lambda e: (e.get("branch", "singular"), -e["eps"]))


def figure(out: Path, param: str, runs) -> None:
    """t_f(singular branch) - t_f(bang-bang branch) against the parameter per eps, and the total
    interior length and the singular length (u3 ~ u3_sing) against it, one curve per (branch,
    eps)."""
    plt = pyplot()

    spec = PATHS[param]
    sym = spec["symbol"]
    sing_name = f"from {sym} = {spec['singular_end']:g} (singular)"
    bb_name = f"from {sym} = {spec['bangbang_end']:g} (bang-bang)"
    data = load_runs(out)
    epss = sorted({e for _, e in data}, reverse=True)
    color = {e: plt.cm.viridis(k / max(len(epss) - 1, 1)) for k, e in enumerate(epss)}
    fig, ax = plt.subplots(1, 3, figsize=(15, 4.2))
    for eps in epss:
        if ("singular", eps) in data and ("bangbang", eps) in data:
            a, b = data[("singular", eps)], data[("bangbang", eps)]
            xa, xb = np.array([value_of(r) for r in a]), np.array([value_of(r) for r in b])
            lo, hi = max(xa.min(), xb.min()), min(xa.max(), xb.max())
            if lo < hi:
                xs = np.linspace(lo, hi, 800)
                d = np.interp(xs, xa, [r["tf"] for r in a]) - np.interp(xs, xb, [r["tf"] for r in b])
                ax[0].plot(xs, d, color=color[eps], label=f"eps = {eps:.0e}")
        elif ("singular", eps) in data:
            a = data[("singular", eps)]
            ax[0].plot([value_of(r) for r in a], [r["tf"] for r in a], color=color[eps],
                       label=f"eps = {eps:.0e}")
    if ax[0].lines and any(("bangbang", e) in data for e in epss):
        ax[0].axhline(0.0, color="k", lw=0.6)
        ax[0].set_ylim(-1e-3, 3e-3)
        ax[0].set_ylabel(f"t_f({sing_name}) - t_f({bb_name})", fontsize=8)
    else:
        ax[0].set_ylabel("t_f")
    ax[0].legend(fontsize=8)
    for branch, eps in runs:
        rows = data.get((branch, eps))
        if not rows:
            continue
        x = np.array([value_of(r) for r in rows])
        lab = f"{bb_name if branch == 'bangbang' else sing_name}, eps = {eps:.0e}"
        ls = "--" if branch == "bangbang" else "-"
        ax[1].plot(x, [r["interior_length"] for r in rows], ls, color=color[eps], lw=1, label=lab)
        if "singular_pieces_length" in rows[0]:
            ax[2].plot(x, [r["singular_pieces_length"] for r in rows], ls, color=color[eps], lw=1,
                       label=lab)
        elif "singular_length" in rows[0]:
            ax[2].plot(x, [r["singular_length"] for r in rows], ls, color=color[eps], lw=0.6,
                       alpha=0.6, label=lab + " (rms test)")
    ax[1].set_ylabel("total length of |u3| < 0.9 b3 intervals")
    ax[1].set_title(f"solid: branch {sing_name}, dashed: {bb_name}", fontsize=9)
    ax[2].set_ylabel("length of singular pieces: |u3 - u3_sing| < 0.05 b3")
    for a in ax:
        a.set_xlabel(spec["label"])
        a.grid(alpha=0.3)
    for a in ax[1:]:
        if spec["zoom"]:
            a.set_xlim(*spec["zoom"])
            top = [np.max(y[(x >= spec["zoom"][0]) & (x <= spec["zoom"][1])], initial=0.0)
                   for x, y in (map(np.asarray, ln.get_data()) for ln in a.lines)]
            a.set_ylim(-0.02, 1.08 * max(top, default=1.0) + 0.02)
        for v, text, c in spec["marks"]:
            a.axvline(v, color=c, ls=":", lw=1, label=text)
    ax[1].legend(fontsize=7)
    ax[2].legend(fontsize=7)
    fig.suptitle(f"Regularized extremals continued in {spec['label']}: the branches and their "
                 "u3 interior arcs")
    save_figure(fig, out / f"regularized_{param}.png", dpi=100)


def profiles_figure(out: Path, param: str, model) -> Path | None:
    """u3 / b3 and u3_sing / b3 against t on the kept members (member*_eps*_<symbol><value>.json):
    one panel per value, the smallest eps drawn; the regularized singular arcs are where the two
    curves coincide inside the bounds."""
    import re

    plt = pyplot()

    sym = PATHS[param]["symbol"]
    found: dict[float, tuple[float, Path]] = {}
    for f in out.glob(f"member_eps*_{sym}*.json"):
        m = re.match(rf"member_eps(.+)_{sym}(.+)\.json$", f.name)
        if not m:
            continue
        eps, v = float(m.group(1)), float(m.group(2))
        if v not in found or eps < found[v][0]:
            found[v] = (eps, f)
    if not found:
        return None
    values = sorted(found, reverse=PATHS[param]["bangbang_end"] < PATHS[param]["singular_end"])
    fig, axes = plt.subplots(len(values), 1, figsize=(11, 1.9 * len(values) + 0.6), sharex=True,
                             squeeze=False)
    flow = None
    for ax, v in zip(axes[:, 0], values):
        eps, f = found[v]
        member = json.loads(f.read_text())
        flow = (flow or Path1D(model, param, eps).flow)
        sh, z = start_from(flow.with_parameters({sym: v, "eps": eps}), member)
        fl = sh.flow
        b = float(fl.flow.hi[fl.control])
        t = np.linspace(0.0, sh.unpack(z)[1], 20001)
        Y = sh.states_at(z, t)
        U = np.array([fl.controls(y) for y in Y])
        us = np.array([fl.sing.control(Y[k], U[k]) for k in range(len(t))])
        ax.plot(t, U[:, fl.control] / b, lw=1.1, label="u3 / b3")
        ax.plot(t, np.clip(us / b, -1.6, 1.6), lw=0.7, label="u3_sing(w, lambda) / b3")
        ax.set_ylim(-1.3, 1.3)
        ax.grid(alpha=0.3)
        sw = int(np.count_nonzero(np.diff(np.sign(U[:, fl.control])) != 0))
        ax.text(0.005, 0.92, f"{sym} = {v:g}, eps = {eps:.0e}, t_f = {member['tf']:.7f}, "
                f"u3 changes sign {sw} times",
                transform=ax.transAxes, fontsize=8, va="top",
                bbox={"facecolor": "white", "alpha": 0.8, "lw": 0})
    axes[0, 0].legend(fontsize=7, loc="upper right", ncol=2)
    axes[-1, 0].set_xlabel("t")
    fig.suptitle(f"Regularized extremals along the homotopy in {PATHS[param]['label']}: u3 and the "
                 "singular feedback (singular arcs where they coincide)", fontsize=10)
    return save_figure(fig, out / f"profiles_{param}.png", dpi=90, rect=(0, 0, 1, 0.975))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--param", choices=tuple(PATHS), default="inertia")
    ap.add_argument("--eps", type=float, nargs="+", default=[1e-5, 1e-4])
    ap.add_argument("--branch", choices=("singular", "bangbang"), default="singular",
                    help="singular: from the bang-singular end (I = 0.12, b3 = 1); bangbang: from the "
                         "shipped bang-bang extremal at the other end (I = 2, or b3 = 0.08)")
    ap.add_argument("--to", type=float, default=None,
                    help="where the path ends (default: the other end of the homotopy)")
    ap.add_argument("--step", type=float, default=0.02)
    ap.add_argument("--min-step", type=float, default=1e-4)
    ap.add_argument("--tol", type=float, default=2e-9)
    ap.add_argument("--depth", type=float, default=0.9, help="interior: |u3| < depth * b3")
    ap.add_argument("--min-length", type=float, default=0.03)
    ap.add_argument("--agree", type=float, default=0.05,
                    help="singular: rms |u3 - u3_sing| / b3 on the central half of the interval below this")
    ap.add_argument("--npoints", type=int, default=8001)
    ap.add_argument("--adapt-every", type=int, default=4)
    ap.add_argument("--bisect", type=int, default=5)
    ap.add_argument("--profiles", type=float, nargs="*", default=[],
                    help="parameter values where the whole member is kept (member[_bb]_eps<eps>_"
                         "<symbol><value>.json) and drawn in profiles_<param>.png")
    ap.add_argument("--out", default=None, help="default: results/regularized_<param>")
    ap.add_argument("--resume", action="store_true")
    ap.add_argument("--no-figure", action="store_true")
    ap.add_argument("--report-only", action="store_true",
                    help="no solving: rebuild summary.json's analysis and the figure from the files")
    args = ap.parse_args(argv)
    spec = PATHS[args.param]
    if not all(e > 0 for e in args.eps) or not args.step > 0 or (args.to is not None and not args.to > 0):
        print("error: eps, step and --to must be > 0", file=sys.stderr)
        return 2
    out = Path(args.out or spec["out"])
    out.mkdir(parents=True, exist_ok=True)
    model = get_model("underwater_vehicle")
    t0 = time.perf_counter()
    status = 0
    old = json.loads((out / "summary.json").read_text()) if (out / "summary.json").is_file() else {}
    summ = {"schema": SCHEMA, "param": spec["symbol"],
            "settings": {k: v for k, v in vars(args).items() if k != "resume"},
            "per_eps": old.get("per_eps", [])}
    for eps in [] if args.report_only else args.eps:
        try:
            s = sweep(model, eps, args, out)
        except RuntimeError as exc:      # a start that cannot be reached: a reported result
            print(f"eps = {eps:.0e}: not converged: {exc}", flush=True)
            status = 1
            continue
        s["seconds_total"] = time.perf_counter() - t0
        summ["per_eps"] = merge_summary(out / "summary.json", s)
        print(f"eps = {eps:.0e}: last interior intervals bracketed in {s['bracket']}, longest "
              f"interior -> 0 (linear) at {s['longest_interior_zero_linear']}; last singular pieces "
              f"in {s['singular_pieces_bracket']}, their length -> 0 (linear) at "
              f"{s['singular_pieces_length_zero_linear']}", flush=True)
        (out / "summary.json").write_text(json.dumps(summ, indent=1) + "\n")
    if args.report_only:         # per-run summaries recomputed from the files (new keys too)
        for f in sorted(out.glob("sweep*_eps*.jsonl")):
            rows = read_rows(f)
            if rows:
                branch = "bangbang" if f.name.startswith("sweep_bb") else "singular"
                entry = summarize_eps(float(rows[0]["eps"]), rows, branch)
                entry.update({k: v for k, v in _old_entry(summ["per_eps"], entry).items()
                              if k not in entry})
                summ["per_eps"] = merge_summary(out / "summary.json", entry, summ["per_eps"])
    lo, hi = sorted((spec["singular_end"], spec["bangbang_end"]))
    summ["analysis"] = analysis(out, np.round(np.arange(lo, hi + 1e-9, spec["grid_step"]), 6))
    (out / "summary.json").write_text(json.dumps(summ, indent=1) + "\n")
    sym = spec["symbol"]
    for k, v in summ["analysis"]["branch_crossing"].items():
        print(f"{k}: t_f(singular branch) = t_f(bang-bang branch) at {sym} = {v['value']}; "
              f"difference {v['tf_singular_minus_bangbang_at']}")
    for k, v in summ["analysis"]["singular_arc_changes"].items():
        print(f"{k}: singular arcs (u3 ~ u3_sing) appear / vanish between {v}; interior u3 "
              f"intervals between {summ['analysis']['interior_changes'][k]}")
    if not args.no_figure:
        figure(out, args.param, list(load_runs(out)))
        profiles_figure(out, args.param, model)
    print(f"total {time.perf_counter() - t0:.1f} s")
    return status


if __name__ == "__main__":
    sys.exit(main())
