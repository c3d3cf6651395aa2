"""The analysis layer: what can be proved about an extremal once it is found.

- `arcs`: the arc-duration problem of Kaya and Noakes for a fixed bang-bang structure (minimum
  time, Bolza costs, fixed or free t_f, terminal manifolds), its KKT point by the one Newton;
- `ssc`: the second-order sufficient conditions of bang-bang extremals (projected Hessian in
  durations and switching times, strict bang-bang property, simultaneous switches split), and
  `verify_extremal`, what ``pmp-shoot verify`` runs on a bang-bang extremal;
- `sensitivity`: parametric sensitivities of switching times, t_f and the cost from the KKT
  system, with a finite-difference check by re-solves;
- `conjugate`: conjugate and focal times of extremals with smooth (or regularized, singular)
  controls from the Jacobi fields of the flow's variational equations;
- `verify`: the whole verification of one extremal (``pmp-shoot verify``): the SSC path for a
  bang-bang extremal, the conjugate-point path otherwise;
- `branches`: the catalogue of verified extremals a model declares (which known extremal is this,
  is a faster one known).
"""

from .arcs import ArcEvaluation, ArcProblem, ArcSolution, structure_of
from .branches import Identification, identify, known_extremals, signature
from .conjugate import ConjugateReport, conjugate_points, segments_of
from .sensitivity import Sensitivities, finite_difference_check, kkt_sensitivities
from .ssc import SSCReport, second_order_test, split_switch_test, strict_bang_bang
from .verify import VerifyReport, verify, verify_extremal

__all__ = ["ArcEvaluation", "ArcProblem", "ArcSolution", "ConjugateReport", "Identification",
           "SSCReport", "Sensitivities", "VerifyReport", "conjugate_points", "finite_difference_check", "identify",
           "kkt_sensitivities", "known_extremals", "second_order_test", "segments_of", "signature",
           "split_switch_test", "strict_bang_bang", "structure_of", "verify", "verify_extremal"]
