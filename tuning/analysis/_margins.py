"""Stability margins of the integral loop across joint angle: closed form and python-control."""

import math
from dataclasses import dataclass, field

import numpy as np

from ...symbolic import OptionError
from ...symbolic.errors import check_choice, check_range
from ...symbolic.model import check_points
from ...symbolic.params import check_gain
from ...symbolic.results import GainScale, Result, gain_dict, jsonable

__all__ = ["reported_phase_margin", "delay_margin", "OperatingLoop", "operating_loop",
           "LoopMargins", "loop_margins_all", "MarginSweep", "margin_sweep", "point_columns",
           "METHODS"]

#: How ``margin_sweep`` computes: vectorised closed form, or python-control point by point.
METHODS = ("python-control", "closed-form")
_MARGIN_FIELDS = ("gain_margin", "phase_margin_deg", "crossover", "delay_margin",
                  "damping_min", "decay_rate")


def point_columns(params, n, *, inertia=None, payload_mass=None):
    """Per-point parameter columns for ``ActuatorModel.evaluate(..., vary=...)``.

    Parameters
    ----------
    params : ActuatorParams
        The actuator.
    n : int
        Number of points.
    inertia : float or array_like, optional
        Link inertia, replacing ``dynamics.inertia``; not below it [kg m^2].
    payload_mass : float or array_like, optional
        Tip payload carried at ``payload.distance`` [kg].

    Returns
    -------
    dict of ndarray
    """
    vary = {}
    if inertia is not None:
        inertia = params.check_inertia(inertia)
        vary["inertia"] = np.ascontiguousarray(np.broadcast_to(inertia, (n,)), dtype=float)
    if payload_mass is not None:
        payload_mass = check_range("payload_mass", payload_mass, 0.0, None, "kg")
        vary["payload_mass"] = np.ascontiguousarray(
            np.broadcast_to(np.asarray(payload_mass, dtype=float), (n,)))
    return vary


@dataclass(frozen=True)
class OperatingLoop(Result):
    """The integral loop linearised at one operating point, as python-control objects.

    Attributes
    ----------
    theta : float
        Reference angle θ_d [rad].
    k_i : float
        Integral gain [1/(rad s)].
    a2, a1, a0 : float
        Monic closed-loop coefficients from the AD Jacobian [1/s, 1/s², 1/s³].
    b0 : float
        Loop numerator per unit gain f/I [N m/(kg m²)].
    loop : control.TransferFunction
        L(s) = k_i b0 / (s (s² + a2 s + a1)).
    closed_loop : control.TransferFunction
        L / (1 + L).
    """

    theta: float
    k_i: float
    a2: float
    a1: float
    a0: float
    b0: float
    loop: object
    closed_loop: object

    def to_dict(self):
        """The operating point and the loop as numbers: L(s) = num/den in descending powers.

        Returns
        -------
        dict
        """
        return jsonable({"theta_deg": float(np.rad2deg(self.theta)), "k_i": self.k_i,
                         "a2": self.a2, "a1": self.a1, "a0": self.a0, "b0": self.b0,
                         "num": [self.k_i * self.b0], "den": [1.0, self.a2, self.a1, 0.0]})


def operating_loop(model, params, theta, k_i, *, inertia=None, payload_mass=None):
    """Loop and closed loop at one angle, from the cubic's AD coefficients.

    Parameters
    ----------
    model : ActuatorModel
        The CasADi model.
    params : ActuatorParams
        The actuator.
    theta : float
        Reference angle [rad].
    k_i : float
        Integral gain [1/(rad s)].
    inertia : float, optional
        Link inertia instead of ``dynamics.inertia`` [kg m^2].
    payload_mass : float, optional
        Tip payload [kg].

    Returns
    -------
    OperatingLoop
    """
    from . import lti as _lti
    vary = point_columns(params, 1, inertia=inertia, payload_mass=payload_mass)
    v = model.evaluate(["coeffs", "b0"], np.atleast_1d(theta), params, k_i=k_i, vary=vary)
    a2, a1, a0 = (float(c) for c in v["coeffs"][0, :, 0])
    b0 = float(v["b0"][0])
    loop = _lti.loop_from_coefficients(a2, a1, b0, k_i)
    return OperatingLoop(float(theta), float(k_i), a2, a1, a0, b0, loop, _lti.closed_loop(loop))


