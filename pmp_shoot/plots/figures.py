"""The one figure tail: a non-interactive matplotlib, an atomic save, and math-text labels."""

from __future__ import annotations

import re
from pathlib import Path

from ..io import atomic_output


def pyplot():
    """matplotlib.pyplot on the non-interactive Agg backend (no screen needed)."""
    import matplotlib  # the plots layer's own heavy dependency, imported when a figure is made

    matplotlib.use("Agg", force=True)
    import matplotlib.pyplot as plt

    return plt


def save_figure(fig, path: str | Path, *, dpi: int = 110, rect: tuple | None = None) -> Path:
    """Lay out, write ``fig`` atomically to ``path`` (the format from its suffix), close it."""
    plt = pyplot()
    if rect is not None:
        fig.tight_layout(rect=rect)
    else:
        fig.tight_layout()
    with atomic_output(path) as tmp:
        fig.savefig(tmp, dpi=dpi)
    plt.close(fig)
    return Path(path)


_GREEK = {"alpha", "beta", "gamma", "delta", "theta", "lambda", "mu", "nu", "xi", "pi", "rho", "sigma",
          "tau", "psi", "omega", "Omega", "Theta", "Lambda", "Phi", "Psi", "Gamma", "Delta"}
_ALIASES = {"phi": "\\varphi", "eps": "\\varepsilon", "epsilon": "\\varepsilon"}


def _math(name: str) -> str | None:
    m = re.fullmatch(r"([A-Za-z]+?)(\d*)(?:_([A-Za-z0-9]+))?", name)
    if not m:
        return None
    base, digits, sub = m.groups()
    base = _ALIASES.get(base) or ("\\" + base if base in _GREEK else base)
    if sub:
        inner = _math(sub) if re.fullmatch(r"[A-Za-z]\d+|[A-Za-z]", sub) or sub in _GREEK else None
        sub = inner or (f"\\mathrm{{{sub}}}" if len(sub) > 1 else sub)
    parts = [p for p in (digits, sub) if p]
    return f"{base}_{{{','.join(parts)}}}" if parts else base


def literal(text: str) -> str:
    """``text`` (a problem's description or name, a user's string) shown as it is: its dollar signs
    escaped, so that matplotlib does not read them as math (an odd count fails the figure)."""
    return str(text).replace("$", "\\$")


def tex(name: str) -> str:
    """Math text for a symbol name: ``theta`` -> ``$\\theta$``, ``u3`` -> ``$u_{3}$``, ``lambda4`` ->
    ``$\\lambda_{4}$``, ``t_f`` -> ``$t_{f}$``, ``phi_u3`` -> ``$\\varphi_{u_{3}}$``, ``eps`` ->
    ``$\\varepsilon$``, ``u3_sing`` -> ``$u_{3,\\mathrm{sing}}$``; a name that is not a symbol is returned as
    it is."""
    inner = _math(name)
    return f"${inner}$" if inner else literal(name)
