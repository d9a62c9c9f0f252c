"""The threshold search forked at the push, and warm-started from a guess: the cold answer."""

from __future__ import annotations

import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from walker import load_scenario
from walker.errors import ScenarioError
from walker.push import find_threshold, parse_direction
from walker.push.lattice import next_force, speculate

pytestmark = pytest.mark.xdist_group("test_push_search")  # its module fixtures once

FAST = ["gait.steps=4"]  # a 9 s walk
# what may differ between two searches with the same answer: their cost, and how they ran
COST = ("wall_time_s", "sims", "rounds", "forked", "jobs", "guess_n", "guess_step_n")


CAP = 2_000  # lattice steps of the synthetic searches
COLD_START = 10


def _search(survives, guess: int | None, jobs: int = 1, step: int = 1) -> tuple[int, int, int]:
    """find_threshold's loop over a synthetic outcome: (lo, hi, forces simulated)."""
    outcome: dict[int, bool] = {}
    while queries := speculate(outcome, COLD_START, CAP, jobs, guess=guess, step=step):
        outcome.update({k: survives(k) for k in queries})
    _, lo, hi = next_force(outcome, COLD_START, CAP, guess, step)
    return lo, hi, len(outcome)


@settings(max_examples=300, deadline=None)
@given(
    threshold=st.integers(-1, CAP),
    guess=st.integers(0, CAP),
    jobs=st.integers(1, 4),
    step=st.integers(1, 300),
)
def test_a_warm_start_anywhere_gives_the_cold_answer_when_survival_is_monotone(
    threshold, guess, jobs, step
):
    def survives(k: int) -> bool:
        return k <= threshold

    assert _search(survives, guess, jobs, step)[:2] == _search(survives, None)[:2]