@dataclass(frozen=True)
class LoopMargins(Result):
    """Every crossover of one loop, as ``allmargin`` lists them, and its stability margin.

    Attributes
    ----------
    gain_crossovers_rad_s : list of float
        Every ω with abs(L(jω)) = 1, ascending [rad/s].
    phase_crossovers_rad_s : list of float
        Every ω > 0 with ∠L(jω) = -180° [rad/s].
    gain_margin : float
        1/abs(L) at the phase crossover; inf without one [-].
    phase_margin_deg : float
        180° + ∠L at the gain crossover where it is smallest in magnitude
        (``reported_phase_margin``) [deg].
    phase_margins_deg : list of float
        180° + ∠L at each gain crossover [deg].
    delay_margin_s : float
        0 for an unstable closed loop, else the smallest PM/ω over the gain crossovers, each PM
        in (0, 360] deg (``delay_margin``) [s].
    stability_margin : float
        min over ω of abs(1 + L(jω)), python-control's ``sm`` [-].
    stability_margin_rad_s : float
        Where it is reached [rad/s].
    ms : float
        The sensitivity peak 1/sm [-].
    stable : bool
        The closed loop is stable (the Routh test on the cubic).
    """

    gain_crossovers_rad_s: list
    phase_crossovers_rad_s: list
    gain_margin: float
    phase_margin_deg: float
    phase_margins_deg: list
    delay_margin_s: float
    stability_margin: float
    stability_margin_rad_s: float
    ms: float
    stable: bool


def reported_phase_margin(phase_margins_deg):
    """The phase margin a loop reports when it has several gain crossovers: the one of
    smallest magnitude, as python-control's ``stability_margins`` picks it (the same rule for
    the continuous and the sampled loop; docs/model.md, "Margin conventions").

    Parameters
    ----------
    phase_margins_deg : sequence of float
        The phase margin at each gain crossover [deg].

    Returns
    -------
    float
        [deg]; inf without a gain crossover.
    """
    pms = [float(p) for p in phase_margins_deg]
    return min(pms, key=abs) if pms else math.inf


def delay_margin(phase_margins_deg, crossovers, stable):
    """The delay margin of a loop by kitune's one convention: 0 where the closed loop is
    already unstable; otherwise the smallest extra delay that puts a gain crossover on -180°,
    min PM_i/ω_i with each PM_i taken in (0, 360] deg (a negative margin at a crossover of a
    stable loop is reached after a further lag of PM_i + 360°); inf without a gain crossover.

    Parameters
    ----------
    phase_margins_deg : sequence of float
        The phase margin at each gain crossover [deg].
    crossovers : sequence of float
        The gain-crossover frequencies, in the same order [rad/s].
    stable : bool
        Whether the closed loop is stable.

    Returns
    -------
    float
        [s].
    """
    if not stable:
        return 0.0
    delays = [math.radians(p if p > 0 else p + 360.0) / w
              for p, w in zip(phase_margins_deg, crossovers) if w > 0]
    return float(min(delays)) if delays else math.inf


