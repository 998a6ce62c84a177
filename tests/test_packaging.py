"""What ``pip install`` puts into site-packages: the ``symse3`` package and nothing else.

The repository keeps ``ocp/`` and ``figures/`` at its top level; ``symse3/ocp`` and
``symse3/figures`` are symbolic links to them, so they are imported (from a checkout and from an
installed wheel alike) and installed as ``symse3.ocp`` and ``symse3.figures``. A generic
top-level name such as ``figures`` would clash with a user's own module.
"""

from __future__ import annotations

import re
import tomllib
from pathlib import Path

import setuptools

ROOT = Path(__file__).resolve().parent.parent
_TOP_LEVEL_IMPORT = re.compile(r"^\s*(?:from|import)\s+(ocp|figures)\b", re.M)


def test_only_symse3_is_installed():
    config = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]
    packages = setuptools.find_packages(where=str(ROOT), **config["packages"]["find"])
    assert {p.split(".")[0] for p in packages} == {"symse3"}, packages
    assert {"symse3.ocp", "symse3.figures", "symse3.robot"} <= set(packages)


def test_subpackages_are_the_top_level_folders():
    for name in ("ocp", "figures"):
        link = ROOT / "symse3" / name
        assert link.is_symlink() and link.resolve() == (ROOT / name).resolve()


def test_no_code_imports_the_top_level_names():
    """``import ocp`` works from a checkout only: the code says ``symse3.ocp``."""
    files = [p for folder in ("symse3", "ocp", "figures", "tests", "bench", "examples", "docs")
             for p in (ROOT / folder).rglob("*") if p.suffix in (".py", ".md")
             and "symse3/ocp" not in p.as_posix() and "symse3/figures" not in p.as_posix()]
    offenders = [f"{p.relative_to(ROOT)}: {m.group(0).strip()}" for p in files
                 for m in _TOP_LEVEL_IMPORT.finditer(p.read_text())]
    assert not offenders, "\n".join(offenders)
