"""Reachable joint range and open-loop equilibria of the static torque (docs/model.md)."""

import math
from dataclasses import dataclass, field

import numpy as np

from .errors import PhysicalRangeError, check_interval, check_range, format_value
from .geometry import reach_limits
from .model import POINT_QUANTITIES, build_actuator_model
from .results import GainScale, Result, jsonable, with_gain_unit

__all__ = ["bisect_roots", "ReachableRange", "reachable_range", "TunableRange",
           "tunable_range", "default_angles", "Equilibria", "open_loop_equilibria",
           "check_theta", "check_theta_range", "TorqueFamily", "torque_family", "StiffnessSweep",
           "stiffness_sweep", "PointValues", "point_values"]


@dataclass(frozen=True)
class ReachableRange(Result):
    """The joint range the muscles can reach.

    Attributes
    ----------
    theta_max : float
        Largest reachable angle [rad]; the range is (0, theta_max].
    limited_by : str
        ``"biceps"`` (fully contracted, ε_b = ε_max,b), ``"triceps"`` (fully stretched,
        ε_t = 0) or ``"geometry"`` (θ = 180°, the links fold onto each other).
    theta_biceps : float
        Angle at which the biceps is fully contracted; π if it never is within 180° [rad].
    theta_triceps : float
        Angle at which the triceps reaches ε_t = 0 [rad].
    """

    theta_max: float
    limited_by: str
    theta_biceps: float
    theta_triceps: float
    actuator: dict = field(default_factory=dict)

    @property
    def theta_max_deg(self):
        """Largest reachable angle [deg]."""
        return math.degrees(self.theta_max)

    def to_dict(self):
        """Range in degrees, the binding limit and the actuator.

        Returns
        -------
        dict
        """
        return {"actuator": self.actuator, "theta_max_deg": self.theta_max_deg,
                "limited_by": self.limited_by,
                "theta_biceps_deg": math.degrees(self.theta_biceps),
                "theta_triceps_deg": math.degrees(self.theta_triceps)}


def reachable_range(params):
    """Largest θ with ε_b(θ) <= ε_max,b and ε_t(θ) >= 0, and which limit binds.

    Parameters
    ----------
    params : ActuatorParams
        The actuator.

    Returns
    -------
    ReachableRange

    Notes
    -----
    The two muscles' limits come from ``geometry.reach_limits``.

    Examples
    --------
    >>> from kitune.symbolic import preset
    >>> rr = reachable_range(preset("bonnaud2015-fig6"))
    >>> round(rr.theta_max_deg, 1), rr.limited_by
    (144.3, 'biceps')
    """
    theta_b, theta_t = reach_limits(params)
    candidates = [(theta_t, "triceps"), (math.pi, "geometry")]
    if theta_b < math.pi:
        candidates.insert(0, (theta_b, "biceps"))
    theta_max, limited_by = min(candidates, key=lambda c: c[0])
    return ReachableRange(theta_max, limited_by, theta_b, theta_t, params.identity())


def check_theta(name, theta_deg, params):
    """Check joint angles [deg] against the reachable range (0, θ_max]; returns them [rad].

    With attachment offsets the biceps pulls at full extension (f(0) > 0), and 0 is in the
    range: [0, θ_max].

    Parameters
    ----------
    name : str
        Argument name for the message, e.g. ``"theta_deg"``.
    theta_deg : float or array_like
        Joint angles [deg].
    params : ActuatorParams
        The actuator.

    Returns
    -------
    theta : ndarray
        The angles [rad].
    """
    rr = reachable_range(params)
    g = params.geometry
    at_zero = g.a * g.h_b + g.b * g.h_a > 0  # offsets: the biceps pulls at full extension
    hint = f"{rr.limited_by} limit" + ("" if at_zero else
                                        "; at 0 deg f(0) = 0 and nothing is defined")
    checked = check_range(name, theta_deg, 0.0, rr.theta_max_deg + 1e-9, "deg",
                          lo_open=not at_zero, what="the reachable range", hint=hint)
    return np.deg2rad(np.atleast_1d(checked))


