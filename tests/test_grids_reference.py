"""Shadowed illuminance on the shared scenes' grids against the independent reference lux
(../shared/reference): within 0.5 % at every grid point, or the reference's own stated error where
that is larger (near penumbra edges its ray-cast tessellation limits it to about 1e-4)."""
import pytest

from _grid_reference import relative_errors


@pytest.mark.parametrize("model", ["cylinder", "strip"])
@pytest.mark.parametrize("scene,ref", [("office.json", "office_grids.json"),
                                       ("teapot_rows.json", "teapot_rows_grids.json")])
def test_grid_lux_matches_reference(scene, ref, model):
    for err, ref_err in relative_errors(scene, ref, model):
        bound = max(5e-3, 2 * ref_err + 1e-4)
        assert err.max() < bound, (err.max(), err.argmax(), bound)
