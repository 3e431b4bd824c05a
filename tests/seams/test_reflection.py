"""The reflection map against closed forms: a plane (the mirror image of the eye projects the
surface onto the C-plane, so S is a projective function of the point and its level lines are
straight) and a cylinder (the mirror ray of an orthographic view lies in the cross-section, so the
reflection lines are the rulings, or circles of the cylinder's radius, in closed form)."""
import math

import numpy as np
import pytest

from cylinderlight import bezier, jets, reflection
from cylinderlight.lamps import Rig


def rig(origin, axis, across, rows=5, pitch=0.2, length=4.0, radius=0.01):
    return Rig(origin, axis, across, np.arange(rows) * pitch, [0.0], [length], radius, 1000.0)


def rational_plane():
    """The square [-1, 1]^2 of z = 0 as a rational biquadratic patch with uneven weights (the same
    plane, a rational parametrisation: exercises the quotient rule of the jets)."""
    xs = np.linspace(-1.0, 1.0, 3)
    w = np.array([[1.0, 1.7, 1.0], [0.6, 2.0, 1.3], [1.0, 0.8, 1.4]])
    cp = np.zeros((3, 3, 4))
    for i in range(3):
        for j in range(3):
            cp[i, j] = [w[i, j] * xs[i], w[i, j] * xs[j], 0.0, w[i, j]]
    return cp


def quarter_cylinder(rho, half_length=1.0):
    """x = rho sin(theta), z = rho cos(theta), |theta| <= 45 degrees, y in [-1, 1]: exact
    (rational quadratic arc, middle weight cos 45 degrees) times a line."""
    c = math.cos(math.pi / 4)
    arc = [(-rho * c, rho * c, 1.0), (0.0, rho / c, c), (rho * c, rho * c, 1.0)]
    cp = np.zeros((3, 2, 4))
    for i, (x, z, w) in enumerate(arc):
        for j, y in enumerate((-half_length, half_length)):
            cp[i, j] = [w * x, w * y, w * z, w]
    return cp


UV = np.random.default_rng(3).uniform(0.1, 0.9, (200, 2))


def test_jets_are_the_series_of_the_patch():
    """P's jet equals the quotient rule's first derivatives (bezier.derivatives) and its second
    derivatives equal central differences of them (h = 1e-5: error ~ h^2 |P'''|)."""
    cp = rational_plane()
    cp[1, 1, 2] = 0.7 * cp[1, 1, 3]  # lift the middle: a curved rational patch
    u, v = UV[:, 0], UV[:, 1]
    P = reflection.patch_point(cp, u, v, 3)
    p, pu, pv = bezier.derivatives(cp, u, v)
    assert np.allclose(jets.values(P), p, atol=1e-14)
    assert np.allclose(jets.derivatives(P, 1, 0), pu, atol=1e-12)
    assert np.allclose(jets.derivatives(P, 0, 1), pv, atol=1e-12)
    h = 1e-5
    puu = (bezier.derivatives(cp, u + h, v)[1] - bezier.derivatives(cp, u - h, v)[1]) / (2 * h)
    puv = (bezier.derivatives(cp, u, v + h)[1] - bezier.derivatives(cp, u, v - h)[1]) / (2 * h)
    assert np.allclose(jets.derivatives(P, 2, 0), puu, atol=1e-7)
    assert np.allclose(jets.derivatives(P, 1, 1), puv, atol=1e-7)
    assert np.max(np.abs(jets.derivatives(P, 2, 0))) > 0.1  # the test sees a curved patch


