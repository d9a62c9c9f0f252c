import numpy as np
import pytest

from walker.interfaces import PushSchedule
from walker.scenario import Push, load_scenario
from walker.sim import LipmBackend, bounded_gaussian


def test_push_window_counts_whole_physics_steps_and_gives_the_exact_impulse():
    sched = PushSchedule((Push(time=2.5, duration=0.01, force=(100.0, 0.0, 0.0)),), 0.001)
    w = sched.windows[0]
    assert (w.first_step, w.n_steps) == (2500, 10)
    assert w.impulse[0] == pytest.approx(1.0, abs=1e-12)
    assert sched.force_at(2499)[0] == 0.0 and sched.force_at(2500)[0] == 100.0
    assert sched.force_at(2509)[0] == 100.0 and sched.force_at(2510)[0] == 0.0


def test_a_push_changes_the_lipm_com_velocity_by_impulse_over_mass():
    s = load_scenario("ten_steps")
    b = LipmBackend(s)
    sched = PushSchedule((Push(time=0.0, duration=0.01, force=(90.0, -30.0, 0.0)),), 0.001)

    class Hold:  # a command that keeps the ZMP under the COM
        zmp_desired = np.zeros(2)
        left_foot = right_foot = np.zeros(3)
        left_foot_yaw = right_foot_yaw = heading = 0.0
        com_reference = np.zeros(2)

    b.step(Hold(), sched)  # one 5 ms control period: half the push
    b.step(Hold(), sched)
    v = b.measure().com_velocity
    # with the ZMP at the COM's start the LIPM barely acts within 10 ms: dv = F dt / m to 1e-4
    np.testing.assert_allclose(v, [90.0 * 0.01 / 30.0, -30.0 * 0.01 / 30.0], rtol=1e-3)


def test_bounded_gaussian_respects_its_bound_is_seeded_and_has_about_the_given_std():
    a = bounded_gaussian(np.random.default_rng(3), (20000,), 0.02, 0.05)
    b = bounded_gaussian(np.random.default_rng(3), (20000,), 0.02, 0.05)
    np.testing.assert_array_equal(a, b)
    assert np.max(np.abs(a)) <= 0.05
    assert 0.017 < a.std() < 0.02  # truncation at 2.5 std shrinks it slightly
    assert not np.any(bounded_gaussian(np.random.default_rng(0), (5,), 0.0, 0.05))


def test_acts_during_is_true_exactly_for_the_control_periods_a_push_touches():
    sched = PushSchedule((Push(time=0.0123, duration=0.0071, force=(50.0, 0.0, 0.0)),), 0.001)
    for first in range(0, 40):
        touched = any(sched.force_at(first + i).any() for i in range(5))
        assert sched.acts_during(first, 5) == touched, first
    assert not PushSchedule((), 0.001).acts_during(0, 5)


class _Command:  # what LipmBackend.step reads of a command
    def __init__(self, zmp):
        self.zmp_desired = np.asarray(zmp, dtype=float)
        self.left_foot = np.array([0.0, 0.1, 0.0])
        self.right_foot = np.array([0.0, -0.1, 0.0])
        self.left_foot_yaw = self.right_foot_yaw = self.heading = 0.0
        self.com_reference = np.zeros(2)


# the exact ZOH over a period against its physics steps' and the closed form [m, m/s]
PERIOD_TOLERANCE = 1e-12


def _start(backend: LipmBackend, x: np.ndarray) -> None:
    """Put the backend at the state ``x`` (plane, [pos, vel])."""
    backend._x = np.column_stack([x, np.zeros(2)])


def test_a_period_a_push_acts_in_is_the_exact_step_repeated_per_physics_step_to_the_bit():
    """A pushed period against the plain update s <- s Ad^T + [p, F / m] Bd^T at every physics
    step (the push covers physics steps 2-12: the first three periods)."""
    s = load_scenario("ten_steps")
    sched = PushSchedule((Push(time=0.002, duration=0.011, force=(120.0, -40.0, 0.0)),), 0.001)
    backend = LipmBackend(s)
    x = np.array([[0.01, 0.05], [-0.02, 0.03]])
    _start(backend, x)
    rng = np.random.default_rng(5)
    for period in range(3):
        assert sched.acts_during(period * backend.substeps, backend.substeps)
        zmp = rng.normal(0.0, 0.05, 2)
        backend.step(_Command(zmp), sched)
        for i in range(backend.substeps):
            step = period * backend.substeps + i
            u = np.column_stack([zmp, sched.force_at(step)[:2] / s.robot.mass])
            x = x @ backend._ad.T + u @ backend._bd.T
        assert backend.measure().com.tobytes() == x[:, 0].tobytes(), period
        assert backend.measure().com_velocity.tobytes() == x[:, 1].tobytes(), period


