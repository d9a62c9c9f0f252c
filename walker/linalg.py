"""Small dense solves on the control path: ``np.linalg.solve``'s answer without its overhead.

``np.linalg.solve`` wraps one LAPACK ``gesv`` call (numpy's ``_umath_linalg`` gufunc) in input
checks and an ``np.errstate`` block that together cost 3-4 times the solve itself on the 2x2 to
8x8 systems the planners and the stabilizer solve every tick (about 4 against 1.5 us here).
``solve`` calls the same gufunc directly, so its answer is the same to the bit; a singular
matrix, which numpy's gufunc answers with NaN (and a RuntimeWarning, which ``np.linalg.solve``'s
``errstate`` would have turned into the error), is handed to ``np.linalg.solve`` so that it raises
``LinAlgError`` as it would from the start. Only float64 arrays (a square matrix, and a vector or a matrix of
right-hand sides) are taken, as every caller here has them.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

try:  # numpy's own solver gufuncs (what np.linalg.solve calls)
    from numpy.linalg import _umath_linalg

    _SOLVE1, _SOLVE = _umath_linalg.solve1, _umath_linalg.solve
except (ImportError, AttributeError):  # pragma: no cover - a numpy without them: its public call
    _SOLVE1 = _SOLVE = None

__all__ = ["solve"]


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
