"""Online stability assessment from a precomputed region: a pure function and a stateful wrapper.

:func:`assess` returns the fields of ``vehstab_msgs/StabilityStatus`` for one state and input.
It never raises for bad input (it returns level INVALID with the reason), never extrapolates
beyond the table (NOT_APPLICABLE) and solves nothing heavy: a few scalar evaluations of the
reduced model refine the interpolated equilibrium.

Conventions
-----------
* ``critical_steering_angle_left`` / ``_right``: nearest delta above / below the current one where
  the stable equilibrium the car is on is lost; +inf / -inf with boundary type NONE when the
  segment reaches the edge of the table (|delta| = max_steering_angle).
* ``steering_margin``: distance to the nearer of the two, > 0 inside a stable segment; with no
  stable equilibrium at the input, minus the distance to the nearest stable segment (and the
  critical angles are that segment's nearer ends: where stability is regained). Speeds alike,
  in actual m/s (``critical_speed_lower`` -inf / ``upper`` +inf for NONE).
* Without basin data in the region, ``in_basin`` is False, ``basin_distance`` NaN and the level
  rests on the margins alone (the reason says so).
* ``basin_distance``: signed distance to the basin edge in the scaled state (beta, L r / V_x)
  [rad], L the wheelbase, > 0 inside (see basin.py), to the basin shrunk by
  ``AssessOptions.basin_edge_margin`` (at most half its depth). ``basin_depth``: the same for
  the equilibrium itself, what ``basin_distance`` is relative to. Between basin grid nodes the
  state's offset from its equilibrium is judged at each bracketing node relative to that node's
  equilibrium (:func:`_basin`): inside only if inside at all of them (conservative), the distance
  from the nearest; a node beyond a fold shrinks the others' basins to the distance of the
  saddle at the inputs. A car sitting at its equilibrium is inside, however close the fold.
* LOW_MARGIN thresholds are relative (``AssessOptions``): steering margin below 10 % of the
  nearer critical angle, basin distance below half the basin depth; speed margin below 1 m/s.
* Levels, most severe first: INVALID (non-finite input, V_x <= 0, |delta| >= pi/2,
  |beta| >= pi/2, mu <= 0 or inf), NOT_APPLICABLE, UNSTABLE (no stable equilibrium or state
  outside its basin), SUBCRITICAL (inside the subcritical band), LOW_MARGIN (a margin or the basin
  distance below its threshold), STABLE.
"""

from __future__ import annotations

import enum
import math
from bisect import bisect_right
from dataclasses import dataclass, field
from functools import lru_cache
from operator import itemgetter

from ..model.single_track import _MATH, _jet, tyre_peak_force
from ..model.reduction import linearisation_scalar, reduced_jet_scalar, reduced_point_scalar
from ..model.roots import reference_equilibria
from ..model.axle import Axle
from .grip import LimitKind
from .kernels import compiled_basins
from .prediction import fold_time_to_loss, integrated_time_to_loss
from .table import Region

__all__ = ["Level", "WarningRule", "AssessOptions", "Assessment", "assess", "steering_reference",
           "StabilityMonitor", "DecisionFlags", "decision_flags", "outside_reason",
           "low_margin_reason", "plough_reason", "GripState", "grip_state", "limit_kind",
           "not_applicable_reason", "NO_BASIN_NOTE", "REASON_SUBCRITICAL",
           "REASON_STABLE", "REASON_NO_EQUILIBRIUM", "REASON_EDGE_OF_SEGMENT"]

INF = math.inf
NAN = math.nan


class Level(enum.IntEnum):
    """Values of StabilityStatus.level."""

    STABLE = 0
    LOW_MARGIN = 1
    SUBCRITICAL = 2
    UNSTABLE = 3
    INVALID = 4
    STALE = 5
    NOT_APPLICABLE = 6


class WarningRule(enum.IntEnum):
    """What makes a state UNSTABLE (``AssessOptions.warning_rule``)."""

    STATIC = 0
    """No stable equilibrium at the inputs, or the state outside its basin (the original rule)."""
    PREDICTIVE = 1
    """As STATIC, but only when loss of control is also predicted within
    ``AssessOptions.prediction_horizon`` (``time_to_loss_s``); a static UNSTABLE with loss
    further away is LOW_MARGIN, the reason saying when. Where the time is unknown (NaN) the
    static rule stands."""


# Severity order used for worst-case and hysteresis (INVALID/N/A/STALE handled apart).
_SEVERITY = {Level.STABLE: 0, Level.LOW_MARGIN: 1, Level.SUBCRITICAL: 2, Level.UNSTABLE: 3,
             Level.NOT_APPLICABLE: 4, Level.STALE: 5, Level.INVALID: 6}


@dataclass(frozen=True)
class AssessOptions:
    """Thresholds and worst-case settings of the assessment (design values, frozen)."""

    steering_margin_fraction: float = 0.1
    """LOW_MARGIN when the steering margin is below this fraction of the nearer critical
    steering angle's magnitude [-] (0.1: beyond 90 % of the critical angle). Relative, because
    the critical angle itself spans 0.019 rad (40 m/s, mu 0.3) to 0.3 rad."""
    speed_margin_threshold: float = 1.0
    """LOW_MARGIN below this speed margin [m/s]."""
    basin_depth_fraction: float = 0.5
    """LOW_MARGIN when the basin distance is below this fraction of the basin depth (the
    equilibrium's own distance to the edge) [-]: the state has used half of its basin. Relative,
    because the depth spans 0.09 (10 m/s, straight) to a few mrad (near a fold, 40 m/s)."""
    basin_edge_margin: float = 0.005
    """The basin is shrunk by this much [rad, scaled state], at most by half its depth, before
    use, except in the subcritical band: it covers the change of the basin's shape between grid
    nodes (test_region.py checks the rule against simulation)."""
    mu_interval: tuple[float, float] = (0.1, 1.0)
    """Friction range scanned when mu is unknown (NaN) [-]."""
    mu_samples: int = 10
    """Friction values scanned (geometric, ends included) when mu is unknown."""
    sideslip_sigma_factor: float = 2.0
    """k: the worst case is taken over beta +/- k sigma."""
    max_steering_angle: float = math.pi / 2
    """|delta| at or beyond this is INVALID [rad] (physically meaningless)."""
    predict: bool = False
    """Whether ``time_to_loss_s`` is computed also under the STATIC rule (False: NaN). Off by
    default while its cost is 1.7-2.2x an assessment without it (docs/prediction.md); the
    PREDICTIVE rule always computes it."""
    warning_rule: WarningRule = WarningRule.STATIC
    """STATIC (the original rule) or PREDICTIVE (UNSTABLE only with loss within the horizon)."""
    prediction_horizon: float = 1.5
    """Under PREDICTIVE: UNSTABLE when the predicted time to loss is at most this [s]."""
    grip_margin_fraction: float = 0.1
    """LOW_MARGIN when the lateral acceleration margin is below this fraction of the grip limit
    (the largest steady a_y of the stable branch, region/grip.py) [-], or the steering is past
    the a_y peak of a plough limit (0.1: beyond 90 % of the limit). Relative, because the limit
    scales with friction (10.2 m/s^2 for bmw_320i on a dry road, a third of it on snow)."""