def loop_margins_all(op):
    """All crossovers of L(s) = K/(s³ + a2 s² + a1 s) in closed form, and its stability margin.

    With s = jω the denominator is D = -a2 ω² + j ω (a1 - ω²): the phase crosses -180° where
    D is real and negative, at ω = sqrt(a1) (a1 > 0); abs(L) = 1 where abs(D)² = K², i.e.
    x³ + (a2² - 2 a1) x² + a1² x - K² = 0 in x = ω² (up to three crossovers), roots refined
    by Newton's method. sm = min abs(1 + L(jω)) is located on a log grid and refined by a
    bounded search.

    Parameters
    ----------
    op : OperatingLoop
        The loop at one operating point.

    Returns
    -------
    LoopMargins
    """
    from scipy.optimize import minimize_scalar  # here: `kitune margins --help` stays light
    a2, a1, gain = op.a2, op.a1, op.k_i * op.b0
    poly = np.array([1.0, a2**2 - 2 * a1, a1**2, -gain**2])
    x = np.roots(poly)
    x = np.real(x[(np.abs(x.imag) <= 1e-9 * np.abs(x)) & (x.real > 0)])
    for _ in range(3):  # Newton polish of each root
        x = x - np.polyval(poly, x) / np.polyval(np.polyder(poly), x)
    w_gc = np.unique(np.sqrt(x))

    def loop_at(w):
        s = 1j * np.asarray(w, dtype=float)
        return gain / (s**3 + a2 * s**2 + a1 * s)
    pm = [float(180.0 + math.degrees(np.angle(loop_at(w)))) for w in w_gc]
    pm = [p - 360.0 if p > 180.0 else p for p in pm]
    w_pc = [math.sqrt(a1)] if a1 > 0 else []
    gm = float(a2 * a1 / gain) if w_pc else math.inf
    scales = list(w_gc) + [math.sqrt(abs(a1)), a2]
    scales = [v for v in scales if v > 0] or [1.0]
    grid = np.geomspace(1e-3 * min(scales), 1e3 * max(scales), 8001)
    dist = np.abs(1 + loop_at(grid))
    j = int(np.argmin(dist))
    lo, hi = grid[max(j - 1, 0)], grid[min(j + 1, grid.size - 1)]
    best = minimize_scalar(lambda w: abs(1 + loop_at(w)), bounds=(lo, hi), method="bounded",
                           options={"xatol": 1e-12 * hi})
    sm, w_sm = (float(best.fun), float(best.x)) if best.fun <= dist[j] else (
        float(dist[j]), float(grid[j]))
    stable = bool(a2 > 0 and a1 > 0 and gain > 0 and a2 * a1 > gain)
    return LoopMargins([float(w) for w in w_gc], w_pc, gm, reported_phase_margin(pm), pm,
                       delay_margin(pm, w_gc, stable), sm, w_sm,
                       1.0 / sm if sm > 0 else math.inf, stable)


