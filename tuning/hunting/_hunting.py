"""Hunting: the limit cycles that integral action and stiction make, from the exact
stick-to-stick return map of the piecewise-smooth loop, with the describing-function estimate
beside it (docs/model.md, "Hunting").

The map. A joint stuck at θ ≠ θ_d stays stuck while u integrates the error, until |τ_a| reaches
τ_S: the break-away state (θ, 0, u_b) depends on θ alone. It then slips (and maybe slips back)
until it sticks at P(θ). P is smooth between events and computed exactly by the stick-slip
integrator. A stick below θ_d is followed by one above it or again below; a hunting cycle is a
fixed point θ* = P(P(θ*)) below θ_d, attracting when |d P²/dθ| < 1 there.
"""

import math
from dataclasses import dataclass

import numpy as np
from scipy.integrate import quad
from scipy.optimize import brentq

from ...symbolic.errors import PhysicalRangeError, check_range, format_value
from ...symbolic.results import GainScale, Result, gain_dict
from ..simulate import Reference, SimulationSettings, default_duration, integrate_stick_slip, \
    simulate_closed_loop, simulation_flags, stick_slip_callables

__all__ = ["LimitCycle", "DescribingFunctionEstimate", "HuntingPoint", "HuntingMap",
           "HuntingFreeGain", "hunting_point", "hunting_map", "hunting_free_gain",
           "describing_function_estimate", "SCAN_POINTS", "RUN_EVALUATIONS",
           "POINT_EVALUATIONS"]

#: Stick errors scanned for fixed points of P² below θ_d, geometric from 1e-3 deg to the
#: scan's largest error.
SCAN_POINTS = 14
_SMALLEST_DEG = 1e-3
_TOL = {"rtol": 1e-10, "atol": 1e-12}
#: Right-hand-side evaluations of one run of the map at most, and of all runs of one point's
#: map: a run beyond its budget (a slip that creeps for hours onto its target at speeds near
#: the integrator's resolution) leaves its start undecided, and a point beyond its budget
#: leaves the rest of its scan undecided; both are counted (``HuntingPoint.undecided``). A
#: run of a lightly damped joint takes 10 000 at most, the paper's heavily damped one ~2000
#: once BDF has taken over from LSODA.
RUN_EVALUATIONS, POINT_EVALUATIONS = 40_000, 400_000


@dataclass(frozen=True)
class LimitCycle(Result):
    """A hunting cycle: a fixed point of the stick-to-stick map P² below θ_d.

    Attributes
    ----------
    low_deg, high_deg : float
        The two stick angles of the cycle [deg].
    amplitude_deg : float
        Half the cycle's peak-to-peak angle [deg].
    offset_deg : float
        The cycle's middle minus θ_d [deg].
    period_s : float
        Break-away to break-away at the low stick, twice [s].
    multiplier : float
        d P²/dθ at the fixed point: the cycle attracts when its magnitude is below 1 [-].
    stable : bool
        Whether it attracts.
    """

    low_deg: float
    high_deg: float
    amplitude_deg: float
    offset_deg: float
    period_s: float
    multiplier: float
    stable: bool


@dataclass(frozen=True)
class DescribingFunctionEstimate(Result):
    """The classical estimate: the friction's describing function N(a) of the velocity
    amplitude a against the loop linearised at θ_d, G(s) = s²/(I s³ + f_v s² + K s + f k_I)
    from the friction torque to ω; a cycle where 1 + N(a) G(jω) = 0. It ignores sticking.

    Attributes
    ----------
    predicts_cycle : bool
        Whether harmonic balance has a solution.
    amplitude_deg, period_s : float or None
        Its angle amplitude a/ω [deg] and period 2π/ω [s]; None without a solution.
    reason : str
        Why (or where) it has one.
    """

    predicts_cycle: bool
    amplitude_deg: float | None
    period_s: float | None
    reason: str