@dataclass(frozen=True)
class Assessment:
    """One assessment, field names as in StabilityStatus (SI units, radians)."""

    level: Level
    reason: str
    boundary_type_left: int = 0
    boundary_type_right: int = 0
    boundary_type_lower: int = 0
    boundary_type_upper: int = 0
    critical_steering_angle_left: float = NAN
    critical_steering_angle_right: float = NAN
    steering_margin: float = NAN
    critical_speed_lower: float = NAN
    critical_speed_upper: float = NAN
    speed_margin: float = NAN
    in_basin: bool = False
    basin_distance: float = NAN
    basin_depth: float = NAN
    """Distance of the equilibrium itself to its basin edge [rad, scaled state]; NaN if none."""
    in_subcritical_region: bool = False
    equilibrium_sideslip_angle: float = NAN
    equilibrium_yaw_rate: float = NAN
    eigenvalues_real: tuple[float, float] = (NAN, NAN)
    eigenvalues_imag: tuple[float, float] = (NAN, NAN)
    front_utilisation: float = NAN
    rear_utilisation: float = NAN
    mu_used: float = NAN
    """Friction the worst case was found at [-] (the given one if known)."""
    time_to_loss_s: float = NAN
    """Predicted time until |beta| exceeds the loss bound if the inputs are held [s]
    (region/prediction.py): +inf when the state converges, NaN when not known (no basin or
    prediction data in the region, or not computed)."""
    lateral_acceleration_margin: float = NAN
    """Grip limit minus the current steady lateral acceleration, a_y,max - |V_x r| [m/s^2]
    (region/grip.py); NaN when not known (old region file, no stable straight-ahead branch)."""
    limit_kind: LimitKind = LimitKind.NONE
    """Which limit is near: SPIN (the stable set's end, a fold or Hopf point, or the state is
    past it), PLOUGH (the steady a_y peaks first: terminal understeer) or NONE."""
    saturating_axle: Axle = Axle.NONE
    """The axle that saturates first at this speed's grip limit (NONE: not known)."""

    def to_dict(self) -> dict:
        """JSON-ready dict with the StabilityStatus field names (level as its name too)."""
        d = {k: getattr(self, k) for k in self.__dataclass_fields__}
        d["level"] = int(self.level)
        d["level_name"] = self.level.name
        d["limit_kind"] = int(self.limit_kind)
        d["saturating_axle"] = int(self.saturating_axle)
        d["eigenvalues_real"] = list(self.eigenvalues_real)
        d["eigenvalues_imag"] = list(self.eigenvalues_imag)
        return d


_FIELD_DEFAULTS = {k: f.default for k, f in Assessment.__dataclass_fields__.items()
                   if k not in ("level", "reason")}
_new = object.__new__


def _assessment(level: Level, reason: str, fields: dict) -> Assessment:
    """``Assessment(level, reason, **fields)`` for the hot path, without the frozen dataclass's
    ``__init__``: that sets each of the 27 fields through ``object.__setattr__`` and binds 25
    keywords, 6 us of an assessment's ~100 (2 us this way). The same object: every field set
    (the defaults, then ``fields``), nothing validated in either."""
    a = _new(Assessment)
    d = a.__dict__
    d.update(_FIELD_DEFAULTS)
    d.update(fields)
    d["level"] = level
    d["reason"] = reason
    return a


def _relabelled(a: Assessment, level: Level, reason: str) -> Assessment:
    """``dataclasses.replace(a, level=level, reason=reason)`` by :func:`_assessment`.

    ``replace`` rebuilds all 27 fields through the frozen ``__init__``: in the running monitor
    on Odometry + Imu (py-spy, bench/results/nodes_monitor_profile_car.json) it was 14 % of the
    input callback, through the hysteresis, the PREDICTIVE rule and the sigma/friction suffix
    below. The same object; ``a`` itself is left as it was."""
    return _assessment(level, reason, a.__dict__)


_AXLES = {int(a): a for a in Axle}


def _axle(value: int) -> Axle:
    """``Axle(value)`` by a lookup (an enum's call costs a microsecond; an unknown value still
    raises as the call does)."""
    a = _AXLES.get(value)
    return Axle(value) if a is None else a


def _invalid(reason: str) -> Assessment:
    return Assessment(Level.INVALID, reason)


def _finite(x) -> bool:
    try:
        return math.isfinite(x)
    except TypeError:
        return False


def assess(region: Region, steering_angle: float, longitudinal_speed: float,
           sideslip_angle: float, yaw_rate: float, mu: float | None = None,
           sideslip_angle_stddev: float = 0.0, options: AssessOptions = AssessOptions()
           ) -> Assessment:
    """Assess one state (beta [rad], r [rad/s]) at input (delta [rad], V_x [m/s], mu [-]).

    ``mu`` None: the region preset's; NaN: unknown, worst case over ``options.mu_interval``.
    ``sideslip_angle_stddev`` [rad]: worst case over beta +/- k sigma. Never raises for bad
    values: returns level INVALID with the reason.
    """
    try:
        d, v, b, r = (float(steering_angle), float(longitudinal_speed), float(sideslip_angle),
                      float(yaw_rate))
        sigma = float(sideslip_angle_stddev)
        m = region.params.road.mu if mu is None else float(mu)
    except (TypeError, ValueError):
        return _invalid("inputs must be numbers")
    finite = math.isfinite
    if not (finite(d) and finite(v) and finite(b) and finite(r)):  # which one, only then
        for name, x in (("steering_angle", d), ("longitudinal_speed", v),
                        ("sideslip_angle", b), ("yaw_rate", r)):
            if not finite(x):
                return _invalid(f"{name} is not finite ({x})")
    if not math.isfinite(sigma) or sigma < 0:
        return _invalid(f"sideslip_angle_stddev must be finite and >= 0 ({sigma})")
    if v <= 0:
        return _invalid(f"longitudinal_speed must be > 0 m/s ({v})")
    if abs(b) >= math.pi / 2:
        # beta = atan(v_y / V_x) with V_x > 0 lies in (-pi/2, pi/2) by definition.
        return _invalid(f"|sideslip_angle| {abs(b):.3g} rad is not below pi/2 (beta = "
                        f"atan(v_y / V_x) with V_x > 0)")
    if abs(d) >= options.max_steering_angle:
        return _invalid(f"|steering_angle| {abs(d):.3g} rad is beyond {options.max_steering_angle:.3g}")
    if math.isinf(m) or (not math.isnan(m) and m <= 0):
        return _invalid(f"friction coefficient must be > 0 and finite, or NaN if unknown ({m})")
    betas = (b,) if sigma == 0 else (b - options.sideslip_sigma_factor * sigma, b,
                                     b + options.sideslip_sigma_factor * sigma)
    if math.isnan(m):
        lo, hi = options.mu_interval
        n = max(options.mu_samples, 2)
        mus = [lo * (hi / lo) ** (i / (n - 1)) for i in range(n)]
        reason_mu = f" (mu unknown: worst case over [{lo:g}, {hi:g}])"
    else:
        mus = [m]
        reason_mu = ""
    worst: Assessment | None = None
    for mu_k in mus:
        for beta in betas:
            a = _assess_one(region, d, v, beta, r, mu_k, options)
            if options.warning_rule is WarningRule.PREDICTIVE:
                a = _predictive_level(a, options.prediction_horizon)
            if worst is None or _worse(a, worst):
                worst = a
    assert worst is not None
    if reason_mu or len(betas) > 1:
        extra = reason_mu + (f" (beta +/- {options.sideslip_sigma_factor:g} sigma)"
                             if len(betas) > 1 else "")
        worst = _relabelled(worst, worst.level, worst.reason + extra)
    return worst


