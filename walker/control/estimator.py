"""The state estimator: one Kalman filter per plane on the LIPM's [COM, DCM] (eq. 3).

Its explicit state is the two filters (each plane's state and covariance, held as filterpy's
``KalmanFilter`` holds them, ``_PlaneFilter``), whether each covariance has converged bit for
bit, and the per-tick input and measurement columns it fills in place; once both covariances
have converged, both planes' state in one array (``_steady``).

filterpy is the reference it reproduces to the bit (``walker.control.lqg.make_kalman_filter``,
the tests), not code it runs: every step here is its own (the covariance recursion, the steady
pair) or filterpy's steady-state calls written out, and filterpy's package imports
scipy.stats (about 0.6 s, most of a reduced-model search's time).
"""

from __future__ import annotations

import functools
from typing import NamedTuple

import numpy as np
from numpy.linalg import _umath_linalg
from numpy.typing import NDArray

from walker.control.lipm import LipmModel, add_column_times_row
from walker.control.lqg import kalman_matrices

__all__ = ["DcmEstimator"]


class DcmEstimator:
    """The sagittal and lateral Kalman filters of the COM and DCM, driven by the CMP.

    Args:
        model: the discrete LIPM the filters predict with.
        process_noise_std, measurement_noise_std, initial_std: ``controller.*``.
        start: the point both planes' COM and DCM start at [m], (2,).
    """

    def __init__(
        self,
        model: LipmModel,
        process_noise_std: float,
        measurement_noise_std: float,
        start: NDArray[np.float64],
        initial_std: float,
    ) -> None:
        # The two planes' filters run the same covariance recursion (``_covariance``).
        self.filters = [
            _PlaneFilter(
                model,
                process_noise_std,
                measurement_noise_std,
                np.array([start[i], start[i]]),
                initial_std,
            )
            for i in range(2)
        ]
        # Per filter: whether its covariance has converged bit for bit (then the steady-state
        # calls take over), and its last posterior covariance's bytes.
        self.steady = [False, False]
        self._posterior: list[bytes | None] = [None, None]
        # the filter input u (1, 1) and measurement z (2, 1) columns, filled in place each tick
        self._u_column = np.zeros((1, 1))
        self._z_column = np.zeros((2, 1))
        # Both planes converged (``_SteadyPair``), None during the transient
        self._steady: _SteadyPair | None = None
        # the transient's predicting ticks, both planes as one pair with each tick's gain
        self._transient: _SteadyPair | None = None
        # the covariance recursion's rows (``_recursion``) and the row of the last tick
        self._sequence: _Sequence | None = None
        self._row = -1
        # what the covariance recursion depends on besides the covariance (``_recursion``)
        first = self.filters[0]
        self._recursion_key = (
            *(np.ascontiguousarray(a, dtype=float).tobytes() for a in
              (first.F, first.H, first.R, first.Q, first._I)),
            float(first._alpha_sq),
        )  # fmt: skip

    def update(
        self,
        com: NDArray[np.float64],
        dcm: NDArray[np.float64],
        u_prev: NDArray[np.float64] | None,
    ) -> NDArray[np.float64]:
        """Predict with the CMP ``u_prev`` that drove the COM over the last period (None: the
        first tick, no prediction), correct with the measured ``com`` and ``dcm``. Returns the
        estimate (plane, [COM, DCM]), a new array."""
        if u_prev is not None and (self._steady is not None or self._start_steady()):
            return self._steady.update(com, dcm, u_prev)
        steady, posteriors = self.steady, self._posterior
        predict = u_prev is not None
        if predict and not (steady[0] or steady[1]):
            return self._transient_step(com, dcm, u_prev)
        if self._transient is not None:  # a tick without input mid-transient: the pair's states
            self._hand_back()
        est = np.empty((2, 2))
        u_column, z_column = self._u_column, self._z_column
        if not (predict and steady[0]):  # both planes' covariance: one recursion (see _covariance)
            self._covariance(predict)
        for i, kf in enumerate(self.filters):
            z_column[0, 0] = com[i]
            z_column[1, 0] = dcm[i]
            if predict:
                u_column[0, 0] = u_prev[i]
            if predict and steady[i]:
                # The covariance recursion has reached its fixed point: filterpy's steady-state
                # calls compute x exactly as predict/update would, with the same K.
                kf.steady_step(u_column, z_column)
            else:
                # filterpy's predict and update of x (``dot`` on the (2, 1) columns, here
                # ndarray.dot), with the gain _covariance has just set
                x = kf.F.dot(kf.x) + kf.B.dot(u_column) if predict else kf.x
                kf.x = x + kf.K.dot(z_column - kf.H.dot(x))
            if predict and not steady[i]:
                # P, K and S do not depend on the data: a posterior P equal bit for bit to the
                # last tick's is a fixed point, and every later tick would repeat it.
                posterior = kf.P.tobytes()
                steady[i] = posterior == posteriors[i]
                posteriors[i] = posterior
            est[i] = kf.x[:, 0]
        return est

    def _transient_step(
        self, com: NDArray[np.float64], dcm: NDArray[np.float64], u_prev: NDArray[np.float64]
    ) -> NDArray[np.float64]:
        """A predicting tick of the transient, both planes at once: the covariance recursion
        (``_covariance``), then filterpy's predict and update of ``x`` with its new gain as one
        ``_SteadyPair`` step (the same products as filterpy's per plane, see ``_SteadyPair``)
        with that gain. The filters' own states are written back once a covariance converges
        (the per-plane calls and the steady pair take them from there)."""
        pair = self._transient_pair(self._covariance(True))
        est = pair.update(com, dcm, u_prev)
        self._check_fixed_point()
        if self.steady[0]:  # the per-plane calls and the steady pair go on from here
            self._hand_back()
        return est

    def _covariance(self, predict: bool) -> NDArray[np.float64]:
        """filterpy's covariance recursion once for both planes: the same model and initial
        covariance make the same ``P`` and ``K`` every tick, read from the sequence
        ``_recursion`` computes in one call (a new one from the current ``P`` when a tick
        does not predict, or at the sequence's end). Sets both filters' ``K`` and ``P`` (read
        only); returns ``K`` reversed in both axes (as ``_SteadyPair`` holds it)."""
        sequence, row = self._sequence, self._row + 1
        if sequence is None or not predict or row == len(sequence.gains):
            first = self.filters[0]
            sequence = self._sequence = _recursion(self._recursion_key, first.P.tobytes(), predict)
            row = 0
        self._row = row
        k, p = sequence.gains[row], sequence.covariances[row]
        for kf in self.filters:
            kf.K, kf.P = k, p
        return sequence.reversed_gains[row]

    def steady_pair(self) -> _SteadyPair | None:
        """The pair whose state the caller's kernel steps this tick (``_SteadyPair.constants``
        and ``state``, as ``walker.control.tick_kernels`` does), or None: before the first tick,
        or once the planes have converged to gains that differ (``update`` steps them then).

        Once both covariances have converged to the same gain, both planes' steady state (made
        here, as ``update`` would make it). During the transient, this predicting tick's: the
        covariance recursion steps (``_covariance``, the filters' ``K``, ``P`` and ``steady``
        as ``update`` sets them) and the pair of the transient holds this tick's gain, so a
        call stands for one predicting tick, which the caller then steps. The floats are
        ``update``'s: the kernel's step is ``_SteadyPair.update``'s with that gain.
        """
        if self._steady is None and not self._start_steady():
            if self._sequence is None or all(self.steady):
                return None
            k = self._covariance(True)
            pair = self._transient_pair(k)
            pair.constants[2] = self.filters[0].K
            self._check_fixed_point()
            return pair
        return self._steady

    def _transient_pair(self, gain: NDArray[np.float64]) -> _SteadyPair:
        """The transient's pair (both planes, made from the filters' states once) with this
        tick's ``gain`` reversed in both axes."""
        pair = self._transient
        if pair is None:  # the filters' states, F, H and B, once
            pair = self._transient = _SteadyPair(*self.filters)
        pair._k = gain
        return pair

    def _check_fixed_point(self) -> None:
        """Whether this predicting tick's posterior covariance is the last one's bit for bit
        (both filters hold the same P): then each later tick would repeat it."""
        steady, posteriors = self.steady, self._posterior
        posterior = self.filters[0].P.tobytes()
        for i in range(2):
            steady[i] = posterior == posteriors[i]
            posteriors[i] = posterior

    def _start_steady(self) -> bool:
        """Hand both planes to one ``_SteadyPair`` once both covariances have converged to the
        same gain (they run the same recursion). Returns whether it did."""
        if not all(self.steady):
            return False
        if self._transient is not None:  # stepped by the caller's kernel since its last tick
            self._hand_back()
        first, second = self.filters
        same = all(
            np.array_equal(getattr(first, m), getattr(second, m)) for m in ("F", "B", "H", "K")
        )
        if same:
            self._steady = _SteadyPair(first, second)
        return same

    def _hand_back(self) -> None:
        """The transient pair's state back into the filters' own (the per-plane calls and the
        steady pair go on from there)."""
        x = self._transient.state  # (rows DCM, COM; a column a plane)
        first, second = self.filters
        first.x = np.array([[x[1, 0]], [x[0, 0]]])
        second.x = np.array([[x[1, 1]], [x[0, 1]]])
        self._transient = None


