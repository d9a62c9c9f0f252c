"""The gait envelope: the gaits the walker is meant to walk, and a walk/fall map over them.

``ENVELOPE`` states the box of gait parameters (step duration, double support as a fraction of
it, step length, lateral advance, step width, swing height, number of steps) and the walking
speed limit. Sampled and gridded gaits lie on a lattice inside it: durations in 0.01 s (whole
multiples of the 5 ms control tick), lengths in 0.01 m.

Some gaits inside the box are physically impossible (the feet collide when
``step_width - |step_lateral| < foot_width``; a step may be out of the leg's reach). The scenario
loader is the judge of that: every gait is loaded with ``load_scenario(base, overrides)``, and a
``ScenarioError`` is recorded as ``refused``, not as a fall. ``feet_collide`` states the
collision rule so that a result can say whether the loader agreed with it.

A gait *walks* when the run ends ``ok``; it *meets the criteria* when, in addition, the DCM
tracking RMS is at most ``MAX_DCM_RMS_M`` in each plane and every landing is within
``MAX_LANDING_ERROR_M`` of its plan.
"""

from __future__ import annotations

import io
import math
import time as _time
from collections.abc import Callable, Mapping, Sequence
from concurrent.futures import ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from walker.errors import BackendUnavailableError, ScenarioError, WalkerError
from walker.scenario import Gait

__all__ = [
    "ENVELOPE",
    "Envelope",
    "envelope_of",
    "GAIT_FIELDS",
    "MAX_DCM_RMS_M",
    "MAX_LANDING_ERROR_M",
    "STATUSES",
    "MAPS",
    "GaitGrid",
    "EnvelopeResult",
    "feet_collide",
    "meets_criteria",
    "gait_overrides",
    "sample_gaits",
    "RANGE_FIELDS",
    "narrow_envelope",
    "grid_gaits",
    "run_envelope",
    "measure_envelope",
    "count_results",
    "format_result",
    "format_counts",
    "write_envelope_json",
    "plot_envelope",
]

MAX_DCM_RMS_M = 0.015  # walking criterion: DCM tracking RMS per plane [m]
MAX_LANDING_ERROR_M = 0.015  # walking criterion: every landing this close to its plan [m]
GAIT_FIELDS = (
    "steps",
    "step_length",
    "step_lateral",
    "step_width",
    "step_duration",
    "double_support_duration",
    "swing_height",
)
FALL_STATUSES = ("fell", "diverged", "ik_failed")
STATUSES = ("ok", *FALL_STATUSES, "refused", "crashed")  # crashed: the run raised (a bug)
_EPS = 1e-9  # float slack when a value is compared with a bound on the lattice
# The envelope's defaults are stated for a leg this long (the bundled biped's, hip to ankle) and
# a sole this wide; ``Envelope.for_robot`` scales its lengths to another robot's leg.
REFERENCE_LEG_M = 0.9
REFERENCE_FOOT_WIDTH_M = 0.095


@dataclass(frozen=True)
class Envelope:
    """The gait envelope: closed ranges ``(lo, hi)`` of the ``Gait`` fields, and two limits.

    Attributes:
        step_duration: SD [s].
        double_support_fraction: DSD / SD [-].
        step_length: SL, forward advance per step [m].
        step_lateral: sideways advance per step [m].
        step_width: SW, lateral distance between the feet [m]; from the sole width up.
        swing_height: swing-foot apex [m].
        steps: number of steps [-].
        max_speed: walking speed |SL| / SD at most this [m/s].
        duration_resolution: sampled durations are multiples of this [s] (of the control tick).
        length_resolution: sampled lengths are multiples of this [m].
    """

    step_duration: tuple[float, float] = (0.5, 2.0)
    double_support_fraction: tuple[float, float] = (0.0, 0.4)
    step_length: tuple[float, float] = (-0.2, 0.3)
    step_lateral: tuple[float, float] = (-0.1, 0.1)
    step_width: tuple[float, float] = (REFERENCE_FOOT_WIDTH_M, 0.2)
    swing_height: tuple[float, float] = (0.03, 0.12)
    steps: tuple[int, int] = (1, 40)
    max_speed: float = 0.5
    duration_resolution: float = 0.01
    length_resolution: float = 0.01

    def violations(self, gait: Mapping[str, float]) -> list[str]:
        """What puts ``gait`` outside the envelope (empty when it is inside), one phrase each."""
        out = []
        for name in GAIT_FIELDS:
            if name == "double_support_duration":
                continue
            lo, hi = getattr(self, name)
            if not lo - _EPS <= gait[name] <= hi + _EPS:
                out.append(f"{name} {gait[name]:g} outside [{lo:g}, {hi:g}]")
        sd, dsd = gait["step_duration"], gait["double_support_duration"]
        lo, hi = self.double_support_fraction
        if not lo * sd - _EPS <= dsd <= hi * sd + _EPS:
            out.append(f"double_support_duration {dsd:g} outside [{lo:g}, {hi:g}] x {sd:g} s")
        if abs(gait["step_length"]) > self.max_speed * sd + _EPS:
            out.append(f"speed {abs(gait['step_length']) / sd:.3f} m/s above {self.max_speed:g}")
        for name in ("step_duration", "double_support_duration"):
            if not _on_lattice(gait[name], self.duration_resolution):
                out.append(
                    f"{name} {gait[name]:g} not a multiple of {self.duration_resolution:g} s"
                )
        for name in ("step_length", "step_lateral", "step_width", "swing_height"):
            if not _on_lattice(gait[name], self.length_resolution):
                out.append(f"{name} {gait[name]:g} not a multiple of {self.length_resolution:g} m")
        return out

    def contains(self, gait: Mapping[str, float]) -> bool:
        """Whether ``gait`` lies inside the envelope and on its lattice."""
        return not self.violations(gait)

    @classmethod
    def for_robot(cls, leg_length: float, foot_width: float, hip_spacing: float) -> Envelope:
        """The envelope of a robot whose leg is ``leg_length`` [m] (hip to ankle, straight), sole
        ``foot_width`` [m] wide and hips ``hip_spacing`` [m] apart: the step lengths, lateral
        advances, swing heights and the speed limit scaled by the leg's ratio to
        ``REFERENCE_LEG_M`` (on the 0.01 m lattice), the widths from the sole's to twice the
        hips', the durations and double-support fractions as they are (``ENVELOPE`` for the
        bundled biped)."""
        base = cls()
        ratio = leg_length / REFERENCE_LEG_M

        def scaled(values: tuple[float, float]) -> tuple[float, float]:
            lo, hi = values
            return round(lo * ratio, 2), round(hi * ratio, 2)

        widest = max(round(2.0 * hip_spacing, 2), round(foot_width + 0.01, 2))
        return replace(
            base,
            step_length=scaled(base.step_length),
            step_lateral=scaled(base.step_lateral),
            step_width=(foot_width, widest),
            swing_height=scaled(base.swing_height),
            max_speed=round(base.max_speed * ratio, 3),
        )


