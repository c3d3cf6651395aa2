"""The models pmp_shoot ships; each file states one problem and nothing else."""

from __future__ import annotations

from ..model import ControlAffineModel, ModelError
from .double_integrator import MODEL as DOUBLE_INTEGRATOR
from .singular_tracking import MODEL as SINGULAR_TRACKING
from .underwater import MODEL as UNDERWATER_VEHICLE

MODELS: dict[str, ControlAffineModel] = {
    UNDERWATER_VEHICLE.name: UNDERWATER_VEHICLE,
    DOUBLE_INTEGRATOR.name: DOUBLE_INTEGRATOR,
    SINGULAR_TRACKING.name: SINGULAR_TRACKING,
}


def get_model(name: str) -> ControlAffineModel:
    """The shipped model called ``name``."""
    try:
        return MODELS[name]
    except KeyError:
        raise ModelError(f"unknown model '{name}' (known: {', '.join(MODELS)})") from None