class _PlaneFilter:
    """One plane's Kalman filter on [x, zeta], as ``make_kalman_filter`` makes filterpy's
    ``KalmanFilter`` (the same attributes and initial values; K zero until the first update),
    without filterpy: the estimator runs the steps itself.

    Args:
        model: the discretised LIPM (F = Ad, B = Bd).
        process_noise_std, measurement_noise_std, initial_std: as ``make_kalman_filter``'s [m].
        initial_state: [x, zeta] at start [m], (2,).
    """

    def __init__(
        self,
        model: LipmModel,
        process_noise_std: float,
        measurement_noise_std: float,
        initial_state: NDArray[np.float64],
        initial_std: float,
    ) -> None:
        matrices = kalman_matrices(
            model, process_noise_std, measurement_noise_std, initial_state, initial_std
        )
        self.F, self.B, self.H = matrices["F"], matrices["B"], matrices["H"]
        self.Q, self.R, self.P, self.x = matrices["Q"], matrices["R"], matrices["P"], matrices["x"]
        self.K = np.zeros((2, 2))
        self._I = np.eye(2)
        self._alpha_sq = 1.0  # filterpy's fading memory, off

    def steady_step(self, u: NDArray[np.float64], z: NDArray[np.float64]) -> None:
        """filterpy's ``predict_steadystate(u=u)`` then ``update_steadystate(z)`` on ``x``: the
        input ``u`` (1, 1) and the measurement ``z`` (2, 1) columns, the same ``np.dot`` calls
        in the same order, with the gain ``K`` as it stands."""
        x = np.dot(self.F, self.x) + np.dot(self.B, u)
        self.x = x + np.dot(self.K, z - np.dot(self.H, x))