def _predicting(opt: AssessOptions) -> bool:
    """Whether time_to_loss_s is computed under these options."""
    return opt.predict or opt.warning_rule is WarningRule.PREDICTIVE


def _predictive_level(a: Assessment, horizon: float) -> Assessment:
    """The PREDICTIVE rule: a static UNSTABLE whose predicted loss is beyond the horizon is
    LOW_MARGIN (NaN: unknown, the static rule stands)."""
    t = a.time_to_loss_s
    if a.level is not Level.UNSTABLE or math.isnan(t) or t <= horizon:
        return a
    return _relabelled(a, Level.LOW_MARGIN, a.reason + predictive_suffix(t, horizon))


def predictive_suffix(t: float, horizon: float) -> str:
    """What the PREDICTIVE rule appends to the reason of a static UNSTABLE it calls LOW_MARGIN
    (time to loss ``t`` beyond ``horizon`` [s])."""
    when = "no loss predicted" if math.isinf(t) else f"loss predicted in {t:.2f} s"
    return f"; {when}, beyond the {horizon:g} s horizon"


def steering_reference(left: float, right: float, steering_angle: float) -> float:
    """Magnitude of the nearer critical steering angle [rad] (inf when neither exists)."""
    if left - steering_angle <= steering_angle - right:
        return abs(left)
    return abs(right)


def _worse(a: Assessment, b: Assessment) -> bool:
    sa, sb = _SEVERITY[a.level], _SEVERITY[b.level]
    if sa != sb:
        return sa > sb
    ma = a.steering_margin if math.isfinite(a.steering_margin) else INF
    mb = b.steering_margin if math.isfinite(b.steering_margin) else INF
    if ma != mb:
        return ma < mb
    return (a.basin_distance if math.isfinite(a.basin_distance) else INF) < (
        b.basin_distance if math.isfinite(b.basin_distance) else INF)


def _segment_ends(pieces, vals: list, seg, x: float, edges: tuple[float, float]
                  ) -> tuple[float, float, int, int]:
    """(low, high, type_low, type_high) of a segment of the nearest line, evaluated at ``at``
    (``vals``: every curve piece's value there, ``pieces.values_at(at)``, once per line).

    The ends come from the curve pieces that bound the segment on its line. Where a bounding
    curve crosses inside the segment at ``at`` although it does not on the nearest line (a curve
    leaving the table between two lines), that crossing cuts the segment: the nearest crossings
    below and above ``x`` win.
    """
    # An end tied to a curve piece takes the piece's value at ``x``; where the piece does not
    # reach ``x`` it has left through the table edge (the curves end only at the edges: they
    # are continued until they leave it), so the end is that edge, NONE.
    e_lo, e_hi = edges
    p_lo, p_hi = seg.piece_low, seg.piece_high
    lo, hi, t_lo, t_hi = seg.low, seg.high, seg.type_low, seg.type_high
    if p_lo >= 0:
        val = vals[p_lo]
        lo, t_lo = (e_lo, 0) if val is None else (val, t_lo)
    if p_hi >= 0:
        val = vals[p_hi]
        hi, t_hi = (e_hi, 0) if val is None else (val, t_hi)
    # A crossing beyond the table (the curves are traced a little past it) is no boundary
    # within the table.
    if lo <= e_lo:
        lo, t_lo = e_lo, 0
    if hi >= e_hi:
        hi, t_hi = e_hi, 0
    if lo < x < hi:
        for i, val in enumerate(vals):
            if i == p_lo or i == p_hi:
                continue
            if val is None or not lo < val < hi:
                continue
            if val <= x:
                lo, t_lo = val, pieces.type[i]
            else:
                hi, t_hi = val, pieces.type[i]
    return lo, hi, t_lo, t_hi


def _interp(xs: list[float], ys: list[float], x: float) -> float:
    k = min(max(bisect_right(xs, x) - 1, 0), len(xs) - 2)
    if len(xs) == 1:
        return ys[0]
    w = (x - xs[k]) / (xs[k + 1] - xs[k]) if xs[k + 1] != xs[k] else 0.0
    return ys[k] + w * (ys[k + 1] - ys[k])


def _newton_on_h(p, a: float, d: float, v_eff: float, max_step: float, tol: float,
                 iterations: int) -> tuple[float, float, float, float] | None:
    """Newton on h from rear slip angle ``a`` [rad], steps clamped to ``max_step``: (root, trace,
    det, r_ref) -- the linearisation at the last iterate -- once a step is below ``tol``; None
    if h_a vanishes or it does not converge within ``iterations``."""
    for _ in range(iterations):
        h, h_a, tr, det, r_ref = reduced_point_scalar(p, a, d, v_eff)
        if h_a == 0:
            return None
        step = max(-max_step, min(max_step, h / h_a))
        a -= step
        if abs(step) < tol:
            return a, tr, det, r_ref
    return None


def _refine_alpha(region: Region, a: float, d: float, v_eff: float
                  ) -> tuple[float, float, float, float]:
    """(alpha_r, trace, det, r_ref) of the stable equilibrium at (d, v_eff) from a guess."""
    p = region.params
    a0 = a
    # quadratic convergence: once a step is below 1e-9 the update just made is ~1e-18
    found = _newton_on_h(p, a, d, v_eff, 0.05, 1e-9, 12)
    if found is not None and found[1] < 0 and found[2] > 0 and abs(found[0] - a0) < 0.1:
        return found
    # Within a hair of a fold Newton may slide to the saddle or crawl: take the stable root
    # nearest the guess from the complete search instead (rare).
    a = _local_stable_root(p, a0, d, v_eff)
    _, _, tr, det, r_ref = reduced_point_scalar(p, a, d, v_eff)
    return a, tr, det, r_ref


@lru_cache(maxsize=512)
def _local_stable_root(p, a0: float, d: float, v_eff: float) -> float:
    """Stable root nearest a0 by the complete search within 0.3 rad (handles near-double roots).

    Memoised: it costs milliseconds, and the rows of one state's worst case over beta +/- k sigma
    repeat it with the same arguments (a third of the searches of the fleet bench's mix)."""
    roots, _ = reference_equilibria(p, d, v_eff, 0.3, center=a0)
    best = None
    for root in roots.tolist():
        tr, det = linearisation_scalar(p, root, d, v_eff)
        if tr < 0 and det > 0 and (best is None or abs(root - a0) < abs(best - a0)):
            best = root
    return a0 if best is None else best