ENVELOPE = Envelope()


def envelope_of(scenario: Any) -> Envelope:
    """The envelope of a scenario's robot (``Envelope.for_robot``)."""
    robot = scenario.robot_model
    return Envelope.for_robot(robot.leg_length, robot.foot_width, robot.hip_spacing)


# the Envelope's ranges a sample may be narrowed to (``walker envelope --within``)
RANGE_FIELDS = (
    "step_duration",
    "double_support_fraction",
    "step_length",
    "step_lateral",
    "step_width",
    "swing_height",
    "steps",
)
_LATTICE = {  # each range's lattice, by the Envelope's resolution attribute (None: none)
    "step_duration": "duration_resolution",
    "double_support_fraction": None,
    "step_length": "length_resolution",
    "step_lateral": "length_resolution",
    "step_width": "length_resolution",
    "swing_height": "length_resolution",
    "steps": None,
}


def narrow_envelope(ranges: Sequence[str], envelope: Envelope = ENVELOPE) -> Envelope:
    """The envelope with some ranges narrowed by ``FIELD=LO:HI`` strings (``--within``).

    Each range must lie inside the envelope's own and hold a value of its lattice (0.01 s,
    0.01 m; whole steps); the speed limit stays. Samples drawn from the result are gaits of
    the envelope, so ``--within`` looks closer at part of it and never outside it.

    Raises:
        ScenarioError: naming ``--within`` and the field: not ``FIELD=LO:HI``, an unknown or
            repeated field, a bound that is not a number, ``LO > HI``, a range outside the
            envelope's or without a lattice value.
    """
    narrowed: dict[str, tuple[float, float] | tuple[int, int]] = {}
    for text in ranges:
        name, sep, bounds = str(text).partition("=")
        name = name.strip()
        lo_text, colon, hi_text = bounds.partition(":")
        if not (sep and colon and name):
            raise ScenarioError("--within", name or "within", f"expected FIELD=LO:HI, got {text!r}")
        if name not in RANGE_FIELDS:
            raise ScenarioError(
                "--within", name, f"not a range of the envelope; one of {', '.join(RANGE_FIELDS)}"
            )
        if name in narrowed:
            raise ScenarioError("--within", name, "given twice")
        elo, ehi = getattr(envelope, name)
        try:
            lo, hi = float(lo_text), float(hi_text)
        except ValueError:
            raise ScenarioError(
                "--within", name, f"bounds must be numbers, got {bounds!r}"
            ) from None
        if not (math.isfinite(lo) and math.isfinite(hi)) or lo > hi:
            raise ScenarioError("--within", name, f"must be LO:HI with LO <= HI, got {bounds!r}")
        if lo < elo - _EPS or hi > ehi + _EPS:
            raise ScenarioError(
                "--within", name, f"{lo:g}:{hi:g} leaves the envelope's {elo:g}:{ehi:g}"
            )
        if name == "steps":
            if lo != int(lo) or hi != int(hi):
                raise ScenarioError("--within", name, f"bounds must be whole steps, got {bounds!r}")
            narrowed[name] = (int(lo), int(hi))
            continue
        lattice = _LATTICE[name]
        if lattice is not None:
            resolution = getattr(envelope, lattice)
            k_lo, k_hi = _ticks(lo, hi, resolution)
            if k_lo > k_hi:
                raise ScenarioError(
                    "--within", name, f"{lo:g}:{hi:g} holds no multiple of {resolution:g}"
                )
        narrowed[name] = (lo, hi)
    out = replace(envelope, **narrowed)
    sd_hi = out.step_duration[1]
    if _shortest_step(out) > out.max_speed * sd_hi + _EPS:
        raise ScenarioError(
            "--within",
            "step_length",
            f"{out.step_length[0]:g}:{out.step_length[1]:g} is faster than "
            f"{out.max_speed:g} m/s at every step duration up to {sd_hi:g} s",
        )
    return out