@dataclass(frozen=True)
class HuntingPoint(Result):
    """Whether the loop hunts at one target angle and gain.

    Attributes
    ----------
    theta_d_deg : float
        The target [deg].
    k_i : float
        Integral gain [1/(rad s), or bar/(rad s) in co-contraction].
    linear_stable : bool
        Whether the loop linearised at θ_d is stable (k_I below the Routh bound): above it the
        joint does not hunt, it diverges, and ``hunts`` is False.
    hunts : bool
        Whether an attracting limit cycle exists within the scanned errors.
    cycles : tuple of LimitCycle
        Every fixed point of P² found, attracting or not.
    amplitude_deg, period_s : float or None
        The attracting cycle's (the largest, if several); None without hunting [deg, s].
    error_band_deg : float or None
        Without hunting: the largest error over the last tenth of a step of ``step_deg``
        onto θ_d lasting ``horizon_s`` (the band the joint settles into); None when it hunts
        or the loop is unstable [deg].
    step_deg, horizon_s : float
        That step [deg] and its length [s].
    scan_deg : float
        The largest stick error scanned for cycles [deg].
    describing_function : DescribingFunctionEstimate
        The classical estimate, for comparison.
    gain_scale : GainScale
        The gain's unit.
    undecided : int
        Stick angles of the scan (and of the root search) whose run of the map exceeded its
        budget of evaluations (``RUN_EVALUATIONS``, ``POINT_EVALUATIONS``): no cycle is known
        through them, and ``hunts`` is about the others.
    """

    theta_d_deg: float
    k_i: float
    linear_stable: bool
    hunts: bool
    cycles: tuple
    amplitude_deg: float | None
    period_s: float | None
    error_band_deg: float | None
    step_deg: float
    horizon_s: float
    scan_deg: float
    describing_function: DescribingFunctionEstimate
    gain_scale: GainScale = GainScale()
    undecided: int = 0

    def to_dict(self):
        """The point, its cycles and the estimate, with the gain in both units.

        Returns
        -------
        dict
        """
        out = super().to_dict()
        out.pop("gain_scale", None)
        out.pop("k_i", None)
        return {**gain_dict(self.k_i, self.gain_scale), **out}


@dataclass(frozen=True)
class HuntingMap(Result):
    """Hunting over target angles and gains.

    Attributes
    ----------
    theta_d_deg : tuple of float
        Target angles [deg].
    k_i : tuple of float
        Gains [1/(rad s), or bar/(rad s)].
    points : tuple of HuntingPoint
        One per (gain, angle), gains outer.
    tuned_k_i : float or None
        The gain ``kitune tune`` gives, to mark [1/(rad s), or bar/(rad s)].
    friction : str
        The dry friction analysed, in words.
    gain_scale : GainScale
        The gains' unit.
    """

    theta_d_deg: tuple
    k_i: tuple
    points: tuple
    tuned_k_i: float | None
    friction: str
    gain_scale: GainScale = GainScale()

    def amplitudes(self):
        """The attracting cycle's amplitude per (gain, angle), 0 where the loop does not hunt
        [deg].

        Returns
        -------
        ndarray, shape (len(k_i), len(theta_d_deg))
        """
        return np.array([p.amplitude_deg or 0.0 for p in self.points]).reshape(
            len(self.k_i), len(self.theta_d_deg))

    def hunting_gains(self):
        """Per angle, the gains of the map at which the loop hunts.

        Returns
        -------
        dict of float to list of float
        """
        hunts = self.amplitudes() > 0
        return {th: [k for k, h in zip(self.k_i, hunts[:, j]) if h]
                for j, th in enumerate(self.theta_d_deg)}

    def to_dict(self):
        """Angles, gains, every point, and the gain unit.

        Returns
        -------
        dict
        """
        scale = self.gain_scale
        gains = {"k_i": list(self.k_i), "k_i_unit": scale.unit}
        if scale.bar is not None:
            gains["k_i_bar"] = [k * scale.bar for k in self.k_i]
        return {"theta_d_deg": list(self.theta_d_deg), **gains,
                "tuned": gain_dict(self.tuned_k_i, scale),
                "friction": self.friction, "points": [p.to_dict() for p in self.points]}


class _Undecided(Exception):
    """A run of the map exceeded its budget of evaluations."""


