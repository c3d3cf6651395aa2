"""The layering of docs/architecture.md, checked on the source: each layer imports only from the
layers below it (the models, written with the public API like a user's file, stand aside)."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "pmp_shoot"

#: bottom to top, as in docs/architecture.md
LAYERS = ["runs", "errors", "io", "results", "problem", "flow", "solution", "shooting", "paths", "direct",
          "singular", "analysis", "solver", "api", "atlas", "plots", "cli"]
#: the shipped problems import the public API (``from pmp_shoot import ...``) and the problem layer
MODELS_MAY_IMPORT = {"__init__", "errors", "problem"}
#: who may load a shipped model by its name (a command line option, an atlas task sent to a worker)
LOADS_MODELS = {"cli", "atlas"}


def _layer(module: str) -> str:
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else "__init__"


def _imports(path: Path) -> set[str]:
    """The pmp_shoot modules ``path`` imports (absolute names)."""
    rel = path.relative_to(PACKAGE.parent).with_suffix("")
    package = list(rel.parts[:-1]) if path.name != "__init__.py" else list(rel.parts[:-1])
    out = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom) and node.level > 0:
            base = package[: len(package) - (node.level - 1)]
            out.add(".".join(base + ([node.module] if node.module else [])))
        elif isinstance(node, ast.ImportFrom) and (node.module or "").startswith("pmp_shoot"):
            out.add(node.module)
        elif isinstance(node, ast.Import):
            out.update(a.name for a in node.names if a.name.startswith("pmp_shoot"))
    return out


#: vendored files, left out of the layering check (and of ruff: pyproject.toml's extend-exclude)
VENDORED = {"flow/_dop853.py"}


def _sources() -> list[Path]:
    return sorted(p for p in PACKAGE.rglob("*.py") if p.relative_to(PACKAGE).as_posix() not in VENDORED)


@pytest.mark.parametrize("path", _sources(), ids=lambda p: str(p.relative_to(PACKAGE)))
def test_a_module_imports_only_downward(path: Path):
    rel = path.relative_to(PACKAGE)
    src = rel.parts[0].removesuffix(".py") if len(rel.parts) > 1 or rel.name != "__init__.py" else "__init__"
    if src in ("__init__", "data"):
        return
    for target in _imports(path):
        dst = _layer(target)
        if dst == src:
            continue
        if src == "models":
            assert dst in MODELS_MAY_IMPORT, f"{rel} imports {target}: a model uses the public API only"
            continue
        if dst == "models":
            assert src in LOADS_MODELS, f"{rel} imports {target}: below the command line, problems are objects"
            continue
        assert src in LAYERS and dst in LAYERS, f"{rel} imports {target}: a layer missing from LAYERS"
        assert LAYERS.index(dst) < LAYERS.index(src), f"{rel} ({src}) imports {target} ({dst}): an upward import"


def test_every_layer_is_listed():
    found = {p.stem if p.is_file() else p.name for p in PACKAGE.iterdir()
             if (p.is_dir() and (p / "__init__.py").exists()) or (p.suffix == ".py" and p.name != "__init__.py")}
    assert found - set(LAYERS) - {"models"} == set(), "add the new layer to LAYERS and to docs/architecture.md"


def test_the_excluded_files_exist():
    """The vendored files named here and in ruff's extend-exclude exist (a rename leaves no stale name)."""
    tomllib = pytest.importorskip("tomllib")  # Python >= 3.11
    ruff = tomllib.loads((PACKAGE.parent / "pyproject.toml").read_text())["tool"]["ruff"].get("extend-exclude", [])
    assert {f"pmp_shoot/{name}" for name in VENDORED} == set(ruff)
    for name in ruff:
        assert (PACKAGE.parent / name).is_file(), f"pyproject.toml's extend-exclude names a missing file: {name}"