# _SegmentAt and _Equilibrium are made several times per assess call: slotted but not frozen,
# because a frozen dataclass's __init__ sets each field through object.__setattr__, which cost
# ~7 % of assess's median (bench/refactor_region.py, frozen against not frozen, side by side).
# Nothing assigns to them after construction.


@dataclass(slots=True)
class _SegmentAt:
    """A stable segment of the nearest row with its ends evaluated at the actual V_eff."""

    low: float
    """Steering angle of the low end [rad]."""
    high: float
    """Steering angle of the high end [rad]."""
    type_low: int
    """BoundaryType value at the low end."""
    type_high: int
    """BoundaryType value at the high end."""
    segment: object
    """The row's segment (its parameter/alpha_r samples interpolate the equilibrium)."""


@dataclass(slots=True)
class _Equilibrium:
    """The stable equilibrium on one candidate segment, refined at the inputs (reference road)."""

    distance: float
    """Distance of the state from it in the scaled state (beta, L r / V_x) [rad]."""
    ends: _SegmentAt
    """The segment it lies on."""
    alpha_r: float
    """Rear slip angle [rad]."""
    sideslip_angle: float
    """beta [rad]."""
    yaw_rate_ref: float
    """r on the reference road [rad/s]."""
    trace: float
    """trace J on the reference road [1/s]."""
    det: float
    """det J on the reference road [1/s^2]."""


def _not_applicable(region: Region, d: float, v: float, v_eff: float, uf: float, ur: float,
                    mu: float) -> Assessment | None:
    """NOT_APPLICABLE when the inputs are outside the table, else None."""
    why = not_applicable_reason(region.grid, d, v, v_eff)
    if why is None:
        return None
    return Assessment(Level.NOT_APPLICABLE, why, front_utilisation=uf, rear_utilisation=ur,
                      mu_used=mu)


def not_applicable_reason(g, d: float, v: float, v_eff: float) -> str | None:
    """Why inputs (delta [rad], V_x and V_eff [m/s]) are outside the table ``g``, or None."""
    if v_eff < g.speed_min:
        return (f"speed {v:.3g} m/s (V_eff {v_eff:.3g}) below the table's lowest effective "
                f"speed {g.speed_min:g} m/s")
    if v_eff > g.speed_max:
        return f"effective speed {v_eff:.3g} m/s above the table's {g.speed_max:g} m/s"
    if abs(d) > g.max_steering_angle:
        return f"|steering_angle| {abs(d):.3g} rad beyond the table's {g.max_steering_angle:g} rad"
    return None


def _row_segments(region: Region, d: float, v_eff: float, nearest: int | None = None
                  ) -> list[_SegmentAt]:
    """The steering structure at this speed: the nearest row's segments (``nearest``: its index
    if known), ends from the curves."""
    g = region.grid
    if nearest is None:
        nearest = region.rows.nearest(v_eff, log=True)
    row = region.rows.lines[nearest]
    segs = []
    vals = region.vpieces.values_at(v_eff)
    for s in row:
        lo, hi, t_lo, t_hi = _segment_ends(region.vpieces, vals, s, d,
                                           (-g.max_steering_angle, g.max_steering_angle))
        segs.append(_SegmentAt(lo, hi, t_lo, t_hi, s))
    return segs


def _nearest_equilibrium(region: Region, segs: list[_SegmentAt], d: float, v_eff: float,
                         beta: float, kappa: float) -> _Equilibrium | None:
    """The stable equilibrium nearest the state among the segments holding ``d``, or None."""
    veh = region.params.vehicle
    best = None
    for z in segs:
        if not z.low < d < z.high:
            continue
        s = z.segment
        a, tr, det, r_ref = _refine_alpha(region, _interp(s.parameter, s.alpha_r, d), d, v_eff)
        if not (tr < 0 and det > 0):
            continue  # the nearest row's segment does not reach this speed
        b_eq = a + veh.rear_axle_distance * r_ref / v_eff
        k_eq = veh.wheelbase * r_ref / v_eff
        dist = math.hypot(beta - b_eq, kappa - k_eq)
        if best is None or dist < best.distance:
            best = _Equilibrium(dist, z, a, b_eq, r_ref, tr, det)
    return best


def _eigenvalues(tr: float, det: float, root: float
                 ) -> tuple[tuple[float, float], tuple[float, float]]:
    """(real parts, imaginary parts) on the actual road of the eigenvalues of trace/det
    on the reference road (time scales by ``root`` = sqrt(mu / mu_ref))."""
    disc = 0.25 * tr * tr - det
    if disc >= 0:
        sq = math.sqrt(disc)
        return ((0.5 * tr - sq) * root, (0.5 * tr + sq) * root), (0.0, 0.0)
    sq = math.sqrt(-disc)
    return (0.5 * tr * root, 0.5 * tr * root), (-sq * root, sq * root)


NO_BASIN_NOTE = " (region without basin data: basin not checked)"
REASON_SUBCRITICAL = "inside the subcritical band: stable focus within an unstable limit cycle"
REASON_STABLE = "stable equilibrium with margins"
REASON_NO_EQUILIBRIUM = "no stable equilibrium at this steering angle and speed"
REASON_EDGE_OF_SEGMENT = "no stable equilibrium found at the edge of a stable segment"


@dataclass(slots=True)
class DecisionFlags:
    """Which conditions of the level rule hold (bools, or boolean arrays for a batch)."""

    outside: object
    """UNSTABLE: the region has basins and the state is not inside its equilibrium's."""
    subcritical: object
    """SUBCRITICAL: inside the subcritical band (and not outside the basin)."""
    low_steering: object
    low_speed: object
    low_basin: object
    low_grip: object
    """The lateral acceleration margin below its fraction of the grip limit, or the steering
    past a plough's a_y peak (only where the row has a limit: kind SPIN or PLOUGH)."""


@dataclass(frozen=True)
class GripState:
    """The grip margin of one state (or arrays of them): what :func:`decision_flags` and the
    reasons read."""

    limit: object
    """a_y,max on the actual road [m/s^2]."""
    margin: object
    """a_y,max - |V_x r| [m/s^2]."""
    peak_steering_angle: object
    """delta where a_y peaks [rad] (friction invariant)."""
    kind: object
    """The row's LimitKind value (NONE: no limit in the table)."""
    axle: object
    """The row's Axle value."""