class _ReturnMap:
    """P: the joint stuck at θ (at rest with τ_a = 0) -> where it next sticks after breaking
    away; exact to the integrator's tolerances."""

    def __init__(self, model, params, k_i, theta_d, settings):
        self.theta_d = theta_d
        P = np.r_[params.vector(),
                  simulation_flags(k_i, Reference("step", target=theta_d), settings), 0.0]
        self.rhs, self.torques = stick_slip_callables(model, P)
        self.horizon = 1e7  # a stuck phase is cheap to integrate, however long
        lo, hi = params.pressure.control_range
        self.controls = (lo + 0.25 * (hi - lo), lo + 0.75 * (hi - lo))  # inside: unsaturated
        self.known = {}  # θ -> P(θ): the scan, the root search and the multiplier share them
        self.method = "LSODA"
        self.evaluations, self.undecided = 0, 0
        rhs = self.rhs

        def counted(t, y, mode):
            self.evaluations += 1
            self._run_evaluations += 1
            if (self._run_evaluations > RUN_EVALUATIONS
                    or self.evaluations > POINT_EVALUATIONS):
                raise _Undecided
            return rhs(t, y, mode)
        self.rhs, self._run_evaluations = counted, 0

    def start(self, theta):
        """The state stuck at θ with τ_a = 0 (τ_a is affine in the control inside its
        range)."""
        a, b = self.controls
        t_a = self.torques(0.0, np.array([theta, 0.0, a]))[0]
        t_b = self.torques(0.0, np.array([theta, 0.0, b]))[0]
        return np.array([theta, 0.0, a - t_a * (b - a) / (t_b - t_a)])

    def run(self, theta, sticks):
        """The trajectory from a stick at θ through ``sticks`` slips that end stuck; None if
        it stays stuck (or slipping) to the horizon, or when the run exceeds its budget of
        evaluations (counted in ``undecided``)."""
        self._run_evaluations = 0
        try:
            traj = integrate_stick_slip(self.rhs, self.torques, self.start(theta),
                                        [(0.0, self.horizon, False)], sticks=sticks,
                                        method=self.method, **_TOL)
        except _Undecided:
            self.undecided += 1
            return None
        self.method = traj.method  # BDF, once LSODA has stalled on this loop's creeping
        return traj if traj.pieces[-1][1] < self.horizon else None

    def __call__(self, theta):
        if theta not in self.known:
            traj = self.run(theta, 1)
            self.known[theta] = None if traj is None else float(traj.pieces[-1][3].y[0])
        return self.known[theta]

    def twice(self, theta):
        first = self(theta)
        return None if first is None else self(first)


def hunting_point(model, params, k_i, theta_d, *, settings=None, step_deg=10.0, horizon=None,
                  scan_deg=None):
    """Whether the loop hunts at ``theta_d`` and ``k_i``: the limit cycles of the exact
    stick-to-stick map, the error band of a step where it does not, and the describing
    function's estimate.

    Parameters
    ----------
    model : ActuatorModel
        The CasADi model.
    params : ActuatorParams
        The actuator, with dry friction.
    k_i : float
        Integral gain [1/(rad s), or bar/(rad s) in co-contraction].
    theta_d : float
        Target angle [rad].
    settings : SimulationSettings, optional
        Saturation and anti-windup (the controller continuous); default the rig's.
    step_deg : float
        The step onto θ_d (from below) whose final band is reported without hunting [deg].
    horizon : float, optional
        That step's length; default ten linear time constants, within 5..3600 s [s].
    scan_deg : float, optional
        Largest stick error scanned for cycles; default ``step_deg`` [deg].

    Returns
    -------
    HuntingPoint
    """
    if not params.dry_friction:
        raise PhysicalRangeError("the joint has no dry friction: set dynamics.coulomb (and "
                                 "dynamics.stiction, dynamics.stribeck_speed) or a muscle's "
                                 "dry_friction", arguments=("dynamics.coulomb",))
    settings = settings or SimulationSettings()
    step_deg = float(check_range("step_deg", step_deg, 0.0, 90.0, "deg", lo_open=True))
    scan_deg = step_deg if scan_deg is None else float(
        check_range("scan_deg", scan_deg, 0.0, 90.0, "deg", lo_open=True))
    scan_deg = min(scan_deg, math.degrees(theta_d) * 0.999)  # the sticks stay above 0 deg
    linear_stable = bool(k_i < float(model.evaluate("k_lim_gravity", theta_d, params)))
    pmap = _ReturnMap(model, params, k_i, theta_d, settings)
    cycles = tuple(_cycles(pmap, theta_d, scan_deg)) if linear_stable else ()
    stable = [c for c in cycles if c.stable]
    hunts = bool(stable)
    if horizon is None:
        horizon = default_duration(model, params, k_i, theta_d)
    band = None
    if linear_stable and not hunts:
        run = simulate_closed_loop(model, params, k_i, Reference("step", target=theta_d),
                                   duration=horizon, output_rate=max(10.0, 2000.0 / horizon),
                                   theta0=theta_d - math.radians(step_deg), settings=settings)
        band = run.metrics.error_band_deg
    best = max(stable, key=lambda c: c.amplitude_deg) if stable else None
    return HuntingPoint(math.degrees(theta_d), float(k_i), linear_stable, hunts, cycles,
                        best.amplitude_deg if best else None, best.period_s if best else None,
                        band, step_deg, float(horizon), float(scan_deg),
                        describing_function_estimate(model, params, k_i, theta_d),
                        params.pressure.gain_scale, pmap.undecided)