def test_a_period_no_push_acts_in_is_the_closed_form_lipm_under_the_held_zmp():
    """An unpushed period is one product by the period's exact ZOH matrix, and that is the
    LIPM's closed form over the period (x - p) cosh + v / omega sinh, and the physics steps'
    repeated update, to rounding."""
    s = load_scenario("ten_steps")
    none = PushSchedule((), s.simulation.dt)
    backend = LipmBackend(s)
    x = np.array([[0.01, 0.05], [-0.02, 0.03]])
    _start(backend, x)
    w, t = backend.omega, backend.substeps * backend.dt
    rng = np.random.default_rng(7)
    for period in range(6):
        zmp = rng.normal(0.0, 0.05, 2)
        before = backend._x.copy()
        backend.step(_Command(zmp), none)
        after = backend.measure()
        product = np.column_stack([before[:, :2], zmp]) @ backend._period
        assert after.com.tobytes() == product[:, 0].tobytes(), period
        assert after.com_velocity.tobytes() == product[:, 1].tobytes(), period
        d = x[:, 0] - zmp
        closed = np.column_stack([
            zmp + d * np.cosh(w * t) + x[:, 1] / w * np.sinh(w * t),
            d * w * np.sinh(w * t) + x[:, 1] * np.cosh(w * t),
        ])  # fmt: skip
        stepped = x
        for _ in range(backend.substeps):
            stepped = stepped @ backend._ad.T + np.column_stack([zmp, np.zeros(2)]) @ backend._bd.T
        for expected in (closed, stepped):
            np.testing.assert_allclose(after.com, expected[:, 0], rtol=0, atol=PERIOD_TOLERANCE)
            np.testing.assert_allclose(
                after.com_velocity, expected[:, 1], rtol=0, atol=PERIOD_TOLERANCE
            )
        x = np.column_stack([after.com, after.com_velocity])


def _arrays(record) -> dict[str, bytes]:
    """The bytes of every array field of a ``Command`` or ``TrueState``."""
    return {k: v.tobytes() for k, v in vars(record).items() if isinstance(v, np.ndarray)}


@pytest.mark.parametrize(
    ("name", "sets"),
    [
        ("ten_steps", ["gait.steps=4"]),
        ("step_adjust_push_120", ["gait.steps=4", "step_adjustment.timing=true"]),
    ],
)
def test_no_array_a_lipm_walk_hands_out_is_written_later(name, sets):
    """A lipm walk's commands and measurements hold views, not copies (the plan's sampled rows,
    the estimate, the commanded COM, the state after a step, the command's ZMP and feet): each
    tick's arrays must keep the bytes they had when handed out, through re-plans, step
    adjustment and re-timing, to the walk's end."""
    from walker.runner import Walk

    walk = Walk(load_scenario(name, sets), "lipm")
    ctrl, sim = walk._ctrl, walk._sim
    handed: list[tuple[object, dict[str, bytes]]] = []

    def keep(fn):
        def wrapped(*args):
            record = fn(*args)
            handed.append((record, _arrays(record)))
            return record

        return wrapped

    ctrl.update, sim.measure = keep(ctrl.update), keep(sim.measure)
    result = walk.finish()
    assert result.status == "ok" and len(handed) == 2 * walk.tick  # every tick's two
    if name == "step_adjust_push_120":
        assert len(result.log["adjustments"]) or len(result.log["retimings"])
    for i, (record, at_hand_out) in enumerate(handed):
        assert _arrays(record) == at_hand_out, (i, type(record).__name__)


def test_a_lipm_measurement_s_zmp_offset_is_the_read_only_none():
    from walker.control.controller import NO_ZMP_OFFSET

    offset = LipmBackend(load_scenario("ten_steps")).measure().zmp_offset
    assert offset is NO_ZMP_OFFSET and not offset.flags.writeable and not offset.any()
