"""LQG tracking control: a Kalman filter (filterpy) and an LQR with a DCM-error integrator.

Per plane, the tracking error e = [x - x_des, zeta - zeta_des] of the LIPM (eq. 3) obeys the same
discrete dynamics as the state, with input u = p - p_ref (the reference itself satisfies eq. 3).
The LQR acts on the error augmented with the integral of the DCM error, x_i:

    [e; x_i]_{k+1} = [[Ad, 0], [dt C, 1]] [e; x_i]_k + [Bd; 0] u_k,   C = [0, 1]

and u = -K [x_est - x_des; x_i] is added to the reference ZMP. K is the discrete Riccati solution
(scipy ``solve_discrete_are``), computed once.
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray
from scipy.linalg import solve_discrete_are

from walker.control.lipm import LipmModel

if TYPE_CHECKING:  # filterpy's package imports scipy.stats and scipy.ndimage (2-3 s here): it is
    # imported where a filter is made, so that a command that stops at bad input never loads it
    from filterpy.kalman import KalmanFilter

__all__ = ["LqrGains", "design_lqr", "kalman_matrices", "make_kalman_filter", "augmented_system"]


def augmented_system(model: LipmModel) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """The error system with the DCM integrator appended: (A_aug 3x3, B_aug 3x1)."""
    a = np.zeros((3, 3))
    a[:2, :2] = model.a_discrete
    a[2, 1] = model.dt
    a[2, 2] = 1.0
    b = np.zeros((3, 1))
    b[:2] = model.b_discrete
    return a, b


@dataclass(frozen=True)
class LqrGains:
    """State-feedback gain K (1x3) on [com error, dcm error, dcm-error integral] and its Riccati P."""

    k: NDArray[np.float64]
    p: NDArray[np.float64]
    a_aug: NDArray[np.float64]
    b_aug: NDArray[np.float64]

    def closed_loop_eigenvalues(self) -> NDArray[np.complex128]:
        return np.linalg.eigvals(self.a_aug - self.b_aug @ self.k)


def design_lqr(model: LipmModel, q_diag: tuple[float, float, float], r: float) -> LqrGains:
    """Discrete infinite-horizon LQR for the augmented error system.

    Args:
        model: the discretised LIPM.
        q_diag: weights on (COM error^2, DCM error^2, integral^2).
        r: weight on the ZMP offset^2.
    """
    a, b = augmented_system(model)
    k, p = _riccati(a.tobytes(), b.tobytes(), tuple(map(float, q_diag)), float(r))
    return LqrGains(k, p, a, b)


@functools.lru_cache(maxsize=16)
def _riccati(
    a_bytes: bytes, b_bytes: bytes, q_diag: tuple[float, ...], r: float
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """K and P of ``design_lqr`` for the system whose (3, 3) and (3, 1) matrices have these
    bytes, read-only: every walk of a push search or map asks for the same ones, and the Riccati
    solve costs from 0.3 ms to 20 ms (when OpenBLAS's threads wait for a busy core)."""
    a = np.frombuffer(a_bytes).reshape(3, 3)
    b = np.frombuffer(b_bytes).reshape(3, 1)
    q = np.diag(q_diag)
    rr = np.array([[r]])
    p = solve_discrete_are(a, b, q, rr)
    k = np.linalg.solve(rr + b.T @ p @ b, b.T @ p @ a)
    k.flags.writeable = p.flags.writeable = False
    return k, p


def make_kalman_filter(
    model: LipmModel,
    process_noise_std: float,
    measurement_noise_std: float,
    initial_state: NDArray[np.float64],
    initial_std: float,
    inverse: Callable[[NDArray[np.float64]], NDArray[np.float64]] | None = None,
) -> KalmanFilter:
    """A filterpy Kalman filter on [x, zeta] of one plane, measuring both, driven by the ZMP.

    Args:
        model: the discretised LIPM (F = Ad, B = Bd).
        process_noise_std: std of the per-tick state disturbance on both states [m].
        measurement_noise_std: std of the COM and DCM measurement noise [m].
        initial_state: [x, zeta] at start [m].
        initial_std: std of the initial state estimate [m].
        inverse: the matrix inverse the filter uses (``KalmanFilter.inv``); default
            ``np.linalg.inv``.
    """
    from filterpy.kalman import KalmanFilter

    kf = KalmanFilter(dim_x=2, dim_z=2, dim_u=1)
    if inverse is not None:
        kf.inv = inverse
    for name, value in kalman_matrices(
        model, process_noise_std, measurement_noise_std, initial_state, initial_std
    ).items():
        setattr(kf, name, value)
    return kf


def kalman_matrices(
    model: LipmModel,
    process_noise_std: float,
    measurement_noise_std: float,
    initial_state: NDArray[np.float64],
    initial_std: float,
) -> dict[str, NDArray[np.float64]]:
    """``make_kalman_filter``'s filter matrices and initial state, by filterpy's attribute
    names (F, B, H, Q, R, P and x, a column as filterpy wants it); the arguments are its."""
    return {
        "F": model.a_discrete.copy(),
        "B": model.b_discrete.copy(),
        "H": np.eye(2),
        "Q": np.eye(2) * process_noise_std**2,
        "R": np.eye(2) * measurement_noise_std**2,
        "P": np.eye(2) * initial_std**2,
        "x": np.asarray(initial_state, dtype=float).reshape(2, 1),
    }