def _shortest_step(envelope: Envelope) -> float:
    """The smallest |step length| of the envelope's range [m] (0 unless narrowed off zero)."""
    lo, hi = envelope.step_length
    return 0.0 if lo <= 0.0 <= hi else min(abs(lo), abs(hi))


def _on_lattice(value: float, resolution: float) -> bool:
    return abs(round(value / resolution) * resolution - value) < _EPS


def _ticks(lo: float, hi: float, resolution: float) -> tuple[int, int]:
    """The lattice indices k with lo <= k resolution <= hi."""
    return math.ceil(lo / resolution - _EPS), math.floor(hi / resolution + _EPS)


def _value(k: int, resolution: float) -> float:
    return round(k * resolution, 9)  # 57 * 0.01 -> 0.57, not 0.5700000000000001


def feet_collide(gait: Mapping[str, float], foot_width: float) -> bool:
    """The feet collide when the step width less the lateral advance is under the sole width."""
    return gait["step_width"] - abs(gait["step_lateral"]) < foot_width - _EPS


def gait_overrides(gait: Mapping[str, Any]) -> list[str]:
    """``--set`` strings that give a scenario this gait, e.g. ``gait.step_length=0.2``."""
    return [f"gait.{k}={gait[k]!r}" for k in GAIT_FIELDS if k in gait]


# -- the gaits ---------------------------------------------------------------------------------
def sample_gaits(n: int, seed: int, envelope: Envelope = ENVELOPE) -> list[dict[str, Any]]:
    """``n`` gaits drawn uniformly from the envelope's lattice (the same for the same seed).

    Each field is uniform over its lattice values; the double support is uniform over the
    durations allowed by the drawn step duration, the step length over the lengths within the
    speed limit at it. Gaits the loader will refuse (colliding feet, out of reach) are kept.
    """
    if not isinstance(n, int) or isinstance(n, bool) or n < 0:
        raise ScenarioError("--samples", "samples", f"must be a non-negative integer, got {n!r}")
    rng = np.random.default_rng(seed)
    dres, lres = envelope.duration_resolution, envelope.length_resolution
    # the step durations at which some step length of the range is within the speed limit
    # (all of them unless the range is narrowed away from zero, see narrow_envelope)
    sd_lo, sd_hi = envelope.step_duration
    sl_lo, sl_hi = envelope.step_length
    sd_ticks = _ticks(max(sd_lo, _shortest_step(envelope) / envelope.max_speed), sd_hi, dres)
    gaits = []
    for _ in range(n):
        sd_k = int(rng.integers(*_closed(sd_ticks)))
        sd = _value(sd_k, dres)
        lo, hi = envelope.double_support_fraction
        dsd_ticks = _ticks(lo * sd, hi * sd, dres)
        if dsd_ticks[0] > dsd_ticks[1]:  # only a narrowed fraction can miss the lattice
            raise ScenarioError(
                "--within",
                "double_support_fraction",
                f"{lo:g}:{hi:g} of SD {sd:g} s holds no multiple of {dres:g} s",
            )
        dsd_k = int(rng.integers(*_closed(dsd_ticks)))
        reach = envelope.max_speed * sd
        sl_k = int(rng.integers(*_closed(_ticks(max(sl_lo, -reach), min(sl_hi, reach), lres))))
        lat_k = int(rng.integers(*_closed(_ticks(*envelope.step_lateral, lres))))
        sw_k = int(rng.integers(*_closed(_ticks(*envelope.step_width, lres))))
        sh_k = int(rng.integers(*_closed(_ticks(*envelope.swing_height, lres))))
        steps = int(rng.integers(envelope.steps[0], envelope.steps[1] + 1))
        gaits.append(
            {
                "steps": steps,
                "step_length": _value(sl_k, lres),
                "step_lateral": _value(lat_k, lres),
                "step_width": _value(sw_k, lres),
                "step_duration": sd,
                "double_support_duration": _value(dsd_k, dres),
                "swing_height": _value(sh_k, lres),
            }
        )
    return gaits


def _closed(ticks: tuple[int, int]) -> tuple[int, int]:
    return ticks[0], ticks[1] + 1  # rng.integers excludes its upper end


@dataclass(frozen=True)
class GaitGrid:
    """A 2-D map: ``gaits[i * len(x_values) + j]`` has y_values[i] and x_values[j].

    Attributes:
        name: "sd_dsd" or "sl_sw".
        x_field, y_field: what the axes are (a Gait field, or "double_support_fraction").
        x_values, y_values: the axis values [s, m, or - for the fraction].
        gaits: every gait of the map, row by row (y outer, x inner).
    """

    name: str
    x_field: str
    y_field: str
    x_values: tuple[float, ...]
    y_values: tuple[float, ...]
    gaits: tuple[dict[str, Any], ...] = field(repr=False)

    @property
    def shape(self) -> tuple[int, int]:
        """(rows, columns) = (len(y_values), len(x_values))."""
        return len(self.y_values), len(self.x_values)


