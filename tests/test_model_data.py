"""A model declares its own data (`pmp_shoot.ModelData`): known extremals, shipped starts and members,
command-line flags, reference values.  No generic module names a model: checked on the source
(the syntax tree, docstrings and comments left out), and the mechanism works for any model."""

from __future__ import annotations

import argparse
import ast
import copy
import textwrap
from pathlib import Path

import pytest

from pmp_shoot import Control, ModelData, Problem, free
from pmp_shoot.analysis import identify, known_extremals
from pmp_shoot.errors import ProblemError
from pmp_shoot.io import read_json_object, shipped, shipped_guess, shipped_member
from pmp_shoot.models import underwater_vehicle
from pmp_shoot.solution.extremal import Extremal

PACKAGE = Path(__file__).resolve().parents[1] / "pmp_shoot"
VEHICLE = underwater_vehicle.PROBLEM
#: words that name the flagship model or its parameters' aliases (in identifiers or strings)
WORDS = {"underwater", "inertia", "u3_bound", "u3-bound", VEHICLE.name, *VEHICLE.aliases}
#: the vehicle's parameters its data names, refused as whole string literals ("I", "b3")
LITERALS = {"I", "b3", *(p for p, _, _ in VEHICLE.data.options.values())}
_WORDS = sorted({w.lower() for w in WORDS})


def _docstrings(tree: ast.AST) -> set[int]:
    """ids of the docstring nodes (module, class, function), the strings that may cite an example."""
    out = set()
    for node in ast.walk(tree):
        if isinstance(node, (ast.Module, ast.ClassDef, ast.FunctionDef, ast.AsyncFunctionDef)):
            body = node.body
            if body and isinstance(body[0], ast.Expr) and isinstance(body[0].value, ast.Constant) \
                    and isinstance(body[0].value.value, str):
                out.add(id(body[0].value))
        # attribute docstrings: a bare string right after an assignment (``x = 1`` then ``"""doc"""``)
        for field in ("body", "orelse", "finalbody"):
            stmts = getattr(node, field, None)
            if isinstance(stmts, list):
                for prev, stmt in zip(stmts, stmts[1:]):
                    if isinstance(prev, (ast.Assign, ast.AnnAssign)) and isinstance(stmt, ast.Expr) \
                            and isinstance(stmt.value, ast.Constant) and isinstance(stmt.value.value, str):
                        out.add(id(stmt.value))
    return out


def violations(source: str, where: str = "<source>") -> list[str]:
    """Where ``source``'s code (not its docstrings or comments) names the flagship model: an
    identifier or string containing one of WORDS, or a string literal equal to one of LITERALS."""
    tree = ast.parse(source)
    skip = _docstrings(tree)
    found = []
    for node in ast.walk(tree):
        texts: list[str] = []
        if isinstance(node, ast.Constant) and isinstance(node.value, str) and id(node) not in skip:
            if node.value.strip() in LITERALS:
                found.append(f"{where}:{node.lineno}: the parameter name {node.value!r} as a literal")
            texts.append(node.value)
        elif isinstance(node, ast.Name):
            texts.append(node.id)
        elif isinstance(node, ast.Attribute):
            texts.append(node.attr)
        elif isinstance(node, ast.arg):
            texts.append(node.arg)
        elif isinstance(node, ast.keyword) and node.arg:
            texts.append(node.arg)
        elif isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
            texts.append(node.name)
        elif isinstance(node, ast.alias):
            texts += [node.name, node.asname or ""]
        for text in texts:
            low = text.lower()
            hit = next((w for w in _WORDS if w in low), None)
            if hit:
                found.append(f"{where}:{getattr(node, 'lineno', '?')}: {hit!r} in {text[:60]!r}")
    return found


def _generic_sources() -> list[Path]:
    return sorted(p for p in PACKAGE.rglob("*.py") if p.relative_to(PACKAGE).parts[0] != "models")


def test_no_generic_module_names_the_flagship_model():
    found = [v for p in _generic_sources() for v in violations(p.read_text(), str(p.relative_to(PACKAGE)))]
    assert not found, "a generic module names a model (declare it in the model's ModelData):\n" + "\n".join(found)


def test_the_scan_finds_what_it_must_and_only_that():
    planted = textwrap.dedent('''
        """A docstring may cite the underwater vehicle, its inertia "I" and b3."""
        # a comment may too: underwater_vehicle, --u3-bound
        KNOWN = {"underwater_I2_table1.json": "Table 1"}
        def f(args):
            """The inertia, as an example."""
            x = args.inertia
            return {"I": 0.12}, f"--u3-bound {x}", "b3"
        ''')
    found = violations(planted)
    assert len(found) == 5, found
    assert sorted(int(v.split(":")[1]) for v in found) == [4, 7, 8, 8, 8], found
    assert violations('"""the underwater vehicle"""\nx = 1  # inertia\n') == []


