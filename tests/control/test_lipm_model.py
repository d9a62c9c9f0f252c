import numpy as np

from walker.control import LipmModel, omega_for_height
from walker.control.lipm import add_column_times_row

OMEGA = omega_for_height(1.0)
EXACT = 1e-12


def test_discrete_lipm_matches_the_closed_form_solution_for_a_constant_zmp():
    dt = 0.005
    m = LipmModel.create(OMEGA, dt)
    p, x0, z0 = 0.1, 0.02, 0.15
    state = np.array([x0, z0])
    for _ in range(100):
        state = m.a_discrete @ state + m.b_discrete[:, 0] * p
    t = 100 * dt
    zeta = p + (z0 - p) * np.exp(OMEGA * t)  # eq. (3): zeta' = w (zeta - p)
    # x' = w (zeta - x): x = p + (z0 - p) sinh(wt) + (x0 - p) e^{-wt}
    x = p + (z0 - p) * np.sinh(OMEGA * t) + (x0 - p) * np.exp(-OMEGA * t)
    np.testing.assert_allclose(state, [x, zeta], atol=1e-10)


def test_a_push_acceleration_moves_only_the_dcm_in_the_continuous_model():
    m = LipmModel.create(OMEGA, 0.001)
    np.testing.assert_allclose(m.a_continuous, [[-OMEGA, OMEGA], [0.0, OMEGA]], atol=EXACT)
    np.testing.assert_allclose(m.b_continuous[:, 0], [0.0, -OMEGA], atol=EXACT)
    np.testing.assert_allclose(m.e_continuous[:, 0], [0.0, 1.0 / OMEGA], atol=EXACT)


def test_the_remembered_matrix_exponential_is_scipys_to_the_bit_and_a_private_copy():
    from scipy.linalg import expm

    from walker.control.lipm import exact_expm

    a = np.array([[0.0, 1.0], [OMEGA**2, 0.0]]) * 0.001
    first, second = exact_expm(a), exact_expm(a.copy())
    assert first.tobytes() == second.tobytes() == expm(a).tobytes()
    first[0, 0] = 7.0  # each caller's own array: the remembered one is not changed
    assert exact_expm(a).tobytes() == second.tobytes()
    assert exact_expm(-a).tobytes() == expm(-a).tobytes()  # other bits, another answer


def test_a_column_times_a_row_added_in_floats_is_the_broadcast_to_the_bit() -> None:
    rng = np.random.default_rng(7)
    for _ in range(3000):
        x = rng.standard_normal((2, 2)) * 10.0 ** rng.integers(-6, 3, (2, 2))
        column = rng.standard_normal((2, 1)) * 10.0 ** rng.integers(-6, 1)
        row = rng.standard_normal(2)
        want = x.copy()
        want += column * row  # the broadcast the estimator and the tracker replaced
        got = x.copy()
        add_column_times_row(got, (float(column[0, 0]), float(column[1, 0])), row)
        assert np.array_equal(got.view(np.int64), want.view(np.int64))
