"""The one expansion the derivation uses.

``sympy.expand`` splits exp(a + b) into exp(a) exp(b) (``power_exp``): a drag e^{-k (r - 1)} with
k = 500 becomes e^{500} e^{-500 r}, which overflows to inf * 0 = nan in floating point although
the product is ~1 (Goddard's rocket).  `expand` keeps exponentials of sums whole and combines
products of exponentials (exp(a) exp(b) -> exp(a + b), so that exp(a) exp(-a) is 1 and a
coefficient that vanishes through it is seen to vanish); everything else is sympy's expansion.
"""

from __future__ import annotations

import sympy as sp


def expand(expr: sp.Expr) -> sp.Expr:
    """``sympy.expand`` without splitting exp(a + b) (module docstring)."""
    out = sp.expand(expr, power_exp=False)
    if out.has(sp.exp):
        out = sp.expand(sp.powsimp(out, combine="exp", deep=True), power_exp=False)
    return out
