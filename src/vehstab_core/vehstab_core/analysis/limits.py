r"""A car's limits at one speed, from continuation alone (no region file).

For a speed V_x and friction mu, :func:`steering_limits` answers "where are this car's limits?":

* the **critical steering angles** of the stable set the car is on when driving straight (the
  stable segment of the equilibrium branch through delta = 0), on both sides, with what ends it:
  a saddle-node (the stable node meets a saddle: the car spins), a Hopf point (the focus loses
  stability), or none within the steering range (+inf / -inf, as in StabilityStatus);
* every stable interval in delta at that speed (stability can be regained beyond a Hopf point);
* the **grip limit** (:func:`grip_limit`): the largest steady lateral acceleration on that stable
  set, the steering angle where it peaks, and which axle saturates first;
* the **subcritical band** beyond each subcritical Hopf point (l1 > 0), where a stable focus
  coexists with an unstable cycle and its basin is small;

and :func:`critical_speeds` gives, at a steering angle, the speed up to which the low-speed
equilibrium stays stable.

Steady lateral acceleration
---------------------------
At an equilibrium dbeta/dt = 0, so a_y = V_x (dbeta/dt + r) = V_x r, and with the reduction of
:mod:`vehstab_core.model.reduction` (r = L F_yr / (l_f m V) on the reference road)

    a_y = (mu / mu_ref) L F_r(alpha_r) / (l_f m)        [m/s^2]

a function of the rear slip angle alone. Along the stable segment a_y peaks either where
d alpha_r / d delta = 0, i.e. dh/d delta = 0: the front axle's force (times cos delta) has peaked,
more steering gives less grip -- **plough** (terminal understeer, a loss of path, not of
stability) -- or at the segment's end: the stable set ends first (**spin** at a saddle-node, or
a Hopf point). The limiting axle is the one nearer its peak force at the grip limit.

The grip limit is the one function the monitor's plough margin calls at precompute time: it takes
an existing one-parameter diagram (``diagram=``), so that a region row computes its continuation
once; on the reference road (``params.with_mu(mu_ref)`` and ``speed`` = V_eff) it returns the
reference a_y, which scales with mu / mu_ref. Steering angles are friction invariant.

Units SI, angles radians, signs REP-103 (positive delta and a_y turn left). The model is odd, so
the right-hand limits are the mirror images of the left-hand ones; both are computed, not
mirrored, so that a test can check the symmetry.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass
from typing import Callable

import numpy as np
from scipy.optimize import minimize_scalar

from ..errors import InputError
from ..model.axle import Axle
from ..model.params import ModelParams
from ..model.reduction import reduced_jet_scalar, state_from_alpha_r_scalar
from ..model.single_track import friction_scale, tyre_jet_scalar, tyre_peak_force
from .branches import (BifurcationDiagram, BoundaryType, Parameter, StableSegment,
                       bifurcation_diagram, stable_segments)

__all__ = [
    "Axle",
    "Side",
    "GripLimitKind",
    "GripLimit",
    "SteeringLimit",
    "StableInterval",
    "SubcriticalInterval",
    "SteeringLimits",
    "CriticalSpeed",
    "grip_limit",
    "steering_limits",
    "critical_speeds",
]

INF = math.inf
NAN = math.nan

BandEnd = Callable[[ModelParams, float], float]
"""``band_end(reference_params, V_eff)`` -> delta where the subcritical cycle ends [rad] (NaN if
not found); :func:`vehstab_core.phaseplane.cycles.cycle_end` does this (a layer above)."""


class Side(enum.IntEnum):
    """Turning direction: the sign of delta and a_y (REP-103: left is positive)."""

    LEFT = 1
    RIGHT = -1


class GripLimitKind(str, enum.Enum):
    """What ends the rise of steady lateral acceleration with steering."""

    PLOUGH = "plough"
    """a_y peaks inside the stable set: beyond it more steering gives less a_y (terminal
    understeer); the car stays stable but runs wide."""
    STABILITY = "stability"
    """The stable set ends (saddle-node or Hopf point) while a_y still rises: the car spins."""
    NONE = "none"
    """a_y still rises at the edge of the steering range (no limit in range)."""


@dataclass(frozen=True)
class GripLimit:
    """The grip limit on one side at one speed (actual friction)."""

    longitudinal_speed: float
    """V_x [m/s]."""
    mu: float
    """Road friction [-]."""
    side: Side
    max_lateral_acceleration: float
    """Largest steady a_y = V_x r on the stable set through delta = 0 [m/s^2], signed like the
    side; NaN if driving straight is not stable."""
    steering_angle: float
    """delta where it peaks [rad] (signed like the side)."""
    kind: GripLimitKind
    limiting_axle: Axle | None
    """The axle nearer its peak force at the grip limit (saturates first); None if NaN."""
    front_utilisation: float
    """|F_yf| / peak front force at the grip limit [-]."""
    rear_utilisation: float
    """|F_yr| / peak rear force at the grip limit [-]."""
    sideslip_angle: float
    """beta at the grip limit [rad]."""
    yaw_rate: float
    """r at the grip limit [rad/s]."""

    def to_dict(self) -> dict:
        """JSON-ready dict (non-finite floats left to the CLI's convention)."""
        return {"side": self.side.name.lower(),
                "max_lateral_acceleration": self.max_lateral_acceleration,
                "steering_angle": self.steering_angle, "kind": self.kind.value,
                "limiting_axle": None if self.limiting_axle is None
                else self.limiting_axle.name.lower(),
                "front_utilisation": self.front_utilisation,
                "rear_utilisation": self.rear_utilisation,
                "sideslip_angle": self.sideslip_angle, "yaw_rate": self.yaw_rate}


@dataclass(frozen=True)
class SteeringLimit:
    """One end of the stable set through delta = 0."""

    steering_angle: float
    """Critical delta [rad]; +inf (left) / -inf (right) with boundary NONE when the set reaches
    the edge of the steering range; NaN if driving straight is not stable."""
    boundary: BoundaryType

    def to_dict(self) -> dict:
        """JSON-ready dict."""
        return {"steering_angle": self.steering_angle,
                "boundary": self.boundary.name.lower()}


@dataclass(frozen=True)
class StableInterval:
    """A stable interval in delta [rad] at one speed, with what ends it on each side."""

    low: float
    high: float
    boundary_low: BoundaryType
    boundary_high: BoundaryType

    def to_dict(self) -> dict:
        """JSON-ready dict."""
        return {"low": self.low, "high": self.high,
                "boundary_low": self.boundary_low.name.lower(),
                "boundary_high": self.boundary_high.name.lower()}


@dataclass(frozen=True)
class SubcriticalInterval:
    """The subcritical band beyond one subcritical Hopf point, in delta [rad]."""

    hopf_steering_angle: float
    """delta_H: the focus is stable on the far side of it (away from delta = 0)."""
    end_steering_angle: float
    """delta where the unstable cycle ends (homoclinic loop); NaN if not computed."""
    lyapunov_coefficient: float
    """l1 > 0 at the Hopf point (actual coordinates)."""

    def to_dict(self) -> dict:
        """JSON-ready dict."""
        return {"hopf_steering_angle": self.hopf_steering_angle,
                "end_steering_angle": self.end_steering_angle,
                "lyapunov_coefficient": self.lyapunov_coefficient}


@dataclass(frozen=True)
class SteeringLimits:
    """Everything :func:`steering_limits` finds at one speed."""

    longitudinal_speed: float
    """V_x [m/s]."""
    mu: float
    """Road friction [-]."""
    max_steering_angle: float
    """The steering range searched is |delta| <= this [rad]."""
    left: SteeringLimit
    right: SteeringLimit
    grip_left: GripLimit
    grip_right: GripLimit
    stable_intervals: tuple[StableInterval, ...]
    subcritical_bands: tuple[SubcriticalInterval, ...]
    success: bool
    message: str

    def to_dict(self) -> dict:
        """JSON-ready dict."""
        return {"longitudinal_speed": self.longitudinal_speed, "mu": self.mu,
                "max_steering_angle": self.max_steering_angle,
                "critical_steering_angle_left": self.left.to_dict(),
                "critical_steering_angle_right": self.right.to_dict(),
                "grip_limit_left": self.grip_left.to_dict(),
                "grip_limit_right": self.grip_right.to_dict(),
                "stable_intervals": [s.to_dict() for s in self.stable_intervals],
                "subcritical_bands": [b.to_dict() for b in self.subcritical_bands],
                "success": self.success, "message": self.message}


@dataclass(frozen=True)
class CriticalSpeed:
    """At one steering angle: the speed range of the stable set through the lowest speed."""

    steering_angle: float
    """delta [rad]."""
    mu: float
    """Road friction [-]."""
    lower: float
    """Lowest stable V_x [m/s]: the low end of the speed range (boundary NONE) unless the
    low-speed equilibrium is unstable there; NaN if none is stable at the lowest speed."""
    upper: float
    """Critical V_x [m/s] where that equilibrium loses stability; +inf with boundary NONE if it
    stays stable to the top of the speed range."""
    boundary_upper: BoundaryType
    speed_range: tuple[float, float]
    """The V_x range searched [m/s]."""

    def to_dict(self) -> dict:
        """JSON-ready dict."""
        return {"steering_angle": self.steering_angle, "mu": self.mu,
                "critical_speed_lower": self.lower, "critical_speed_upper": self.upper,
                "boundary_upper": self.boundary_upper.name.lower(),
                "speed_range": list(self.speed_range)}


# ---------------------------------------------------------------------------------------------


def _check(speed: float, mu: float, max_steering_angle: float) -> None:
    for name, value in (("longitudinal_speed", speed), ("mu", mu),
                        ("max_steering_angle", max_steering_angle)):
        if not math.isfinite(value) or value <= 0:
            raise InputError(f"{name} must be finite and > 0, got {value!r}")
    if max_steering_angle >= math.pi / 2:
        raise InputError(f"max_steering_angle must be < pi/2 rad, got {max_steering_angle!r}")


def _diagram(params: ModelParams, speed: float, mu: float, max_steering_angle: float,
             diagram: BifurcationDiagram | None) -> BifurcationDiagram:
    if diagram is None:
        return bifurcation_diagram(params, Parameter.STEERING_ANGLE, longitudinal_speed=speed,
                                   mu=mu, parameter_range=(-max_steering_angle,
                                                           max_steering_angle))
    if (diagram.vary is not Parameter.STEERING_ANGLE
            or not math.isclose(float(diagram.longitudinal_speed), speed, rel_tol=1e-12)
            or not math.isclose(diagram.mu, mu, rel_tol=1e-12)):
        raise InputError("diagram must vary steering_angle at the given speed and friction")
    return diagram


def _straight_segment(segments: tuple[StableSegment, ...]) -> StableSegment | None:
    """The stable segment that holds delta = 0 (the car driving straight), if any."""
    for s in segments:
        if s.low <= 0.0 <= s.high and s.high > s.low:
            return s
    return None


def _lateral_acceleration(params: ModelParams, alpha_r: float, s: float) -> float:
    """Steady a_y [m/s^2] at rear slip angle alpha_r, friction scale s = mu / mu_ref."""
    veh = params.vehicle
    fr = tyre_jet_scalar(params.tyre_rear, alpha_r, 0)[0]
    return s * veh.wheelbase * fr / (veh.front_axle_distance * veh.mass)


def _solve_alpha(params: ModelParams, guess: float, delta: float, v_eff: float) -> float:
    """Newton on h(a; delta) from a nearby guess (the segment's polyline): the stable root."""
    a = guess
    for _ in range(30):
        j = reduced_jet_scalar(params, a, delta, v_eff)
        step = j.h / j.h_a
        a -= step
        if abs(step) < 1e-14:
            break
    return a


def _refine_peak(params: ModelParams, seg_p: np.ndarray, seg_a: np.ndarray, k: int,
                 v_eff: float, s: float, sign: int) -> tuple[float, float]:
    """(delta, alpha_r) of the a_y peak between the polyline's neighbours of node k."""
    lo, hi = float(seg_p[k - 1]), float(seg_p[k + 1])

    def alpha(d: float) -> float:
        return _solve_alpha(params, float(np.interp(d, seg_p, seg_a)), d, v_eff)

    res = minimize_scalar(lambda d: -sign * _lateral_acceleration(params, alpha(d), s),
                          bounds=(lo, hi), method="bounded", options={"xatol": 1e-9})
    d = float(res.x)
    return d, alpha(d)


def _grip_result(params: ModelParams, speed: float, mu: float, side: Side, delta: float,
                 a: float, kind: GripLimitKind) -> GripLimit:
    s = float(friction_scale(params, mu))
    v_eff = speed / math.sqrt(s)
    veh = params.vehicle
    beta, r_ref = state_from_alpha_r_scalar(params, a, v_eff)
    alpha_f = a + veh.wheelbase * r_ref / v_eff - delta
    uf = abs(tyre_jet_scalar(params.tyre_front, alpha_f, 0)[0]) / tyre_peak_force(params.tyre_front)
    ur = abs(tyre_jet_scalar(params.tyre_rear, a, 0)[0]) / tyre_peak_force(params.tyre_rear)
    return GripLimit(speed, mu, side, _lateral_acceleration(params, a, s), delta, kind,
                     Axle.FRONT if uf >= ur else Axle.REAR, uf, ur, beta,
                     r_ref * math.sqrt(s))


def _no_grip(speed: float, mu: float, side: Side) -> GripLimit:
    return GripLimit(speed, mu, side, NAN, NAN, GripLimitKind.NONE, None, NAN, NAN, NAN, NAN)


def _grip_on_segment(params: ModelParams, seg: StableSegment, speed: float, mu: float,
                     side: Side) -> GripLimit:
    """The a_y peak on the part of ``seg`` from delta = 0 towards ``side``."""
    s = float(friction_scale(params, mu))
    v_eff = speed / math.sqrt(s)
    sign = int(side)
    p, a = seg.parameter, seg.alpha_r
    a0 = _solve_alpha(params, float(np.interp(0.0, p, a)), 0.0, v_eff)
    # The polyline from delta = 0 outwards, as (|delta| increasing) arrays.
    keep = sign * p > 0
    p_side = np.concatenate([[0.0], p[keep]]) if sign > 0 else np.concatenate([p[keep], [0.0]])
    a_side = np.concatenate([[a0], a[keep]]) if sign > 0 else np.concatenate([a[keep], [a0]])
    if sign < 0:
        p_side, a_side = p_side[::-1], a_side[::-1]
    ay = np.array([sign * _lateral_acceleration(params, float(x), s) for x in a_side])
    k = int(np.argmax(ay))
    if k == ay.size - 1:
        end = seg.type_high if sign > 0 else seg.type_low
        kind = GripLimitKind.NONE if end is BoundaryType.NONE else GripLimitKind.STABILITY
        return _grip_result(params, speed, mu, side, float(p_side[k]), float(a_side[k]), kind)
    if k == 0:  # only if the segment is degenerate: a_y rises from zero with steering
        return _grip_result(params, speed, mu, side, 0.0, a0, GripLimitKind.PLOUGH)
    order = np.argsort(p_side)
    idx = int(np.nonzero(order == k)[0][0])
    d, al = _refine_peak(params, p_side[order], a_side[order], idx, v_eff, s, sign)
    return _grip_result(params, speed, mu, side, d, al, GripLimitKind.PLOUGH)


def grip_limit(params: ModelParams, longitudinal_speed: float, mu: float | None = None, *,
               side: Side = Side.LEFT, max_steering_angle: float = 0.3,
               diagram: BifurcationDiagram | None = None) -> GripLimit:
    """The largest steady lateral acceleration on the stable set through delta = 0.

    Parameters
    ----------
    longitudinal_speed : V_x [m/s] (V_eff on the reference road).
    mu : road friction [-]; default the preset's.
    side : LEFT (delta, a_y > 0) or RIGHT (the mirror image).
    max_steering_angle : steering range searched, |delta| <= this [rad].
    diagram : a steering diagram at this speed and friction to reuse (e.g. a region row's);
        computed if not given.

    Returns the peak a_y [m/s^2], the delta where it peaks [rad], whether it is a plough
    (interior peak), the end of the stable set, or neither within the range, and which axle
    saturates first. NaN fields if driving straight is not stable at this speed.
    """
    mu = params.road.mu if mu is None else float(mu)
    speed = float(longitudinal_speed)
    _check(speed, mu, max_steering_angle)
    diag = _diagram(params, speed, mu, max_steering_angle, diagram)
    seg = _straight_segment(stable_segments(diag))
    if seg is None:
        return _no_grip(speed, mu, Side(side))
    return _grip_on_segment(params, seg, speed, mu, Side(side))


def _side_limit(seg: StableSegment | None, side: Side) -> SteeringLimit:
    if seg is None:
        return SteeringLimit(NAN, BoundaryType.NONE)
    end, kind = (seg.high, seg.type_high) if side is Side.LEFT else (seg.low, seg.type_low)
    if kind is BoundaryType.NONE:
        return SteeringLimit(INF if side is Side.LEFT else -INF, kind)
    return SteeringLimit(float(end), kind)


def _bands(params: ModelParams, diag: BifurcationDiagram, band_end: BandEnd | None
           ) -> tuple[SubcriticalInterval, ...]:
    """Subcritical Hopf points on either side, with the cycle's end if ``band_end`` is given."""
    out = []
    ref = params.with_mu(params.road.mu_ref)
    v_eff = float(diag.longitudinal_speed) / math.sqrt(float(friction_scale(params, diag.mu)))
    ends: dict[float, float] = {}
    for p in diag.points:
        if p.type is not BoundaryType.HOPF or not (p.lyapunov_coefficient or 0.0) > 0:
            continue
        key = round(abs(p.steering_angle), 9)
        if band_end is not None and key not in ends:
            ends[key] = float(band_end(ref, v_eff))  # mirror symmetric: once per |delta_H|
        end = ends.get(key, NAN)
        out.append(SubcriticalInterval(p.steering_angle, math.copysign(end, p.steering_angle),
                                       float(p.lyapunov_coefficient)))
    return tuple(out)


def steering_limits(params: ModelParams, longitudinal_speed: float, mu: float | None = None, *,
                    max_steering_angle: float = 0.3, band_end: BandEnd | None = None,
                    diagram: BifurcationDiagram | None = None) -> SteeringLimits:
    """The car's limits in steering at one speed (see the module docstring).

    ``band_end(reference_params, V_eff)`` locates where a subcritical cycle ends (the phase
    plane's job, a layer above this one); without it the bands' ends are NaN.
    """
    mu = params.road.mu if mu is None else float(mu)
    speed = float(longitudinal_speed)
    _check(speed, mu, max_steering_angle)
    diag = _diagram(params, speed, mu, max_steering_angle, diagram)
    segments = stable_segments(diag)
    seg = _straight_segment(segments)
    grips = [_no_grip(speed, mu, side) if seg is None
             else _grip_on_segment(params, seg, speed, mu, side)
             for side in (Side.LEFT, Side.RIGHT)]
    intervals = tuple(StableInterval(s.low, s.high, s.type_low, s.type_high) for s in segments)
    return SteeringLimits(speed, mu, float(max_steering_angle), _side_limit(seg, Side.LEFT),
                          _side_limit(seg, Side.RIGHT), grips[0], grips[1], intervals,
                          _bands(params, diag, band_end), diag.success, diag.message)


def critical_speeds(params: ModelParams, steering_angle: float, mu: float | None = None, *,
                    speed_range: tuple[float, float] = (2.5, 90.0)) -> CriticalSpeed:
    """At steering angle delta [rad]: up to which V_x [m/s] the low-speed equilibrium is stable.

    The stable segment in V_x that holds the lowest speed of ``speed_range`` [m/s]; its upper end
    and boundary type (+inf, NONE if it reaches the top of the range).
    """
    mu = params.road.mu if mu is None else float(mu)
    delta = float(steering_angle)
    lo, hi = (float(v) for v in speed_range)
    if not (math.isfinite(delta) and abs(delta) < math.pi / 2):
        raise InputError(f"steering_angle must be finite with |delta| < pi/2, got {delta!r}")
    if not (math.isfinite(lo) and math.isfinite(hi) and 0 < lo < hi):
        raise InputError(f"speed_range must be finite with 0 < low < high, got {speed_range}")
    diag = bifurcation_diagram(params, Parameter.LONGITUDINAL_SPEED, steering_angle=delta, mu=mu,
                               parameter_range=(lo, hi))
    low_end = [s for s in stable_segments(diag) if s.low <= lo * (1 + 1e-9)]
    if not low_end:
        return CriticalSpeed(delta, mu, NAN, NAN, BoundaryType.NONE, (lo, hi))
    seg = max(low_end, key=lambda s: s.high)
    upper = INF if seg.type_high is BoundaryType.NONE else float(seg.high)
    return CriticalSpeed(delta, mu, float(seg.low), upper, seg.type_high, (lo, hi))