def decision_flags(opt: AssessOptions, has_basins: bool, in_basin, in_band, steer_margin,
                   steer_ref, speed_margin, bdist, bdepth, steer_abs, grip: GripState
                   ) -> DecisionFlags:
    """The level rule's conditions for a state with a stable equilibrium. One rule for the
    scalar :func:`assess` and the batch: only comparisons, ``&`` and ``^``, which floats and
    numpy arrays evaluate alike. Levels: UNSTABLE if ``outside``, else SUBCRITICAL if
    ``subcritical``, else LOW_MARGIN if any ``low_*``, else STABLE. ``steer_abs`` = |delta|."""
    outside = has_basins & (in_basin ^ True)
    past_peak = (grip.kind == LimitKind.PLOUGH) & (steer_abs >= grip.peak_steering_angle)
    low_grip = (grip.kind != LimitKind.NONE) & (
        (grip.margin < opt.grip_margin_fraction * grip.limit) | past_peak)
    return DecisionFlags(outside, in_band & (outside ^ True),
                         steer_margin < opt.steering_margin_fraction * steer_ref,
                         speed_margin < opt.speed_margin_threshold,
                         has_basins & (bdist < opt.basin_depth_fraction * bdepth), low_grip)


def outside_reason(bdist: float) -> str:
    """Why a state with a stable equilibrium is UNSTABLE (basin distance [rad])."""
    return ("state outside the basin of its stable equilibrium" if bdist < 0 else
            "state at the edge of the basin (within one grid cell of a bifurcation)")


def plough_reason(steer_abs: float, margin: float, limit: float, peak: float,
                  axle: int) -> str:
    """Why a state is near a plough limit (terminal understeer): the axle at its grip limit."""
    name = Axle(int(axle)).name.lower()
    if steer_abs >= peak:
        return (f"plough: {name} axle past the grip limit (steering {steer_abs - peak:.4f} rad "
                f"beyond the a_y peak at {peak:.4f} rad; running wide)")
    return (f"plough: {name} axle at the grip limit (lateral acceleration margin "
            f"{margin:.2f} m/s^2, {margin / limit:.0%} of {limit:.2f} m/s^2)")


def low_margin_reason(low_steering: bool, low_speed: bool, low_basin: bool, steer_margin: float,
                      steer_ref: float, speed_margin: float, bdist: float, bdepth: float,
                      note: str, low_grip: bool = False, steer_abs: float = NAN,
                      grip: GripState | None = None) -> str:
    """The LOW_MARGIN reason, quoting the margins below their thresholds; a plough limit
    first, with a reason of its own ("plough: front axle at the grip limit ...")."""
    low = []
    plough = low_grip and grip is not None and int(grip.kind) == LimitKind.PLOUGH
    if low_steering:
        low.append(f"steering margin {steer_margin:.4f} rad ({steer_margin / steer_ref:.0%})")
    if low_speed:
        low.append(f"speed margin {speed_margin:.3g} m/s")
    if low_basin:
        low.append(f"basin distance {bdist:.4f} ({bdist / bdepth:.0%} of its depth)")
    if low_grip and not plough and grip is not None:
        low.append(f"lateral acceleration margin {float(grip.margin):.2f} m/s^2 "
                   f"({float(grip.margin) / float(grip.limit):.0%} of the grip limit)")
    if not plough:
        return "low margin: " + ", ".join(low) + note
    text = plough_reason(steer_abs, float(grip.margin), float(grip.limit),
                         float(grip.peak_steering_angle), int(grip.axle))
    return text + ("; low margin: " + ", ".join(low) if low else "") + note


def _classify(region: Region, opt: AssessOptions, d: float, common: dict, grip: GripState
              ) -> Assessment:
    """The level and reason from the fields of a state with a stable equilibrium."""
    note = "" if region.has_basins else NO_BASIN_NOTE
    bdist, bdepth = common["basin_distance"], common["basin_depth"]
    steer_margin, speed_margin = common["steering_margin"], common["speed_margin"]
    steer_ref = steering_reference(common["critical_steering_angle_left"],
                                   common["critical_steering_angle_right"], d)
    f = decision_flags(opt, region.has_basins, common["in_basin"],
                       common["in_subcritical_region"], steer_margin, steer_ref, speed_margin,
                       bdist, bdepth, abs(d), grip)
    common["limit_kind"] = limit_kind(bool(f.outside), grip.kind, steer_ref)
    if f.outside:
        return _assessment(Level.UNSTABLE, outside_reason(bdist), common)
    if f.subcritical:
        return _assessment(Level.SUBCRITICAL, REASON_SUBCRITICAL + note, common)
    if f.low_steering or f.low_speed or f.low_basin or f.low_grip:
        return _assessment(Level.LOW_MARGIN, low_margin_reason(
            f.low_steering, f.low_speed, f.low_basin, steer_margin, steer_ref, speed_margin,
            bdist, bdepth, note, bool(f.low_grip), abs(d), grip), common)
    return _assessment(Level.STABLE, REASON_STABLE + note, common)


def limit_kind(outside: bool, row_kind: int, steer_ref: float) -> LimitKind:
    """Which limit is near a state with a stable equilibrium: SPIN outside its basin; PLOUGH
    where the row's a_y peaks inside the stable set; SPIN where the nearer steering boundary is a
    fold or Hopf point (``steer_ref`` finite); else NONE."""
    if outside:
        return LimitKind.SPIN
    if row_kind == LimitKind.PLOUGH:
        return LimitKind.PLOUGH
    return LimitKind.SPIN if steer_ref < INF else LimitKind.NONE


def grip_state(region: Region, v_eff: float, v: float, r: float, mu_scale: float,
               nearest: int | None = None) -> GripState:
    """The grip margin at V_eff [m/s] of a state with V_x [m/s], yaw rate r [rad/s] on a road
    with mu / mu_ref = ``mu_scale``; ``nearest``: the nearest row's index if known."""
    if nearest is None:
        nearest = region.rows.nearest(v_eff, log=True)
    ay, peak, kind, axle = region.grip.at(v_eff, nearest)
    limit = ay * mu_scale
    return GripState(limit, limit - abs(v * r), peak, kind, axle)