def test_the_vehicle_declares_its_data():
    d = VEHICLE.data
    assert shipped_guess(VEHICLE) == d.start == "underwater_I2_paper.json" and shipped(d.start).is_file()
    assert all(shipped(f).is_file() for f in (*d.known_extremals, *d.members))
    values = VEHICLE.parameter_values({"I": 0.12})
    assert shipped_member(VEHICLE, values) == ("underwater_I012_regularized.json", "u3")
    assert shipped_member(VEHICLE, VEHICLE.parameter_values()) is None
    assert shipped_member(VEHICLE) == ("underwater_I012_regularized.json", "u3")
    assert d.reference(VEHICLE, values) == 9.254699 and d.reference(VEHICLE, VEHICLE.parameter_values()) is None


def _toy(**data) -> Problem:
    import sympy as sp

    x, v, u, vmax = sp.symbols("x v u vmax", real=True)
    return Problem(name="toy", states=(x, v), controls=(Control(u, -vmax, vmax),), dynamics=(v, u), lagrange=1,
                   final_time=free(guess=2.0), initial=(0, 0), final=(1, 0), parameters={vmax: 1.0},
                   data=ModelData(**data) if data else None)


def test_a_problem_without_data_has_none():
    p = _toy()
    assert p.data == ModelData() and shipped_guess(p) is None and shipped_member(p) is None
    assert known_extremals(p) == [] and p.data.sensitivity is None


@pytest.mark.parametrize("data, message", [
    ({"options": {"Max": ("vmax", "")}}, "must be a flag name"),
    ({"options": {"max-speed": ("nope", "")}}, "names 'nope', which is not a parameter"),
    ({"options": {"max-speed": ("vmax", "a", "b", "c")}}, "(parameter, help[, metavar])"),
    ({"members": {"m.json": ("w", {"vmax": 1.0})}}, "names control 'w'"),
    ({"members": {"m.json": ("u", {"vmax": "x"})}}, "finite number"),
    ({"sensitivity": "vmax"}, "not a string"),
    ({"marks": [("vmax", 1.0)]}, "(parameter, value, label)"),
    ({"reference_tf": [({"nope": 1.0}, 2.0)]}, "names 'nope'"),
])
def test_bad_model_data_refused_in_one_line(data, message):
    with pytest.raises(ProblemError) as exc:
        _toy(**data)
    assert message in str(exc.value) and "\n" not in str(exc.value)


def test_any_model_declares_known_extremals():
    """The catalogue is the problem's: the same file labelled by another declaration (an absolute path)."""
    path = shipped("underwater_I2_table1.json")
    ext = Extremal.from_dict(read_json_object(path, "extremal"))
    mine = copy.copy(VEHICLE)
    mine.data = ModelData(known_extremals={str(path): "my label"})
    ext.problem = mine
    assert identify(ext).match == "my label" and identify(ext).best_file == str(path)
    bare = copy.copy(VEHICLE)
    bare.data = ModelData()
    assert identify(ext, bare).match is None and identify(ext, bare).best_tf is None


TOY_FILE = '''
import sympy as sp
from pmp_shoot import Control, ModelData, Problem, free

x, v, u, vmax = sp.symbols("x v u vmax", real=True)
PROBLEM = Problem(name="toy_flags", states=(x, v), controls=(Control(u, -vmax, vmax),), dynamics=(v, u),
                  lagrange=1, final_time=free(guess=2.0), initial=(0, 0), final=(1, 0), parameters={vmax: 1.0},
                  data=ModelData(title="toy", options={"max-speed": ("vmax", "the bound |u| <= V", "V")}))
'''


def test_a_model_file_declares_its_flags(tmp_path, capsys):
    from pmp_shoot.cli import build_parser, main
    from pmp_shoot.cli.options import flag_values

    path = tmp_path / "toy_flags.py"
    path.write_text(TOY_FILE)
    argv = ["solve", "--model", str(path), "--max-speed", "2"]
    args = build_parser(argv).parse_args(argv)
    from pmp_shoot.models import load_problem

    assert flag_values(args, load_problem(str(path))) == {"vmax": 2.0}
    solve = next(a for a in build_parser(argv)._actions if isinstance(a, argparse._SubParsersAction)).choices["solve"]
    text = solve.format_help()
    assert "--max-speed V" in text and "toy: the bound |u| <= V (same as --param vmax=...)" in text
    # the default model's flags stay known, refused with the reason; another model's are unknown
    assert main(["solve", "--model", str(path), "--inertia", "2"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("pmp-shoot: error: --inertia is an option of the underwater vehicle; for toy_flags use")
    assert "\n" not in err
    assert main(["solve", "--max-speed", "2"]) == 2
    err = capsys.readouterr().err.strip()
    assert "unrecognized arguments: --max-speed 2" in err and "\n" not in err


def test_the_default_usage_keeps_the_vehicle_flags():
    from pmp_shoot.cli import usage_summary

    text = usage_summary()
    assert text.count("[--inertia I]") == 5 and text.count("[--u3-bound B]") == 5
