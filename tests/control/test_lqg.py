import numpy as np
from scipy.linalg import solve_discrete_are

from walker.control import LipmModel, design_lqr, make_kalman_filter, omega_for_height

OMEGA = omega_for_height(1.0)
RICCATI_TOL = 1e-9
KALMAN_TOL = 1e-9


def test_lqr_gain_is_the_discrete_riccati_solution_and_the_loop_is_stable():
    m = LipmModel.create(OMEGA, 0.005)
    g = design_lqr(m, (1.0, 50.0, 100.0), 1.0)
    a, b, q, r = g.a_aug, g.b_aug, np.diag([1.0, 50.0, 100.0]), np.array([[1.0]])
    p = g.p
    residual = a.T @ p @ a - p - a.T @ p @ b @ np.linalg.solve(r + b.T @ p @ b, b.T @ p @ a) + q
    assert np.max(np.abs(residual)) < RICCATI_TOL * np.max(np.abs(p))
    np.testing.assert_allclose(g.k, np.linalg.solve(r + b.T @ p @ b, b.T @ p @ a), atol=1e-12)
    assert np.all(np.abs(g.closed_loop_eigenvalues()) < 1.0)
    # the augmented system integrates the DCM error: x_i += dt * e_zeta
    assert a[2, 1] == 0.005 and a[2, 2] == 1.0 and a[2, 0] == 0.0


def test_open_loop_lipm_is_unstable_so_the_feedback_is_what_stabilises_it():
    m = LipmModel.create(OMEGA, 0.005)
    assert np.max(np.abs(np.linalg.eigvals(m.a_discrete))) > 1.0


def test_kalman_filter_covariance_converges_to_the_steady_state_riccati_solution():
    m = LipmModel.create(OMEGA, 0.005)
    q_std, r_std = 0.001, 0.02
    kf = make_kalman_filter(m, q_std, r_std, np.zeros(2), 0.1)
    for _ in range(3000):
        kf.predict(u=np.array([[0.0]]))
        kf.update(np.zeros((2, 1)))
    # the filter's prior covariance solves the dual (estimation) Riccati equation
    p_prior = solve_discrete_are(
        m.a_discrete.T, np.eye(2), np.eye(2) * q_std**2, np.eye(2) * r_std**2
    )
    kf.predict(u=np.array([[0.0]]))
    np.testing.assert_allclose(kf.P, p_prior, rtol=1e-6, atol=KALMAN_TOL)