def check_theta_range(name, lo_deg, hi_deg, params):
    """Check a joint range [deg]: LO < HI, both inside the reachable range; returns it [rad].

    Parameters
    ----------
    name : str
        Argument name for the message, e.g. ``"--theta-range-deg"``.
    lo_deg, hi_deg : float
        The range's ends [deg].
    params : ActuatorParams
        The actuator.

    Returns
    -------
    lo, hi : float
        The ends [rad].
    """
    lo_deg, hi_deg = check_interval(name, lo_deg, hi_deg, "deg")
    lo, hi = check_theta(name, [lo_deg, hi_deg], params)
    return float(lo), float(hi)


@dataclass(frozen=True)
class TunableRange(Result):
    """The angles where the joint can be held at rest and some k_I > 0 stabilises it.

    Attributes
    ----------
    theta_lo, theta_hi : float
        The largest such interval of the reachable range, to 1e-6 rad [rad].
    below, above : str
        What fails just outside it: ``"cannot be held"`` (u_eq outside the control range),
        ``"no gain is stable"`` (f <= 0 or S_eff <= 0: gravity beats the muscles' stiffness), or
        ``"reachable limit"``.
    payload_mass : float
        The tip payload it holds for [kg].
    """

    theta_lo: float
    theta_hi: float
    below: str
    above: str
    payload_mass: float = 0.0

    @property
    def theta_lo_deg(self):
        """Lower end [deg]."""
        return math.degrees(self.theta_lo)

    @property
    def theta_hi_deg(self):
        """Upper end [deg]."""
        return math.degrees(self.theta_hi)

    def to_dict(self):
        """The range in degrees, and what limits it.

        Returns
        -------
        dict
        """
        return {"theta_lo_deg": self.theta_lo_deg, "theta_hi_deg": self.theta_hi_deg,
                "below": self.below, "above": self.above, "payload_mass": self.payload_mass}


def _tunable(model, params, theta, payload_mass):
    """(ok, reason) at each angle: held with u_eq in the control range and some k_I > 0
    stable."""
    v = model.evaluate(["held", "unstable_for_all"], theta, params,
                       vary={"payload_mass": np.full(np.size(theta), payload_mass)})
    held = v["held"]
    ok = held & ~v["unstable_for_all"]
    reason = np.where(~held, "cannot be held", "no gain is stable")
    return ok, reason


def tunable_range(params, *, payload_mass=0.0, n_grid=2000):
    """The largest interval of the reachable range where a gain can be tuned at all.

    Parameters
    ----------
    params : ActuatorParams
        The actuator.
    payload_mass : float
        Tip payload at ``payload.distance`` [kg].
    n_grid : int
        Angles sampled before the ends are refined by bisection.

    Returns
    -------
    TunableRange

    Raises
    ------
    PhysicalRangeError
        When no angle of the reachable range can be held and stabilised.

    Examples
    --------
    >>> from kitune.symbolic import preset
    >>> tr = tunable_range(preset("bonnaud2015-fig6"))
    >>> round(tr.theta_lo_deg, 1), round(tr.theta_hi_deg, 1), tr.below
    (0.0, 142.0, 'no gain is stable')
    """
    model = build_actuator_model()
    theta_max = reachable_range(params).theta_max
    grid = np.linspace(theta_max / n_grid, theta_max, n_grid)
    ok, reason = _tunable(model, params, grid, payload_mass)
    if not ok.any():
        raise PhysicalRangeError(
            f"no angle of the reachable range (0, {format_value(math.degrees(theta_max))}] deg "
            f"can be held and stabilised with payload {format_value(payload_mass)} kg: "
            f"{reason[np.argmin(np.abs(grid - theta_max / 2))]} there")
    runs = np.flatnonzero(np.diff(np.r_[0, ok.astype(int), 0]))
    starts, stops = runs[::2], runs[1::2]
    k = int(np.argmax(stops - starts))
    i, j = int(starts[k]), int(stops[k]) - 1

    # the ends bisected together, one evaluation a step (the upper one only below the limit)
    inside, outside = [grid[i]], [grid[i - 1] if i > 0 else 0.0]
    if j < n_grid - 1:
        inside.append(grid[j])
        outside.append(grid[j + 1])
    a, b = np.array(inside), np.array(outside)
    for _ in range(40):
        mid = 0.5 * (a + b)
        good = _tunable(model, params, mid, payload_mass)[0]
        a, b = np.where(good, mid, a), np.where(good, b, mid)
    lo, hi = float(a[0]), (float(a[1]) if j < n_grid - 1 else grid[j])
    below = reason[i - 1] if i > 0 else "no gain is stable"
    above = "reachable limit" if j == n_grid - 1 else str(reason[j + 1])
    return TunableRange(lo, float(hi), str(below), above, float(payload_mass))