@dataclass(frozen=True)
class MarginSweep(Result):
    """Loop stability margins across joint angle, one entry per operating point.

    Attributes
    ----------
    theta : ndarray, shape (n,)
        Reference angle [rad].
    k_i : ndarray, shape (n,)
        Integral gain used [1/(rad s)].
    inertia : ndarray, shape (n,)
        Total inertia about the joint, payload included [kg m^2].
    payload_mass : ndarray, shape (n,)
        Tip payload [kg].
    gain_margin : ndarray, shape (n,)
        Gain margin as a ratio, k_lim/k_i; inf where the phase never crosses -180° (there
        no k_i > 0 is stable: see ``unstable_for_all``) [-].
    phase_margin_deg : ndarray, shape (n,)
        Phase margin [deg].
    crossover : ndarray, shape (n,)
        Gain-crossover frequency [rad/s].
    delay_margin : ndarray, shape (n,)
        Largest extra loop delay that keeps the loop stable; 0 if already unstable [s].
    poles : ndarray, complex, shape (n, 3)
        Closed-loop poles [1/s].
    damping_min : ndarray, shape (n,)
        Damping ratio of the least-damped pole [-].
    decay_rate : ndarray, shape (n,)
        -max Re(pole) [1/s].
    stable : ndarray of bool, shape (n,)
    unstable_for_all : ndarray of bool, shape (n,)
        True where f <= 0 or S_eff <= 0: no k_i > 0 stabilises.
    k_lim : ndarray, shape (n,)
        Routh bound with gravity as configured [1/(rad s)].
    method : str
        ``"closed-form"`` or ``"python-control"``.
    disk_margin : ndarray or None, shape (n,)
        Symmetric disk margin (python-control path with ``disk=True``) [-].
    actuator : dict
        ``ActuatorParams.identity()`` of the actuator analysed.
    gain_scale : GainScale or None
        The gain's unit and pressure scale (``params.pressure.gain_scale``).
    """

    theta: np.ndarray
    k_i: np.ndarray
    inertia: np.ndarray
    payload_mass: np.ndarray
    gain_margin: np.ndarray
    phase_margin_deg: np.ndarray
    crossover: np.ndarray
    delay_margin: np.ndarray
    poles: np.ndarray
    damping_min: np.ndarray
    decay_rate: np.ndarray
    stable: np.ndarray
    unstable_for_all: np.ndarray
    k_lim: np.ndarray
    method: str
    disk_margin: np.ndarray | None = None
    actuator: dict = field(default_factory=dict)
    gain_scale: GainScale | None = None

    _UNITS = {"theta_deg": "deg", "k_i": "1/(rad s)", "inertia": "kg m^2", "payload_mass": "kg",
             "gain_margin": "-", "phase_margin_deg": "deg", "delay_margin_s": "s",
             "crossover_rad_s": "rad/s", "poles": "1/s, [re, im]", "damping_min": "-",
             "decay_rate": "1/s", "k_lim": "1/(rad s)", "disk_margin": "-"}

    @property
    def theta_deg(self):
        """Reference angle [deg]."""
        return np.rad2deg(self.theta)

    def rows(self):
        """One dict per operating point, in the units of ``units`` (numbers, not JSON-ready).

        Returns
        -------
        list of dict
        """
        out = []
        for j, deg in enumerate(np.round(self.theta_deg, 10)):  # the degrees typed
            row = {"theta_deg": float(deg), "k_i": float(self.k_i[j]),
                   "inertia": float(self.inertia[j]), "payload_mass": float(self.payload_mass[j]),
                   "gain_margin": float(self.gain_margin[j]),
                   "phase_margin_deg": float(self.phase_margin_deg[j]),
                   "delay_margin_s": float(self.delay_margin[j]),
                   "crossover_rad_s": float(self.crossover[j]),
                   "poles": self.poles[j], "damping_min": float(self.damping_min[j]),
                   "decay_rate": float(self.decay_rate[j]), "stable": bool(self.stable[j]),
                   "unstable_for_all": bool(self.unstable_for_all[j]),
                   "k_lim": float(self.k_lim[j])}
            if self.disk_margin is not None:
                row["disk_margin"] = float(self.disk_margin[j])
            out.append(row)
        return out

    def to_dict(self):
        """The actuator, gain and method, and one entry per operating point.

        Returns
        -------
        dict
        """
        k = np.unique(self.k_i)
        notes = []
        if np.isinf(self.gain_margin).any():
            notes.append("gain_margin is null where it is infinite: the loop's phase never "
                         "crosses -180 deg there (python-control's convention); no k_I > 0 is "
                         "stable at those angles")
        if (~self.stable & ~self.unstable_for_all).any():
            notes.append("the loop is unstable where stable is false: its gain margin is below "
                         "1 and its phase margin negative")
        scale = self.gain_scale or GainScale()
        gain = gain_dict(float(k[0]), scale) if k.size == 1 else {
            "k_i": k.tolist(), "k_i_unit": scale.unit}
        return {"actuator": self.actuator, **gain, "method": self.method,
                "points": jsonable(self.rows()), "units": self.units,
                "notes": notes}