def _cycles(pmap, theta_d, scan_deg):
    """The fixed points of P² below θ_d over the scanned errors, each with its cycle."""
    errors = np.deg2rad(np.geomspace(_SMALLEST_DEG, scan_deg, SCAN_POINTS))
    thetas = theta_d - errors[::-1]          # from the farthest up to θ_d

    def h(theta):
        back = pmap.twice(theta)
        return None if back is None else back - theta
    values = [h(th) for th in thetas]
    for (a, ha), (b, hb) in zip(zip(thetas, values), zip(thetas[1:], values[1:])):
        if ha is None or hb is None or np.sign(ha) == np.sign(hb):
            continue
        def defined(th):
            v = h(th)
            if v is None:
                raise ValueError("the map leaves its domain")
            return v
        try:
            root = brentq(defined, a, b, xtol=1e-13, rtol=1e-12, maxiter=200)
        except (ValueError, RuntimeError):  # the map leaves its domain, or jumps, inside
            continue
        if abs(defined(root)) > 1e-9:  # a jump of the map (a stick on θ_d), not a root
            continue
        cycle = _cycle(pmap, root, theta_d)
        if cycle is not None:
            yield cycle


def _cycle(pmap, theta, theta_d):
    """The cycle through a fixed point of P²: its sticks, period, amplitude and multiplier;
    None when the joint comes to rest on the way round."""
    traj = pmap.run(theta, 3)
    if traj is None or len(traj.breakaways) < 3:  # it comes to rest on the way round
        return None
    breaks = [b[0] for b in traj.breakaways]
    t0 = breaks[0]
    t = np.linspace(t0, breaks[2], 4001)
    theta_t = traj.states(t)[0]
    lo, hi = float(np.min(theta_t)), float(np.max(theta_t))
    step = 1e-6 * max(abs(theta_d - theta), 1e-3)
    up, down = pmap.twice(theta + step), pmap.twice(theta - step)
    multiplier = (up - down) / (2 * step) if up is not None and down is not None else math.inf
    high = pmap(theta)
    return LimitCycle(math.degrees(theta), math.degrees(high), math.degrees(hi - lo) / 2,
                      math.degrees((hi + lo) / 2 - theta_d), float(breaks[2] - breaks[0]),
                      float(multiplier), bool(abs(multiplier) < 1))


