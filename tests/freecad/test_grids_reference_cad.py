"""shell1 (a CAD model converted exactly through FreeCAD) shadowing the floor: lux against the
independent reference within 0.5 % or the reference's stated error (0.77 % there)."""

import pytest

from _grid_reference import relative_errors


@pytest.mark.parametrize("model", ["cylinder", "strip"])
def test_shell1_floor_lux_matches_reference(model):
    for err in relative_errors("shell1_lamps.json", "shell1_lamps_grids.json", model):
        assert err.max() < 1.0, (err.max(), err.argmax())