def margin_sweep(model, params, theta, k_i, *, inertia=None, payload_mass=None,
                 method="closed-form", disk=False, omega=None):
    """Margins, poles, damping and decay of the integral loop at many operating points.

    Parameters
    ----------
    model : ActuatorModel
        The CasADi model.
    params : ActuatorParams
        The actuator (gravity, mount angle and payload distance as configured).
    theta : array_like, shape (n,)
        Reference angles, inside the reachable range [rad].
    k_i : float or array_like, shape (n,)
        Integral gain, > 0 [1/(rad s)].
    inertia : float or array_like, optional
        Link inertia instead of ``dynamics.inertia`` [kg m^2].
    payload_mass : float or array_like, optional
        Tip payload (adds inertia and gravity) [kg].
    method : {"closed-form", "python-control"}
        Closed-form CasADi expressions (vectorised, poles from the in-graph cubic solver), or
        python-control's ``stability_margins`` point by point with the poles as eigenvalues
        of the cubic's companion matrix (the reference).
    disk : bool
        Also compute python-control's disk margin (python-control method only; ~50 ms
        a point).
    omega : ndarray, optional
        Frequency grid for the disk margin [rad/s]; default 2000 points over 1e-3..1e4.

    Returns
    -------
    MarginSweep
    """
    theta = np.atleast_1d(np.asarray(theta, dtype=float))
    n = check_points(theta.size)
    k_i = np.broadcast_to(check_gain("k_i", k_i),
                          (n,)).astype(float)
    check_choice("method", method, METHODS)
    if disk and method == "closed-form":
        raise OptionError("python-control alone computes the disk-based margins: give "
                          "method python-control with disk", arguments=("method", "disk"))
    vary = point_columns(params, n, inertia=inertia, payload_mass=payload_mass)
    names = ("inertia_total", "k_lim_gravity", "unstable_for_all") + _MARGIN_FIELDS + (
        "poles_re", "poles_im", "stable")
    if method == "python-control":
        names = ("inertia_total", "k_lim_gravity", "unstable_for_all", "coeffs", "b0")
    v = model.evaluate(names, theta, params, k_i=k_i, vary=vary)
    payload = vary.get("payload_mass", np.zeros(n))
    common = dict(theta=theta, k_i=k_i, inertia=v["inertia_total"], payload_mass=payload,
                  unstable_for_all=v["unstable_for_all"], k_lim=v["k_lim_gravity"],
                  method=method, actuator=params.identity(),
                  gain_scale=params.pressure.gain_scale)
    if method == "closed-form":
        poles = v["poles_re"][:, :, 0] + 1j * v["poles_im"][:, :, 0]
        return MarginSweep(**common, **{k: v[k] for k in _MARGIN_FIELDS}, poles=poles,
                           stable=v["stable"])
    return _python_control_sweep(common, v, disk, omega)


def _companion_poles(coeffs, k_i, b0):
    """Roots of s³ + a2 s² + a1 s + k_i b0 at every point: eigenvalues of the companion
    matrices, vectorised, no transfer function built."""
    n = coeffs.shape[0]
    C = np.zeros((n, 3, 3))
    C[:, 0, :] = -np.column_stack([coeffs[:, 0], coeffs[:, 1], k_i * b0])
    C[:, 1, 0] = C[:, 2, 1] = 1.0
    return np.linalg.eigvals(C).astype(complex)


def _python_control_sweep(common, v, disk, omega):
    from . import lti as _lti
    n = common["theta"].size
    out = {k: np.empty(n) for k in _MARGIN_FIELDS}
    poles = _companion_poles(v["coeffs"][:, :, 0], common["k_i"], v["b0"])
    dm = np.empty(n) if disk else None
    omega = np.logspace(-3, 4, 2000) if omega is None else np.asarray(omega, dtype=float)
    for j in range(n):
        a2, a1, _ = v["coeffs"][j, :, 0]
        loop = _lti.loop_from_coefficients(a2, a1, v["b0"][j], common["k_i"][j])
        gm, pm, _wpc, wgc = _lti.loop_margins(loop)
        p = poles[j]
        out["gain_margin"][j] = gm
        out["phase_margin_deg"][j] = pm
        out["crossover"][j] = wgc
        out["damping_min"][j] = np.min(-p.real / np.maximum(np.abs(p), 1e-300))
        out["decay_rate"][j] = -p.real.max()
        out["delay_margin"][j] = delay_margin([pm], [wgc], out["decay_rate"][j] > 0)
        if disk:
            dm[j] = _lti.disk_margin(loop, omega)[0]
    stable = out["decay_rate"] > 0
    return MarginSweep(**common, **out, poles=poles, stable=stable, disk_margin=dm)
