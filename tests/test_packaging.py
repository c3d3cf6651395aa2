"""The installed package is the source tree: every subpackage and every shipped data file is in the wheel.

CI installs with ``pip install .`` (not editable), so a subpackage missing from ``setup.cfg`` or a data
file outside ``package_data`` only shows on a fresh machine. These checks catch it here.
"""

from __future__ import annotations

import configparser
from pathlib import Path

from setuptools import find_packages

ROOT = Path(__file__).resolve().parents[1]


def _declared_packages() -> set[str]:
    cfg = configparser.ConfigParser()
    cfg.read(ROOT / "setup.cfg")
    return {line.strip() for line in cfg["options"]["packages"].splitlines() if line.strip()}


def test_every_subpackage_is_declared():
    found = set(find_packages(where=str(ROOT), include=["pmp_shoot", "pmp_shoot.*"]))
    declared = _declared_packages()
    assert found - declared == set(), f"subpackages missing from setup.cfg [options] packages: {found - declared}"
    assert declared - found == {"pmp_shoot.data"}, f"setup.cfg declares unknown packages: {declared - found}"


def test_shipped_data_is_package_data():
    cfg = configparser.ConfigParser()
    cfg.read(ROOT / "setup.cfg")
    assert cfg["options"]["package_dir"].split("=")[1].strip() == "data"
    assert cfg["options.package_data"]["pmp_shoot.data"].strip() == "*.json"
    shipped = {p.name for p in (ROOT / "data").iterdir() if p.is_file() and p.name != "__init__.py"}
    assert shipped and all(name.endswith(".json") for name in shipped), shipped


def test_the_version_has_one_home():
    """setup.cfg reads the version from the package, and setuptools reads it without importing
    pmp_shoot (a build under isolation has no sympy): ``__version__`` stays a literal assignment."""
    import sys

    from setuptools.config.expand import read_attr

    import pmp_shoot

    cfg = configparser.ConfigParser()
    cfg.read(ROOT / "setup.cfg")
    assert cfg["metadata"]["version"].strip() == "attr: pmp_shoot.__version__"

    class _NoImport:
        def find_spec(self, name, path=None, target=None):
            if name.split(".")[0] == "pmp_shoot":
                raise ImportError(f"the build imported {name}")

    saved = {name: sys.modules.pop(name) for name in list(sys.modules) if name.split(".")[0] == "pmp_shoot"}
    sys.meta_path.insert(0, _NoImport())
    try:
        static = read_attr("pmp_shoot.__version__", {"pmp_shoot.data": "data"}, str(ROOT))
    finally:
        sys.meta_path.pop(0)
        sys.modules.update(saved)
    assert static == pmp_shoot.__version__


def test_the_installed_version_is_the_package_version():
    """The metadata pip installed (``pip show``, ``importlib.metadata``) names the version the package
    reports; after a version change, reinstall (``pip install -e .``) to refresh it."""
    from importlib.metadata import version

    import pmp_shoot

    assert version("pmp_shoot") == pmp_shoot.__version__