def describing_function_estimate(model, params, k_i, theta_d):
    """The describing-function estimate of a friction limit cycle at θ_d (see
    ``DescribingFunctionEstimate``).

    Parameters
    ----------
    model : ActuatorModel
        The CasADi model.
    params : ActuatorParams
        The actuator.
    k_i : float
        Integral gain [1/(rad s), or bar/(rad s)].
    theta_d : float
        Target angle [rad].

    Returns
    -------
    DescribingFunctionEstimate
    """
    v = model.evaluate(["a2", "a1", "b0", "inertia_total", "u_eq_gravity", "k_lim_gravity"],
                       theta_d, params, k_i=k_i)
    a2, a1, b0, inertia = (float(v[n]) for n in ("a2", "a1", "b0", "inertia_total"))
    levels = model.evaluate(["coulomb_torque", "stiction_torque"], theta_d, params,
                            u=float(v["u_eq_gravity"]))
    tau_c, tau_s = float(levels["coulomb_torque"]), float(levels["stiction_torque"])
    speed = params.dynamics.stribeck_speed or 1.0
    k_lim = float(v["k_lim_gravity"])
    if not a1 > 0:
        return DescribingFunctionEstimate(False, None, None, "the linear loop has no "
                                          "oscillation at theta_d (S_eff <= 0)")
    w = math.sqrt(a1)  # where G(jω) is real
    # G(jw) = -w² / (I (b0 k_i - a2 w²)): negative, as 1 + N G = 0 needs with N > 0, only
    # where b0 k_i > a2 a1, i.e. above the Routh bound
    need = inertia * (b0 * k_i - a2 * a1) / a1     # N(a) = -1/G(jw)
    if not need > 0:
        return DescribingFunctionEstimate(
            False, None, None, f"the friction's describing function is real and positive, and "
            f"G(jw) crosses the real axis at +{1 / (-need):.4g} rad/(N m s) (w = {w:.4g} "
            f"rad/s): no harmonic balance below the Routh bound k_lim = {format_value(k_lim)}; "
            f"it ignores sticking")

    def n_of(a):  # N(a) = (1/(π a)) ∫ F(a sin φ) sin φ dφ over a period, F odd
        def f(phi):
            om = a * math.sin(phi)
            return (tau_c + (tau_s - tau_c) * math.exp(-(om / speed)**2)) * math.sin(phi)
        return 2 * quad(f, 0.0, math.pi, limit=200)[0] / (math.pi * a)
    lo, hi = 1e-9, 1e3
    if not (n_of(hi) - need) < 0 < (n_of(lo) - need):
        return DescribingFunctionEstimate(False, None, None, "no velocity amplitude balances "
                                          "the loop")
    a = brentq(lambda x: n_of(x) - need, lo, hi, xtol=1e-14, rtol=1e-12, maxiter=500)
    return DescribingFunctionEstimate(True, math.degrees(a / w), 2 * math.pi / w,
                                      f"harmonic balance at w = {w:.4g} rad/s (k_I above the "
                                      f"Routh bound {format_value(k_lim)})")


def hunting_map(model, params, gains, thetas_deg, *, settings=None, tuned_k_i=None,
                step_deg=10.0, workers=1, progress=None):
    """``hunting_point`` over target angles and gains.

    Parameters
    ----------
    model : ActuatorModel
        The CasADi model.
    params : ActuatorParams
        The actuator, with dry friction.
    gains : sequence of float
        Integral gains [1/(rad s), or bar/(rad s)].
    thetas_deg : sequence of float
        Target angles [deg].
    settings : SimulationSettings, optional
        Saturation and anti-windup; default the rig's.
    tuned_k_i : float, optional
        The tuned gain, to mark [1/(rad s), or bar/(rad s)].
    step_deg : float
        The step whose band is reported where the loop does not hunt [deg].
    workers : int
        Processes (1: this one).
    progress : callable, optional
        Called with (done, total) after each point.

    Returns
    -------
    HuntingMap
    """
    from ..simulate import friction_description
    jobs = [(float(k), float(th)) for k in gains for th in thetas_deg]
    args = (params, settings, step_deg)
    if workers > 1 and len(jobs) > 1:
        from concurrent.futures import ProcessPoolExecutor
        with ProcessPoolExecutor(max_workers=workers) as pool:
            futures = [pool.submit(_point_job, args, job) for job in jobs]
            points = []
            for i, fut in enumerate(futures):
                points.append(fut.result())
                if progress:
                    progress(i + 1, len(jobs))
    else:
        points = []
        for i, job in enumerate(jobs):
            points.append(hunting_point(model, params, job[0], math.radians(job[1]),
                                        settings=settings, step_deg=step_deg))
            if progress:
                progress(i + 1, len(jobs))
    return HuntingMap(tuple(float(t) for t in thetas_deg), tuple(float(k) for k in gains),
                      tuple(points), tuned_k_i, friction_description(params),
                      params.pressure.gain_scale)


def _point_job(args, job):
    from ...symbolic.model import build_actuator_model
    params, settings, step_deg = args
    return hunting_point(build_actuator_model(), params, job[0], math.radians(job[1]),
                         settings=settings, step_deg=step_deg)


