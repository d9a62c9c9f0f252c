import numpy as np
import pytest

from walker.control.lipm import omega_for_height
from walker.planning import com_eq5, solve_com_phase, zmp_at, zmp_segments

OMEGA = omega_for_height(1.0)
EXACT = 1e-10
FD_TOL = 1e-5  # central differences with h = 1e-4 s


def test_zmp_is_constant_in_single_support_and_ramps_linearly_in_double_support():
    p0, p1 = np.array([0.2, 0.05]), np.array([0.4, -0.05])
    t = np.array([0.0, 0.3, 0.79, 0.8, 0.9, 0.99])
    p = zmp_at(t, p0, p1, 0.8, 0.2)
    np.testing.assert_allclose(p[:4], np.tile(p0, (4, 1)))
    np.testing.assert_allclose(
        p[4], p0 + 0.5 * (p1 - p0), atol=1e-15
    )  # eq. (4): SL (t - Tss) / Tds
    np.testing.assert_allclose(p[5], p0 + 0.95 * (p1 - p0), atol=1e-15)
    assert len(zmp_segments(p0, p1, 1.0, 0.0)) == 1


def test_single_segment_com_is_eq5_and_meets_both_boundary_values():
    p, x0, xf = np.array([0.2, -0.05]), np.array([0.1, -0.02]), np.array([0.3, 0.01])
    ph = solve_com_phase(3.0, zmp_segments(p, p, 1.0, 0.0), x0, xf, OMEGA)
    t = np.linspace(3.0, 4.0 - 1e-9, 101)
    _, x, _ = ph.evaluate(t)
    for i in range(2):
        np.testing.assert_allclose(
            x[:, i], com_eq5(t, p[i], x0[i], xf[i], 3.0, 4.0, OMEGA), atol=EXACT
        )
    np.testing.assert_allclose(x[0], x0, atol=EXACT)
    np.testing.assert_allclose(ph.evaluate(np.array([4.0]))[1][0], xf, atol=EXACT)


@pytest.mark.parametrize("dsd", [0.0, 0.2])
def test_com_obeys_the_lipm_and_its_velocity_is_the_analytic_derivative(dsd):
    p0, p1 = np.array([0.0, 0.05]), np.array([0.2, -0.05])
    ph = solve_com_phase(
        0.0,
        zmp_segments(p0, p1, 1.0 - dsd, dsd),
        np.array([-0.1, 0.0]),
        np.array([0.1, 0.0]),
        OMEGA,
    )
    h = 1e-4
    t = np.array([0.1, 0.5, 0.7, 0.85, 0.95])
    zmp, x, v = ph.evaluate(t)
    xp, xm = ph.evaluate(t + h)[1], ph.evaluate(t - h)[1]
    np.testing.assert_allclose((xp - xm) / (2 * h), v, atol=FD_TOL)
    acc = (xp - 2 * x + xm) / h**2
    np.testing.assert_allclose(acc, OMEGA**2 * (x - zmp), atol=1e-3)  # eq. (1)
    if dsd:  # position and velocity continuous across the single/double-support knot
        knot = 1.0 - dsd
        a, b = ph.evaluate(np.array([knot - 1e-9])), ph.evaluate(np.array([knot + 1e-9]))
        np.testing.assert_allclose(a[1], b[1], atol=1e-7)
        np.testing.assert_allclose(a[2], b[2], atol=1e-6)