def test_plane_stripe_is_the_mirror_eyes_projection():
    cp = rational_plane()
    eye = np.array([0.3, -2.0, 3.0])
    cam = {"eye": eye, "target": np.zeros(3), "up": np.array([0.0, 0.0, 1.0])}
    # a ceiling rig at z = 2 tilted about x, emitting downward
    a = np.array([-1.0, 0.0, 0.0])
    across = np.array([0.0, math.cos(0.3), math.sin(0.3)])
    r = rig([2.0, -1.0, 2.0], a, across)
    frame = reflection.StripeFrame(r)
    assert frame.normal[2] < 0
    u, v = UV[:, 0], UV[:, 1]
    P, N, S, lit, _ = reflection.patch_stripe(cp, u, v, cam, frame)
    assert lit.all()
    p = jets.values(P)
    # closed form: X = E' + s (P - E'), E' the eye mirrored in z = 0
    em = eye * [1, 1, -1]
    n, o = frame.normal, frame.origin
    q = p - em
    b = q @ n
    s = ((o - em) @ n) / b
    X = em + s[:, None] * q
    S_ref = ((X - o) @ across) / 0.2
    assert np.max(np.abs(S.value - S_ref)) < 1e-12 * np.max(np.abs(S_ref))
    # its gradient: dy/dP = s across - s / b (q.across) n, projected on the plane z = 0
    g_ref = (s[:, None] * across - (s / b * (q @ across))[:, None] * n) / 0.2
    g_ref[:, 2] = 0.0
    grad, tangent, curvature = reflection.line_geometry(P, S)
    assert np.max(np.abs(grad - g_ref)) < 1e-11 * np.max(np.abs(g_ref))
    assert np.allclose(tangent @ g_ref.T * np.eye(len(u)), 0.0, atol=1e-12)
    # a projective map sends lines to lines: the level lines are straight
    assert np.max(np.linalg.norm(curvature, axis=1)) < 1e-10


@pytest.mark.parametrize("rho", [0.5, 2.0])
def test_cylinder_reflection_lines_along_the_rulings(rho):
    """Tubes parallel to the cylinder, orthographic view from above: S = x(theta) / pitch with
    t = (H - rho cos th) / cos 2th, x = rho sin th + t sin 2th; the lines are the rulings."""
    H = 3.0
    cam = {"eye": np.array([0.0, 0.0, 10.0]), "target": np.zeros(3), "ortho_height": 4.0}
    r = rig([-2.0, -2.0, H], [0.0, 1.0, 0.0], [1.0, 0.0, 0.0])  # y x x = -z: emits down
    frame = reflection.StripeFrame(r)
    u = np.linspace(0.15, 0.85, 50)
    v = np.linspace(0.1, 0.9, 50)
    P, N, S, lit, _ = reflection.patch_stripe(quarter_cylinder(rho), u, v, cam, frame)
    p = jets.values(P)
    th = np.arctan2(p[:, 0], p[:, 2])
    t = (H - rho * np.cos(th)) / np.cos(2 * th)
    x = rho * np.sin(th) + t * np.sin(2 * th)
    assert lit.all()
    assert np.max(np.abs(S.value - (x + 2.0) / 0.2)) < 1e-11 * np.max(np.abs(S.value))
    dt = (rho * np.sin(th) * np.cos(2 * th) + 2 * (H - rho * np.cos(th)) * np.sin(2 * th)) \
        / np.cos(2 * th) ** 2
    dx = rho * np.cos(th) + dt * np.sin(2 * th) + 2 * t * np.cos(2 * th)
    e_th = np.stack([np.cos(th), np.zeros_like(th), -np.sin(th)], axis=1)
    grad, tangent, curvature = reflection.line_geometry(P, S)
    g_ref = (dx / rho / 0.2)[:, None] * e_th
    assert np.max(np.abs(grad - g_ref)) < 1e-11 * np.max(np.abs(g_ref))
    assert np.max(np.abs(np.abs(tangent[:, 1]) - 1.0)) < 1e-13
    assert np.max(np.linalg.norm(curvature, axis=1)) < 1e-10 / rho