def _assess_one(region: Region, d: float, v: float, beta: float, r: float, mu: float,
                opt: AssessOptions) -> Assessment:
    p = region.params
    veh = p.vehicle
    root = math.sqrt(mu / p.road.mu_ref)
    v_eff = v / root
    uf, ur = _utilisations(region, d, v, beta, r)
    outside = _not_applicable(region, d, v, v_eff, uf, ur, mu)
    if outside is not None:
        return outside
    kappa = veh.wheelbase * r / v  # scaled yaw rate, invariant under the friction scaling
    row = region.rows.nearest(v_eff, log=True)
    segs = _row_segments(region, d, v_eff, row)
    eq = _nearest_equilibrium(region, segs, d, v_eff, beta, kappa)
    if eq is None:
        ttl = _past_boundary_time_to_loss(region, segs, d, v_eff, beta, r / root) / root \
            if _predicting(opt) else NAN
        return _no_equilibrium(region, d, v_eff, segs, uf, ur, mu,
                               grip_state(region, v_eff, v, r, mu / p.road.mu_ref, row), ttl)
    t_left_lo, t_left_hi = eq.ends.type_low, eq.ends.type_high
    left = eq.ends.high if t_left_hi else INF
    right = eq.ends.low if t_left_lo else -INF
    steer_margin = min(d - right, left - d)
    # --- speed structure at this steering angle (mirror: columns hold |delta|)
    v_lo, v_hi, t_lo, t_hi = _speed_limits(region, abs(d), v_eff,
                                           eq.alpha_r if d >= 0 else -eq.alpha_r)
    crit_lower = v_lo * root if t_lo else -INF
    crit_upper = v_hi * root if t_hi else INF
    speed_margin = min(v - crit_lower, crit_upper - v)
    in_band = _in_band(region, abs(d), v_eff)
    # In the subcritical band the basin is the inside of the unstable cycle, only a few mrad
    # tall: a margin of the same size would leave nothing, and the level is SUBCRITICAL anyway.
    in_basin, bdist, bdepth = _basin(region, d, v_eff, beta, r, v, eq.sideslip_angle,
                                     veh.wheelbase * eq.yaw_rate_ref / v_eff,
                                     0.0 if in_band else opt.basin_edge_margin)
    ev_re, ev_im = _eigenvalues(eq.trace, eq.det, root)
    ttl = _basin_time_to_loss(region, opt, in_basin, in_band, d, v_eff, beta, r / root,
                              (eq.sideslip_angle, eq.yaw_rate_ref)) / root
    grip = grip_state(region, v_eff, v, r, mu / p.road.mu_ref, row)
    common = dict(
        boundary_type_left=t_left_hi, boundary_type_right=t_left_lo,
        boundary_type_lower=t_lo, boundary_type_upper=t_hi,
        critical_steering_angle_left=left, critical_steering_angle_right=right,
        steering_margin=steer_margin, critical_speed_lower=crit_lower,
        critical_speed_upper=crit_upper, speed_margin=speed_margin, in_basin=in_basin,
        basin_distance=bdist, basin_depth=bdepth, in_subcritical_region=in_band,
        equilibrium_sideslip_angle=eq.sideslip_angle, equilibrium_yaw_rate=eq.yaw_rate_ref * root,
        eigenvalues_real=ev_re, eigenvalues_imag=ev_im,
        front_utilisation=uf, rear_utilisation=ur, mu_used=mu, time_to_loss_s=ttl,
        lateral_acceleration_margin=grip.margin, saturating_axle=_axle(grip.axle))
    return _classify(region, opt, d, common, grip)


def _basin_time_to_loss(region: Region, opt: AssessOptions, in_basin: bool, in_band: bool,
                        d: float, v_eff: float, beta: float, r_ref: float,
                        equilibrium: tuple[float, float]) -> float:
    """Reference-road time to loss with a stable equilibrium: inf inside its basin, else from
    the escape table (not in the subcritical band: 36 % p90 there in bench/time_to_loss.py) or
    by integration; NaN without basin data or prediction data."""
    if not _predicting(opt) or not region.has_basins or region.folds is None:
        return NAN
    if in_basin:
        return INF
    return _escape_time(region, d, v_eff, beta, r_ref, equilibrium, not in_band)


def _escape_time(region: Region, d: float, v_eff: float, beta: float, r_ref: float,
                 equilibrium: tuple[float, float] | None, table: bool = True) -> float:
    """The escape table's time where it answers (region/prediction.py), else the integration.
    With a stable equilibrium (``equilibrium`` given) the table's +inf is not taken: its
    nodes may lie in the basin the state is outside of."""
    if table and region.escape is not None:
        t = region.escape.at(d, v_eff, beta, region.params.vehicle.wheelbase * r_ref / v_eff)
        if t is not None and (equilibrium is None or t < INF):
            return t
    return integrated_time_to_loss(region.params, d, v_eff, beta, r_ref, region.loss_bound,
                                   equilibrium)


def _nearest_bounded_end(segs: list[_SegmentAt], d: float) -> tuple[_SegmentAt, bool] | None:
    """The stable segment whose bounded end (fold or Hopf) is nearest ``d`` outside it, and
    whether that is its high end."""
    best = None
    for z in segs:
        if z.high <= d and z.type_high:
            cand = (d - z.high, z, True)
        elif z.low >= d and z.type_low:
            cand = (z.low - d, z, False)
        else:
            continue
        if best is None or cand[0] < best[0]:
            best = cand
    return None if best is None else (best[1], best[2])


def _past_boundary_time_to_loss(region: Region, segs: list[_SegmentAt], d: float, v_eff: float,
                                beta: float, r_ref: float) -> float:
    """Reference-road time to loss with no stable equilibrium at the inputs.

    Past a fold, its normal form where it holds (region/prediction.py); else (past a Hopf
    point too: the linear escape from the focus measured 290 % median error, docs/prediction.md)
    the escape table where it answers, and an integration of the model under the held inputs
    where it does not.
    """
    if region.folds is None:
        return NAN
    found = _nearest_bounded_end(segs, d)
    t = None
    if found is not None:
        z, high = found
        s = z.segment
        kind = z.type_high if high else z.type_low
        if kind == 1:
            t = _fold_time(region, s.piece_high if high else s.piece_low, d, v_eff, beta, r_ref)
    if t is not None:
        return t
    return _escape_time(region, d, v_eff, beta, r_ref, None)


def _fold_time(region: Region, piece: int, d: float, v_eff: float, beta: float,
               r_ref: float) -> float | None:
    if piece < 0:
        return None
    row = region.folds.at(piece, v_eff)
    delta_fold = region.vpieces.at(piece, v_eff)
    if row is None or delta_fold is None:
        return None
    return fold_time_to_loss(row, d - delta_fold, beta, r_ref,
                             region.params.vehicle.wheelbase / v_eff)


def _no_equilibrium(region: Region, d: float, v_eff: float, segs: list[_SegmentAt],
                    uf: float, ur: float, mu: float, grip: GripState, time_to_loss: float
                    ) -> Assessment:
    """UNSTABLE without a stable equilibrium at the inputs: the critical angles are where
    stability is regained; past a fold or Hopf point the limit is a spin."""
    extra = dict(front_utilisation=uf, rear_utilisation=ur, mu_used=mu,
                 lateral_acceleration_margin=grip.margin, saturating_axle=_axle(grip.axle),
                 in_basin=False, in_subcritical_region=_in_band(region, abs(d), v_eff),
                 time_to_loss_s=time_to_loss)
    holding = [z for z in segs if z.low < d < z.high]
    if holding:
        # A segment of the nearest row nominally holds delta, but its equilibrium is not stable
        # here: we are within numerical reach of its end. Report that segment, margin <= 0.
        z = min(holding, key=lambda z: min(d - z.low, z.high - d))
        lo, hi = z.low, z.high
        left, tl, right, tr = hi, z.type_high, lo, z.type_low
        margin = -min(d - lo, hi - d)
        left = left if tl else INF
        right = right if tr else -INF
        return _assessment(Level.UNSTABLE, REASON_EDGE_OF_SEGMENT, dict(
            boundary_type_left=tl, boundary_type_right=tr, critical_steering_angle_left=left,
            critical_steering_angle_right=right, steering_margin=margin,
            limit_kind=_spin_if(tl, tr), **extra))
    above = [(z.low, z.type_low) for z in segs if z.low >= d]
    below = [(z.high, z.type_high) for z in segs if z.high <= d]
    left, tl = min(above) if above else (INF, 0)
    right, tr = max(below) if below else (-INF, 0)
    margin = -min(left - d, d - right)
    return _assessment(Level.UNSTABLE, REASON_NO_EQUILIBRIUM, dict(
        boundary_type_left=tl, boundary_type_right=tr, critical_steering_angle_left=left,
        critical_steering_angle_right=right, steering_margin=margin,
        limit_kind=_spin_if(tl, tr), **extra))


