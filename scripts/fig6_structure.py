"""The paper's Fig. 6 redrawn from our runs: t_f and the u3 structure against I, both branches.

    python scripts/fig6_structure.py [--homotopy results/homotopy_inertia]
        [--regularized results/regularized_inertia] [--out results/fig6_structure.png]

Reads, does not solve: the bang-bang continuation from I = 2 (`scripts/homotopy_inertia.py`:
path.jsonl with every point's switching times, summary.json with the structure changes) and the
regularized extremals continued in I (`scripts/regularized_sweep.py --param inertia`: per eps a
sweep file with the interior intervals and the singular pieces of u3 of every member; at each I
the member of the smallest eps available is drawn).  Left: t_f(I) of the bang-bang branch (the
Table 1 family), of the regularized branch from I = 0.12 (the paper's path) and of the regularized
branch from the faster 16-arc I = 2 extremal.  Right: the structure of u3 against I -- the
switching times of the bang-bang branch (dots), and on the regularized branch the singular
pieces (u3 = u3_sing, thick) and the interior intervals where u3 only switches fast (thin) --
with the structure changes of the bang-bang branch and the I* bracket of summary.json marked.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from pmp_shoot.plotting import pyplot, save_figure
from pmp_shoot.regularized_homotopy import read_rows, value_of


def finest_rows(folder: Path, prefix: str) -> list[dict]:
    """The converged rows of folder/<prefix>_eps*.jsonl, each I taken from the finest run (smallest
    eps) whose I-range covers it: a coarser run contributes only outside the finer runs' ranges."""
    runs = []
    for f in folder.glob(f"{prefix}_eps*.jsonl"):
        rows = [r for r in read_rows(f) if r.get("converged")]
        if rows:
            x = [value_of(r) for r in rows]
            runs.append((float(rows[0]["eps"]), min(x), max(x), rows))
    runs.sort(key=lambda q: q[0])
    out, covered = {}, []
    for _, lo, hi, rows in runs:
        for r in rows:
            v = value_of(r)
            if not any(a - 1e-12 <= v <= b + 1e-12 for a, b in covered):
                out[round(v, 9)] = r
        covered.append((lo, hi))
    return [out[k] for k in sorted(out)]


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
    plt = pyplot()

    path = read_rows(hom / "path.jsonl")
    changes = json.loads((hom / "summary.json").read_text()).get("changes", []) \
        if (hom / "summary.json").is_file() else []
    sing = finest_rows(reg, "sweep")
    bb16 = finest_rows(reg, "sweep_bb")
    summ = json.loads((reg / "summary.json").read_text()) if (reg / "summary.json").is_file() else {}
    runs = [e for e in summ.get("per_eps", []) if e.get("branch") == "singular"
            and e.get("singular_pieces_bracket", [None])[0] is not None]
    finest = min(runs, key=lambda e: e["eps"]) if runs else None

    fig = plt.figure(figsize=(16, 6.2))
    gs = fig.add_gridspec(2, 2, width_ratios=[1, 1.45], height_ratios=[1, 1])
    ax_tf, ax_d, ax_s = fig.add_subplot(gs[0, 0]), fig.add_subplot(gs[1, 0]), fig.add_subplot(gs[:, 1])
    I_bb = np.array([r["continuation"]["value"] for r in path])
    tf_bb = np.array([r["tf"] for r in path])
    x_s = np.array([value_of(r) for r in sing])
    tf_s = np.array([r["tf"] for r in sing])
    ax_tf.plot(I_bb, tf_bb, "-", color="C0", lw=2, label="bang-bang branch from Table 1 (continuation)")
    ax_tf.plot(x_s, tf_s, "--", color="C1", lw=1.5, label="regularized branch from I = 0.12")

    def ref(v):
        return np.interp(v, x_s, tf_s)

    ax_d.plot(I_bb, tf_bb - ref(I_bb), "-", color="C0", lw=2)
    ax_d.axhline(0.0, color="C1", ls="--", lw=1.2)
    if bb16:
        x16 = np.array([value_of(r) for r in bb16])
        tf16 = np.array([r["tf"] for r in bb16])
        ax_tf.plot(x16, tf16, ":", color="C2", lw=1.5,
                   label="regularized branch from the 16-arc I = 2 extremal")
        ax_d.plot(x16, tf16 - ref(x16), ":", color="C2", lw=1.5)
    ax_tf.set_ylabel("t_f")
    ax_tf.legend(fontsize=7, loc="lower right")
    ax_tf.set_title("minimum time against the inertia (|u_i| <= 1)", fontsize=10)
    ax_d.set_ylabel("t_f - t_f(branch from I = 0.12)")
    ax_d.set_ylim(-1.2e-2, 2e-3)
    ax_d.set_xlabel("I")
    for axis in (ax_tf, ax_d):
        axis.grid(alpha=0.3)
        axis.set_xlim(0.1, 2.02)
    ax = [None, ax_s]

    # right: u3 structure
    for r in path:
        v = r["continuation"]["value"]
        ts = r["switching_times"].get("u3", [])
        ax[1].plot([v] * len(ts), ts, ".", color="C0", ms=1.6)
    for r in sing:
        v = value_of(r)
        for t0, t1 in r.get("interior", []):
            ax[1].plot([v, v], [t0, t1], "-", color="0.6", lw=0.8)
        for t0, t1 in r.get("singular_pieces", []):
            ax[1].plot([v, v], [t0, t1], "-", color="C3", lw=2.2)
    ax[1].plot([], [], ".", color="C0", label="u3 switching times, bang-bang branch")
    ax[1].plot([], [], "-", color="C3", lw=2.2, label="u3 singular pieces (u3 = u3_sing), regularized")
    ax[1].plot([], [], "-", color="0.6", lw=0.8, label="u3 interior, fast switching only, regularized")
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
                      label=f"I*: last singular pieces {lo:.4f}, length -> 0 at {hi:.4f} "
                            f"(eps = {finest['eps']:.1e})")
    ax[1].set_xlabel("I")
    ax[1].set_ylabel("t")
    ax[1].set_xlim(0.1, 2.02)
    ax[1].grid(alpha=0.3)
    ax[1].legend(fontsize=7, loc="lower right")
    ax[1].set_title("structure of u3 against I", fontsize=10)
    fig.suptitle("The paper's Fig. 6 from our runs: the homotopy in I, bang-bang and bang-singular")
    out = Path(a.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    print(f"figure: {save_figure(fig, out, dpi=110)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