def default_angles(params, *, tunable=False, payload_mass=0.0):
    """The angles a command shows when none are given [deg].

    The multiples of 20 deg inside the reachable range (``tunable``: inside the range where a
    gain can be tuned at all, ``tunable_range``), so the paper's 20, 40, ..., 140 for its
    presets; five evenly spaced angles (to 0.1 deg) where fewer than three multiples fit.

    Parameters
    ----------
    params : ActuatorParams
        The actuator.
    tunable : bool
        Keep to the tunable range.
    payload_mass : float
        Tip payload, for the tunable range [kg].

    Returns
    -------
    list of float
        Angles [deg].

    Examples
    --------
    >>> from kitune.symbolic import preset
    >>> default_angles(preset("bonnaud2015-fig6"))
    [20.0, 40.0, 60.0, 80.0, 100.0, 120.0, 140.0]
    """
    rr = reachable_range(params)
    if rr.theta_max_deg < 1.0:
        raise PhysicalRangeError(f"this actuator reaches only {format_value(rr.theta_max_deg)} "
                                 f"deg ({rr.limited_by} limit): too little to choose angles "
                                 f"for it; give them (theta_deg)",
                                 arguments=("theta_deg",))
    if tunable:
        tr = tunable_range(params, payload_mass=payload_mass)
        lo, hi = tr.theta_lo_deg, tr.theta_hi_deg
    else:
        lo, hi = 0.0, rr.theta_max_deg
    angles = [float(v) for v in range(20, 180, 20) if lo <= v <= hi]
    if len(angles) >= 3:
        return angles
    lo = max(lo, hi / 100)
    return [float(v) for v in np.round(np.linspace(math.ceil(lo * 10) / 10,
                                                   math.floor(hi * 10) / 10, 5), 1)]


@dataclass(frozen=True)
class Equilibria(Result):
    """Open-loop equilibria f(θ)u + g(θ) = 0 of the static torque (no gravity).

    Attributes
    ----------
    u : ndarray, shape (n,)
        Activations [-].
    theta_eq : ndarray, shape (n,)
        Equilibrium angles [rad].
    where : tuple of str
        ``"interior"`` (a root in (0, θ_max)), ``"full-extension"`` (the torque is negative
        on the whole range: the joint rests at θ = 0) or ``"range-limit"`` (still positive
        at θ_max: the joint rests against its limit).
    gravity : bool
        Whether the gravity torque is included.
    """

    u: np.ndarray
    theta_eq: np.ndarray
    where: tuple
    gravity: bool = False

    @property
    def theta_eq_deg(self):
        """Equilibrium angles [deg]."""
        return np.rad2deg(self.theta_eq)

    def to_dict(self):
        """One ``{"u", "theta_eq_deg", "where"}`` per activation.

        Returns
        -------
        dict
        """
        key = "equilibria_gravity" if self.gravity else "equilibria"
        return {key: [{"u": float(u), "theta_eq_deg": float(t), "where": w}
                      for u, t, w in zip(self.u, self.theta_eq_deg, self.where)]}


def bisect_roots(fun, lo, hi, n_iter=60):
    """Vectorised bisection for roots of ``fun`` with fun(lo) > 0 >= fun(hi).

    Parameters
    ----------
    fun : callable
        Maps an array of points to an array of values.
    lo, hi : ndarray
        Brackets, one per root [the unit of the points].
    n_iter : int
        Halvings of each bracket.

    Returns
    -------
    ndarray
        The roots.
    """
    lo, hi = lo.copy(), hi.copy()
    for _ in range(n_iter):
        mid = 0.5 * (lo + hi)
        positive = fun(mid) > 0
        lo = np.where(positive, mid, lo)
        hi = np.where(positive, hi, mid)
    return 0.5 * (lo + hi)


