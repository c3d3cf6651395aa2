"""Indirect estimate of I*, the onset of u3-singular arcs as I decreases (the paper's Fig. 6).

    python scripts/regularized_inertia_sweep.py [--eps 1e-5 1e-4] [--branch singular|bangbang]
        [--I-max 2] [--I-min 0.12] [--step 0.02] [--out results/regularized_inertia] [--resume]
        [--report-only]

For each eps, at that fixed eps, a regularized extremal (`pmp_shoot.regularization`) is continued in
I by multiple shooting (natural-parameter continuation, secant predictor when the node fractions
did not change, node fractions re-adapted to the interior arcs every --adapt-every steps and before
halving a failed step; step halving down to --min-step):
  --branch singular (default): UPWARD from I = 0.12, starting from the shipped eps = 1e-2 member
    (data/underwater_I012_regularized.json) continued down to eps (`continue_eps`, `default_nodes`);
  --branch bangbang: DOWNWARD from I = 2, starting next to the faster bang-bang extremal of
    data/underwater_I2_best.json (its nodes as the guess).
At each I the member is sampled (--npoints times): "interior" intervals, |u3| < --depth * b3 for
longer than --min-length, and among them "singular" ones, where u3 follows the singular feedback
u3_sing(w, lambda) (rms |u3 - u3_sing| < --agree on the central half; a slow switch of a bang-bang
u3 fails this).  Where the presence of interior intervals changes between two accepted steps the
step is bisected (--bisect times).  summary.json["analysis"]: per run the I-brackets where singular
and interior intervals appear / vanish, per eps the I where the two branches' t_f cross, and a
table on a common I grid (linear interpolation).

Writes OUT/sweep_eps<eps>.jsonl (sweep_bb_... for --branch bangbang; one line per accepted I;
keys: schema, eps, I,
converged, reason, tf, costate0, residual_norm, hamiltonian_drift, nodes, interior (list of
[t0, t1] of the |u3| < depth b3 runs longer than min-length), interior_count, interior_length,
longest_interior, interior_05_count / interior_05_length (the same with |u3| < 0.5 b3),
min_abs_u3_interior, u3_minus_using_rms (per interval, on its central half),
singular / singular_count / singular_length (the intervals with u3_minus_using_rms < --agree: the
regularized singular arcs; the others are slow switches of a bang-bang u3), phase ("sweep" /
"bisection"), seconds), OUT/state_eps<eps>.json (the last
accepted shooting unknowns, for --resume), OUT/start_eps<eps>.json (the I = 0.12 member at eps),
OUT/summary.json (per run: bracket of the last interior interval, and the analysis above) and
OUT/regularized_inertia.png.  (In results/regularized_inertia/ the eps = 1e-4 files and the
bang-bang eps = 1e-5 file were written before the u3_sing test existed: no singular_* keys.)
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
from pmp_shoot.regularization import (
    RegularizedFlow,
    RegularizedShooting,
    adapted_fractions,
    continue_eps,
    default_nodes,
    eps_sequence,
    sparse_newton,
    start_from,
)
from pmp_shoot.singular import SingularKernels

SCHEMA = "pmp_shoot.regularized_inertia/1"


def at_inertia(flow: RegularizedFlow, inertia: float) -> RegularizedFlow:
    """The same compiled regularized flow at another inertia I (cheap; mirrors `with_eps`)."""
    other = object.__new__(RegularizedFlow)
    other.__dict__.update(flow.__dict__)
    other.flow = flow.flow.with_parameters({"I": float(inertia)})
    other.sing = SingularKernels(flow.sing.arc, flow.flow.kernels, other.flow.p)
    return other


def runs_below(t: np.ndarray, a: np.ndarray, level: float, min_length: float) -> list[list[float]]:
    """Maximal intervals where a < level (from samples), longer than ``min_length``."""
    inside = a < level
    out = []
    k, n = 0, len(t)
    while k < n:
        if inside[k]:
            j = k
            while j + 1 < n and inside[j + 1]:
                j += 1
            t0, t1 = float(t[k]), float(t[j])
            if t1 - t0 >= min_length:
                out.append([t0, t1])
            k = j + 1
        else:
            k += 1
    return out


def measure_member(shoot: RegularizedShooting, z: np.ndarray, args) -> dict:
    """t_f, H drift and the interior intervals of u3 on a uniform sampling of the member."""
    fl = shoot.flow
    i = fl.control
    lam0, tf, _ = shoot.unpack(z)
    t = np.linspace(0.0, tf, args.npoints)
    Y = shoot.states_at(z, t)
    U = np.array([fl.controls(y) for y in Y])
    H = np.array([fl.hamiltonian(y) for y in Y])
    b = float(fl.flow.hi[i])
    a = np.abs(U[:, i]) / b
    deep = runs_below(t, a, args.depth, args.min_length)
    half = runs_below(t, a, 0.5, args.min_length)
    mins = [float(a[(t >= r[0]) & (t <= r[1])].min()) for r in deep]
    # u3 against the singular feedback u3_sing(y) on the central half of each interval: ~0 on a
    # regularized singular arc, O(1) on a slow (smeared) switch of a bang-bang u3
    agree = []
    for r0, r1 in deep:
        q = (t >= r0 + 0.25 * (r1 - r0)) & (t <= r1 - 0.25 * (r1 - r0))
        d = [U[k, i] - fl.sing.control(Y[k], U[k]) for k in np.flatnonzero(q)]
        agree.append(float(np.sqrt(np.mean(np.square(d)))) if d else float("nan"))
    sing = [r for r, g in zip(deep, agree) if g < args.agree]
    return {"tf": float(tf), "costate0": [float(v) for v in lam0],
            "hamiltonian_drift": float(np.nanmax(np.abs(H - 1.0))),
            "interior": deep, "interior_count": len(deep),
            "interior_length": float(sum(r[1] - r[0] for r in deep)),
            "longest_interior": float(max([r[1] - r[0] for r in deep], default=0.0)),
            "interior_05_count": len(half),
            "interior_05_length": float(sum(r[1] - r[0] for r in half)),
            "min_abs_u3_interior": mins, "u3_minus_using_rms": agree,
            "singular": sing, "singular_count": len(sing),
            "singular_length": float(sum(r[1] - r[0] for r in sing))}


def solve_at(flow: RegularizedFlow, inertia: float, fractions: np.ndarray, z: np.ndarray, tol: float):
    sh = RegularizedShooting(at_inertia(flow, inertia), np.asarray(fractions, float))
    return sh, sparse_newton(sh, z, tol=tol)


def readapt(shoot: RegularizedShooting, z: np.ndarray, eps: float):
    fr = adapted_fractions(shoot, z, shoot.nodes, eps=eps)
    return shoot.refined(z, fr)


def start_member(flow: RegularizedFlow, eps: float, out: Path, say) -> tuple[RegularizedShooting, np.ndarray]:
    """The I = 0.12 member at ``eps`` (continued down from the shipped eps = 1e-2 member)."""
    f = out / f"start_eps{eps:.0e}.json"
    if f.is_file():
        m = json.loads(f.read_text())
        return start_from(flow.with_eps(eps), m)
    ship = json.loads(shipped("underwater_I012_regularized.json").read_text())
    sh, z = start_from(flow, ship)
    seq = [e for e in eps_sequence(ship["parameters"]["eps"], eps) if e >= eps * (1 - 1e-9)]
    steps = continue_eps(flow, z, sh.fractions, seq, nodes_for=default_nodes, measure_every=False,
                         log=say)
    last = steps[-1]
    if not last.report.converged:
        raise RuntimeError(f"eps continuation at I = 0.12 stopped at eps = {last.eps:.3g}")
    _, tf, ys = last.shoot.unpack(last.z)
    m = {"eps": eps, "tf": float(tf), "costate0": [float(v) for v in last.z[:flow.n]],
         "node_fractions": [float(v) for v in last.shoot.fractions],
         "node_values": [[float(x) for x in v] for v in ys[1:]], "parameters": {"I": 0.12, "eps": eps}}
    f.write_text(json.dumps(m) + "\n")
    return last.shoot, last.z


def start_bangbang(flow: RegularizedFlow, eps: float, out: Path,
                   say) -> tuple[RegularizedShooting, np.ndarray]:
    """The regularized member at I = 2 next to the faster bang-bang extremal of
    data/underwater_I2_best.json (its multiple-shooting nodes as the guess, then nodes refined)."""
    f = out / f"start_bb_eps{eps:.0e}.json"
    fl = at_inertia(flow.with_eps(eps), 2.0)
    if f.is_file():
        return start_from(fl, json.loads(f.read_text()))
    best = json.loads(shipped("underwater_I2_best.json").read_text())
    sh = RegularizedShooting(fl, np.asarray(best["extra"]["node_fractions"], float))
    z = sh.vector(best["costate0"], best["tf"], [np.asarray(v, float) for v in best["extra"]["node_values"]])
    sh, z = sh.refined(z, adapted_fractions(sh, z, default_nodes(eps), eps=eps))
    rep = sparse_newton(sh, z, tol=2e-9)
    say(f"bang-bang start at I = 2: {rep.reason}, t_f = {rep.z[fl.n]:.10f} (shooting extremal "
        f"{best['tf']:.10f}), nodes = {sh.nodes}")
    if not rep.converged:
        raise RuntimeError("the regularized member next to the I = 2 bang-bang extremal did not converge")
    lam0, tf, ys = sh.unpack(rep.z)
    f.write_text(json.dumps({"eps": eps, "tf": float(tf), "costate0": [float(v) for v in lam0],
                             "node_fractions": [float(v) for v in sh.fractions],
                             "node_values": [[float(x) for x in v] for v in ys[1:]],
                             "parameters": {"I": 2.0, "eps": eps}}) + "\n")
    return sh, rep.z


def sweep(model, eps: float, args, out: Path) -> dict:
    t_start = time.perf_counter()

    def say(s: str) -> None:
        print(f"[eps {eps:.0e} {time.perf_counter() - t_start:7.1f} s] {s}", flush=True)

    flow = RegularizedFlow(model, "u3", {"I": 0.12, "eps": eps})
    down = args.branch == "bangbang"
    tag = "_bb" if down else ""
    sign = -1.0 if down else 1.0
    i_first, i_last = (2.0, args.I_min) if down else (0.12, args.I_max)
    jsonl = out / f"sweep{tag}_eps{eps:.0e}.jsonl"
    state = out / f"state{tag}_eps{eps:.0e}.json"
    rows: list[dict] = []
    if args.resume and state.is_file() and jsonl.is_file():
        st = json.loads(state.read_text())
        rows = [json.loads(x) for x in jsonl.read_text().splitlines() if x.strip()]
        inertia, h = st["I"], st["step"]
        shoot = RegularizedShooting(at_inertia(flow, inertia), np.array(st["fractions"]))
        z = np.array(st["z"])
        say(f"resuming at I = {inertia:.6g} ({len(rows)} lines)")
    else:
        jsonl.write_text("")
        shoot, z = (start_bangbang if down else start_member)(flow, eps, out, say)
        shoot = RegularizedShooting(at_inertia(flow, i_first), shoot.fractions)
        inertia, h = i_first, args.step
        rep = sparse_newton(shoot, z, tol=args.tol)
        z = rep.z
        row = record(shoot, z, rep, i_first, eps, "sweep", args, jsonl)
        rows.append(row)
        say(line(row))

    def save_state() -> None:
        tmp = state.with_suffix(".tmp")
        tmp.write_text(json.dumps({"I": inertia, "step": h, "fractions": list(shoot.fractions),
                                   "z": list(map(float, z))}))
        tmp.replace(state)

    save_state()
    prev: tuple[float, np.ndarray] | None = None
    since_adapt = 0
    last_row = next((r for r in reversed(rows) if r["converged"] and r["phase"] == "sweep"), rows[-1])
    while sign * (i_last - inertia) > 1e-12 and h >= args.min_step:
        target = inertia + sign * min(h, sign * (i_last - inertia))
        zp = z
        if prev is not None and prev[0] != inertia:
            zp = z + (target - inertia) / (inertia - prev[0]) * (z - prev[1])
        t0 = time.perf_counter()
        sh, rep = solve_at(flow, target, shoot.fractions, zp, args.tol)
        if not rep.converged:
            sh_a, z_a = readapt(shoot, z, eps)
            sh, rep = solve_at(flow, target, sh_a.fractions, z_a, args.tol)
            if rep.converged:
                shoot = sh_a
        if not rep.converged:
            say(f"I = {target:.6g}: {rep.reason}; halving the step to {h / 2:.3g}")
            h /= 2
            prev = None
            continue
        row = record(sh, rep.z, rep, target, eps, "sweep", args, jsonl, time.perf_counter() - t0)
        rows.append(row)
        say(line(row))
        # bracket the change: interior arcs at one of `inertia`, `target` and not at the other
        if (last_row["interior_count"] > 0) != (row["interior_count"] > 0):
            rows += bisect(flow, eps, inertia, z, shoot, target, last_row["interior_count"] > 0,
                           args, jsonl, say)
        prev = (inertia, z) if np.array_equal(sh.fractions, shoot.fractions) else None
        inertia, z, shoot, last_row = target, rep.z, sh, row
        since_adapt += 1
        if since_adapt >= args.adapt_every:
            shoot, z = readapt(shoot, z, eps)
            prev, since_adapt = None, 0
        h = min(h * 1.5, args.step) if rep.iterations <= 4 else h
        save_state()
    say(f"sweep ended at I = {inertia:.6g} (step {h:.3g})")
    return summarize_eps(eps, [json.loads(x) for x in jsonl.read_text().splitlines() if x.strip()],
                         args.branch)


def bisect(flow, eps, i_lo, z_lo, sh_lo, i_hi, arcs_lo, args, jsonl, say) -> list[dict]:
    """Bisect between i_lo (solved: z_lo, sh_lo; interior arcs there iff ``arcs_lo``) and i_hi
    (the opposite), each midpoint solved from the nearer solved i_lo side."""
    rows = []
    for _ in range(args.bisect):
        mid = 0.5 * (i_lo + i_hi)
        t0 = time.perf_counter()
        sh, rep = solve_at(flow, mid, sh_lo.fractions, z_lo, args.tol)
        if not rep.converged:
            say(f"bisection I = {mid:.6g}: {rep.reason}")
            break
        row = record(sh, rep.z, rep, mid, eps, "bisection", args, jsonl, time.perf_counter() - t0)
        rows.append(row)
        say(line(row))
        if (row["interior_count"] > 0) == arcs_lo:
            i_lo, z_lo, sh_lo = mid, rep.z, sh
        else:
            i_hi = mid
    return rows


def record(shoot, z, rep, inertia, eps, phase, args, jsonl, seconds=None) -> dict:
    row = {"schema": SCHEMA, "eps": eps, "I": float(inertia), "phase": phase,
           "converged": bool(rep.converged), "reason": rep.reason,
           "residual_norm": float(rep.residual_norm), "nodes": shoot.nodes,
           "iterations": int(rep.iterations)}
    row.update(measure_member(shoot, z, args))
    row["seconds"] = float(rep.seconds if seconds is None else seconds)
    with open(jsonl, "a") as fh:
        fh.write(json.dumps(row) + "\n")
    return row


def line(r: dict) -> str:
    return (f"I = {r['I']:.6f} ({r['phase']}): t_f = {r['tf']:.10f}, |S| = {r['residual_norm']:.1e}, "
            f"max|H-1| = {r['hamiltonian_drift']:.1e}, interior u3 arcs {r['interior_count']} "
            f"(length {r['interior_length']:.4f}, longest {r['longest_interior']:.4f}), singular "
            f"{r.get('singular_count', '-')} (length {r.get('singular_length', float('nan')):.4f}), "
            f"{r['seconds']:.1f} s")


def summarize_eps(eps: float, rows: list[dict], branch: str = "singular") -> dict:
    ok = sorted((r for r in rows if r["converged"]), key=lambda r: r["I"])
    changes = [[a["I"], b["I"]] for a, b in zip(ok, ok[1:])
               if (a["interior_count"] > 0) != (b["interior_count"] > 0)]
    sing = [r["I"] for r in ok if r["interior_count"] > 0]
    bang = [r["I"] for r in ok if r["interior_count"] == 0]
    lo = max(sing, default=None)
    hi = min([v for v in bang if lo is None or v > lo], default=None)
    # linear extrapolation of the longest interior interval to zero over the last singular points
    tail = [r for r in ok if r["interior_count"] > 0][-3:]
    zero = None
    if len(tail) >= 2:
        x = np.array([r["I"] for r in tail])
        y = np.array([r["longest_interior"] for r in tail])
        c = np.polyfit(x, y, 1)
        if c[0] < 0:
            zero = float(-c[1] / c[0])
    return {"eps": eps, "branch": branch, "bracket": [lo, hi], "changes": changes,
            "longest_interior_zero_linear": zero,
            "members": len(ok), "I_range": [ok[0]["I"], ok[-1]["I"]] if ok else None,
            "max_residual": max((r["residual_norm"] for r in ok), default=None),
            "max_hamiltonian_drift": max((r["hamiltonian_drift"] for r in ok), default=None)}


def load_runs(out: Path) -> dict[tuple[str, float], list[dict]]:
    """All sweep files in ``out``: (branch, eps) -> converged rows sorted by I (one per I)."""
    runs = {}
    for f in sorted(out.glob("sweep*_eps*.jsonl")):
        branch = "bangbang" if f.name.startswith("sweep_bb") else "singular"
        rows = [json.loads(x) for x in f.read_text().splitlines() if x.strip()]
        rows = {round(r["I"], 9): r for r in rows if r["converged"]}
        if rows:
            runs[(branch, float(next(iter(rows.values()))["eps"]))] = [rows[k] for k in sorted(rows)]
    return runs


def analysis(out: Path, grid: np.ndarray) -> dict:
    """On a common I grid (linear interpolation between accepted members of each run): t_f, the
    total interior length and the singular length per (branch, eps); per eps the I where the two
    branches' t_f cross (t_f(singular branch) - t_f(bang-bang branch) changes sign); per run the
    I-brackets where singular arcs (u3 ~ u3_sing) and where interior intervals appear or vanish."""
    runs = load_runs(out)
    table, crossing, onsets, interior = [], {}, {}, {}
    for (branch, eps), rows in sorted(runs.items()):
        x = np.array([r["I"] for r in rows])
        key = f"{branch}_eps{eps:.0e}"
        g = grid[(grid >= x.min() - 1e-9) & (grid <= x.max() + 1e-9)]
        for col in ("tf", "interior_length", "singular_length"):
            y = np.array([r.get(col, np.nan) for r in rows], float)
            for v, val in zip(g, np.interp(g, x, y)):
                table.append({"run": key, "I": float(v), "quantity": col, "value": float(val)})
        inn = [r["interior_count"] > 0 for r in rows]
        interior[key] = [[rows[k]["I"], rows[k + 1]["I"], "vanish" if inn[k] else "appear"]
                         for k in range(len(rows) - 1) if inn[k] != inn[k + 1]]
        has = [r.get("singular_count", 0) > 0 for r in rows]
        onsets[key] = [[rows[k]["I"], rows[k + 1]["I"], "vanish" if has[k] else "appear"]
                       for k in range(len(rows) - 1) if has[k] != has[k + 1]]
    for eps in sorted({e for _, e in runs}):
        if ("singular", eps) in runs and ("bangbang", eps) in runs:
            a, b = runs[("singular", eps)], runs[("bangbang", eps)]
            xa, xb = np.array([r["I"] for r in a]), np.array([r["I"] for r in b])
            lo, hi = max(xa.min(), xb.min()), min(xa.max(), xb.max())
            xs = np.linspace(lo, hi, 4001)
            d = np.interp(xs, xa, [r["tf"] for r in a]) - np.interp(xs, xb, [r["tf"] for r in b])
            k = np.flatnonzero(np.sign(d[1:]) != np.sign(d[:-1]))
            crossing[f"eps{eps:.0e}"] = {
                "I": [float(xs[j] - d[j] * (xs[j + 1] - xs[j]) / (d[j + 1] - d[j])) for j in k],
                "tf_singular_minus_bangbang_at": {f"{v:g}": float(np.interp(v, xs, d))
                                                  for v in (0.12, 0.5, 1.0, 1.5, 2.0) if lo <= v <= hi}}
    return {"grid_table": table, "branch_crossing": crossing, "singular_arc_changes": onsets,
            "interior_changes": interior}


def merge_summary(path: Path, entry: dict) -> list[dict]:
    """The per-eps summaries already in ``path`` (other runs), with this eps replaced."""
    old = json.loads(path.read_text()).get("per_eps", []) if path.is_file() else []
    keep = [e for e in old if abs(e["eps"] / entry["eps"] - 1.0) > 1e-9
            or e.get("branch", "singular") != entry["branch"]]
    return sorted(keep + [entry], key=lambda e: (e.get("branch", "singular"), -e["eps"]))


def figure(out: Path, runs) -> None:
    """t_f(singular branch) - t_f(bang-bang branch) vs I per eps, and the total interior length and
    the singular length (u3 ~ u3_sing) vs I, one curve per (branch, eps)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    data = load_runs(out)
    epss = sorted({e for _, e in data}, reverse=True)
    color = {e: plt.cm.viridis(k / max(len(epss) - 1, 1)) for k, e in enumerate(epss)}
    fig, ax = plt.subplots(1, 3, figsize=(15, 4.2))
    for eps in sorted({e for _, e in data}, reverse=True):
        if ("singular", eps) in data and ("bangbang", eps) in data:
            a, b = data[("singular", eps)], data[("bangbang", eps)]
            xa, xb = np.array([r["I"] for r in a]), np.array([r["I"] for r in b])
            xs = np.linspace(max(xa.min(), xb.min()), min(xa.max(), xb.max()), 800)
            d = np.interp(xs, xa, [r["tf"] for r in a]) - np.interp(xs, xb, [r["tf"] for r in b])
            ax[0].plot(xs, d, color=color[eps], label=f"eps = {eps:.0e}")
    ax[0].axhline(0.0, color="k", lw=0.6)
    ax[0].set_ylim(-1e-3, 3e-3)
    ax[0].set_ylabel("t_f(branch from I = 0.12) - t_f(branch from I = 2)")
    ax[0].legend(fontsize=8)
    for branch, eps in runs:
        rows = data.get((branch, eps))
        if not rows:
            continue
        x = np.array([r["I"] for r in rows])
        name = "from I = 2 (bang-bang)" if branch == "bangbang" else "from I = 0.12 (singular)"
        lab = f"{name}, eps = {eps:.0e}"
        ls = "--" if branch == "bangbang" else "-"
        ax[1].plot(x, [r["interior_length"] for r in rows], ls, color=color[eps], lw=1, label=lab)
        if "singular_length" in rows[0]:
            ax[2].plot(x, [r["singular_length"] for r in rows], ls, color=color[eps], lw=1, label=lab)
    ax[1].set_ylabel("total length of |u3| < 0.9 b3 intervals")
    ax[1].set_title("solid: branch from I = 0.12, dashed: from I = 2", fontsize=9)
    ax[2].set_ylabel("length of those with rms|u3 - u3_sing| < 0.05")
    for a in ax:
        a.set_xlabel("I")
        a.grid(alpha=0.3)
    ax[1].legend(fontsize=7)
    ax[2].legend(fontsize=7)
    fig.suptitle("Regularized extremals continued in I (|u_i| <= 1): "
                 "the two branches and their u3 interior arcs")
    fig.tight_layout()
    fig.savefig(out / "regularized_inertia.png", dpi=100)
    plt.close(fig)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--eps", type=float, nargs="+", default=[1e-5, 1e-4])
    ap.add_argument("--branch", choices=("singular", "bangbang"), default="singular",
                    help="singular: from the I = 0.12 member upward; bangbang: from the faster I = 2 "
                         "bang-bang extremal (data/underwater_I2_best.json) downward")
    ap.add_argument("--I-max", dest="I_max", type=float, default=2.0)
    ap.add_argument("--I-min", dest="I_min", type=float, default=0.12)
    ap.add_argument("--step", type=float, default=0.02)
    ap.add_argument("--min-step", type=float, default=1e-4)
    ap.add_argument("--tol", type=float, default=2e-9)
    ap.add_argument("--depth", type=float, default=0.9, help="interior: |u3| < depth * b3")
    ap.add_argument("--min-length", type=float, default=0.03)
    ap.add_argument("--agree", type=float, default=0.05,
                    help="singular: rms |u3 - u3_sing| on the central half of the interval below this")
    ap.add_argument("--npoints", type=int, default=8001)
    ap.add_argument("--adapt-every", type=int, default=4)
    ap.add_argument("--bisect", type=int, default=5)
    ap.add_argument("--out", default="results/regularized_inertia")
    ap.add_argument("--resume", action="store_true")
    ap.add_argument("--no-figure", action="store_true")
    ap.add_argument("--report-only", action="store_true",
                    help="no solving: rebuild summary.json's analysis and the figure from the files")
    args = ap.parse_args(argv)
    if not all(e > 0 for e in args.eps) or not args.step > 0 or not args.I_max > 0.12:
        print("error: eps and step must be > 0 and --I-max > 0.12", file=sys.stderr)
        return 2
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    model = get_model("underwater_vehicle")
    t0 = time.perf_counter()
    status = 0
    old = json.loads((out / "summary.json").read_text()) if (out / "summary.json").is_file() else {}
    summ = {"schema": SCHEMA, "settings": {k: v for k, v in vars(args).items() if k != "resume"},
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
        print(f"eps = {eps:.0e}: I* bracket {s['bracket']}, longest interior -> 0 (linear) at "
              f"{s['longest_interior_zero_linear']}", flush=True)
        (out / "summary.json").write_text(json.dumps(summ, indent=1) + "\n")
    summ["analysis"] = analysis(out, np.round(np.arange(0.12, 2.0001, 0.02), 6))
    (out / "summary.json").write_text(json.dumps(summ, indent=1) + "\n")
    for k, v in summ["analysis"]["branch_crossing"].items():
        print(f"{k}: t_f(singular branch) = t_f(bang-bang branch) at I = {v['I']}; "
              f"difference {v['tf_singular_minus_bangbang_at']}")
    for k, v in summ["analysis"]["singular_arc_changes"].items():
        print(f"{k}: singular arcs (u3 ~ u3_sing) appear / vanish between {v}; interior u3 "
              f"intervals between {summ['analysis']['interior_changes'][k]}")
    if not args.no_figure:
        figure(out, list(load_runs(out)))
    print(f"total {time.perf_counter() - t0:.1f} s")
    return status


if __name__ == "__main__":
    sys.exit(main())
