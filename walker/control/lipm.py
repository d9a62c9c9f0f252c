"""The LIPM in DCM form (eq. 3) and its exact discretisation at the control period."""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.linalg import expm

__all__ = ["GRAVITY", "LipmModel", "add_column_times_row", "exact_expm", "omega_for_height"]

GRAVITY = 9.81  # [m/s^2]


def omega_for_height(com_height: float, gravity: float = GRAVITY) -> float:
    """Natural frequency sqrt(g / z) of the LIPM [1/s] (eq. 1 with zddot = 0)."""
    return float(np.sqrt(gravity / com_height))


def exact_expm(a: NDArray[np.float64]) -> NDArray[np.float64]:
    """``scipy.linalg.expm(a)`` of a float64 matrix, remembered by ``a``'s exact bits (a new,
    writable copy each call).

    Every walk discretises the same few matrices (the controller's LIPM, the lipm backend's),
    and scipy's Pade step calls a threaded LAPACK solve that takes milliseconds on a busy
    host for a 4x4 matrix (18 us with one thread): a tenth of a reduced-model walk, each run of
    a search. The same bits in give the same bits out, so the answer is scipy's first one.
    """
    a = np.ascontiguousarray(a, dtype=np.float64)
    return _expm_of_bits(a.shape, a.tobytes()).copy()


@functools.lru_cache(maxsize=16)
def _expm_of_bits(shape: tuple[int, ...], data: bytes) -> NDArray[np.float64]:
    result = expm(np.frombuffer(data, dtype=np.float64).reshape(shape))
    result.setflags(write=False)  # shared by every caller: each gets a copy
    return result


@dataclass(frozen=True)
class LipmModel:
    """d/dt [x, zeta] = A [x, zeta] + B p + E a (eq. 3), per plane.

    ``a`` is an external horizontal acceleration (a push F / m): it enters the COM acceleration,
    so the DCM rate gets a / omega and the COM position none.

    Attributes:
        omega: natural frequency [1/s].
        dt: sampling period of the discrete matrices [s].
        a_continuous, b_continuous, e_continuous: eq. (3) matrices.
        a_discrete, b_discrete, e_discrete: exact zero-order-hold discretisation (matrix exponential).
    """

    omega: float
    dt: float
    a_continuous: NDArray[np.float64]
    b_continuous: NDArray[np.float64]
    e_continuous: NDArray[np.float64]
    a_discrete: NDArray[np.float64]
    b_discrete: NDArray[np.float64]
    e_discrete: NDArray[np.float64]

    @classmethod
    def create(cls, omega: float, dt: float) -> LipmModel:
        a = np.array([[-omega, omega], [0.0, omega]])  # eq. (3)
        b = np.array([[0.0], [-omega]])
        e = np.array([[0.0], [1.0 / omega]])
        # Van Loan: expm([[A, [B E]], [0, 0]] dt) = [[Ad, [Bd Ed]], [0, I]].
        big = np.zeros((4, 4))
        big[:2, :2] = a
        big[:2, 2:3] = b
        big[:2, 3:4] = e
        phi = exact_expm(big * dt)
        return cls(omega, dt, a, b, e, phi[:2, :2], phi[:2, 2:3], phi[:2, 3:4])


def add_column_times_row(
    x: NDArray[np.float64], column: tuple[float, float], row: NDArray[np.float64]
) -> None:
    """``x += column[:, None] * row`` for a (2, 2) ``x`` (a discrete input matrix's (2, 1)
    column times both planes' input as a row), each entry's product and sum in floats: the
    broadcast's rounding to the bit, at half its cost on arrays this small."""
    b0, b1 = column
    u0, u1 = row.tolist()
    (x00, x01), (x10, x11) = x.tolist()
    x[0, 0] = x00 + b0 * u0
    x[0, 1] = x01 + b0 * u1
    x[1, 0] = x10 + b1 * u0
    x[1, 1] = x11 + b1 * u1