def open_loop_equilibria(params, u, *, n_grid=512, gravity=False):
    """Equilibrium angle θ_eq(u) of the static torque for constant activations.

    The torque is sampled on a grid of (0, θ_max] to bracket its first sign change from
    positive to negative (a stable rest), which is then refined by bisection to machine
    precision.

    Parameters
    ----------
    params : ActuatorParams
        The actuator.
    u : float or array_like
        Controls, each in the control range: activations in [0, 1], or ΔP in bar in
        co-contraction [-, or bar].
    n_grid : int
        Grid points used to bracket the root.
    gravity : bool
        Include the gravity torque τ_g (the paper's Fig. 4 leaves it out).

    Returns
    -------
    Equilibria
    """
    u = np.atleast_1d(params.pressure.check_control("u", u))
    model = build_actuator_model()
    theta_max = reachable_range(params).theta_max
    grid = np.linspace(theta_max / n_grid, theta_max, n_grid)
    p = params.vector()

    def net(theta, act):
        v = model.evaluate(["torque", "tau_gravity"], theta, p, u=act)
        return v["torque"] + v["tau_gravity"] if gravity else v["torque"]
    torque = net(np.tile(grid, u.size), np.repeat(u, n_grid)).reshape(u.size, n_grid)
    theta_eq = np.zeros(u.size)
    where = []
    lo = np.zeros(u.size)
    hi = np.zeros(u.size)
    interior = np.zeros(u.size, dtype=bool)
    for k in range(u.size):
        pos = torque[k] > 0
        down = np.flatnonzero(pos[:-1] & ~pos[1:])  # the first stable crossing, + to -
        if down.size == 0:
            where.append("range-limit" if pos[-1] else "full-extension")
            theta_eq[k] = theta_max if pos[-1] else 0.0
            continue
        j = down[0] + 1
        lo[k], hi[k] = grid[j - 1], grid[j]
        interior[k] = True
        where.append("interior")
    if interior.any():
        uu = u[interior]
        theta_eq[interior] = bisect_roots(lambda th: net(th, uu), lo[interior], hi[interior])
    return Equilibria(u, theta_eq, tuple(where), gravity)


@dataclass(frozen=True)
class TorqueFamily(Result):
    """Static torque curves T(θ, u) for several activations (the paper's Fig. 4).

    Attributes
    ----------
    theta : ndarray, shape (n,)
        Joint angles over the reachable range [rad].
    u : ndarray, shape (m,)
        Controls [-, or bar in co-contraction].
    torque : ndarray, shape (m, n)
        Muscle torque, no gravity [N m].
    equilibria : Equilibria
        Where each curve crosses zero.
    gain_scale : GainScale or None
        The control's unit (``params.pressure.gain_scale``).
    """

    theta: np.ndarray
    u: np.ndarray
    torque: np.ndarray
    equilibria: Equilibria
    gain_scale: GainScale | None = None

    _UNITS = {"theta": "rad", "u": "-", "torque": "N m"}


def torque_family(params, u=None, *, n=361):
    """Torque curves over the reachable range and their open-loop equilibria.

    Parameters
    ----------
    params : ActuatorParams
        The actuator.
    u : sequence of float, optional
        Controls, each in the control range; default five from the top of the range down:
        (1, 0.8, 0.6, 0.4, 0.2) antagonistic (the paper's Fig. 4), ±ΔP_max, ±ΔP_max/2 and 0
        in co-contraction [-, or bar].
    n : int
        Angles per curve.

    Returns
    -------
    TorqueFamily
    """
    if u is None:
        lo, hi = params.pressure.control_range
        u = (1.0, 0.8, 0.6, 0.4, 0.2) if lo == 0 else np.linspace(hi, lo, 5)
    u = np.atleast_1d(params.pressure.check_control("u", u))
    theta = np.linspace(0.0, reachable_range(params).theta_max, n)
    model = build_actuator_model()
    torque = model.evaluate("torque", np.tile(theta, u.size), params,
                            u=np.repeat(u, n)).reshape(u.size, n)
    return TorqueFamily(theta, u, torque, open_loop_equilibria(params, u),
                        params.pressure.gain_scale)