# the longest sequence one ``_recursion`` call computes: the transients seen take about 190
# ticks; a covariance that has not converged by then goes on in a further sequence from its last P
_MAX_ROWS = 4096


class _Sequence(NamedTuple):
    """The covariance recursion's rows from one covariance (``_recursion``): per tick, the gain
    ``K``, the posterior ``P`` (read only, the same objects for every estimator on the model)
    and ``K`` reversed in both axes (as ``_SteadyPair`` holds it)."""

    gains: tuple[NDArray[np.float64], ...]  # views of one (rows, 2, 2) array each
    covariances: tuple[NDArray[np.float64], ...]
    reversed_gains: tuple[NDArray[np.float64], ...]


@functools.lru_cache(maxsize=64)
def _recursion(key: tuple, posterior: bytes, predict: bool) -> _Sequence:
    """filterpy's covariance recursion from the (2, 2) covariance whose bytes are ``posterior``,
    tick after tick until its fixed point: the first tick predicts if ``predict``, every later
    one does (predict's ``P``, then update's ``S``, ``K`` and ``P``), with the same NumPy calls
    in the same order (the inverse ``np.linalg.inv``'s LAPACK call, to the bit). ``key`` holds
    the bytes of the filter's F, H, R, Q and identity and its alpha squared.

    It does not depend on the data: every walk on one model runs the same transient (about 190
    ticks), computed here in one call, so a push search or map computes it once. The last row is
    the first predicting one whose ``P`` is bit for bit the previous predicting row's (a fixed
    point: every later tick would repeat it), or row ``_MAX_ROWS - 1``.
    """
    f, h, r, q, eye = (np.frombuffer(b).reshape(2, 2).copy() for b in key[:5])
    alpha_sq = key[5]
    p = np.frombuffer(posterior).reshape(2, 2).copy()
    f_t, h_t = f.T, h.T  # the transposed views filterpy's ``.T`` makes
    gains, covariances = [], []
    last = None  # the last predicting row's bytes
    # np.linalg.inv's own LAPACK call and error state, once for the whole sequence
    with np.errstate(
        call=_singular, invalid="call", over="ignore", divide="ignore", under="ignore"
    ):
        for row in range(_MAX_ROWS):
            # ndarray.dot: np.dot's C function without its Python dispatch; each sum adds
            # into its left term's new array (the same rounding as ``a + b``)
            if predict or row:
                p = f.dot(p).dot(f_t)
                if alpha_sq != 1.0:  # filterpy's fading memory (times 1.0 is the same floats)
                    p = alpha_sq * p
                p += q
            pht = p.dot(h_t)
            s = h.dot(pht)
            s += r
            k = pht.dot(_inverse(s))
            i_kh = eye - k.dot(h)
            p = i_kh.dot(p).dot(i_kh.T)
            p += k.dot(r).dot(k.T)
            gains.append(k)
            covariances.append(p)
            if predict or row:
                bits = p.tobytes()
                if bits == last:
                    break
                last = bits
    stacks = np.array(gains), np.array(covariances)
    stacks += (np.ascontiguousarray(stacks[0][:, ::-1, ::-1]),)  # each gain reversed
    for a in stacks:
        a.flags.writeable = False
    return _Sequence(*(tuple(a) for a in stacks))