@pytest.mark.parametrize("rho", [0.5, 2.0])
def test_cylinder_reflection_lines_around_it_are_circles(rho):
    """Tubes across the cylinder: R has no component along the axis, so S = -(y - y_origin) /
    pitch and the reflection lines are circles of radius rho, curvature vector toward the axis."""
    cam = {"eye": np.array([0.0, 0.0, 10.0]), "target": np.zeros(3), "ortho_height": 4.0}
    r = rig([-2.0, 2.0, 3.0], [1.0, 0.0, 0.0], [0.0, -1.0, 0.0])
    frame = reflection.StripeFrame(r)
    u = np.linspace(0.15, 0.85, 50)
    v = np.linspace(0.1, 0.9, 50)[::-1]
    P, N, S, lit, _ = reflection.patch_stripe(quarter_cylinder(rho), u, v, cam, frame)
    p = jets.values(P)
    assert np.max(np.abs(S.value - (2.0 - p[:, 1]) / 0.2)) < 1e-12 * np.max(np.abs(S.value))
    grad, tangent, curvature = reflection.line_geometry(P, S)
    assert np.max(np.abs(grad - [0.0, -1.0 / 0.2, 0.0])) < 1e-11
    toward_axis = -p * [1, 0, 1] / rho
    assert np.max(np.abs(curvature - toward_axis / rho)) < 1e-11 / rho


def test_stripe_samples_take_the_nearest_rig_and_nan_elsewhere():
    """Rays straight up from z = 0 (either normal's sign): the low rig where its footprint is
    crossed, the high one beyond it, none past both; S = (X - origin).across / pitch."""
    cam = {"eye": np.array([0.0, 0.0, 10.0]), "target": np.zeros(3), "ortho_height": 4.0}
    low = rig([-1.0, 0.2, 2.0], [1.0, 0.0, 0.0], [0.0, -1.0, 0.0], rows=3, length=2.0)
    high = rig([-3.0, 3.0, 5.0], [1.0, 0.0, 0.0], [0.0, -1.0, 0.0], rows=30, length=6.0)
    P = np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 0.0], [2.5, 0.0, 0.0], [9.0, 0.0, 0.0]])
    N = np.array([[0.0, 0.0, 1.0], [0.0, 0.0, -1.0], [0.0, 0.0, 1.0], [0.0, 0.0, 1.0]])
    S, which = reflection.stripe_samples([high, low], cam, P, N)
    assert which.tolist() == [1, 1, 0, -1]
    assert S[:3] == pytest.approx([0.2 / 0.2, 0.2 / 0.2, 3.0 / 0.2], abs=1e-12)
    assert np.isnan(S[3])


def test_render_writes_the_stripe_channel():
    """A rendered plane's stripe.S at every pixel equals the mirror-eye projection of its visible
    point (depth channel along the pixel's ray), NaN off the plane and beyond the rig."""
    from cylinderlight import camera as cammod
    from cylinderlight.render import render
    from cylinderlight.scene import Scene

    d = {"format": "cylinderlight-scene/1",
         "camera": {"eye": [0.3, -2.0, 3.0], "target": [0, 0, 0], "fov_y_deg": 50,
                    "width": 40, "height": 30},
         "materials": {"m": {"diffuse": 0.5}},
         "objects": [{"quad": [[-1, -1, 0], [1, -1, 0], [1, 1, 0], [-1, 1, 0]], "material": "m"}],
         "lamps": [{"frame": {"origin": [2.0, -0.5, 2.0], "axis": [-1, 0, 0],
                              "across": [0, 1, 0]},
                    "rows": 10, "row_pitch": 0.25, "tubes_per_row": 1, "tube_length": 4.0,
                    "diameter": 0.02, "luminance": 1000}],
         "render": {"antialias": 1, "shadows": False}}
    scene = Scene.from_dict(d)
    ch = render(scene).channels
    S = ch["stripe.S"].astype(np.float64)
    origins, dirs = cammod.pixel_rays(cammod.camera_from_scene(scene.camera))
    p = origins + dirs * ch["depth.Z"][..., None].astype(np.float64)
    on = ch["patch.id"] >= 0
    em = np.array([0.3, -2.0, -3.0])  # the eye mirrored in z = 0
    p = np.where(on[..., None], p, 0.0)
    X = em + ((2.0 - em[2]) / (p[..., 2] - em[2]))[..., None] * (p - em)
    S_ref = (X[..., 1] + 0.5) / 0.25
    inside = on & (X[..., 0] >= -2) & (X[..., 0] <= 2) & (S_ref >= -0.5) & (S_ref <= 9.5)
    assert inside.sum() > 100 and (on & ~inside).sum() > 20
    # float32 channels and depth: 1e-5 of a pitch
    assert np.max(np.abs(S[inside] - S_ref[inside])) < 1e-4
    near_edge = np.abs(S_ref - np.clip(S_ref, -0.5, 9.5)) < 1e-3
    assert np.isnan(S[on & ~inside & ~near_edge]).all()
    assert np.isnan(S[~on]).all()


