"""Which extremal is this: signatures and the catalogue of shipped, verified extremals."""

import copy

from pmp_shoot.branches import identify, known_extremals, signature
from pmp_shoot.guess import load_guess, shipped
from pmp_shoot.pipeline import solve_from_guess


def test_table1_identified_and_faster_one_pointed_to(extremal_I2):
    ident = identify(extremal_I2)
    assert ident.signature == {"u1": "+-", "u2": "+-+-+", "u3": "-+-+-+"}
    assert ident.match is not None and "Table 1" in ident.match
    assert ident.best_file == "underwater_I2_best.json"
    assert ident.best_tf < extremal_I2.tf - 1e-3


def test_catalogue_entries_are_verified_extremals(vehicle, flow):
    """Each shipped extremal re-solves from its own data to itself (nothing stale is shipped)."""
    known = known_extremals(vehicle.name)
    assert len(known) >= 3
    for label, name, ext in known:
        g = load_guess(shipped(name), 6)
        fl = flow.with_parameters(ext.parameters)
        again = solve_from_guess(vehicle, g.costate0, g.tf, arcs=g.arcs, flow=fl)
        assert again.converged, label
        assert abs(again.tf - ext.tf) < 1e-9, label
        assert signature(again) == signature(ext)
        assert again.hamiltonian_drift < 1e-10 and again.terminal_error < 1e-10


def test_unknown_structure_is_reported_as_new(extremal_I2):
    other = copy.deepcopy(extremal_I2)
    other.arcs[2].u[1] = 1.0          # u2: +-+-+ becomes +-+-+-+: not in the catalogue
    assert identify(other).match is None
