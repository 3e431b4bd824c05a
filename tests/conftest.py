"""Shared test setup: the helper modules and the reference package (tests/) importable, the paths
of ../shared as fixtures, and one clear failure when ../shared is missing.

The engine (`cylinderlight`) and the workbench (`freecad_cylinderlight`) are installed in the venv
(editable), and FreeCAD's modules are on its path through the `freecad_path.pth` that
tools/setup.sh writes: no test edits sys.path."""
import os
import sys

import pytest

TESTS = os.path.dirname(os.path.abspath(__file__))
if TESTS not in sys.path:  # the one path edit: tests/ helpers and the `reference` package
    sys.path.insert(0, TESTS)

import _paths  # noqa: E402


def pytest_configure(config):
    if not os.path.isdir(_paths.SHARED):
        raise pytest.UsageError(
            f"the tests need ../shared (scenes, CAD data, reference values) beside the checkout, "
            f"at {_paths.SHARED}: it is missing")


@pytest.fixture(scope="session")
def shared():
    """../shared: the shared scenes, data and reference values."""
    return _paths.SHARED


@pytest.fixture(scope="session")
def scenes():
    """../shared/scenes."""
    return _paths.SCENES