def _spin_if(type_left: int, type_right: int) -> LimitKind:
    """No stable equilibrium: SPIN when a fold or Hopf point bounds it, else NONE."""
    return LimitKind.SPIN if type_left or type_right else LimitKind.NONE


def _speed_limits(region: Region, d_abs: float, v_eff: float, a_eq: float
                  ) -> tuple[float, float, int, int]:
    col = region.cols.lines[region.cols.nearest(d_abs, log=False)]
    best = None
    vals = region.dpieces.values_at(d_abs)
    for s in col:
        lo, hi, t_lo, t_hi = _segment_ends(region.dpieces, vals, s, v_eff,
                                           (region.grid.speed_min, region.grid.speed_max))
        if not lo <= v_eff <= hi:
            continue
        err = abs(_interp(s.parameter, s.alpha_r, v_eff) - a_eq)
        if best is None or err < best[0]:
            best = (err, lo, hi, t_lo, t_hi)
    if best is None:
        # The column disagrees with the row (within a grid cell of a boundary): the speed
        # boundary is where we are.
        return v_eff, v_eff, 1, 1
    return best[1], best[2], best[3], best[4]


def _in_band(region: Region, d_abs: float, v_eff: float) -> bool:
    speeds, dh, de = region.band
    if len(speeds) < 2 or not speeds[0] <= v_eff <= speeds[-1]:
        return False
    a, b = _interp(speeds, dh, v_eff), _interp(speeds, de, v_eff)
    return min(a, b) < d_abs < max(a, b)


def _utilisations(region: Region, d: float, v: float, beta: float, r: float) -> tuple[float, float]:
    p = region.params
    veh = p.vehicle
    af = beta + veh.front_axle_distance * r / v - d
    ar = beta - veh.rear_axle_distance * r / v
    ff = _jet(_MATH, p.tyre_front, af, 0)[0]
    fr = _jet(_MATH, p.tyre_rear, ar, 0)[0]
    return abs(ff) / tyre_peak_force(p.tyre_front), abs(fr) / tyre_peak_force(p.tyre_rear)


def _node_shape(region: Region, node: int, b_eq: float, k_eq: float):
    """(index of the shape, its equilibrium (beta*, psi*)) at a node matching (b_eq, k_eq), or
    None."""
    table = region.basins
    best, best_e = -1, 0.0
    for i, cb, ck in table.candidates[node]:
        e = math.hypot(cb - b_eq, ck - k_eq)
        if best < 0 or e < best_e:
            best, best_e = i, e
    if best < 0 or best_e > 0.05 or not table.ok[best]:
        return None
    return best, table.eq[best]


def _saddle_distance(region: Region, d: float, v_eff: float, b_eq: float, k_eq: float) -> float:
    """Scaled distance from the stable equilibrium to the nearest saddle at the inputs (inf: none
    within 0.05 rad of rear slip angle). The basin edge passes through that saddle.

    Near a fold the saddle is the other root of the parabola h ~ h_a x + h_aa x^2 / 2 through
    the equilibrium: Newton from there (a few scalar evaluations); the complete search only if
    that fails.
    """
    p = region.params
    veh = p.vehicle
    a_eq = b_eq - veh.rear_axle_distance * k_eq / veh.wheelbase
    jet = reduced_jet_scalar(p, a_eq, d, v_eff, second=True)
    candidates: list[float] = []
    if jet.h_aa != 0.0 and abs(2.0 * jet.h_a / jet.h_aa) < 0.05:
        found = _newton_on_h(p, a_eq - 2.0 * jet.h_a / jet.h_aa, d, v_eff, 0.01, 1e-12, 20)
        if found is not None and found[2] < 0 and abs(found[0] - a_eq) > 1e-9:
            candidates = [found[0]]
    if not candidates:
        roots, _ = reference_equilibria(p, d, v_eff, 0.05, center=a_eq)
        candidates = [a for a in roots.tolist() if linearisation_scalar(p, a, d, v_eff)[1] < 0]
    best = INF
    for a in candidates:
        r_ref = reduced_point_scalar(p, a, d, v_eff)[4]
        best = min(best, math.hypot(a + veh.rear_axle_distance * r_ref / v_eff - b_eq,
                                    veh.wheelbase * r_ref / v_eff - k_eq))
    return best


def _basin(region: Region, d: float, v_eff: float, beta: float, r: float, v: float,
           b_eq: float, k_eq: float, margin: float) -> tuple[bool, float, float]:
    """(inside, signed distance, depth) by the equilibrium-relative four-node rule.

    Each bracketing node's basin is used relative to its own equilibrium: the state's offset
    from the equilibrium at the actual inputs, (beta - b_eq, psi - k_eq), is placed at the
    node's equilibrium. Between nodes the equilibrium moves much more than the basin's shape
    changes (near a fold it crosses a whole grid cell), and a state at its equilibrium is then
    inside at every node, as it is in truth. Inside = inside at every node that has the
    equilibrium; distance and depth (the node equilibrium's own distance to the edge) from the
    nearest such node. A node beyond a fold (no such equilibrium) has the basin shrinking to
    nothing between it and the others: there the other nodes' basins are shrunk, offsets scaled
    up, until their depth is at most the distance to the saddle at the inputs, through which
    the true edge passes. The edge margin is at most half the depth.
    """
    if not region.has_basins:
        return False, NAN, NAN
    if d < 0:  # the basin grid holds delta >= 0; mirror the state
        d, beta, r, b_eq, k_eq = -d, -beta, -r, -b_eq, -k_eq
    bd, bv = region.basin_delta, region.basin_speed
    i = min(max(bisect_right(bd, d) - 1, 0), len(bd) - 2)
    j = min(max(bisect_right(bv, v_eff) - 1, 0), len(bv) - 2)
    nd = len(bd)
    wi = (d - bd[i]) / (bd[i + 1] - bd[i])
    wj = math.log(v_eff / bv[j]) / math.log(bv[j + 1] / bv[j])
    wheelbase = region.params.vehicle.wheelbase
    to_r = v / wheelbase  # scaled yaw rate psi -> r [rad/s]
    offset_b, offset_k = beta - b_eq, wheelbase * r / v - k_eq
    corners = []  # (closeness rank, shape, node equilibrium)
    missing = False
    for jj in (j, j + 1):
        for ii in (i, i + 1):
            found = _node_shape(region, jj * nd + ii, b_eq, k_eq)
            if found is None:
                missing = True
            else:
                far = abs(ii - i - wi) + abs(jj - j - wj)
                corners.append((far, found[0], found[1]))
    if not corners:
        return False, 0.0, NAN  # no node has this equilibrium: within a cell of a bifurcation
    corners.sort(key=itemgetter(0))
    bound = _saddle_distance(region, d, v_eff, b_eq, k_eq) if missing else INF
    if missing and math.isinf(bound):
        return False, 0.0, NAN  # a node lost it, and no saddle explains why: at the edge
    ka = compiled_basins(region)  # the compiled star-polygon kernels, or None: the shapes' own
    if ka is not None:
        inside, dist, depth = ka.corners_one([c[1] for c in corners], to_r, v, offset_b,
                                             offset_k, bound, missing)
    else:
        inside, dist, depth = _corner_shapes(region, corners, to_r, v, offset_b, offset_k,
                                             bound, missing)
    margin = min(margin, 0.5 * depth) if depth > 0 else margin
    dist -= margin
    depth -= margin
    if dist <= 0:
        inside = False
    elif not inside:
        dist = 0.0
    return inside, dist, depth


