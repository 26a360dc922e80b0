"""The examples in the package's docstrings run (``>>>`` lines; those marked ``# doctest: +SKIP`` train or
simulate for minutes and are only checked to import what they name)."""

from __future__ import annotations

import doctest
import importlib
import re

import pytest

from tests.scripts import ROOT

MODULES = sorted(
    ".".join(p.relative_to(ROOT).with_suffix("").parts)
    for p in (ROOT / "maeact").rglob("*.py")
    if ">>>" in p.read_text()
)


@pytest.mark.parametrize("name", MODULES)
def test_docstring_examples_run(name):
    module = importlib.import_module(name)
    result = doctest.testmod(module, optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE)
    assert result.failed == 0, f"{name}: {result.failed} of {result.attempted} examples failed"


@pytest.mark.parametrize("name", MODULES)
def test_skipped_examples_import_what_they_name(name):
    """A skipped example still names real modules and functions (``from maeact.train import train`` did not)."""
    text = importlib.import_module(name).__doc__ or ""
    source = (ROOT / (name.replace(".", "/") + ".py")).read_text()
    for module, names in re.findall(r">>> from (maeact[\w.]*) import ([\w, ]+)", text + source):
        imported = importlib.import_module(module)
        for attr in (n.strip() for n in names.split(",")):
            assert hasattr(imported, attr), f"{name}: {module} has no {attr}"


def test_the_modules_with_examples_are_found():
    assert len(MODULES) >= 8 and "maeact.training.loop" in MODULES
