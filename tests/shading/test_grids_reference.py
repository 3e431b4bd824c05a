"""Shadowed illuminance on the shared scenes' grids against the independent reference lux
(../shared/reference): within 0.5 % at every grid point (or twice the reference's own cubature
estimate where larger), plus 1e-4 of the grid's maximum: the reference's stated accuracy near
penumbra edges, which matters only in nearly full shadow."""
import pytest

from _grid_reference import relative_errors


@pytest.mark.parametrize("model", ["cylinder", "strip"])
@pytest.mark.parametrize("scene,ref", [("office.json", "office_grids.json"),
                                       ("teapot_rows.json", "teapot_rows_grids.json")])
def test_grid_lux_matches_reference(scene, ref, model):
    for err in relative_errors(scene, ref, model):
        assert err.max() < 1.0, (err.max(), err.argmax())
