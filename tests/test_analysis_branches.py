"""Which extremal is this: signatures and the catalogue of shipped, verified extremals."""

import copy

import pytest

from pmp_shoot.analysis import identify, known_extremals, signature
from pmp_shoot.flow import HamiltonianFlow
from pmp_shoot.io import shipped
from pmp_shoot.models import underwater_vehicle
from pmp_shoot.shooting.solve import shoot, solve_guess
from pmp_shoot.solution.guess import load_guess

PAPER_COSTATE0 = [2.293213, -0.000011, 0.052879, 10.51066, 2.243136, -0.229126]


@pytest.fixture(scope="module")
def vflow():
    return HamiltonianFlow(underwater_vehicle.PROBLEM)


@pytest.fixture(scope="module")
def extremal_I2(vflow):
    ext = shoot(vflow, PAPER_COSTATE0, 9.63621866)
    assert ext.converged, ext.reason
    return ext


def test_table1_identified_and_faster_one_pointed_to(extremal_I2):
    ident = identify(extremal_I2)
    assert ident.signature == {"u1": "+-", "u2": "+-+-+", "u3": "-+-+-+"}   # the paper's Table 1
    catalogue = underwater_vehicle.PROBLEM.data.known_extremals      # declared by the model
    assert ident.match == catalogue["underwater_I2_table1.json"] == "Table 1 of the paper (10 arcs)"
    assert ident.best_file == "underwater_I2_best.json"
    assert ident.best_label == "faster 16-arc extremal (found by the transcription warm start)"
    assert ident.best_tf < extremal_I2.tf - 1e-3
    assert set(ident.to_dict()) == {"match", "match_file", "best_known", "best_known_file", "best_known_tf",
                                    "signature"}


def test_catalogue_entries_are_verified_extremals(vflow):
    """Each shipped extremal re-solves from its own data to itself (nothing stale is shipped)."""
    problem = underwater_vehicle.PROBLEM
    known = known_extremals(problem)
    assert [name for _, name, _ in known] == list(problem.data.known_extremals)
    for label, name, ext in known:
        g = load_guess(shipped(name), problem)
        again = solve_guess(vflow.with_parameters(ext.parameters), g.costate0, g.tf, arcs=g.arcs)
        assert again.converged, label
        assert abs(again.tf - ext.tf) < 1e-9, label
        assert signature(again) == signature(ext)
        assert identify(again).match == label
        assert again.hamiltonian_drift < 1e-10 and again.terminal_error < 1e-10


def test_unknown_structure_is_reported_as_new(extremal_I2):
    other = copy.deepcopy(extremal_I2)
    other.arcs[2].u[1] = 1.0          # u2: +-+-+ becomes +-+-+-+: not in the catalogue
    assert signature(other)["u2"] == "+-+-+-+"
    assert identify(other).match is None