def _corner_shapes(region: Region, corners: list, to_r: float, v: float, offset_b: float,
                   offset_k: float, bound: float, missing: bool) -> tuple[bool, float, float]:
    """:func:`_basin`'s rule over the matching nodes (``corners``: (closeness, shape, node
    equilibrium), nearest first) by the shapes' own methods: (inside, distance, depth) before
    the edge margin. ``BasinArrays.corners_one`` (region/kernels.py) is its compiled form."""
    inside = True
    dist = depth = NAN
    for rank, (_, s, (cb, ck)) in enumerate(corners):
        shape = region.basins.shape(s)
        if rank == 0 or missing:  # the other corners need it only to shrink towards a saddle
            node_depth = shape.signed_distance(cb, ck * to_r, v)
        k = max(1.0, node_depth / bound) if missing and node_depth > 0 else 1.0
        sb, sr = cb + k * offset_b, (ck + k * offset_k) * to_r
        if rank == 0:
            dist = shape.signed_distance(sb, sr, v) / k
            depth = node_depth / k
            if dist < 0:
                inside = False
        elif not shape.contains(sb, sr, v):
            inside = False
    return inside, dist, depth


@dataclass
class StabilityMonitor:
    """Hysteresis and staleness around :func:`assess` (the monitor node's state).

    A more severe level is reported at once; a less severe one only after it has held for
    ``hold_time`` seconds of message time. INVALID bypasses hysteresis and resets it: the next
    good input is assessed afresh. :meth:`check_stale` reports STALE once after ``stale_timeout``
    seconds (steady clock) without input. With ``unstable_delay`` > 0 an UNSTABLE assessment is
    reported only once it has held that long in message time (before that as LOW_MARGIN, the
    reason saying so): the on-delay that bench/early_warning.py evaluates at equal false alarms.
    """

    region: Region
    options: AssessOptions = AssessOptions()
    hold_time: float = 0.3
    """Seconds a less severe level must persist before it is reported [s]."""
    stale_timeout: float = 0.5
    """Seconds without input before STALE [s] (steady clock)."""
    unstable_delay: float = 0.0
    """Seconds an UNSTABLE assessment must hold before it is reported [s] (0: at once)."""
    _reported: Level | None = field(default=None, init=False)
    _candidate: Level | None = field(default=None, init=False)
    _candidate_since: float = field(default=0.0, init=False)
    _last_input: float | None = field(default=None, init=False)
    _stale_sent: bool = field(default=False, init=False)
    _watch_start: float | None = field(default=None, init=False)
    _unstable_since: float | None = field(default=None, init=False)

    def update(self, stamp: float, steady_now: float, steering_angle: float,
               longitudinal_speed: float, sideslip_angle: float, yaw_rate: float,
               mu: float | None = None, sideslip_angle_stddev: float = 0.0) -> Assessment:
        """Assess one state with message time ``stamp`` [s]; returns what to publish."""
        self.note_input(steady_now)
        a = assess(self.region, steering_angle, longitudinal_speed, sideslip_angle, yaw_rate,
                   mu, sideslip_angle_stddev, self.options)
        level, suffix = self.step(a.level, stamp)
        if level is a.level and not suffix:
            return a
        return _relabelled(a, level, a.reason + suffix)

    def note_input(self, steady_now: float) -> None:
        """An input arrived at steady time ``steady_now`` [s] (restarts the staleness watch)."""
        self._last_input = steady_now
        self._stale_sent = False

    def step(self, level: Level, stamp: float) -> tuple[Level, str]:
        """The hysteresis and on-delay for one assessed ``level`` at message time ``stamp`` [s]:
        (level to report, text to append to the assessment's reason). :meth:`update` and the
        series driver (:func:`vehstab_core.region.series.run_monitor`) share it."""
        if level is Level.INVALID:
            self._reported = None  # bypass and reset
            self._candidate = None
            self._unstable_since = None
            return level, ""
        suffix = ""
        if level is Level.UNSTABLE:
            if self._unstable_since is None or stamp < self._unstable_since:
                self._unstable_since = stamp
            held_for = stamp - self._unstable_since
            if held_for < self.unstable_delay:
                level = Level.LOW_MARGIN
                suffix = (f" (UNSTABLE for {held_for:.2f} s; reported after "
                          f"{self.unstable_delay:g} s)")
        else:
            self._unstable_since = None
        if self._reported is None or _SEVERITY[level] >= _SEVERITY[self._reported]:
            self._reported = level
            self._candidate = None
            return level, suffix
        # Less severe than what we report: wait until it has held for hold_time.
        if self._candidate != level or stamp < self._candidate_since:
            self._candidate, self._candidate_since = level, stamp
        if stamp - self._candidate_since >= self.hold_time:
            self._reported = level
            self._candidate = None
            return level, suffix
        held = self._reported
        return held, f"{suffix} (holding {held.name} for hysteresis)"

    def resume(self, steady_now: float) -> None:
        """Restart the staleness watch at ``steady_now`` [s, steady clock] after a pause the
        caller chose (the monitor node's lifecycle deactivation): the time paused does not count
        towards ``stale_timeout`` and the hysteresis state is kept."""
        self._watch_start = steady_now
        if self._last_input is not None:
            self._last_input = steady_now

    def check_stale(self, steady_now: float) -> Assessment | None:
        """STALE once when no input arrived for ``stale_timeout`` s; None otherwise."""
        if self._stale_sent:
            return None
        if self._watch_start is None:
            self._watch_start = steady_now
        last = self._last_input if self._last_input is not None else self._watch_start
        if steady_now - last < self.stale_timeout:
            return None
        self._stale_sent = True
        self._reported = None
        self._candidate = None
        self._unstable_since = None
        since = "" if self._last_input is None else \
            f" for {steady_now - self._last_input:.2f} s"
        return Assessment(Level.STALE, f"no vehicle state received{since}")