MAPS = {
    "sd_dsd": ("step_duration", "double_support_fraction"),
    "sl_sw": ("step_length", "step_width"),
}


def _axis(lo: float, hi: float, n: int, resolution: float, what: str) -> tuple[float, ...]:
    k_lo, k_hi = _ticks(lo, hi, resolution)
    if n > k_hi - k_lo + 1:
        raise ScenarioError(
            "--grid",
            "grid",
            f"must be at most {k_hi - k_lo + 1}: the {what} axis has that many values "
            f"{resolution:g} apart, got {n}",
        )
    ks = np.round(np.linspace(k_lo, k_hi, n)).astype(int)
    return tuple(_value(int(k), resolution) for k in ks)


def _capped_length(length: float, sd: float, envelope: Envelope) -> float:
    """``length`` with its magnitude cut to the speed limit at ``sd``, on the lattice."""
    res = envelope.length_resolution
    limit = math.floor(envelope.max_speed * sd / res + _EPS)
    k = max(-limit, min(limit, round(length / res)))
    return _value(k, res)


def grid_gaits(
    name: str,
    n: int,
    *,
    base_gait: Gait | None = None,
    step_duration: float = 1.0,
    double_support_duration: float = 0.2,
    envelope: Envelope = ENVELOPE,
) -> GaitGrid:
    """An ``n`` x ``n`` map over the envelope, the other fields from ``base_gait``.

    ``"sd_dsd"``: step duration x double support as a fraction of it (the DSD rounded down to
    the lattice); step length the base's (ten_steps: 0.2 m) cut to the speed limit.
    ``"sl_sw"``: step length x step width at ``step_duration`` and ``double_support_duration``
    [s]. ``base_gait`` defaults to the ten_steps scenario's.
    """
    if name not in MAPS:
        raise ScenarioError("grid_gaits", "name", f"must be one of {', '.join(MAPS)}, got {name!r}")
    if not isinstance(n, int) or isinstance(n, bool) or n < 2:
        raise ScenarioError("--grid", "grid", f"must be 0 (no maps) or at least 2, got {n!r}")
    if base_gait is None:
        from walker.scenario import load_scenario

        base_gait = load_scenario("ten_steps").gait
    base = {k: getattr(base_gait, k) for k in GAIT_FIELDS}
    dres, lres = envelope.duration_resolution, envelope.length_resolution
    gaits = []
    if name == "sd_dsd":
        xs = _axis(*envelope.step_duration, n, dres, "step duration")
        lo, hi = envelope.double_support_fraction
        ys = tuple(float(f) for f in np.linspace(lo, hi, n))
        for frac in ys:
            for sd in xs:
                dsd = _value(math.floor(frac * sd / dres + _EPS), dres)
                sl = _capped_length(base["step_length"], sd, envelope)
                gaits.append(
                    {**base, "step_duration": sd, "double_support_duration": dsd, "step_length": sl}
                )
    else:
        xs = _axis(*envelope.step_length, n, lres, "step length")
        ys = _axis(*envelope.step_width, n, lres, "step width")
        for sw in ys:
            for sl in xs:
                gaits.append(
                    {
                        **base,
                        "step_duration": step_duration,
                        "double_support_duration": double_support_duration,
                        "step_length": _capped_length(sl, step_duration, envelope),
                        "step_width": sw,
                    }
                )
    for gait in gaits:  # e.g. a base gait or an SD/DSD outside the envelope
        problems = envelope.violations(gait)
        if problems:
            raise ScenarioError("grid_gaits", name, "a gait outside the envelope: " + problems[0])
    x_field, y_field = MAPS[name]
    return GaitGrid(name, x_field, y_field, xs, ys, tuple(gaits))


# -- the runs ----------------------------------------------------------------------------------
@dataclass(frozen=True)
class EnvelopeResult:
    """One gait, run (or refused) on one backend.

    Attributes:
        gait: the gait fields asked for.
        overrides: the ``--set`` strings applied to the base scenario.
        status: ok, fell, diverged, ik_failed, refused (the loader's ScenarioError) or crashed.
        reason: the failure reason, the loader's message, or the exception.
        fall_time_s: when the run ended early [s] (None if it did not).
        rms_dcm_error_m: DCM tracking RMS per plane {"x", "y"} [m] (None if refused).
        max_landing_error_m: largest landing-to-plan distance [m] (None if refused).
        steps_taken: landings (None if refused).
        feet_collide: what ``feet_collide`` says of the gait (the loader should refuse then).
        walks: the run ended ok.
        meets_criteria: walks, DCM RMS <= MAX_DCM_RMS_M per plane, landings within
            MAX_LANDING_ERROR_M.
        wall_time_s: time spent on this gait [s].
    """

    gait: dict[str, Any]
    overrides: tuple[str, ...]
    status: str
    reason: str
    fall_time_s: float | None
    rms_dcm_error_m: dict[str, float] | None
    max_landing_error_m: float | None
    steps_taken: int | None
    feet_collide: bool
    walks: bool
    meets_criteria: bool
    wall_time_s: float

    def to_dict(self) -> dict[str, Any]:
        d = asdict(self)
        d["overrides"] = list(self.overrides)
        return d


