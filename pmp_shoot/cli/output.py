"""What the subcommands print and write for an extremal: the paper's Table 1 layout, the branch of
the catalogue, the JSON and the figure (atomically), the exit code."""

from __future__ import annotations

import argparse
import sys
from typing import TextIO

from ..analysis.branches import identify, signature_text
from ..io import remove_stale, shipped
from ..shooting.explore import extremals_text, left_guess_text
from .exits import EXIT_NOT_CONVERGED, EXIT_OK


def annotate_branch(ext) -> None:
    """Record in ``ext.extra["branch"]`` which known extremal this is (the branch catalogue)."""
    if ext.converged and ext.arcs and getattr(ext, "bang_bang", True):
        ext.extra["branch"] = identify(ext).to_dict()


def print_branch(ext, out: TextIO | None = None) -> None:
    """One or two lines: the signature, the known extremal matched, a faster known one."""
    out = out or sys.stdout
    b = ext.extra.get("branch")
    if not b:
        return
    data = getattr(getattr(ext, "problem", None), "data", None)
    catalogue = bool(data is not None and data.known_extremals)
    what = (f"   (known extremal: {b['match']})" if b["match"] else
            "   (not in the catalogue of known extremals)" if catalogue else "")   # no catalogue: nothing to say
    print(f"branch: {signature_text(b['signature'])}{what}", file=out)
    if b["best_known_tf"] is not None and b["best_known_tf"] < ext.tf - 1e-9:
        print(f"note: a faster extremal is known for these parameters: {b['best_known']}, "
              f"t_f = {b['best_known_tf']:.10f} (--guess {shipped(b['best_known_file'])})", file=out)


def _value(v, kind: str) -> str:
    if v is None:
        return {"smooth": "smth", "singular": "sing"}.get(kind, kind[:4])
    return f"{v:5.3g}"


def print_extremal(ext, out: TextIO | None = None) -> None:
    """The paper's Table 1 layout, then t_f, the cost, lambda(0) and the checks."""
    out = out or sys.stdout
    names = list(ext.switching_times)
    print(f"{'k':>3} {'xi_k':>14} {'t_k':>14}  " + " ".join(f"{n:>5}" for n in names), file=out)
    for (k, xi, tk, u), arc in zip(ext.switching_table, ext.arcs):
        print(f"{k:>3} {xi:14.8f} {tk:14.8f}  "
              + " ".join(f"{_value(v, getattr(arc, 'kinds', {}).get(n, 'bang')):>5}" for v, n in zip(u, names)),
              file=out)
    print(f"t_f = {ext.tf:.10f}" + ("" if getattr(ext, "tf_free", True) else " (fixed)"), file=out)
    pr = getattr(ext, "problem", None)
    if pr is not None and not pr.minimum_time:
        print(f"cost = {ext.cost:.10g}", file=out)
    print("lambda(0) = [" + ", ".join(f"{v:.10g}" for v in ext.costate0) + "]", file=out)
    h_label = "max |H - 1|" if pr is None or pr.minimum_time else ("max |H|" if pr.tf_free else "max |H - H(0)|")
    print(f"residual |S| = {ext.residual_norm:.2e}   {h_label} = {ext.hamiltonian_drift:.2e}   "
          f"|x(t_f) - x_f| = {ext.terminal_error:.2e}   max-condition violation = "
          f"{max(ext.maximum_condition, 0.0):.1e}", file=out)
    if getattr(ext, "checks", {}).get("transversality"):
        print(f"transversality residual = {ext.checks['transversality']:.2e}", file=out)
    sim = [s for s in ext.switches if s.get("simultaneous")]
    if sim:
        print("simultaneous switches: " + ", ".join(f"{s['control']} at {s['t']:.10f}" for s in sim), file=out)
    ref = ext.extra.get("refinement")
    if ref:
        print(f"refinement: {ref['method']}: {ref['reason']}"
              + (f", condition number {ref['condition_number']:.1e}" if ref.get("converged") else ""), file=out)
    print_branch(ext, out)
    met = ext.extra.get("extremals_met")
    if met and len(met) > 1:
        print(extremals_text(met), file=out)
    left = ext.extra.get("left_guess")
    if left:
        print(left_guess_text(left), file=out)
    compile_s = ext.extra.get("compile_seconds")
    print(f"method: {ext.method} shooting ({ext.nodes} segment{'s' if ext.nodes > 1 else ''}), "
          f"{ext.iterations} iterations, {ext.solve_seconds * 1e3:.1f} ms"
          + (f" (kernels compiled in {compile_s:.1f} s, cached for later runs)" if compile_s else ""), file=out)


def report(ext, args: argparse.Namespace, flow=None) -> int:
    """Print, write the JSON and the figure (atomically), and return the exit code."""
    if ext.converged:
        annotate_branch(ext)
    if not args.quiet:
        print_extremal(ext)
    reason = ext.reason if ext.reason.startswith(("converged", "not converged")) else (
        ("converged: " if ext.converged else "not converged: ") + ext.reason)
    print(reason if ext.converged else reason.replace("not converged", "NOT converged", 1))
    if not ext.converged and "chattering" in ext.reason and not (ext.extra or {}).get("chattering"):
        singular = [n for n, k in zip(ext.problem.control_names, getattr(flow, "law_kinds", ()))
                    if k == "bang"] if ext.problem is not None else []
        print("hint: the switches pile up (chattering): the extremal likely has singular arcs; run "
              f"`pmp-shoot solve --model {ext.problem.name if ext.problem else '...'}` with its parameters and no "
              f"--guess (a transcription detects them), or --singular {singular[-1] if singular else 'CONTROL'}")
    if args.json:
        ext.to_json(args.json)
        print(f"wrote {args.json}")
    if args.plot:
        if flow is None:
            remove_stale(args.plot)
        else:
            from ..plots.extremal import plot_extremal  # matplotlib: imported only when a figure is asked for

            plot_extremal(ext, flow, args.plot)
            print(f"wrote {args.plot}")
    return EXIT_OK if ext.converged else EXIT_NOT_CONVERGED
