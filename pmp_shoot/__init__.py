"""pmp_shoot: indirect shooting for Pontryagin boundary-value problems.

The path of the data: a model statement (`pmp_shoot.models`) -> its Hamiltonian system
(`pmp_shoot.hamiltonian`) -> the compiled flow with switching events (`pmp_shoot.integrate`) ->
shooting and Newton (`pmp_shoot.shooting`) -> an `Extremal` (`pmp_shoot.extremal`).
"""

from .extremal import Extremal
from .integrate import HamiltonianFlow
from .model import ControlAffineModel, ModelError
from .shooting import ShootingFunction, solve

__all__ = ["ControlAffineModel", "Extremal", "HamiltonianFlow", "ModelError", "ShootingFunction",
           "solve"]
__version__ = "0.1.0"
