"""The C library refuses a lamp rig whose frame is not orthonormal at every entry point (one check,
rig.c): the diffuse, specular and shadow code read C-plane coordinates as dot products with the
frame, so a skewed or scaled frame would give wrong light without a word."""
import numpy as np
import pytest

from _shadows_util import RigStruct
from _stability_util import make_scene, scene_dict
from cylinderlight import _clib, shadows
from cylinderlight.clscene import CScene

P, N = np.array([0.3, 0.2, 0.0]), np.array([0.0, 0.0, 1.0])


def rig(axis=(1, 0, 0), across=(0, -1, 0), normal=None):
    """Two rows 2 m above P, emitting downward (normal = axis x across = -z) unless normal is
    given."""
    r = RigStruct((0, 0, 2.0), axis, across, [0.0, 0.3], [0.0], [1.2])
    if normal is not None:
        r.struct.normal = _clib.vec3(np.array(normal, float))
    return r


BAD = {
    "skewed": dict(across=np.array((0.01, -1.0, 0.0)) / np.linalg.norm((0.01, -1.0, 0.0))),
    "long axis": dict(axis=(1.001, 0.0, 0.0)),
    "normal not axis x across": dict(normal=(0.0, 0.0, 1.0)),
}


def floor_scene():
    """A square occluder between P and the rig."""
    quad = {"quad": [[0.4, 0.1, 0.5], [0.6, 0.1, 0.5], [0.6, 0.3, 0.5], [0.4, 0.3, 0.5]],
            "material": "m"}
    return CScene(make_scene(scene_dict([], [quad])).patches)


def shade_error(r):
    cs = floor_scene()
    settings = _clib.ShadeSettings(shadows=1, specular=0, threads=1, diffuse_model=0, tol=1e-3,
                                   penumbra_lines=0)
    E = np.zeros(1)
    rc, msg = _clib.status("cl_shade", cs.handle, _clib.rig_array([r.struct]), 1, None, 0, 1,
                           _clib.ptr(P), _clib.ptr(N), None, None, None, _clib.ref(settings),
                           _clib.ptr(E), None, None, None, None, None)
    return rc, msg, E[0]


def test_orthonormal_frame_is_accepted_and_lit():
    rc, msg, E = shade_error(rig())
    assert rc == 0, msg
    assert E > 0


@pytest.mark.parametrize("case", sorted(BAD))
def test_other_frames_are_refused_everywhere(case):
    r = rig(**BAD[case])
    rc, msg, _ = shade_error(r)
    assert rc != 0 and "orthonormal" in msg and "rig 0" in msg, (rc, msg)
    with pytest.raises(_clib.InvalidArgument, match="orthonormal"):
        _clib.row_illuminance(r.struct, 0, P, N)
    with pytest.raises(_clib.InvalidArgument, match="orthonormal"):
        _clib.row_specular(r.struct, 0, P, N, N, 10.0)
    with pytest.raises(_clib.CLibError):
        shadows.row_visible(floor_scene(), r.struct, 0, P, N)
    with pytest.raises(_clib.CLibError):
        shadows.shadow_candidates(floor_scene(), r.struct, P, N)