@dataclass(frozen=True)
class HuntingFreeGain(Result):
    """The largest gain up to a given one at which the joint does not hunt (or hunts no wider
    than allowed) at any of some target angles.

    Attributes
    ----------
    k_i : float
        That gain [1/(rad s), or bar/(rad s)].
    k_top : float
        The gain it started from (``tune``'s) [1/(rad s), or bar/(rad s)].
    max_amplitude_deg : float
        The largest hunting amplitude allowed; 0: none [deg].
    limited : bool
        Whether hunting lowered the gain.
    at_top : HuntingMap
        Hunting at ``k_top``: where, and how wide.
    at_gain : HuntingMap
        Hunting at ``k_i``.
    gains_tried : tuple of float
        Every gain evaluated, in order [1/(rad s), or bar/(rad s)].
    """

    k_i: float
    k_top: float
    max_amplitude_deg: float
    limited: bool
    at_top: HuntingMap
    at_gain: HuntingMap
    gains_tried: tuple

    def to_dict(self):
        """The gain, whether hunting limited it, and hunting at the top and at the gain.

        Returns
        -------
        dict
        """
        return {"k_i": self.k_i, "k_top": self.k_top, "max_amplitude_deg": self.max_amplitude_deg,
                "limited": self.limited, "gains_tried": list(self.gains_tried),
                "at_top": self.at_top.to_dict(), "at_gain": self.at_gain.to_dict()}


def _acceptable(hmap, max_amplitude_deg):
    return all(p.linear_stable and (not p.hunts or p.amplitude_deg <= max_amplitude_deg)
               for p in hmap.points)


def hunting_free_gain(model, params, k_top, thetas_deg, *, max_amplitude_deg=0.0,
                      k_floor=0.0, settings=None, step_deg=10.0, factor=0.7, refine=4,
                      workers=1):
    """The largest gain at most ``k_top`` at which no target angle hunts (wider than
    ``max_amplitude_deg``): ``k_top`` if it does not, else the first of k_top·factor^j that
    does not, then ``refine`` bisections in log k between it and the gain above.

    Hunting need not be monotone in k_I: the answer is the largest acceptable gain of that
    search, each gain checked at every angle by the exact return map.

    Parameters
    ----------
    model : ActuatorModel
        The CasADi model.
    params : ActuatorParams
        The actuator, with dry friction.
    k_top : float
        The gain to start from [1/(rad s), or bar/(rad s)].
    thetas_deg : sequence of float
        The target angles [deg].
    max_amplitude_deg : float
        The largest hunting amplitude allowed; 0: no hunting [deg].
    k_floor : float
        The lowest gain the other requirements allow (decay, damping): below it the search
        stops [1/(rad s), or bar/(rad s)].
    settings : SimulationSettings, optional
        Saturation and anti-windup.
    step_deg : float
        ``hunting_point``'s step [deg].
    factor : float
        The ratio of one gain of the scan to the one before, in (0, 1) [-].
    refine : int
        Bisections after the scan.
    workers : int
        Processes.

    Returns
    -------
    HuntingFreeGain

    Raises
    ------
    InfeasibleError
        When no gain of the scan down to ``k_floor`` (or 1e-6 k_top) avoids hunting.
    """
    from ...symbolic import InfeasibleError
    max_amplitude_deg = float(check_range("max_amplitude_deg", max_amplitude_deg, 0.0, None,
                                          "deg"))
    tried = []

    def at(k):
        tried.append(float(k))
        return hunting_map(model, params, [k], thetas_deg, settings=settings,
                           tuned_k_i=k_top, step_deg=step_deg, workers=workers)
    top = at(k_top)
    if _acceptable(top, max_amplitude_deg):
        return HuntingFreeGain(float(k_top), float(k_top), max_amplitude_deg, False, top, top,
                               tuple(tried))
    bad, good, good_map = k_top, None, None
    lowest = max(k_floor, 1e-6 * k_top)
    k = k_top * factor
    while k >= lowest:
        hmap = at(k)
        if _acceptable(hmap, max_amplitude_deg):
            good, good_map = k, hmap
            break
        bad, k = k, k * factor
    if good is None:
        worst = max(top.points, key=lambda p: p.amplitude_deg or 0.0)
        raise InfeasibleError(
            f"every gain from {format_value(k_top)} down to {format_value(lowest)} "
            f"{params.pressure.gain_scale.unit} (steps of x{factor:g}) hunts"
            + (f" wider than {max_amplitude_deg:g} deg" if max_amplitude_deg else "")
            + f" somewhere; at the top it hunts at {worst.theta_d_deg:g} deg with "
            f"{worst.amplitude_deg:.3g} deg", arguments=("no_hunting",))
    for _ in range(refine):
        mid = math.sqrt(good * bad)
        hmap = at(mid)
        if _acceptable(hmap, max_amplitude_deg):
            good, good_map = mid, hmap
        else:
            bad = mid
    return HuntingFreeGain(float(good), float(k_top), max_amplitude_deg, True, top, good_map,
                           tuple(tried))
