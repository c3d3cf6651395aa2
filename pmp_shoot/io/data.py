"""The data files pmp_shoot ships (the repository's ``data/``, installed as ``pmp_shoot.data``) and the
starts a problem declares among them (`pmp_shoot.problem.modeldata.ModelData`): which file starts
which problem, read the same way by every command."""

from __future__ import annotations

from collections.abc import Mapping
from importlib import resources
from pathlib import Path


def shipped(name: str) -> Path:
    """Path of a data file: an absolute path as it is, else a shipped file (``data/`` in a source
    checkout, ``pmp_shoot.data`` installed)."""
    if Path(name).is_absolute():
        return Path(name)
    try:
        path = Path(str(resources.files("pmp_shoot.data").joinpath(name)))
        if path.exists():
            return path
    except ModuleNotFoundError:
        pass
    return Path(__file__).resolve().parents[2] / "data" / name


def _data(problem):
    return getattr(problem, "data", None)


def shipped_guess(problem) -> str | None:
    """The file of the start the problem declares (``ModelData.start``: costates, t_f, the
    structure), or None.  A command uses it where the problem's parameters are the file's (else a
    transcription starts)."""
    data = _data(problem)
    return data.start if data is not None else None


def shipped_member(problem, values: Mapping[str, float] | None = None) -> tuple[str, str] | None:
    """(file, control) of the regularized member the problem declares at ``values`` (every
    parameter; None: its first member), or None."""
    data = _data(problem)
    return data.member(problem, values) if data is not None else None