def meets_criteria(summary: Mapping[str, Any]) -> bool:
    """The walking criteria on a run summary: no fall, DCM RMS and landing errors within bounds."""
    rms = summary["rms_dcm_error_m"]
    return (
        summary["status"] == "ok"
        and max(rms["x"], rms["y"]) <= MAX_DCM_RMS_M
        and summary["max_landing_error_m"] <= MAX_LANDING_ERROR_M
    )


def _run_gait(base: str, gait: dict[str, Any], backend: str) -> EnvelopeResult:
    """Load and run one gait; never raises for a refused or crashed run (it is recorded)."""
    from walker.runner import run
    from walker.scenario import load_scenario

    wall0 = _time.perf_counter()
    overrides = tuple(gait_overrides(gait))

    def result(
        status: str, reason: str, collide: bool, summary: dict | None = None
    ) -> EnvelopeResult:
        s = summary or {}
        return EnvelopeResult(
            gait=dict(gait),
            overrides=overrides,
            status=status,
            reason=reason,
            fall_time_s=s.get("fall_time_s"),
            rms_dcm_error_m=s.get("rms_dcm_error_m"),
            max_landing_error_m=s.get("max_landing_error_m"),
            steps_taken=s.get("steps_taken"),
            feet_collide=collide,
            walks=status == "ok",
            meets_criteria=summary is not None and meets_criteria(summary),
            wall_time_s=_time.perf_counter() - wall0,
        )

    try:
        scenario = load_scenario(base, list(overrides))
    except ScenarioError as exc:
        return result("refused", str(exc), feet_collide(gait, load_scenario(base).robot.foot_width))
    collide = feet_collide(gait, scenario.robot.foot_width)
    try:
        summary = run(scenario, backend=backend).summary
    except Exception as exc:  # a crash is a result too: the map goes on, the exit status says 1
        return result("crashed", f"{type(exc).__name__}: {exc}", collide)
    return result(str(summary["status"]), str(summary["failure_reason"]), collide, summary)


def _check_backend(base: str, backend: str) -> None:
    """Fail here, not in every worker, if the backend is unknown or unavailable."""
    from walker.runner import BACKENDS, make_backend
    from walker.scenario import load_scenario

    if backend not in BACKENDS:
        raise BackendUnavailableError(
            f"unknown backend {backend!r}; choose one of {', '.join(BACKENDS)}"
        )
    scenario = load_scenario(base)
    if backend == "mujoco":
        from walker.guards import check_full_body

        check_full_body(scenario.robot_model)
    make_backend(backend, scenario)


def run_envelope(
    gaits: Sequence[Mapping[str, Any]],
    backend: str = "lipm",
    jobs: int = 1,
    base: str = "ten_steps",
    progress: Callable[[int, EnvelopeResult], None] | None = None,
) -> list[EnvelopeResult]:
    """Run every gait on ``backend`` (``jobs`` processes), results in the order of ``gaits``.

    Each gait is the ``base`` scenario with ``--set gait.X=...`` overrides; a ScenarioError from
    the loader makes the result ``refused``. ``progress(i, result)`` is called in order.

    Raises:
        ScenarioError: jobs is not a positive integer.
        BackendUnavailableError: unknown or unavailable backend.
        WalkerError: a worker process died.
    """
    if not isinstance(jobs, int) or isinstance(jobs, bool) or jobs < 1:
        raise ScenarioError("--jobs", "jobs", f"must be a positive integer, got {jobs!r}")
    _check_backend(base, backend)
    todo = [dict(g) for g in gaits]
    results: list[EnvelopeResult] = []
    if jobs == 1 or len(todo) <= 1:
        for i, gait in enumerate(todo):
            results.append(_run_gait(base, gait, backend))
            if progress is not None:
                progress(i, results[-1])
        return results
    pool = ProcessPoolExecutor(max_workers=min(jobs, len(todo)))
    try:
        futures = [pool.submit(_run_gait, base, gait, backend) for gait in todo]
        for i, future in enumerate(futures):
            results.append(future.result())
            if progress is not None:
                progress(i, results[-1])
    except BrokenProcessPool as exc:
        raise WalkerError(f"a worker process died during the envelope runs: {exc}") from None
    finally:
        pool.shutdown(wait=False, cancel_futures=True)
    return results


def count_results(results: Sequence[EnvelopeResult | Mapping[str, Any]]) -> dict[str, int]:
    """How many gaits meet the criteria, walk outside them, fall, are refused, crashed."""
    rows = [r.to_dict() if isinstance(r, EnvelopeResult) else r for r in results]
    return {
        "total": len(rows),
        "meets_criteria": sum(r["meets_criteria"] for r in rows),
        "walks_outside_criteria": sum(r["walks"] and not r["meets_criteria"] for r in rows),
        "falls": sum(r["status"] in FALL_STATUSES for r in rows),
        "refused": sum(r["status"] == "refused" for r in rows),
        "crashed": sum(r["status"] == "crashed" for r in rows),
        "collide_but_accepted": sum(r["feet_collide"] and r["status"] != "refused" for r in rows),
    }