# np.linalg.inv's gufunc (LAPACK dgesv against the identity), its float64 loop
_inverse = _umath_linalg.inv


def _singular(err: str, flag: int) -> None:
    """np.linalg.inv's answer to a singular matrix (its error callback)."""
    raise np.linalg.LinAlgError("Singular matrix")


def _reversed(a: NDArray[np.float64]) -> NDArray[np.float64]:
    """``a`` with its rows and columns in reverse order, C-contiguous."""
    return np.ascontiguousarray(a[::-1, ::-1])


class _SteadyPair:
    """Both planes' steady-state filters as one matrix product per step, bit for bit as
    filterpy's ``predict_steadystate`` and ``update_steadystate`` per plane.

    filterpy computes ``x = F x + B u`` and ``x = x + K (z - H x)`` with ``dot`` on a (2, 1)
    column, which OpenBLAS forms per row as ``fma(a_0, x_0, a_1 x_1)``. A (2, 2) product of two
    C-contiguous matrices forms each entry as ``fma(a_1, b_1, a_0 b_0)`` instead: with the
    states in reverse order ([DCM, COM] by rows, one column a plane) and each matrix reversed in
    both axes, that is the same rounding of the same products, for both planes at once.
    """

    def __init__(self, first, second) -> None:
        self._f = _reversed(first.F)
        self._h = _reversed(first.H)
        self._k = _reversed(first.K)
        self._b = np.ascontiguousarray(first.B[::-1])  # (2, 1)
        self._b_entries = tuple(self._b[:, 0].tolist())
        # (state reversed: DCM, COM; plane)
        self._x = np.array([[first.x[1, 0], second.x[1, 0]], [first.x[0, 0], second.x[0, 0]]])
        self._z = np.zeros((2, 2))  # the measurement in the same layout, filled each tick
        # F, H, K and B (in column 0) in the states' own order, for the controller's kernel
        # (``walker.control.tick_kernels``), which updates ``state`` in place
        self.constants = np.zeros((4, 2, 2))
        self.constants[0], self.constants[1], self.constants[2] = first.F, first.H, first.K
        self.constants[3, :, 0] = first.B[:, 0]

    @property
    def state(self) -> NDArray[np.float64]:
        """The state (rows DCM, COM; a column a plane) [m], (2, 2)."""
        return self._x

    def update(
        self, com: NDArray[np.float64], dcm: NDArray[np.float64], u: NDArray[np.float64]
    ) -> NDArray[np.float64]:
        """Predict with the input ``u`` (2,), correct with the measured ``com`` and ``dcm``;
        returns the estimate (plane, [COM, DCM]), a new array."""
        z = self._z
        z[0] = dcm
        z[1] = com
        # ndarray.dot: np.dot's C function (the BLAS product @ makes here) without its Python
        # dispatch; the sums add into the products' new arrays. B u: the input times u as a
        # row (add_column_times_row: the broadcast ``x += b * u``'s floats).
        x = self._f.dot(self._x)
        add_column_times_row(x, self._b_entries, u)
        z -= self._h.dot(x)
        x += self._k.dot(z)
        self._x = x
        return x[::-1].T.copy()
