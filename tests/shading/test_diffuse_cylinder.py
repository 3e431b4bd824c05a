"""CL_DIFFUSE_CYLINDER (the exact outline of the true Lambertian cylinder) against high-order
quadrature over the cylinder's lateral surface (tests/reference/planar.py), for single tubes of
the shared scenes (office: T8 tubes 1.2 m at 2.75 m; teapot rows: 0.6 m at 1.6 m; shell: 3 m at
1.8 m) and receivers from far to a few radii, clipped by the tangent plane or not.
The stated error: the model is exact (closed-form arcs), so the relative error is rounding, below
1e-9 here (the benchmark measures about 1e-12) whatever the tolerance passed."""

import numpy as np
import pytest

from reference import planar as ref

from cylinderlight import lamps
from cylinderlight.illuminance import row_illuminance

LUM = 1e4
R = 0.013

# (tube start, tube length, height of the axis) as in the shared scenes
TUBES = {"office": ([0.15, 3.7167, 2.75], 1.2), "teapot": ([-1.275, 0.825, 1.6], 0.6),
         "shell": ([-1.5, 1.1, 1.8], 3.0)}


def receivers(start, length):
    """Receivers around a tube along +x at `start`: (P, N) pairs."""
    s = np.asarray(start, dtype=np.float64)
    down = s[2]
    up = np.array([0, 0, 1.0])
    return [
        (s + [0.4 * length, -0.3, -down + 0.75], up),                 # work plane
        (s + [0.9 * length, 0.8, -down], up),                          # floor, off to the side
        (s + [1.3 * length, -0.2, -down + 0.3], up),                   # beyond the end
        (s + [0.5 * length, -1.0, -1.0], np.array([0, 1.0, 0])),       # wall facing the tube
        (s + [0.5 * length, 0.05, -0.3], np.array([0, 1.0, 0.2])),     # wall under it: clipped
        (s + [0.2 * length, 0.1, -0.1], np.array([1.0, 0.3, 0.5])),    # close, clipped across
        (s + [length, 0.3, -0.5], np.array([-1.0, 0, 0])),             # end circle in tangent plane
        (s + [0.3 * length, 0.0, -5 * R], up),                         # 5 radii under the axis
        (s + [0.7 * length, 2 * R, -2 * R], np.array([-0.5, -1, 1.0])),  # 2.8 radii, oblique
        (s + [length + 0.02, 0.01, -0.03], np.array([-1.0, 0, 1.0])),  # just beyond an end
    ]


def cases():
    for name, (start, length) in TUBES.items():
        for k, (P, N) in enumerate(receivers(start, length)):
            yield pytest.param(start, length, P, N / np.linalg.norm(N), id=f"{name}-{k}")


@pytest.mark.parametrize("start,length,P,N", list(cases()))
def test_cylinder_matches_surface_quadrature(start, length, P, N):
    rig = lamps.Rig(start, [1, 0, 0], [0, -1, 0], [0.0], [0.0], [length], R, LUM)
    want, err = ref.cylinder_illuminance(start, [1, 0, 0], R, 0.0, length, P, N, LUM)
    assert want > 0 and err <= 1e-10 * want
    # nothing is approximated (cl_row_illuminance has no tolerance): to the reference's 1e-10
    assert row_illuminance(rig, 0, P, N, "cylinder") == pytest.approx(want, rel=1e-9)


def test_cylinder_close_to_the_surface():
    """Points a fraction of a radius from the tube (the strip model fails there by up to tens of
    percent) keep the stated error; on the surface the limit is pi L (a half-space of
    luminance L)."""
    rig = lamps.Rig([0, 0, 0], [1, 0, 0], [0, -1, 0], [0.0], [0.0], [1.0], R, LUM)
    n = np.array([0, 0.6, -0.8])
    for gap in (0.5, 0.2, 0.05):
        P = np.array([0.5, 0, 0]) + (1 + gap) * R * n
        want, err = ref.cylinder_illuminance([0, 0, 0], [1, 0, 0], R, 0, 1, P, -n, LUM)
        assert err <= 1e-9 * want
        got = row_illuminance(rig, 0, P, -n, "cylinder")
        assert got == pytest.approx(want, rel=1e-6)
    P = np.array([0.5, 0, 0]) + (1 + 1e-9) * R * n
    near = row_illuminance(rig, 0, P, -n, "cylinder")
    assert 0.99 * np.pi * LUM < near <= np.pi * LUM


def test_several_tubes_and_rows_add_up():
    """A row is the sum of its tubes; arcs at every true tube end."""
    x0, x1 = np.array([0.0, 1.5]), np.array([1.2, 2.7])
    rig = lamps.Rig([0, 0, 2.75], [1, 0, 0], [0, -1, 0], [0.0, 0.1], x0, x1, R, LUM)
    P, N = np.array([1.35, -0.4, 0.75]), np.array([0, 0, 1.0])
    for row, off in enumerate((0.0, 0.1)):
        want = sum(ref.cylinder_illuminance([0, -off, 2.75], [1, 0, 0], R, a, b, P, N, LUM)[0]
                   for a, b in zip(x0, x1))
        assert row_illuminance(rig, row, P, N, "cylinder") == pytest.approx(want, rel=1e-8)


def test_random_receivers_clipped_or_not():
    """Random points around a tube and random normals: the tangent plane cuts the generators and
    the end arcs anywhere; every case in a randomly rotated and shifted frame."""
    rng = np.random.default_rng(5)
    clipped = 0
    for _ in range(40):
        P = np.array([rng.uniform(-0.5, 1.7), rng.uniform(-0.3, 0.3), -rng.uniform(2 * R, 0.5)])
        N = rng.normal(size=3)
        N /= np.linalg.norm(N)
        want, err = ref.cylinder_illuminance([0, 0, 0], [1, 0, 0], R, 0.0, 1.2, P, N, LUM)
        assert err <= 1e-10 * max(want, 1e-300)
        q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
        q *= np.sign(np.linalg.det(q))          # a rotation
        shift = rng.uniform(-10, 10, 3)
        rig = lamps.Rig(shift, q[:, 0], -q[:, 1], [0.0], [0.0], [1.2], R, LUM)
        got = row_illuminance(rig, 0, q @ P + shift, q @ N, "cylinder")
        assert got == pytest.approx(want, rel=1e-9, abs=1e-13 * LUM)
        # some point of the tube's ends behind the tangent plane, some in front
        ends = [np.array([x, R * np.cos(f), R * np.sin(f)]) for x in (0, 1.2)
                for f in np.linspace(0, 2 * np.pi, 16)]
        h = [N @ (e - P) for e in ends]
        clipped += min(h) < 0 < max(h) and want > 0
    assert clipped >= 10