def measure_envelope(
    *,
    grid: int = 6,
    samples: int = 20,
    seed: int = 0,
    backend: str = "lipm",
    jobs: int = 1,
    base: str = "ten_steps",
    sl_sw_step_duration: float = 1.0,
    sl_sw_double_support_duration: float = 0.2,
    progress: Callable[[str, int, EnvelopeResult], None] | None = None,
    command: str = "",
    started: Callable[[list[tuple[str, int]]], None] | None = None,
    within: Sequence[str] = (),
) -> dict[str, Any]:
    """The two maps (``grid`` x ``grid`` each, none if 0) and ``samples`` random gaits, run.

    ``within`` narrows the random gaits' ranges (``narrow_envelope``: ``FIELD=LO:HI`` strings);
    the maps span the whole envelope.

    Returns the JSON-ready record: settings, envelope, criteria, maps (axes, shape, results),
    samples, counts. ``started`` is told every gait's (kind, index), in the order they run, before
    the first runs; ``progress(kind, index, result)`` is called once per gait, in that order.
    """
    from walker.scenario import load_scenario

    if not isinstance(grid, int) or isinstance(grid, bool) or grid < 0 or grid == 1:
        raise ScenarioError("--grid", "grid", f"must be 0 (no maps) or at least 2, got {grid!r}")
    if not isinstance(seed, int) or isinstance(seed, bool) or seed < 0:
        raise ScenarioError("--seed", "seed", f"must be a non-negative integer, got {seed!r}")
    base_scenario = load_scenario(base)
    envelope, sampled_from, grids, sampled = _envelope_gaits(
        base_scenario, grid, samples, seed, within, sl_sw_step_duration,
        sl_sw_double_support_duration,
    )  # fmt: skip
    kinds = [(g.name, i) for g in grids for i in range(len(g.gaits))]
    kinds += [("sample", i) for i in range(len(sampled))]
    gaits = [gait for g in grids for gait in g.gaits] + sampled

    def step(i: int, r: EnvelopeResult) -> None:
        if progress is not None:
            progress(kinds[i][0], kinds[i][1], r)

    if started is not None:
        started(list(kinds))
    wall0 = _time.perf_counter()
    results = run_envelope(gaits, backend=backend, jobs=jobs, base=base, progress=step)
    wall = _time.perf_counter() - wall0
    rows = [r.to_dict() for r in results]
    maps, at = _map_records(grids, rows)
    settings = {
        "base": base,
        "backend": backend,
        "grid": grid,
        "samples": samples,
        "seed": seed,
        "jobs": jobs,
        "sl_sw_step_duration_s": sl_sw_step_duration,
        "sl_sw_double_support_duration_s": sl_sw_double_support_duration,
        "foot_width_m": base_scenario.robot.foot_width,
        "control_dt_s": base_scenario.controller.control_dt,
    }
    return {
        "settings": settings,
        "command": command,
        **_envelope_ranges(envelope, sampled_from),
        "criteria": {
            "max_dcm_rms_m": MAX_DCM_RMS_M,
            "max_landing_error_m": MAX_LANDING_ERROR_M,
            "walks": "status ok (no fall, divergence, IK failure; the DCM ends capturable)",
        },
        "maps": maps,
        "samples": {"results": rows[at:]},
        "counts": count_results(results),
        "wall_time_s": wall,
    }


def _envelope_gaits(
    base_scenario: Any,
    grid: int,
    samples: int,
    seed: int,
    within: Sequence[str],
    sl_sw_step_duration: float,
    sl_sw_double_support_duration: float,
) -> tuple[Envelope, Envelope, list[GaitGrid], list[dict[str, Any]]]:
    """The gaits ``measure_envelope`` runs: (the robot's envelope, the one the random gaits are
    drawn from, the maps, the random gaits). Refuses a ``--within`` outside the envelope and
    a run of nothing (no maps and no samples)."""
    envelope = envelope_of(base_scenario)
    sampled_from = narrow_envelope(within, envelope)
    grids = [
        grid_gaits(
            name,
            grid,
            base_gait=base_scenario.gait,
            step_duration=sl_sw_step_duration,
            double_support_duration=sl_sw_double_support_duration,
            envelope=envelope,
        )
        for name in (MAPS if grid else ())
    ]
    sampled = sample_gaits(samples, seed, sampled_from)
    if not grids and not sampled:
        raise ScenarioError("--grid/--samples", "grid", "nothing to run: both are 0")
    return envelope, sampled_from, grids, sampled


def _map_records(grids: Sequence[GaitGrid], rows: list[dict]) -> tuple[dict[str, Any], int]:
    """Each map's record (its axes, shape and results, the map's share of ``rows``, which
    hold the maps' results in ``grids``' order, then the samples'), and where the samples'
    results start in ``rows``."""
    maps, at = {}, 0
    for g in grids:
        maps[g.name] = {
            "x_field": g.x_field,
            "y_field": g.y_field,
            "x_values": list(g.x_values),
            "y_values": list(g.y_values),
            "shape": list(g.shape),
            "results": rows[at : at + len(g.gaits)],
        }
        at += len(g.gaits)
    return maps, at


def _envelope_ranges(envelope: Envelope, sampled_from: Envelope) -> dict[str, Any]:
    """The record's ``envelope`` (every range as a list) and ``sampled_within`` (the ranges
    ``--within`` narrowed for the random gaits; empty when it narrowed none)."""
    env = asdict(envelope)
    return {
        "envelope": {k: list(v) if isinstance(v, tuple) else v for k, v in env.items()},
        # the ranges the random gaits were drawn from: the envelope's unless --within narrowed them
        "sampled_within": {
            name: list(getattr(sampled_from, name))
            for name in RANGE_FIELDS
            if getattr(sampled_from, name) != getattr(envelope, name)
        },
    }


