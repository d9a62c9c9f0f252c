"""The estimator's covariance transient: computed in one call (``_recursion``), read a row a tick,
and stepped by the compiled tick's kernel through ``steady_pair``, all filterpy's to the bit."""

from __future__ import annotations

import numpy as np
import pytest

from walker.control import LipmModel, make_kalman_filter, omega_for_height
from walker.control import estimator as estimator_module
from walker.control.estimator import DcmEstimator

DT = 0.005
NOISE = (0.001, 0.02, 0.1)  # process, measurement and initial std [m]
START = np.array([0.01, -0.02])


def _model() -> LipmModel:
    return LipmModel.create(omega_for_height(1.0), DT)


def _filterpy_pair(model: LipmModel) -> list:
    q, r, p0 = NOISE
    return [make_kalman_filter(model, q, r, np.array([s, s]), p0) for s in START]


def _estimator(model: LipmModel) -> DcmEstimator:
    q, r, p0 = NOISE
    return DcmEstimator(model, q, r, START, p0)


def test_the_sequence_is_filterpy_s_gain_and_covariance_tick_for_tick_to_its_fixed_point():
    """Row by row the sequence holds the gain and posterior covariance filterpy's update makes
    (the first tick without prediction, then predict and update), and it ends at the first
    posterior equal bit for bit to the previous one, none before."""
    model = _model()
    estimator = _estimator(model)
    first = estimator.filters[0]
    sequence = estimator_module._recursion.__wrapped__(
        estimator._recursion_key, first.P.tobytes(), False
    )
    kf = _filterpy_pair(model)[0]
    rows = len(sequence.gains)
    assert 100 < rows < 1000
    assert len({p.tobytes() for p in sequence.covariances}) == rows - 1  # the last repeats
    for row in range(rows):
        if row:
            kf.predict(u=np.array([[0.0]]))
        kf.update(np.zeros((2, 1)))
        assert sequence.gains[row].tobytes() == kf.K.tobytes(), row
        assert sequence.covariances[row].tobytes() == kf.P.tobytes(), row
        assert sequence.reversed_gains[row].tobytes() == kf.K[::-1, ::-1].tobytes(), row
    kf.predict(u=np.array([[0.0]]))
    kf.update(np.zeros((2, 1)))
    assert sequence.covariances[-1].tobytes() == sequence.covariances[-2].tobytes()
    assert kf.P.tobytes() == sequence.covariances[-1].tobytes()  # a fixed point indeed
    for a in (*sequence.gains, *sequence.covariances, *sequence.reversed_gains):
        assert not a.flags.writeable


def _assert_filterpy_s(estimator, plain, rng, ticks: int, skip_predict=()) -> None:
    """``estimator.update`` gives the ``plain`` filterpy filters' estimates to the bit over
    ``ticks`` random measurements; tick 0 and the ticks in ``skip_predict`` do not predict."""
    for tick in range(ticks):
        com, dcm, u = rng.normal(scale=0.05, size=(3, 2))
        predict = tick and tick not in skip_predict
        got = estimator.update(com, dcm, u if predict else None)
        for i, kf in enumerate(plain):
            if predict:
                kf.predict(u=np.array([[u[i]]]))
            kf.update(np.array([[com[i]], [dcm[i]]]), H=kf.H)
            assert got[i].tobytes() == kf.x[:, 0].tobytes(), (tick, i)
            assert estimator.filters[i].P.tobytes() == kf.P.tobytes(), (tick, i)


def test_a_tick_without_prediction_mid_transient_starts_a_sequence_from_there():
    """A tick that only corrects (no input) in the transient: the next rows are a new
    sequence from that covariance, and the estimates stay filterpy's."""
    model = _model()
    estimator = _estimator(model)
    _assert_filterpy_s(estimator, _filterpy_pair(model), np.random.default_rng(3), 400, (40,))
    assert estimator.steady == [True, True]


def test_a_sequence_cut_short_goes_on_from_its_last_covariance(monkeypatch):
    """A transient longer than a sequence's rows (here 50) goes on in further sequences, each
    from the last one's covariance: the same estimates, and the same fixed point."""
    monkeypatch.setattr(estimator_module, "_MAX_ROWS", 50)
    estimator_module._recursion.cache_clear()
    try:
        model = _model()
        estimator = _estimator(model)
        _assert_filterpy_s(estimator, _filterpy_pair(model), np.random.default_rng(4), 400)
        assert estimator.steady == [True, True]
    finally:
        estimator_module._recursion.cache_clear()


@pytest.mark.parametrize("ticks", [1, 120, 400])
def test_the_transient_stepped_through_steady_pair_is_update_s_bit_for_bit(ticks):
    """The compiled tick's way through the transient: each tick ``steady_pair`` (this tick's
    gain in the pair's constants) then the kernel's steady step on the pair's state (here
    ``tick_kernels``' own, compiled): the estimates, the filters' covariances, the steady
    flags and, once converged, the steady pair are ``update``'s, also for a walk that goes
    back to ``update`` after ``ticks`` ticks."""
    from walker.control import tick_kernels as tk

    model = _model()
    ours, reference = _estimator(model), _estimator(model)
    rng = np.random.default_rng(5)
    out = np.zeros(tk.OUT_SIZE)
    for tick in range(450):
        com, dcm, u = rng.normal(scale=0.05, size=(3, 2))
        want = reference.update(com, dcm, u if tick else None)
        pair = ours.steady_pair() if 0 < tick < ticks else None
        if pair is None:
            got = ours.update(com, dcm, u if tick else None)
        else:
            tk._steady_step(pair.constants, pair.state, u[0], u[1], com, dcm, out)
            got = np.stack([out[tk.COM_ESTIMATE : tk.COM_ESTIMATE + 2],
                            out[tk.DCM_ESTIMATE : tk.DCM_ESTIMATE + 2]], axis=1)  # fmt: skip
        assert got.tobytes() == want.tobytes(), tick
        assert ours.steady == reference.steady, tick
        for a, b in zip(ours.filters, reference.filters, strict=True):
            assert a.P.tobytes() == b.P.tobytes() and a.K.tobytes() == b.K.tobytes(), tick
    assert ours.steady == [True, True]
    assert ours.steady_pair().state.tobytes() == reference.steady_pair().state.tobytes()
    assert ours.steady_pair().constants.tobytes() == reference.steady_pair().constants.tobytes()
