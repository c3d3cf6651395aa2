"""Which extremal is this?  Structure signatures and the catalogue of known extremals.

The maximum principle has several extremals for the same data (at I = 2: the paper's Table 1,
t_f = 9.6362182028, and a faster 16-arc one, t_f = 9.6275238968, both strict local minima by the
second-order test).  An extremal is identified by its *signature*, the sequence of values of each
control (e.g. ``u1: +-  u2: +-+-+  u3: -+-+-+``), and its t_f.  The catalogue is the set of
verified Extremal JSON files shipped in ``data/`` (``underwater_I2_table1.json``,
``underwater_I2_best.json``, ...): `identify` says which known extremal a new one is, or that it
is new, and which known extremal for the same parameters is the fastest.
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

from .extremal import Extremal
from .guess import shipped

#: shipped verified extremals: file name -> label
CATALOGUE = {
    "underwater_I2_table1.json": "Table 1 of the paper (10 arcs)",
    "underwater_I2_best.json": "faster 16-arc extremal (found by the transcription warm start)",
    "underwater_I012_b008_best.json": "I = 0.12, |u3| <= 0.08: the faster of two bang-bang extremals",
}


def signature(ext: Extremal) -> dict[str, str]:
    """Per control, the sequence of its bang values on the arcs: '+', '-' or 's' (other)."""
    names = list(ext.switching_times) or [f"u{i + 1}" for i in range(len(ext.arcs[0].u))]
    out: dict[str, str] = {}
    for i, name in enumerate(names):
        seq = ""
        for a in ext.arcs:
            v = a.u[i]
            c = "+" if v > 0 else "-" if v < 0 else "s"
            if not seq or seq[-1] != c:
                seq += c
        out[name] = seq
    return out


def signature_text(sig: Mapping[str, str]) -> str:
    return "  ".join(f"{k}: {v}" for k, v in sig.items())


@dataclass
class Identification:
    """What `identify` found: the matching known extremal (or None) and the best known one."""

    match: str | None
    match_file: str | None
    best_label: str | None
    best_file: str | None
    best_tf: float | None
    signature: dict[str, str]

    def to_dict(self) -> dict:
        return {"match": self.match, "match_file": self.match_file, "best_known": self.best_label,
                "best_known_file": self.best_file, "best_known_tf": self.best_tf,
                "signature": self.signature}


def _same_parameters(a: Mapping[str, float], b: Mapping[str, float], rtol: float = 1e-12) -> bool:
    keys = set(a) & set(b)
    return bool(keys) and all(abs(float(a[k]) - float(b[k])) <= rtol * max(1.0, abs(float(b[k])))
                              for k in keys)


def known_extremals(model: str) -> list[tuple[str, str, Extremal]]:
    """(label, file, Extremal) for the shipped verified extremals of ``model``."""
    out = []
    for name, label in CATALOGUE.items():
        path = shipped(name)
        if not Path(path).is_file():
            continue
        try:
            ext = Extremal.from_dict(json.loads(Path(path).read_text()))
        except (ValueError, KeyError, TypeError):
            continue
        if ext.model == model and ext.converged:
            out.append((label, name, ext))
    return out


def identify(ext: Extremal, tf_tol: float = 1e-7) -> Identification:
    """Match ``ext`` against the catalogue (same model and parameters, signature and t_f)."""
    sig = signature(ext)
    match = match_file = None
    best = None
    for label, name, known in known_extremals(ext.model):
        if not _same_parameters(ext.parameters, known.parameters):
            continue
        if best is None or known.tf < best[2].tf:
            best = (label, name, known)
        if signature(known) == sig and abs(known.tf - ext.tf) <= tf_tol * max(1.0, known.tf):
            match, match_file = label, name
    return Identification(match, match_file, best[0] if best else None, best[1] if best else None,
                          best[2].tf if best else None, sig)