# -- output ------------------------------------------------------------------------------------
def _short_gait(g: Mapping[str, Any]) -> str:
    return (
        f"SD {g['step_duration']:.2f} DSD {g['double_support_duration']:.2f} "
        f"SL {g['step_length']:+.2f} LAT {g['step_lateral']:+.2f} SW {g['step_width']:.2f} "
        f"SH {g['swing_height']:.2f} N {g['steps']:2d}"
    )


def format_result(kind: str, index: int, r: EnvelopeResult | Mapping[str, Any]) -> str:
    """One line about one gait."""
    d = r.to_dict() if isinstance(r, EnvelopeResult) else r
    head = f"{kind:6s} {index:3d}  {_short_gait(d['gait'])}  "
    if d["status"] == "refused":
        return head + f"refused: {d['reason']}"
    if d["status"] == "crashed":
        return head + f"CRASHED: {d['reason']}"
    rms, landing = d["rms_dcm_error_m"], d["max_landing_error_m"]
    numbers = (
        f"DCM RMS {rms['x'] * 1000:5.1f}/{rms['y'] * 1000:5.1f} mm, "
        f"landing {landing * 1000:5.1f} mm"
    )
    if d["walks"]:
        verdict = "walks, meets the criteria" if d["meets_criteria"] else "walks, misses criteria"
        return head + f"{verdict} ({numbers})"
    return head + f"{d['status']} at {d['fall_time_s']:.2f} s ({numbers}): {d['reason']}"


def format_counts(counts: Mapping[str, int]) -> str:
    """The summary line: "N of M gaits walk within the criteria; K fall; R refused" (and more)."""
    line = (
        f"{counts['meets_criteria']} of {counts['total']} gaits walk within the criteria; "
        f"{counts['falls']} fall; {counts['refused']} refused"
    )
    if counts["walks_outside_criteria"]:
        line += f"; {counts['walks_outside_criteria']} walk but miss the criteria"
    if counts["crashed"]:
        line += f"; {counts['crashed']} crashed"
    if counts["collide_but_accepted"]:
        line += f"; {counts['collide_but_accepted']} with colliding feet were not refused"
    return line


def write_envelope_json(data: Mapping[str, Any], path: Path) -> None:
    """Write the record as JSON, atomically."""
    import json

    from walker.atomic import atomic_write_bytes

    atomic_write_bytes(Path(path), (json.dumps(data, indent=2) + "\n").encode())


# marker, colour, label; filled markers get a dark edge so they read on white
_STYLE = {
    "meets": ("o", "tab:green", "walks, meets the criteria"),
    "misses": ("o", "tab:orange", "walks, misses the RMS/landing criteria"),
    "falls": ("x", "tab:red", "falls (fell, diverged, IK failed)"),
    "refused": ("s", "0.65", "refused by the scenario loader"),
    "crashed": ("+", "k", "crashed"),
}


def _category(r: Mapping[str, Any]) -> str:
    if r["status"] == "refused":
        return "refused"
    if r["status"] == "crashed":
        return "crashed"
    if r["walks"]:
        return "meets" if r["meets_criteria"] else "misses"
    return "falls"


def _collide_accepted(r: Mapping[str, Any]) -> bool:
    return bool(r["feet_collide"]) and r["status"] != "refused"


def _scatter(ax, points: list[tuple[float, float, str]]) -> None:
    for cat, (marker, colour, label) in _STYLE.items():
        xy = [(x, y) for x, y, c in points if c == cat]
        if not xy:
            continue
        xs, ys = zip(*xy, strict=True)
        filled = marker in "os"
        ax.scatter(
            xs,
            ys,
            marker=marker,
            s=70 if filled else 80,
            c=colour,
            edgecolors="0.2" if filled else None,
            linewidths=0.6 if filled else 2.0,
            label=f"{label} ({len(xy)})",
            zorder=3,
        )


def plot_envelope(data: Mapping[str, Any], path: Path) -> None:
    """The walk/fall map: SD x DSD/SD, SL x SW, and the random samples (SD x SL), as a PNG."""
    from matplotlib.figure import Figure  # no pyplot: no global state, renders with Agg

    from walker.atomic import atomic_write_bytes

    maps, samples = data["maps"], data["samples"]["results"]
    settings, env = data["settings"], data["envelope"]
    panels = [*maps, *(["samples"] if samples else [])]
    # wide enough for the title with one panel too
    fig = Figure(figsize=(max(9.0, 5.2 * len(panels)), 5.4), layout="constrained")
    axes = fig.subplots(1, max(1, len(panels)), squeeze=False)[0]
    for ax, name in zip(axes, panels, strict=False):
        if name == "sd_dsd":
            pts = _sd_dsd_panel(ax, maps[name]["results"], env)
        elif name == "sl_sw":
            pts = _sl_sw_panel(ax, maps[name]["results"], settings)
        else:
            pts = _samples_panel(ax, samples, data)
        _scatter(ax, pts)
        _mark_collisions(ax, pts, samples if name == "samples" else maps[name]["results"])
        ax.grid(True, alpha=0.3)
        ax.margins(0.08)
        ax.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.13), ncol=2)
    c = data["counts"]
    fig.suptitle(
        f"Gait envelope of {settings['base']} on {settings['backend']}: {c['meets_criteria']} of "
        f"{c['total']} gaits walk within the criteria, {c['walks_outside_criteria']} walk outside "
        f"them, {c['falls']} fall, {c['refused']} refused\n"
        f"criteria: no fall, DCM RMS <= {MAX_DCM_RMS_M * 1000:g} mm per plane, every landing "
        f"within {MAX_LANDING_ERROR_M * 1000:g} mm of its plan",
        fontsize=10,
    )
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=100)
    atomic_write_bytes(Path(path), buf.getvalue())


