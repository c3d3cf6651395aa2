"""Which extremal is this?  Structure signatures and the catalogue of known extremals.

The maximum principle has several extremals for the same data (for the underwater vehicle at
I = 2: the paper's Table 1, t_f = 9.6362182028, and a faster 16-arc one, t_f = 9.6275238968, both
strict local minima by the second-order test).  An extremal is identified by its *signature*,
the sequence of arc kinds of each control (`Structure.signature`, e.g.
``u1: +-  u2: +-+-+  u3: -+-+-+``), and its t_f.  A problem's catalogue is the set of verified
Extremal JSON files its model declares (``ModelData.known_extremals``: file -> label, the files
shipped in ``data/``): `identify` says which known extremal a new one is, or that it is new, and
which known extremal for the same problem and parameters is the fastest.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

from ..errors import GuessError
from ..io import read_json_object, shipped
from ..solution.extremal import Extremal
from ..solution.structure import Structure


def signature(ext: Extremal) -> dict[str, str]:
    """Per control, the sequence of its arc kinds (`Structure.signature`: + - for bang arcs)."""
    return Structure.from_extremal(ext).signature()


def signature_text(sig: Mapping[str, str]) -> str:
    """``u1: +-  u2: +-+-+  u3: -+-+-+``"""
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
                "best_known_file": self.best_file, "best_known_tf": self.best_tf, "signature": self.signature}


def _same_parameters(a: Mapping[str, float], b: Mapping[str, float], rtol: float = 1e-12) -> bool:
    keys = set(a) & set(b)
    return bool(keys) and all(abs(float(a[k]) - float(b[k])) <= rtol * max(1.0, abs(float(b[k]))) for k in keys)


def known_extremals(problem) -> list[tuple[str, str, Extremal]]:
    """(label, file, Extremal) for the verified extremals ``problem`` declares
    (``problem.data.known_extremals``), each with ``problem`` attached so that its bounds read the arcs."""
    data = getattr(problem, "data", None)
    out = []
    for name, label in (data.known_extremals if data is not None else {}).items():
        path = shipped(name)
        if not path.is_file():
            continue
        try:
            ext = Extremal.from_dict(read_json_object(path, "catalogue file"))
        except (GuessError, KeyError, TypeError, ValueError):
            continue
        if ext.model == problem.name and ext.converged:
            ext.problem = problem
            out.append((label, name, ext))
    return out


def identify(ext: Extremal, problem=None, tf_tol: float = 1e-7) -> Identification:
    """Match ``ext`` against the catalogue of its problem (``problem``, else ``ext.problem``): same
    parameters, signature and t_f.  Without a problem of ``ext``'s model the catalogue is empty."""
    sig = signature(ext)
    problem = problem if problem is not None else ext.problem
    if problem is None or problem.name != ext.model:
        problem = None
    match = match_file = None
    best = None
    for label, name, known in known_extremals(problem) if problem is not None else ():
        if not _same_parameters(ext.parameters, known.parameters):
            continue
        if best is None or known.tf < best[2].tf:
            best = (label, name, known)
        if signature(known) == sig and abs(known.tf - ext.tf) <= tf_tol * max(1.0, known.tf):
            match, match_file = label, name
    return Identification(match, match_file, best[0] if best else None, best[1] if best else None,
                          best[2].tf if best else None, sig)
