import numpy as np
import pytest

PHI = np.linspace(-3.0, 9.0, 397)


def test_spline_matches_closed_form(geometry):
    exact, fast = geometry.exact(PHI), geometry.evaluate(PHI)
    for name in ("vartheta", "s", "ds", "dds", "rho", "tau", "curvature", "dcurvature_ds"):
        a, b = getattr(exact, name), getattr(fast, name)
        assert np.max(np.abs(a - b)) <= 1e-10 * np.max(np.abs(a)), name
    for k in range(1, 12):
        a, b = getattr(exact, f"x{k}"), getattr(fast, f"x{k}")
        assert np.max(np.abs(a - b)) <= 1e-10 * np.max(np.abs(a)), f"x{k}"


def test_frenet_frame_identities(geometry):
    g = geometry.evaluate(PHI)
    np.testing.assert_allclose(np.linalg.norm(g.tau, axis=-1), 1.0, atol=1e-14)
    np.testing.assert_allclose(np.sum(g.tau * g.kappa, axis=-1), 0.0, atol=1e-12)
    np.testing.assert_allclose(np.sum(g.tau * g.n, axis=-1), 0.0, atol=1e-14)
    # n_out points away from the hinge at the waists (the ball rides outside).
    top = geometry.evaluate(np.array([0.0, np.pi]))
    assert np.all(np.sum(top.n * top.rho, axis=-1) > 0)
    np.testing.assert_allclose(g.x2, -g.curvature, rtol=1e-12)
    np.testing.assert_allclose(g.x11, g.curvature**2, rtol=1e-12)


def test_derivatives_by_finite_differences(geometry):
    """kappa = dtau/ds, s' = |drho/dphi|, s'' = d s'/dphi, xi = dkappa/ds, by central differences
    of the exact closed form (a second, independent method)."""
    h = 1e-5
    phi = np.linspace(0.05, 6.2, 41)
    g = geometry.exact(phi)
    gp, gm = geometry.exact(phi + h), geometry.exact(phi - h)
    drho = (gp.rho - gm.rho) / (2 * h)
    np.testing.assert_allclose(np.linalg.norm(drho, axis=-1), g.ds, rtol=1e-8)
    np.testing.assert_allclose((gp.ds - gm.ds) / (2 * h), g.dds, atol=1e-8 * np.max(g.ds))
    ds_dphi = g.ds[:, None]
    kappa_fd = (gp.tau - gm.tau) / (2 * h) / ds_dphi
    np.testing.assert_allclose(kappa_fd, g.kappa, atol=1e-6 * np.max(np.abs(g.kappa)))
    xi_fd = (gp.kappa - gm.kappa) / (2 * h) / ds_dphi
    np.testing.assert_allclose(xi_fd, g.xi, atol=1e-5 * np.max(np.abs(g.xi)))
    np.testing.assert_allclose((gp.s - gm.s) / (2 * h), g.ds, rtol=1e-8)


def test_perimeter_by_quadrature_of_raw_curve(params, geometry):
    """Polyline length of the raw curve rho(vartheta), Richardson-extrapolated (O(h^2) error)."""

    def polyline(n: int) -> float:
        vt = np.linspace(0.0, 2 * np.pi, n + 1)
        pts = params.rim.offset_point(vt, params.effective_radius)
        return float(np.sum(np.linalg.norm(np.diff(pts, axis=0), axis=-1)))

    l1, l2 = polyline(20000), polyline(40000)
    assert geometry.perimeter == pytest.approx((4 * l2 - l1) / 3, rel=1e-11)
    assert geometry.s(2 * np.pi) == pytest.approx(geometry.perimeter, rel=1e-14)


def test_half_turn_symmetry(geometry):
    a, b = geometry.evaluate(PHI), geometry.evaluate(PHI + np.pi)
    np.testing.assert_allclose(b.rho, -a.rho, atol=1e-14)
    np.testing.assert_allclose(b.tau, -a.tau, atol=1e-12)
    np.testing.assert_allclose(b.ds, a.ds, rtol=1e-12)
    np.testing.assert_allclose(b.curvature, a.curvature, rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(b.s - a.s, geometry.perimeter / 2, rtol=1e-12)


def test_phi_angle_definition_and_inverse(geometry):
    g = geometry.evaluate(PHI)
    angle = np.arctan2(g.rho[:, 0], g.rho[:, 1])
    np.testing.assert_allclose(np.angle(np.exp(1j * (angle - PHI))), 0.0, atol=1e-12)
    np.testing.assert_allclose(geometry.phi_of_s(g.s), PHI, atol=1e-12)
    assert np.all(g.ds > 0)


def test_waists_are_concave(geometry):
    g = geometry.evaluate(np.array([0.0, np.pi / 2, np.pi]))
    assert g.curvature[0] < 0 and g.curvature[2] < 0 and g.curvature[1] > 0