def test_reflection_lines_around_a_cylinder_are_its_circles():
    """Tubes across the cylinder: the traced lines are the circles y = y_row (closed form), from
    side to side of the patch, each point's mirror ray on the row's axis to 1e-6 of the eye
    distance, the chord error rho (1 - cos(dtheta / 2)) of every step below the tolerance."""
    from cylinderlight import reflection_lines as rl

    rho, chord = 0.5, 1e-4
    cam = {"eye": np.array([0.0, 0.0, 10.0]), "target": np.zeros(3), "ortho_height": 4.0}
    frame = reflection.StripeFrame(rig([-2.0, 2.0, 3.0], [1.0, 0.0, 0.0], [0.0, -1.0, 0.0],
                                       rows=30, pitch=0.13))
    cp = quarter_cylinder(rho)
    lines = rl.trace_patch(cp, cam, frame, frame.rows, chord)
    # the rows whose axis y = 2 - 0.13 k lies over y in [-1, 1]: k = 8..23, one line each
    assert sorted(k for k, _ in lines) == list(range(8, 24))
    for k, uv in lines:
        P = bezier.evaluate(cp, uv[:, 0], uv[:, 1])
        assert np.max(np.abs(P[:, 1] - (2.0 - 0.13 * k))) < 1e-12
        th = np.arctan2(P[:, 0], P[:, 2])
        assert th[0] * th[-1] < 0 and np.abs(th[[0, -1]]) == pytest.approx(math.pi / 4, abs=1e-9)
        err = rho * (1.0 - np.cos(np.abs(np.diff(th)) / 2))
        assert err.max() < chord and err.max() > 0.1 * chord  # spaced for it, not far denser
        assert rl.axis_distance(cp, uv, cam, frame, frame.rows[k]).max() < 1e-6


def test_reflection_lines_along_a_cylinder_are_its_rulings():
    """Tubes along the cylinder: the lines are rulings at the theta where the closed form
    x(theta) = rho sin th + t sin 2th (t = (H - rho cos th) / cos 2th) meets the row's axis."""
    from cylinderlight import reflection_lines as rl

    rho, H = 0.5, 3.0
    cam = {"eye": np.array([0.0, 0.0, 10.0]), "target": np.zeros(3), "ortho_height": 4.0}
    frame = reflection.StripeFrame(rig([-2.0, -2.0, H], [0.0, 1.0, 0.0], [1.0, 0.0, 0.0],
                                       rows=30, pitch=0.13))
    cp = quarter_cylinder(rho)
    lines = rl.trace_patch(cp, cam, frame, frame.rows, 1e-4)
    assert len(lines) >= 10
    for k, uv in lines:
        P = bezier.evaluate(cp, uv[:, 0], uv[:, 1])
        th = np.arctan2(P[:, 0], P[:, 2])
        assert np.ptp(th) < 1e-12 and np.abs(P[[0, -1], 1]) == pytest.approx(1.0)
        t = (H - rho * np.cos(th)) / np.cos(2 * th)
        x = rho * np.sin(th) + t * np.sin(2 * th)
        assert np.max(np.abs(x - (-2.0 + 0.13 * k))) < 1e-9
