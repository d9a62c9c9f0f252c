import numpy as np
from scipy.linalg import solve_discrete_are

from walker.control import (
    LipmModel,
    design_lqr,
    make_kalman_filter,
    omega_for_height,
)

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


def test_a_design_asked_again_is_the_riccati_solve_bit_for_bit_and_read_only():
    from walker.control.lqg import augmented_system

    model = LipmModel.create(omega_for_height(0.8), 0.005)
    q, r = (1.0, 50.0, 100.0), 100.0
    first, again = design_lqr(model, q, r), design_lqr(model, q, r)
    a, b = augmented_system(model)
    p = solve_discrete_are(a, b, np.diag(q), np.array([[r]]))
    k = np.linalg.solve(np.array([[r]]) + b.T @ p @ b, b.T @ p @ a)
    for gains in (first, again):
        assert gains.k.tobytes() == k.tobytes() and gains.p.tobytes() == p.tobytes()
        assert not gains.k.flags.writeable and not gains.p.flags.writeable


def test_the_estimator_is_filterpys_two_filters_to_the_bit_through_transient_and_steady_state():
    """``DcmEstimator`` (its transient both planes at once, then the steady pair) against two
    plain filterpy filters predicting and updating per plane, over the covariance's
    convergence (about 190 ticks) and beyond."""
    from walker.control.estimator import DcmEstimator

    m = LipmModel.create(OMEGA, 0.005)
    start = np.array([0.01, -0.02])
    estimator = DcmEstimator(m, 0.001, 0.02, start, 0.1)
    plain = [make_kalman_filter(m, 0.001, 0.02, np.array([s, s]), 0.1) for s in start]
    _assert_filterpy_s(estimator, plain, np.random.default_rng(2), 400)
    assert estimator.steady == [True, True]


def _assert_filterpy_s(estimator, plain, rng, ticks: int, each_tick=None) -> None:
    """``estimator``'s estimates are the ``plain`` filterpy filters' (one a plane) to the bit,
    tick for tick over ``ticks`` random measurements and inputs; ``each_tick()`` after each."""
    for tick in range(ticks):
        com, dcm, u = rng.normal(scale=0.05, size=(3, 2))
        got = estimator.update(com, dcm, None if tick == 0 else u)
        for i, kf in enumerate(plain):
            if tick:
                kf.predict(u=np.array([[u[i]]]))
            kf.update(np.array([[com[i]], [dcm[i]]]), H=kf.H)
            assert got[i].tobytes() == kf.x[:, 0].tobytes(), (tick, i)
        if each_tick is not None:
            each_tick()


def test_a_second_estimator_on_the_model_takes_the_remembered_recursion_and_is_filterpy_s():
    """The covariance recursion is remembered by its exact inputs (``_recursion``): a second
    estimator on the same model gets the first one's read-only gains and covariances, and both
    are two plain filterpy filters to the bit."""
    from walker.control.estimator import DcmEstimator

    m = LipmModel.create(OMEGA, 0.005)
    start = np.array([0.03, 0.01])
    gains = []
    for seed in (5, 6):
        estimator = DcmEstimator(m, 0.0013, 0.017, start, 0.07)
        plain = [make_kalman_filter(m, 0.0013, 0.017, np.array([s, s]), 0.07) for s in start]
        ticks = []
        _assert_filterpy_s(
            estimator, plain, np.random.default_rng(seed), 250,
            lambda e=estimator, t=ticks: t.append(e.filters[0].K),
        )  # fmt: skip
        gains.append(ticks)
    assert all(a is b and not a.flags.writeable for a, b in zip(*gains, strict=True))
