"""The problem layer: a statement (`statement`), what the maximum principle derives from it
(`derivation`, `singular`) and its numeric kernels as source code (`codegen`)."""

from .derivation import Derivation, derive
from .laws import BallLaw, Bang, Branch, ControlLaw, DeadZone, Event, Smooth, register_law
from .modeldata import ModelData
from .statement import TIME, Ball, Control, Free, NumericData, Problem, free

__all__ = ["TIME", "Ball", "BallLaw", "Bang", "Branch", "Control", "ControlLaw", "DeadZone", "Derivation", "Event",
           "Free", "ModelData", "NumericData", "Problem", "Smooth", "derive", "free", "register_law"]