def _sd_dsd_panel(
    ax: Any, rows: list[Mapping[str, Any]], env: Mapping[str, Any]
) -> list[tuple[float, float, str]]:
    """Label the SD x DSD/SD map's axes and title; returns its points (x, y, category)."""
    pts = [
        (
            r["gait"]["step_duration"],
            r["gait"]["double_support_duration"] / r["gait"]["step_duration"],
            _category(r),
        )
        for r in rows
    ]
    ax.set_xlabel("step duration SD [s]")
    ax.set_ylabel("double support DSD / SD [-]")
    sl = sorted({r["gait"]["step_length"] for r in rows})
    sl_text = f"{sl[0]:g} m" if len(sl) == 1 else f"{sl[0]:g} to {sl[-1]:g} m"
    ax.set_title(
        f"SD x DSD/SD (SL {sl_text}, at most {env['max_speed']:g} m/s; "
        f"SW {rows[0]['gait']['step_width']:g} m)",
        fontsize=9,
    )
    return pts


def _sl_sw_panel(
    ax: Any, rows: list[Mapping[str, Any]], settings: Mapping[str, Any]
) -> list[tuple[float, float, str]]:
    """Draw the sole width on the SL x SW map, label its axes and title; returns its points."""
    pts = [(r["gait"]["step_length"], r["gait"]["step_width"], _category(r)) for r in rows]
    ax.axhline(settings["foot_width_m"], color="0.5", ls=":", lw=1)
    ax.text(
        0.02, settings["foot_width_m"], " sole width", color="0.4", fontsize=8,
        va="bottom", transform=ax.get_yaxis_transform(),
    )  # fmt: skip
    ax.set_xlabel("step length SL [m]")
    ax.set_ylabel("step width SW [m]")
    g = rows[0]["gait"]
    ax.set_title(
        f"SL x SW (SD {g['step_duration']:g} s, DSD {g['double_support_duration']:g} s)",
        fontsize=9,
    )
    return pts


def _samples_panel(
    ax: Any, samples: list[Mapping[str, Any]], data: Mapping[str, Any]
) -> list[tuple[float, float, str]]:
    """Draw the random gaits' panel (SD x SL): the envelope's bounds, bent by the speed limit,
    and the part ``--within`` drew from; label it; returns its points."""
    settings, env = data["settings"], data["envelope"]
    pts = [(r["gait"]["step_duration"], r["gait"]["step_length"], _category(r)) for r in samples]
    sd = np.linspace(*env["step_duration"], 301)  # the speed limit bends the bounds
    v = env["max_speed"]
    ax.plot(sd, np.minimum(v * sd, env["step_length"][1]), color="0.5", ls=":", lw=1)
    ax.plot(sd, np.maximum(-v * sd, env["step_length"][0]), color="0.5", ls=":", lw=1)
    ax.set_xlabel("step duration SD [s]")
    ax.set_ylabel("step length SL [m]")
    within = data.get("sampled_within", {})
    drawn = (
        "drawn within " + ", ".join(f"{k} {lo:g}:{hi:g}" for k, (lo, hi) in within.items())
        if within
        else "all fields drawn"
    )
    if "step_duration" in within or "step_length" in within:  # the part drawn from
        (s0, s1), (l0, l1) = (within.get(k, env[k]) for k in ("step_duration", "step_length"))
        ax.plot([s0, s1, s1, s0, s0], [l0, l0, l1, l1, l0], color="tab:blue", ls="--", lw=1)
    ax.set_title(
        f"{len(samples)} random gaits (seed {settings['seed']}; {drawn}; dotted: the envelope)",
        fontsize=9,
        wrap=True,
    )
    return pts


def _mark_collisions(
    ax: Any, pts: list[tuple[float, float, str]], rows: list[Mapping[str, Any]]
) -> None:
    """Ring the gaits whose feet collide that the loader still accepted: the collision rule
    says refuse, the loader did not, and the plot shows the disagreement."""
    collide = [(x, y) for (x, y, _), r in zip(pts, rows, strict=True) if _collide_accepted(r)]
    if collide:  # the collision rule says refuse, the loader did not: show the disagreement
        xs, ys = zip(*collide, strict=True)
        ax.scatter(
            xs, ys, marker="o", s=190, facecolors="none", edgecolors="tab:purple",
            linewidths=1.5, zorder=4,
            label=f"feet collide (SW - |lateral| < sole width), not refused ({len(collide)})",
        )  # fmt: skip
