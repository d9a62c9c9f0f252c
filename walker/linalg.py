"""Small dense solves on the control path: ``np.linalg.solve``'s and ``np.linalg.lstsq``'s
answers without their overhead.

``np.linalg.solve`` wraps one LAPACK ``gesv`` call (numpy's ``_umath_linalg`` gufunc) in input
checks and an ``np.errstate`` block that together cost 3-4 times the solve itself on the 2x2 to
8x8 systems the planners and the stabilizer solve every tick (about 4 against 1.5 us here).
``solve`` calls the same gufunc directly, so its answer is the same to the bit; a singular
matrix, which numpy's gufunc answers with NaN (and a RuntimeWarning, which ``np.linalg.solve``'s
``errstate`` would have turned into the error), is handed to ``np.linalg.solve`` so that it raises
``LinAlgError`` as it would from the start. Only float64 arrays (a square matrix, and a vector or a matrix of
right-hand sides) are taken, as every caller here has them. ``least_norm`` does the same for
``np.linalg.lstsq``'s ``gelsd`` (the humanoid's contact inverse dynamics, every tick).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

try:  # numpy's own solver gufuncs (what np.linalg.solve calls)
    from numpy.linalg import _umath_linalg

    _SOLVE1, _SOLVE = _umath_linalg.solve1, _umath_linalg.solve
    _LSTSQ = _umath_linalg.lstsq
except (ImportError, AttributeError):  # pragma: no cover - a numpy without them: its public call
    _SOLVE1 = _SOLVE = _LSTSQ = None

__all__ = ["least_norm", "solve"]


def solve(a: NDArray[np.float64], b: NDArray[np.float64]) -> NDArray[np.float64]:
    """``np.linalg.solve(a, b)``, bit for bit, for a float64 (n, n) ``a`` and (n,) or (n, k) ``b``.

    Raises:
        numpy.linalg.LinAlgError: ``a`` is singular (as ``np.linalg.solve`` raises it).
    """
    gufunc = _SOLVE1 if b.ndim == 1 else _SOLVE
    if gufunc is None:  # pragma: no cover
        return np.linalg.solve(a, b)
    x = gufunc(a, b, signature="dd->d")
    if x.flat[0] != x.flat[0]:  # NaN: numpy fills the whole answer so when gesv fails
        return np.linalg.solve(a, b)  # raises LinAlgError("Singular matrix")
    return x


def least_norm(a: NDArray[np.float64], b: NDArray[np.float64], rcond: float) -> NDArray[np.float64]:
    """``np.linalg.lstsq(a, b, rcond)[0]`` for a float64 (m, n) ``a`` and (m,) ``b``, bit for bit:
    the same LAPACK ``gelsd`` call (numpy's ``_umath_linalg`` gufunc) without the wrapper's
    checks. A failed solve (NaN) is handed to ``np.linalg.lstsq``, which raises ``LinAlgError``."""
    if _LSTSQ is None:  # pragma: no cover - a numpy without the gufunc
        return np.linalg.lstsq(a, b, rcond=rcond)[0]
    x = _LSTSQ(a, b[:, None], rcond, signature="ddd->ddid")[0][:, 0]
    if x[0] != x[0]:
        return np.linalg.lstsq(a, b, rcond=rcond)[0]
    return x