@given(threshold=st.integers(0, CAP - 1), step=st.integers(1, 300))
def test_a_warm_start_near_the_threshold_costs_the_bisection_of_its_first_step(threshold, step):
    """The guess survives, the force ``step`` above it falls: then the bisection of ``step``."""
    guess = max(0, threshold - step // 2)
    lo, hi, sims = _search(lambda k: k <= threshold, guess, step=step)
    assert (lo, hi) == (threshold, threshold + 1)
    if guess + step <= CAP:
        assert 2 + math.floor(math.log2(step)) <= sims <= 2 + math.ceil(math.log2(step))


def test_a_warm_start_steps_away_by_its_first_step_doubled():
    """From a guess of 100 that falls, with a first step of 10: 100, 90, 70, 30 (survives),
    then bisection of 30-70."""
    seen: list[int] = []

    def survives(k: int) -> bool:
        seen.append(k)
        return k <= 41

    assert _search(survives, 100, step=10)[:2] == (41, 42)
    assert seen[:4] == [100, 90, 70, 30]


@given(threshold=st.integers(0, CAP - 1))
def test_a_warm_start_at_the_threshold_needs_two_simulations(threshold):
    assert _search(lambda k: k <= threshold, threshold) == (threshold, threshold + 1, 2)


@settings(max_examples=300, deadline=None)
@given(
    survived=st.sets(st.integers(0, CAP), min_size=1),
    guess=st.integers(0, CAP),
    jobs=st.integers(1, 4),
)
def test_where_survival_is_not_monotone_a_warm_start_still_names_a_real_transition(
    survived, guess, jobs
):
    """What is guaranteed then: lo survives and lo + 1 falls (maybe another pair than the cold
    search's), and the answer does not depend on the jobs."""

    def survives(k: int) -> bool:
        return k in survived

    lo, hi, _ = _search(survives, guess, jobs)
    assert (lo, hi) == _search(survives, guess, 1)[:2]
    if lo >= 0 and hi >= 0:
        assert survives(lo) and not survives(hi) and hi == lo + 1


def test_a_warm_start_can_name_another_transition_than_the_cold_search_when_not_monotone():
    """The case the guarantee leaves out, shown: survives up to 300 N and again 500-600 N."""

    def survives(k: int) -> bool:
        return k <= 30 or 50 <= k <= 60

    assert _search(survives, None)[:2] == (30, 31)  # cold: 10, 20, 40 falls, then bisection
    assert _search(survives, 55)[:2] == (60, 61)  # warm from a neighbour at 550 N


def _answer(result) -> dict:
    return {k: v for k, v in result.to_dict().items() if k not in COST}


@pytest.mark.parametrize(
    ("direction", "sets"),
    [
        ("forward", FAST),
        (135.0, FAST),
        ("right", [*FAST, "step_adjustment.enabled=true"]),
        ("forward", [*FAST, "controller.feedback=false"]),  # falls without a push
    ],
)
def test_the_forked_search_gives_the_cold_answer_with_the_same_simulations(direction, sets):
    scenario = load_scenario("ten_steps", sets)
    kw = {"backend": "lipm", "resolution": 25.0}
    forked = find_threshold(scenario, direction, **kw)
    cold = find_threshold(scenario, direction, fork=False, **kw)
    assert forked.forked and not cold.forked
    assert _answer(forked) == _answer(cold)
    assert forked.sims == cold.sims  # one job: the same sequence of forces


def test_the_forked_search_with_two_jobs_gives_the_cold_answer():
    scenario = load_scenario("ten_steps", FAST)
    kw = {"backend": "lipm", "resolution": 25.0}
    two = find_threshold(scenario, "backward", jobs=2, **kw)
    assert _answer(two) == _answer(find_threshold(scenario, "backward", fork=False, **kw))


@pytest.mark.slow
def test_the_forked_full_body_search_gives_the_cold_answer():
    scenario = load_scenario("ten_steps", ["gait.steps=3"])
    kw = {"backend": "mujoco", "resolution": 200.0}
    forked = find_threshold(scenario, "forward", **kw)
    assert _answer(forked) == _answer(find_threshold(scenario, "forward", fork=False, **kw))
    assert forked.max_force_n is not None and forked.max_force_n > 0


@pytest.fixture(scope="module")
def cold_forward():
    return find_threshold(
        load_scenario("ten_steps", FAST), "forward", backend="lipm", resolution=50.0
    )


@pytest.mark.parametrize("guess", [0.0, 800.0, 5000.0])  # below, at (measured) and far above
def test_a_warm_started_lipm_search_gives_the_cold_answer(guess, cold_forward):
    scenario = load_scenario("ten_steps", FAST)
    warm = find_threshold(scenario, "forward", backend="lipm", resolution=50.0, guess_force=guess)
    assert warm.guess_n == guess and cold_forward.guess_n is None
    assert _answer(warm) == _answer(cold_forward)


def test_a_guess_that_is_not_a_force_is_refused_naming_it():
    with pytest.raises(ScenarioError, match="guess_force"):
        find_threshold(load_scenario("ten_steps", FAST), guess_force=-1.0)


def test_a_first_step_without_a_guess_is_refused_not_ignored():
    with pytest.raises(ScenarioError, match="guess_step.*needs guess_force"):
        find_threshold(load_scenario("ten_steps", FAST), guess_step=50.0)


@pytest.mark.parametrize(
    ("text", "deg"),
    [("forward", 0.0), ("LEFT", 90.0), ("-90", 270.0), ("360", 0.0), ("-360", 0.0), (22.5, 22.5)],
)
def test_a_direction_is_a_word_or_an_angle_of_at_most_one_turn(text, deg):
    assert parse_direction(text) == deg


@pytest.mark.parametrize("text", ["700", "-361", 360.5, "sideways", "inf"])
def test_a_direction_beyond_one_turn_or_not_a_direction_is_refused_not_wrapped(text):
    with pytest.raises(ScenarioError, match="--direction"):
        parse_direction(text)