@dataclass(frozen=True)
class StiffnessSweep(Result):
    """Stiffness and the Routh bound across θ, with and without gravity (the paper's Fig. 6).

    Attributes
    ----------
    theta : ndarray, shape (n,)
        Joint angles [rad].
    stiffness, stiffness_eff : ndarray, shape (n,)
        S without gravity and S_eff with it [N m/rad].
    k_lim, k_lim_gravity : ndarray, shape (n,)
        f_v S/(I f) and f_v S_eff/(I f) [1/(rad s)].
    gravity : float
        The gravity used for the "with" curves [m/s^2].
    gain_scale : GainScale or None
        The gain's unit and pressure scale (``params.pressure.gain_scale``).
    """

    theta: np.ndarray
    stiffness: np.ndarray
    stiffness_eff: np.ndarray
    k_lim: np.ndarray
    k_lim_gravity: np.ndarray
    gravity: float
    gain_scale: GainScale | None = None

    _UNITS = {"theta": "rad", "stiffness": "N m/rad", "stiffness_eff": "N m/rad",
             "k_lim": "1/(rad s)", "k_lim_gravity": "1/(rad s)", "gravity": "m/s^2"}


def stiffness_sweep(params, theta):
    """S, S_eff, k_lim and k_lim with gravity at the given angles.

    Parameters
    ----------
    params : ActuatorParams
        The actuator.
    theta : array_like, shape (n,)
        Joint angles, inside (0, θ_max] [rad].

    Returns
    -------
    StiffnessSweep
    """
    theta = np.asarray(theta, dtype=float)
    v = build_actuator_model().evaluate(["stiffness", "stiffness_eff", "k_lim", "k_lim_gravity"],
                                        theta, params)
    return StiffnessSweep(theta, v["stiffness"], v["stiffness_eff"], v["k_lim"],
                          v["k_lim_gravity"], params.dynamics.gravity, params.pressure.gain_scale)


@dataclass(frozen=True)
class PointValues(Result):
    """Model quantities at a few joint angles (what ``kitune model`` prints).

    Attributes
    ----------
    theta : ndarray, shape (n,)
        Joint angles [rad].
    u : float
        Activation for the torque and the muscle forces [-].
    values : dict of str to ndarray, shape (n,)
        Each quantity at each angle, in the unit of ``POINT_QUANTITIES``.
    actuator : dict
        ``ActuatorParams.identity()``.
    gain_scale : GainScale or None
        The gain's unit and pressure scale (``params.pressure.gain_scale``).
    """

    theta: np.ndarray
    u: float
    values: dict
    actuator: dict = field(default_factory=dict)
    gain_scale: GainScale | None = None

    def to_dict(self):
        """One ``{"theta_deg", quantity...}`` per angle, with the units.

        Returns
        -------
        dict
        """
        points = [{"theta_deg": float(deg), **{k: jsonable(v[j]) for k, v in self.values.items()}}
                  for j, deg in enumerate(np.round(np.rad2deg(self.theta), 10))]
        return {"actuator": self.actuator, "u": self.u, "points": points,
                "units": with_gain_unit({"theta_deg": "deg", "u": "-",
                                         **{k: POINT_QUANTITIES[k] for k in self.values}},
                                        self.gain_scale)}


#: What ``point_values`` gives by default (``kitune model``).
MODEL_TABLE = ("length_ab", "shortening", "moment_arm", "eps_biceps", "eps_triceps",
               "force_biceps", "force_triceps", "f", "g", "df", "dg", "torque", "stiffness",
               "u_eq", "u_eq_gravity", "tau_gravity", "stiffness_eff", "viscous_total", "k_lim",
               "k_lim_gravity")


def point_values(params, theta, *, u=None, names=MODEL_TABLE):
    """Model quantities at some angles, for one activation.

    Parameters
    ----------
    params : ActuatorParams
        The actuator.
    theta : array_like, shape (n,)
        Joint angles, inside the reachable range [rad].
    u : float, optional
        The control, for the torque and the muscle forces: biceps activation in [0, 1], or
        ΔP in co-contraction; default the top of its range [-, or bar].
    names : sequence of str
        Keys of ``POINT_QUANTITIES``.

    Returns
    -------
    PointValues
    """
    u = params.pressure.check_control("u", params.pressure.control_range[1] if u is None else u)
    theta = np.atleast_1d(np.asarray(theta, dtype=float))
    values = build_actuator_model().evaluate(tuple(names), theta, params, u=u)
    return PointValues(theta, u, values, params.identity(), params.pressure.gain_scale)
