"""Nonlinear closed-loop simulation of the joint under integral action (CasADi cvodes)."""

import dataclasses
import math
from dataclasses import dataclass

import casadi as ca
import numpy as np

from ...symbolic import PARAM_NAMES, Controller, OptionError, PhysicalRangeError
from ...symbolic.kernels import compiled, native
from ...symbolic.errors import check_choice, check_interval, check_range, format_value
from ...symbolic.params import INTEGRATORS, check_gain
from ...symbolic.results import GainScale, Result, gain_dict, jsonable, with_gain_unit
from ...symbolic.statics import check_theta, reachable_range, tunable_range

from ..sampled import SampledLoop, loop_settings, split_delay
from ._stickslip import StickSlipTrajectory, integrate_stick_slip

__all__ = ["closed_loop_dynamics", "simulation_flags", "plant_flow", "plant_ode", "loop_ode",
           "stick_slip_function",
           "stick_slip_callables",
           "FRICTION_METRICS", "friction_description", "SETTINGS_COLUMNS", "SimulationSettings",
           "Reference", "StepMetrics", "TrackingMetrics",
           "SimulationRun", "simulate_closed_loop", "simulate_from_state", "step_metrics",
           "tracking_metrics",
           "MAX_SAMPLES", "SCENARIOS", "ScenarioResult", "run_scenario", "default_duration",
           "linear_step_info",
           "default_start", "PAPER_TARGETS_DEG", "PAPER_PAYLOADS", "PAPER_PAYLOAD_TARGET_DEG",
           "PAPER_SINES_DEG"]

SCENARIOS = ("step", "steps", "payload", "sine", "hold")

MAX_SAMPLES = 10**7
_DENSE_POINTS = 4001    # the grid the step metrics are read off, whatever the output rate
_REFINE_POINTS = 201    # points between two of its points where a crossing is located
_ACC_CHUNK = 4096
_N_P = len(PARAM_NAMES)
# simulation parameter vector: p, then these
SETTINGS_COLUMNS = ("k_i", "ref_kind", "ref_a", "ref_b", "ref_period", "ref_c", "ref_d",
                    "saturation", "antiwindup", "hold")


@dataclass(frozen=True)
class SimulationSettings(Result):
    """What the simulated rig has, and the integrator tolerances.

    Attributes
    ----------
    saturation : bool
        Clamp the control to its range ([0, 1] for the activation u, ±min(P0, P_max - P0)
        in co-contraction): the pressure limits.
    antiwindup : bool
        Stop integrating while u is saturated and the error pushes further.
    sample_time : float
        Controller period with zero-order hold; 0 for a continuous controller [s].
    delay : float
        Transport delay of the sampled controller's output, any fraction of Ts [s].
    valve_tau : float
        Time constant of the valve's first-order lag between the held control and the
        muscles (sampled controller) [s].
    integrator : str
        The sampled controller's ``"euler"`` u[n+1] = u[n] + Ts k_I e[n] or ``"tustin"``
        u[n+1] = u[n] + Ts k_I (e[n] + e[n+1])/2, with e[n+1] from the angle at t_(n+1).
    rtol, atol : float
        cvodes relative and absolute tolerances [-].
    """

    saturation: bool = True
    antiwindup: bool = True
    sample_time: float = 0.0
    delay: float = 0.0
    valve_tau: float = 0.0
    integrator: str = "euler"
    rtol: float = 1e-9
    atol: float = 1e-11

    @classmethod
    def for_controller(cls, controller, **rig):
        """The simulated rig under a controller as configured.

        Parameters
        ----------
        controller : Controller
            The controller (continuous, or sampled with its delay, valve lag, integrator).
        **rig
            The other fields (saturation, antiwindup, tolerances).

        Returns
        -------
        SimulationSettings
        """
        return cls(**rig, **(loop_settings(controller) if controller.sampled else {}))

    @property
    def controller(self):
        """The controller these settings simulate, as ``[controller]`` describes it.

        Returns
        -------
        Controller
        """
        sampled = self.sample_time > 0
        return Controller(self.sample_time if sampled else None, self.delay or None,
                          self.valve_tau or None,
                          self.integrator if sampled or self.integrator != INTEGRATORS[0]
                          else None)

    def __post_init__(self):
        check_range("sample_time", self.sample_time, 0.0, None, "s")
        _ = self.controller  # the controller's own checks: one rule for every description
        check_range("rtol", self.rtol, 0.0, 1e-2, "", lo_open=True)
        check_range("atol", self.atol, 0.0, 1e-2, "", lo_open=True)


@dataclass(frozen=True)
class Reference(Result):
    """The reference angle θ_ref(t).

    Attributes
    ----------
    kind : str
        ``"step"`` (constant ``target`` from t = 0) or ``"sine"`` (from ``low`` at t = 0
        up to ``high`` and back, period ``period``).
    target : float
        Step target [rad].
    low, high : float
        Sine extremes [rad].
    period : float
        Sine period [s].
    """

    kind: str
    target: float = 0.0
    low: float = 0.0
    high: float = 0.0
    period: float = 1.0

    def values(self, t):
        """θ_ref at some times.

        Parameters
        ----------
        t : array_like
            Times [s].

        Returns
        -------
        ndarray
            θ_ref(t) [rad].
        """
        t = np.asarray(t, dtype=float)
        if self.kind == "step":
            return np.full(t.shape, self.target)
        mid, amp = (self.high + self.low) / 2, (self.high - self.low) / 2
        return mid - amp * np.cos(2 * np.pi * t / self.period)

    def to_dict(self):
        """Kind and angles in degrees.

        Returns
        -------
        dict
        """
        if self.kind == "step":
            return {"kind": "step", "target_deg": math.degrees(self.target)}
        return {"kind": "sine", "low_deg": math.degrees(self.low),
                "high_deg": math.degrees(self.high), "period_s": self.period}

    def vector(self):
        """(kind flag, a, b, period, 0, 0) for the simulation parameters."""
        if self.kind == "step":
            return [0.0, self.target, self.target, 1.0, 0.0, 0.0]
        return [1.0, self.low, self.high, self.period, 0.0, 0.0]


@dataclass(frozen=True)
class StepMetrics(Result):
    """How a step response went.

    Attributes
    ----------
    rise_time_s : float or None
        10-90 % rise time; None if 90 % is never reached [s].
    settling_time_s : float or None
        2 % settling time; None if not settled by the end [s].
    overshoot_pct : float
        Largest excursion beyond the target, in % of the step [%].
    steady_state_error_deg : float
        Mean error over the last 5 % of the run [deg].
    iae_deg_s : float
        Integral of the absolute error [deg s].
    left_range_at_s : float or None
        When the angle first left the reachable range; None if never [s].
    error_band_deg, stick_time_s, stick_slip_cycles : float, float, int or None
        With dry friction (``FRICTION_METRICS``); None without.
    """

    rise_time_s: float | None
    settling_time_s: float | None
    overshoot_pct: float
    steady_state_error_deg: float
    iae_deg_s: float
    left_range_at_s: float | None = None
    error_band_deg: float | None = None
    stick_time_s: float | None = None
    stick_slip_cycles: int | None = None


#: The metrics a run with dry friction adds: the largest error over the last tenth of the run
#: (the band the joint ends in: its stick positions, or its hunting) [deg], the time it spent
#: stuck [s] (held stretches left out), and how many times it broke away from a stick.
FRICTION_METRICS = ("error_band_deg", "stick_time_s", "stick_slip_cycles")


@dataclass(frozen=True)
class TrackingMetrics(Result):
    """How a tracking run went.

    Attributes
    ----------
    max_error_deg, rms_error_deg : float
        Largest and RMS error after the first period [deg].
    iae_deg_s : float
        Integral of the absolute error [deg s].
    return_time_s : float or None
        Hold runs: from the release until abs(error) < 2 deg again; None if never [s].
    max_error_after_release_deg : float or None
        Hold runs: the largest error after the release [deg].
    left_range_at_s : float or None
        When the angle first left the reachable range; None if never [s].
    error_band_deg, stick_time_s, stick_slip_cycles : float, float, int or None
        With dry friction (``FRICTION_METRICS``); None without.
    """

    max_error_deg: float
    rms_error_deg: float
    iae_deg_s: float
    return_time_s: float | None = None
    max_error_after_release_deg: float | None = None
    left_range_at_s: float | None = None
    error_band_deg: float | None = None
    stick_time_s: float | None = None
    stick_slip_cycles: int | None = None


@dataclass(frozen=True)
class SimulationRun(Result):
    """One simulated run.

    Attributes
    ----------
    label : str
        What distinguishes the run (target, payload, ...).
    t : ndarray, shape (n,)
        Output times [s].
    theta, theta_ref, omega, u : ndarray, shape (n,)
        Angle [rad], reference [rad], angular velocity [rad/s], applied activation [-].
    metrics : StepMetrics or TrackingMetrics or None
        How the run went (None only while it is being built).
    k_i : float
        Integral gain [1/(rad s)].
    theta0 : float
        Initial angle (at rest, u = u_eq) [rad].
    payload_mass : float
        Tip payload [kg].
    reference : Reference
        The reference.
    settings : SimulationSettings
        What the rig had.
    hold : tuple or None
        (start, duration) of the manual stop [s].
    actuator : dict
        ``ActuatorParams.identity()`` of the actuator simulated.
    warnings : tuple of str
        What makes the metrics untrustworthy (an unstable loop, a run that left the range).
    command : ndarray, shape (n,), or None
        With a sampled controller: the command it sent at the last sample (held until the
        next; the delay and the valve lag act after it), what a rig logs as ``u``; None for a
        continuous controller [-, or bar in co-contraction].
    stick_slip : StickSlipTrajectory or None
        With dry friction: the run's stick and slip phases, exact to the integrator's
        tolerances (its stuck intervals and break-aways); None without.
    """

    label: str
    t: np.ndarray
    theta: np.ndarray
    theta_ref: np.ndarray
    omega: np.ndarray
    u: np.ndarray
    metrics: StepMetrics | TrackingMetrics | None
    k_i: float
    theta0: float
    payload_mass: float
    reference: Reference
    settings: SimulationSettings
    hold: tuple | None = None
    actuator: dict = dataclasses.field(default_factory=dict)
    warnings: tuple = ()
    command: np.ndarray | None = None
    stick_slip: StickSlipTrajectory | None = None

    @property
    def theta_deg(self):
        """Angle [deg]."""
        return np.rad2deg(self.theta)

    @property
    def theta_ref_deg(self):
        """Reference [deg]."""
        return np.rad2deg(self.theta_ref)

    def to_dict(self, *, series=True):
        """The run's inputs, metrics and (with ``series``) time series, in degrees.

        Parameters
        ----------
        series : bool
            Include t, theta_deg, theta_ref_deg, u and (sampled) command.

        Returns
        -------
        dict
        """
        out = {"label": self.label, "k_i": self.k_i, "theta0_deg": math.degrees(self.theta0),
               "payload_mass": self.payload_mass, "reference": self.reference.to_dict(),
               "hold": self.hold, "metrics": self.metrics.to_dict(),
               "warnings": list(self.warnings)}
        if series:
            out.update(t=self.t, theta_deg=self.theta_deg, theta_ref_deg=self.theta_ref_deg,
                       u=self.u)
            if self.command is not None:
                out["command"] = self.command
        if self.stick_slip is not None:
            out.update(self.stick_slip.to_dict())
        return jsonable(out)


def simulation_flags(k_i, reference, settings):
    """The simulation parameters after the parameter vector, but the hold flag: the gain,
    the reference, saturation and anti-windup (``SETTINGS_COLUMNS``).

    Parameters
    ----------
    k_i : float
        Integral gain [1/(rad s), or bar/(rad s) in co-contraction].
    reference : Reference
        θ_ref(t).
    settings : SimulationSettings
        Saturation and anti-windup.

    Returns
    -------
    list of float
    """
    return [k_i, *reference.vector(), float(settings.saturation), float(settings.antiwindup)]


def closed_loop_dynamics(model):
    """(x, t, P) -> (xdot, u, windup flag, ...) from the model's own expressions: the
    plant's one right-hand side, for the simulator and the fits.

    Parameters
    ----------
    model : ActuatorModel
        The CasADi model (the result is built once per model).

    Returns
    -------
    tuple
        The symbols and expressions of the closed loop's dynamics.
    """
    return model.memo("sim_dynamics", lambda: _build_dynamics(model))


def _build_dynamics(model):
    s = model.symbols
    x = ca.SX.sym("x", 3)
    t = ca.SX.sym("t")
    P = ca.SX.sym("P", _N_P + len(SETTINGS_COLUMNS))
    q = dict(zip(SETTINGS_COLUMNS, ca.vertsplit(P[_N_P:])))
    theta, omega, z = ca.vertsplit(x)
    pieces = [model.expressions[n] for n in ("f", "g", "tau_gravity", "inertia_total",
                                             "viscous_total", "u_min", "u_max")]
    f, g, tau_g, inertia, viscous, u_lo, u_hi = ca.substitute(pieces, [s["theta"], s["p"]],
                                                              [theta, P[:_N_P]])
    mid, amp = (q["ref_a"] + q["ref_b"]) / 2, (q["ref_b"] - q["ref_a"]) / 2
    # kind 0: constant ref_a; 1: sine between ref_a and ref_b; 2: the cubic
    # ref_a + ref_b τ + ref_c τ² + ref_d τ³ in τ = t - ref_period (a logged reference between
    # two of its samples)
    tau = t - q["ref_period"]
    cubic = q["ref_a"] + tau * (q["ref_b"] + tau * (q["ref_c"] + tau * q["ref_d"]))
    ref = ca.if_else(q["ref_kind"] > 1.5, cubic, ca.if_else(
        q["ref_kind"] > 0.5, mid - amp * ca.cos(2 * math.pi * t / q["ref_period"]), q["ref_a"]))
    sat = q["saturation"] > 0.5
    u = ca.if_else(sat, ca.fmin(ca.fmax(z, u_lo), u_hi), z)
    err = ref - theta
    pushing = ca.logic_or(ca.logic_and(z >= u_hi, err > 0), ca.logic_and(z <= u_lo, err < 0))
    windup = ca.logic_and(ca.logic_and(sat, q["antiwindup"] > 0.5), pushing)
    tau_a = f * u + g - viscous * omega + tau_g  # the torque on the link but dry friction's
    held = q["hold"] > 0.5
    xdot = ca.vertcat(ca.if_else(held, 0, omega), ca.if_else(held, 0, tau_a / inertia),
                      ca.if_else(windup, 0, q["k_i"] * err))
    return x, t, P, xdot, u, ref, windup, err, tau_a


def stick_slip_function(model):
    """(x, t, P, mode) -> (ẋ, τ_a, τ_S): the loop of ``closed_loop_dynamics`` with the dry
    friction of docs/model.md in one mode (1, -1: slipping forward, backward, with
    I ω̇ = τ_a - mode [τ_C + (τ_S - τ_C) exp(-(ω/ω_s)²)]; 0, 2: stuck or held, θ̇ = ω̇ = 0),
    the applied torque without dry friction and the stiction level at the state's control.

    Parameters
    ----------
    model : ActuatorModel
        The CasADi model.

    Returns
    -------
    casadi.Function
    """
    return model.memo("sim_stick_slip", lambda: _stick_slip_build(model, plant=False))


def plant_stick_slip_function(model):
    """(y, t, P, mode, v, τ) -> (ẏ, τ_a, τ_S): the plant of ``stick_slip_function`` under a
    held input v, y = (θ, ω, w) with w the control acting on the muscles: ẇ = (v - w)/τ
    through the valve's lag (τ > 0), else w is v (ẇ = 0; w starts at v).

    Parameters
    ----------
    model : ActuatorModel
        The CasADi model.

    Returns
    -------
    casadi.Function
    """
    return model.memo("sim_plant_stick_slip", lambda: _stick_slip_build(model, plant=True))


def _stick_slip_build(model, plant):
    """The stick-slip Function: the loop's, or (``plant``) the plant's under a held input."""
    x, t, P, xdot, u, _, _, _, tau_a = closed_loop_dynamics(model)
    s = model.symbols
    mode = ca.SX.sym("mode")
    tau_c, tau_s = ca.substitute([model.expressions["coulomb_torque"],
                                  model.expressions["stiction_torque"]],
                                 [s["theta"], s["u"], s["p"]], [x[0], u, P[:_N_P]])
    inertia = ca.substitute(model.expressions["inertia_total"], s["p"], P[:_N_P])
    speed = P[PARAM_NAMES.index("stribeck_speed")]
    level = tau_c + (tau_s - tau_c) * ca.exp(-(x[1] / speed)**2)
    slipping = ca.fabs(ca.fabs(mode) - 1) < 0.5
    accel = ca.if_else(slipping, (tau_a - mode * level) / inertia, 0)
    if not plant:
        xdot = ca.vertcat(ca.if_else(slipping, x[1], 0), accel, xdot[2])
        return ca.Function("stick_slip", [x, t, P, mode], [xdot, tau_a, tau_s])
    v, tau = ca.SX.sym("v"), ca.SX.sym("tau")
    ydot = ca.vertcat(ca.if_else(slipping, x[1], 0), accel,
                      ca.if_else(tau > 0, (v - x[2]) / tau, 0))
    return ca.Function("plant_stick_slip", [x, t, P, mode, v, tau], [ydot, tau_a, tau_s])


def _outputs_fn(model):
    def build():
        x, t, P, _, u, ref, *_ = closed_loop_dynamics(model)
        return ca.Function("sim_out", [x, t, P], [u, ref])
    return model.memo("sim_outputs", build)


def _integrate(model, x0, grid, P, settings):
    x, t, Ps, xdot, *_ = closed_loop_dynamics(model)
    opts = {"abstol": settings.atol, "reltol": settings.rtol, "max_num_steps": 200000}
    F = ca.integrator("sim", "cvodes", {"x": x, "t": t, "p": Ps, "ode": xdot}, float(grid[0]),
                      [float(v) for v in grid[1:]], opts)
    X = F(x0=x0, p=P)["xf"].full()
    return np.column_stack([np.asarray(x0, dtype=float), X])


#: Most RK4 substeps per controller period (or per stretch between two outputs); beyond,
#: cvodes integrates it.
_MAX_RK_SUBSTEPS = 64


#: RK4 substeps of one sampled-loop function run interpreted, in one process, after which it is
#: compiled (about what gcc takes to compile it: some 0.7 s); one in the disk cache is used
#: from its first run.
_COMPILE_AFTER_SUBSTEPS = 100_000


def _kernel(model, key, function, substeps):
    """``function`` or its compiled kernel (the same numbers, bit for bit), and whether it is
    the kernel: from the disk cache when it is there, else compiled once this process has run
    ``_COMPILE_AFTER_SUBSTEPS`` substeps of it interpreted, counting the ``substeps`` about to
    run (0: the function holds CVODES, which has no C code of its own, and stays as it is)."""
    if substeps == 0:
        return function, False
    state = model.memo(("sim_kernel", *key), lambda: {"kernel": compiled(function, build=False),
                                                       "work": 0})
    if state["kernel"] is None:
        state["work"] += substeps
        if state["work"] >= _COMPILE_AFTER_SUBSTEPS:
            state["kernel"] = compiled(function) or False  # False: no compiler, interpreted
    return (state["kernel"], True) if state["kernel"] else (function, False)


def _substeps(length, rate):
    """RK4 substeps short against the plant's fastest rate (h·rate <= 0.2 keeps the error to
    ~1e-5 rad); 0: more than ``_MAX_RK_SUBSTEPS``, cvodes instead."""
    n = max(1, int(math.ceil(length * rate / 0.2)))
    return n if n <= _MAX_RK_SUBSTEPS else 0


def plant_flow(model, valve, n_sub, settings=None):
    """The plant, the one right-hand side (``closed_loop_dynamics``) under a held input v over
    a length h, in the time scaled to [0, 1]: (y, v, h, τ, P) -> y, y = (θ, ω, w) with w the
    control acting on the muscles (the valve's output; without a valve, v itself). RK4 in
    ``n_sub`` substeps as one loop (a mapaccum: compiled code that does not grow with them), or
    cvodes for 0. The simulator and the fits step the plant with it.

    Parameters
    ----------
    model : ActuatorModel
        The CasADi model.
    valve : bool
        Whether the valve's first-order lag τ is a state.
    n_sub : int
        RK4 substeps over h; 0: cvodes with the tolerances of ``settings``.
    settings : SimulationSettings, optional
        For cvodes (``n_sub == 0``): ``rtol`` and ``atol``.

    Returns
    -------
    casadi.Function
    """
    settings = settings or SimulationSettings()
    key = ("sim_flow", valve, n_sub, *((settings.rtol, settings.atol) if n_sub == 0 else ()))

    def build():
        plant = plant_ode(model, valve)
        y, v, h, tau, P = (ca.MX.sym(name, size) for name, size in (
            ("y", 3), ("v", 1), ("h", 1), ("tau", 1), ("P", plant.size1_in(1) - 3)))
        start = y if valve else ca.vertcat(y[0], y[1], v)
        q = ca.vertcat(v, h, tau, P)
        if n_sub:
            end = ca.simpleRK(plant, 1, 4).expand().mapaccum(n_sub)(start, q, 1.0 / n_sub)[:, -1]
        else:
            yy, qq = plant.sx_in()
            opts = {"abstol": settings.atol, "reltol": settings.rtol, "max_num_steps": 200000}
            F = ca.integrator("piece", "cvodes", {"x": yy, "p": qq, "ode": plant(yy, qq)}, 0.0,
                              1.0, opts)
            end = F(x0=start, p=q)["xf"]
        return ca.Function("flow", [y, v, h, tau, P], [end])
    return model.memo(key, build)


def plant_ode(model, valve):
    """The plant's right-hand side in the time scaled to [0, 1], as ``plant_flow`` integrates
    it: (y, (v, h, τ, P)) -> h·ẏ, y = (θ, ω, w), w the valve's output (rate (v - w)/τ) or,
    without a valve, a constant (rate 0) that ``plant_flow`` starts at v.

    Parameters
    ----------
    model : ActuatorModel
        The CasADi model.
    valve : bool
        Whether the valve's first-order lag τ is a state.

    Returns
    -------
    casadi.Function
        An SX Function of (y, q), q = (v [-], h [s], τ [s], P) with P the simulator's parameter
        vector (``closed_loop_dynamics``).
    """
    def build():
        x, t, P, xdot, *_ = closed_loop_dynamics(model)
        v, h, tau = ca.SX.sym("v"), ca.SX.sym("h"), ca.SX.sym("tau")
        yy = ca.SX.sym("yy", 3)
        ode = h * ca.vertcat(ca.substitute(xdot[:2], x, yy),
                             (v - yy[2]) / tau if valve else ca.SX(0))
        return ca.Function("plant", [yy, ca.vertcat(v, h, tau, P)], [ode])
    return model.memo(("plant_ode", valve), build)


def loop_flow(model, n_sub):
    """The loop with the continuous controller inside (the one right-hand side,
    ``closed_loop_dynamics``) over [t, t + h]: (x, t, h, P) -> x, by RK4 in ``n_sub`` substeps
    as one loop (a mapaccum), so compiled code does not grow with them.

    The fits integrate the continuous loop with it, as they need its derivatives in compiled
    code; the simulator's own runs of that loop use cvodes, at tolerances far below the RK4
    error of the fits' substep rule (a cvodes run is fitted back to its truth to 1e-6).

    Parameters
    ----------
    model : ActuatorModel
        The CasADi model.
    n_sub : int
        RK4 substeps over h.

    Returns
    -------
    casadi.Function
    """
    def build():
        ode = loop_ode(model)
        step = ca.simpleRK(ode, 1, 4).expand()
        xm, tm, hm = ca.MX.sym("x", 3), ca.MX.sym("t"), ca.MX.sym("h")
        Pm = ca.MX.sym("P", ode.size1_in(1))
        end = step.mapaccum(n_sub)(ca.vertcat(xm, tm), Pm, hm / n_sub)[:, -1]
        return ca.Function("loop_flow", [xm, tm, hm, Pm], [end[:3]])
    return model.memo(("loop_flow", n_sub), build)


def loop_ode(model):
    """The loop with the continuous controller inside, as ``loop_flow`` integrates it:
    (y, P) -> ẏ, y = (θ, ω, z, t) with the time a state of rate 1 (the reference depends on it).

    Parameters
    ----------
    model : ActuatorModel
        The CasADi model.

    Returns
    -------
    casadi.Function
        An SX Function of (y, P), P the simulator's parameter vector (``closed_loop_dynamics``).
    """
    def build():
        x, t, P, xdot, *_ = closed_loop_dynamics(model)
        y = ca.SX.sym("y", 4)
        return ca.Function("loop", [y, P], [ca.vertcat(ca.substitute(xdot, ca.vertcat(x, t), y),
                                                       1)])
    return model.memo("loop_ode", build)


def _controller(model):
    """(x, t, P) -> (the saturated control, the windup flag, the error), as a Function."""
    def build():
        x, t, P, xdot, u, ref, windup, err, _ = closed_loop_dynamics(model)
        return ca.Function("ctrl", [x, t, P], [u, windup, err])
    return model.memo("sim_ctrl", build)


def _commands(model, S, tk, P, delay_steps, fractional):
    """From the sampled state S: the new command c[k] (the saturated integrator), the command
    acting after the switch at f Ts (c[k-d]) and before it (c[k-d-1]), the windup flag and the
    error at t_k."""
    ctrl = _controller(model)
    lags = delay_steps + int(fractional)
    buf = [S[4 + j] for j in range(lags)]                  # buf[j] = c[k-1-j]
    command, stop, e_k = ctrl(ca.vertcat(S[0], S[1], S[3]), tk, P)
    now = command if delay_steps == 0 else buf[delay_steps - 1]
    before = buf[delay_steps] if fractional else now
    return command, now, before, stop, e_k, buf


def _sampled_functions(model, settings, delay_steps, fractional, n_sub):
    """The sampled controller's period as a CasADi Function (S, t_k, Ts, f, τ, P) -> S.

    The state is S = (θ, ω, w, z, c[k-1], ..., c[k-L]): w the control acting on the muscles
    (the valve's output, or the held command), z the integrator, c the saturated commands
    sent in the last L = d (+ 1 with a fractional delay) periods. Over a period the muscles
    receive c[k-d-1] for f Ts, then c[k-d] (through the valve when it lags).
    """
    valve = settings.valve_tau > 0
    key = (delay_steps, fractional, valve, settings.integrator, n_sub,
           *((settings.rtol, settings.atol) if n_sub == 0 else ()))

    def build():
        flow = plant_flow(model, valve, n_sub, settings)
        lags = delay_steps + int(fractional)
        S, tk = ca.MX.sym("S", 4 + lags), ca.MX.sym("t")
        ts, frac, tau = ca.MX.sym("ts"), ca.MX.sym("frac"), ca.MX.sym("tau")
        P = ca.MX.sym("P", _N_P + len(SETTINGS_COLUMNS))
        command, now, before, stop, e_k, buf = _commands(model, S, tk, P, delay_steps,
                                                         fractional)
        y0 = S[:3]
        if fractional:
            y_end = flow(flow(y0, before, frac * ts, tau, P), now, (1 - frac) * ts, tau, P)
        else:
            y_end = flow(y0, now, ts, tau, P)
        if settings.integrator == "euler":
            increment = ts * e_k                           # the error sampled at t_k
        else:
            e_next = _controller(model)(ca.vertcat(y_end[0], y_end[1], S[3]), tk + ts, P)[2]
            increment = ts * (e_k + e_next) / 2
        k_i = P[_N_P + SETTINGS_COLUMNS.index("k_i")]
        z_next = S[3] + ca.if_else(stop, 0, k_i * increment)
        S_next = ca.vertcat(y_end, z_next, *([command] + buf[:lags - 1] if lags else []))
        return ca.Function("ctrl_step", [S, tk, ts, frac, tau, P], [S_next])
    return key, model.memo(("sim_sampled", *key), build)


def _dense_function(model, settings, delay_steps, fractional, n_sub):
    """The plant between samples, from one output time to the next, as a Function
    (y, S_k, t_k, h_prev, h, restart, Ts, f, τ, P) -> y at h: from the sample S_k when
    ``restart`` (a new period; h_prev = 0), else from y at h_prev, under the inputs of the
    period (the switch at f Ts included); with its key in the model's cache."""
    valve = settings.valve_tau > 0
    key = (delay_steps, fractional, valve, n_sub,
           *((settings.rtol, settings.atol) if n_sub == 0 else ()))

    def build():
        flow = plant_flow(model, valve, n_sub, settings)
        lags = delay_steps + int(fractional)
        y, S, tk = ca.MX.sym("y", 3), ca.MX.sym("S", 4 + lags), ca.MX.sym("t")
        h_prev, h, restart = ca.MX.sym("h_prev"), ca.MX.sym("h"), ca.MX.sym("restart")
        ts, frac, tau = ca.MX.sym("ts"), ca.MX.sym("frac"), ca.MX.sym("tau")
        P = ca.MX.sym("P", _N_P + len(SETTINGS_COLUMNS))
        _, now, before, *_ = _commands(model, S, tk, P, delay_steps, fractional)
        y0 = ca.if_else(restart > 0.5, S[:3], y)
        if fractional:
            switch = frac * ts
            first = ca.fmax(ca.fmin(h, switch) - h_prev, 0)
            y1 = flow(y0, before, first, tau, P)
            out = flow(y1, now, ca.fmax(h - ca.fmax(h_prev, switch), 0), tau, P)
        else:
            out = flow(y0, now, h - h_prev, tau, P)
        return ca.Function("dense_step", [y, S, tk, h_prev, h, restart, ts, frac, tau, P],
                           [out])
    return key, model.memo(("sim_dense", *key), build)


def simulate_closed_loop(model, params, k_i, reference, *, duration, output_rate=1000.0,
                         theta0, payload_mass=0.0, hold=None, settings=SimulationSettings(),
                         label=""):
    """Simulate I θ̈ = f u + g - f_v ω + τ_g + τ_friction, u̇ = k_i (θ_ref - θ), with the dry
    friction the parameters give (stick-slip, integrated with events) or without.

    Parameters
    ----------
    model : ActuatorModel
        The CasADi model (its f, g, τ_g and inertia expressions are reused).
    params : ActuatorParams
        The actuator.
    k_i : float
        Integral gain, > 0 [1/(rad s)].
    reference : Reference
        θ_ref(t), inside the reachable range.
    duration : float
        Run length [s].
    output_rate : float
        Output samples per second [Hz].
    theta0 : float
        Initial angle, at rest with u(0) = u_eq(θ0) [rad].
    payload_mass : float
        Tip payload [kg].
    hold : tuple of float, optional
        (start, duration): the link is held still in that window and then released [s].
    settings : SimulationSettings
        Saturation, anti-windup, sampling, tolerances.
    label : str
        Name of the run.

    Returns
    -------
    SimulationRun
    """
    k_i, duration, output_rate, payload_mass, u0 = _check_run(
        model, params, k_i, reference, duration, output_rate, theta0, payload_mass, settings)
    p = params.vector(payload_mass=payload_mass)
    flags = simulation_flags(k_i, reference, settings)
    # the last output at the run's end at most (n/rate can pass it by a rounding step)
    t_out = np.minimum(np.arange(int(math.floor(duration * output_rate + 1e-9)) + 1)
                       / output_rate, duration)
    # the metrics are read off a dense grid and refined between its points, whatever the
    # output rate; the output times are a subset of it
    t_all = np.union1d(t_out, np.linspace(0.0, duration, _DENSE_POINTS))
    x0 = np.array([theta0, 0.0, u0])
    segments = _segments(duration, hold)
    stick_slip = None
    if params.dry_friction and settings.sample_time > 0:
        plant = _SampledStickSlip(model, x0, p, flags, segments, settings, duration)
        stick_slip = plant.trajectory
        X_all = plant.states(t_all)
        refine = plant.refine
    elif params.dry_friction:
        stick_slip = _stick_slip(model, x0, np.r_[p, flags, 0.0], segments, settings)
        X_all = stick_slip.states(t_all)

        def refine(t_a, t_b, x_a):
            grid = np.linspace(t_a, t_b, _REFINE_POINTS)
            return grid, stick_slip.states(grid)[0]
    elif settings.sample_time > 0:
        plant = _SampledPlant(model, x0, p, flags, segments, settings, duration)
        X_all = plant.states(t_all)
        refine = plant.refine
    else:
        X_all = _continuous(model, x0, p, flags, segments, t_all, settings)

        def refine(t_a, t_b, x_a):
            grid = np.linspace(t_a, t_b, _REFINE_POINTS)
            return grid, _integrate(model, x_a, grid, np.r_[p, flags, 0.0], settings)[0]
    X = X_all[:, np.searchsorted(t_all, t_out)]
    out = _outputs_fn(model)
    P_all = np.r_[p, flags, 0.0]
    u, ref = (np.asarray(v).ravel() for v in out(X, t_out[None, :], P_all))  # column-wise
    command = None
    if settings.sample_time > 0:  # the command sent at each output's last sample
        k = plant.sample_index(t_out)
        S = plant.X[:, k]
        command = np.asarray(_controller(model)(S[[0, 1, 3]], k[None, :] * plant.ts,
                                                 P_all)[0]).ravel()
    run = SimulationRun(label, t_out, X[0], ref, X[1], u, None, k_i, theta0, payload_mass,
                        reference, settings, hold, params.identity(), command=command)
    theta_max = reachable_range(params).theta_max
    outside = np.flatnonzero((X_all[0] < 0) | (X_all[0] > theta_max + 1e-9))
    left = None if outside.size == 0 else float(t_all[outside[0]])
    if reference.kind == "step":
        metrics = step_metrics(run, dense=(t_all, X_all, refine))
    else:
        metrics = tracking_metrics(run)
    metrics = dataclasses.replace(metrics, left_range_at_s=left)
    if stick_slip is not None:
        last = t_all >= 0.9 * duration
        stuck = stick_slip.stuck_intervals()
        metrics = dataclasses.replace(
            metrics, error_band_deg=float(np.rad2deg(np.max(np.abs(
                X_all[0, last] - reference.values(t_all[last]))))),
            stick_time_s=float(np.sum(stuck[:, 1] - stuck[:, 0])),
            stick_slip_cycles=len(stick_slip.breakaways))
        run = dataclasses.replace(run, stick_slip=stick_slip)
    return dataclasses.replace(run, metrics=metrics, warnings=_warnings(
        model, params, run, metrics, payload_mass))


def _warnings(model, params, run, metrics, payload_mass):
    """What makes a run's metrics untrustworthy: a target the control cannot hold, a loop
    unstable at the target, a run that left the model's range, a run much longer than the
    loop's slowest time constant."""
    out = []
    target = run.reference.target if run.reference.kind == "step" else run.reference.high
    v = model.evaluate(["k_lim_gravity", "decay_rate", "held", "u_eq_gravity"], target, params,
                       k_i=run.k_i, vary={"payload_mass": payload_mass})
    k_lim, decay = float(v["k_lim_gravity"]), float(v["decay_rate"])
    pressure, unit = params.pressure, params.pressure.gain_scale.unit
    if run.settings.saturation and not v["held"]:
        lo, hi = pressure.control_range
        out.append(f"{math.degrees(target):g} deg cannot be held: it needs "
                   f"{pressure.control_name} = {float(v['u_eq_gravity']):.4g}, outside "
                   f"[{lo:g}, {hi:g}]; the control saturates and the joint stops short")
    if not run.k_i < k_lim:
        out.append(f"k_I = {run.k_i:.4g} {unit} is above the Routh bound k_lim = "
                   f"{k_lim:.4g} at {math.degrees(target):g} deg: the loop is unstable there, "
                   f"and the metrics describe a diverging run")
    elif run.settings.sample_time > 0:
        st = run.settings
        c = model.evaluate(["a2", "a1", "b0"], target, params, k_i=run.k_i,
                           vary={"payload_mass": payload_mass})
        rho = SampledLoop(float(c["a2"]), float(c["a1"]), float(c["b0"]), run.k_i,
                          st.sample_time, st.delay, st.valve_tau, st.integrator
                          ).spectral_radius()
        if not rho < 1:
            out.append(f"k_I = {run.k_i:.4g} {unit} is stable continuous but not sampled at "
                       f"Ts = {st.sample_time:g} s (delay {st.delay:g} s, valve lag "
                       f"{st.valve_tau:g} s) at {math.degrees(target):g} deg: the sampled loop's "
                       f"spectral radius is {rho:.4g} >= 1, and the metrics describe a "
                       f"diverging run")
    if metrics.left_range_at_s is not None:
        out.append(f"the angle left the reachable range at t = {metrics.left_range_at_s:.3g} s: "
                   f"the model is not valid beyond, nor the metrics after it")
    if decay > 0 and run.t[-1] > 100 / decay:
        out.append(f"the run ({run.t[-1]:.4g} s) is over 100 times the slowest linear time "
                   f"constant ({1 / decay:.3g} s) at the target")
    return tuple(out)


def _check_angles(params, reference, theta0):
    """The start and the reference's angles inside the reachable range, named in degrees."""
    ends = ((("target", reference.target),) if reference.kind == "step" else
            (("low", reference.low), ("high", reference.high)))
    for name, value in (("theta0", theta0),) + ends:
        check_theta(f"{name}_deg", math.degrees(value), params)


def simulate_from_state(model, params, k_i, theta_ref, x0, t, *, payload_mass=0.0,
                        settings=SimulationSettings()):
    """The continuous closed loop from any state, toward a constant reference.

    Parameters
    ----------
    model : ActuatorModel
        The CasADi model.
    params : ActuatorParams
        The actuator.
    k_i : float
        Integral gain, > 0 [1/(rad s), or bar/(rad s) in co-contraction].
    theta_ref : float
        Constant reference θ_d [rad].
    x0 : array_like, shape (3,)
        Initial (θ [rad], ω [rad/s], u [its unit]).
    t : array_like, shape (n,)
        Output times, increasing, from the start time [s].
    payload_mass : float
        Tip payload [kg].
    settings : SimulationSettings
        Saturation, anti-windup and tolerances (``sample_time`` must be 0).

    Returns
    -------
    ndarray, shape (3, n)
        The states at ``t``.
    """
    if settings.sample_time > 0:
        raise OptionError("simulate_from_state runs the continuous loop: sample_time must be 0")
    p = params.vector(payload_mass=payload_mass)
    flags = simulation_flags(k_i, Reference("step", target=theta_ref), settings)
    return _integrate(model, np.asarray(x0, dtype=float), np.asarray(t, dtype=float),
                      np.r_[p, flags, 0.0], settings)


def _check_run(model, params, k_i, reference, duration, output_rate, theta0, payload_mass,
               settings):
    """The run's inputs checked; returns k_i, duration, output_rate, payload_mass and u(0)."""
    k_i = check_gain("k_i", k_i)
    duration = check_range("duration", duration, 0.0, None, "s", lo_open=True)
    output_rate = check_range("output_rate", output_rate, 0.0, None, "Hz", lo_open=True)
    n_out = int(math.floor(duration * output_rate + 1e-9)) + 1
    if n_out > MAX_SAMPLES:
        raise PhysicalRangeError(f"duration {format_value(duration)} s at "
                                 f"{format_value(output_rate)} Hz gives {n_out:.3g} output "
                                 f"samples, more than the limit of {MAX_SAMPLES:.0e}; lower "
                                 f"output_rate", arguments=("output_rate",))
    if settings.sample_time > duration:
        raise PhysicalRangeError(f"controller.sample_time={format_value(settings.sample_time)} s "
                                 f"is longer than the run (duration={format_value(duration)} s)",
                                 arguments=("duration",))
    if settings.sample_time > 0 and duration / settings.sample_time > MAX_SAMPLES:
        n = duration / settings.sample_time
        rows = 8 + math.ceil((settings.delay or 0.0) / settings.sample_time)  # states, indices
        raise PhysicalRangeError(f"duration {format_value(duration)} s at "
                                 f"controller.sample_time={format_value(settings.sample_time)} s "
                                 f"is {n:.3g} controller samples (about "
                                 f"{n * rows * 8 / 2**30:.3g} GiB of states), more than the "
                                 f"limit of {MAX_SAMPLES:.0e}; shorten duration or lengthen "
                                 f"controller.sample_time", arguments=("duration",))
    _check_angles(params, reference, theta0)
    payload_mass = check_range("payload_mass", payload_mass, 0.0, None, "kg")
    u0 = float(model.evaluate("u_eq_gravity", theta0, params,
                              vary={"payload_mass": payload_mass}))
    lo, hi = params.pressure.control_range
    if settings.saturation and not lo <= u0 <= hi:
        raise PhysicalRangeError(f"theta0_deg={format_value(math.degrees(theta0))} deg cannot be "
                                 f"held at rest: it needs {params.pressure.control_name} = "
                                 f"{format_value(u0)}, outside [{format_value(lo)}, "
                                 f"{format_value(hi)}]")
    return k_i, duration, output_rate, payload_mass, u0


def _segments(duration, hold):
    """[(t0, t1, held)] covering [0, duration]."""
    if hold is None:
        return [(0.0, duration, False)]
    start, length = hold
    start = check_range("hold_start", start, 0.0, duration, "s", lo_open=True, hi_open=True)
    length = check_range("hold_duration", length, 0.0, None, "s", lo_open=True)
    end = min(start + length, duration)
    segs = [(0.0, start, False), (start, end, True)]
    if end < duration:
        segs.append((end, duration, False))
    return segs


def _stick_slip(model, x0, P, segments, settings):
    """The continuous loop with dry friction, through its stick and slip phases."""
    rhs, torques = stick_slip_callables(model, P)
    return integrate_stick_slip(rhs, torques, x0, segments, rtol=settings.rtol,
                                atol=settings.atol)


def stick_slip_callables(model, P, *, plant=False):
    """The stick-slip loop's right-hand side (t, y, mode) -> ẏ and torques (t, y) -> (τ_a,
    τ_S) at one simulation parameter vector, compiled and called through ctypes where gcc
    is there (1.7 µs a call against 60 µs for CasADi's call), else through CasADi.

    Parameters
    ----------
    model : ActuatorModel
        The CasADi model.
    P : array_like
        The simulation parameters: the parameter vector, then ``SETTINGS_COLUMNS`` [SI].
    plant : bool
        The plant under a held input (``plant_stick_slip_function``) instead of the loop;
        then a third callable ``hold(v, tau)`` sets the input and the valve's lag.

    Returns
    -------
    rhs, torques : callable
        (and ``hold`` with ``plant``)
    """
    F = (plant_stick_slip_function if plant else stick_slip_function)(model)
    fast = model.memo(("sim_stick_slip_native", plant), lambda: native(F) or False)
    P = np.asarray(P, dtype=float)
    if fast:
        fast = fast.copy()  # its own buffers, holding this run's parameters
        (y_in, t_in, P_in, mode_in, *held), (xdot, tau_a, tau_s) = fast.inputs, fast.outputs
        P_in[:] = P
        run = fast.run

        def rhs(t, y, mode):
            y_in[:] = y
            t_in[0], mode_in[0] = t, mode
            run()
            return xdot.copy()

        def torques(t, y):
            y_in[:] = y
            t_in[0], mode_in[0] = t, 0.0
            run()
            return float(tau_a[0]), float(tau_s[0])

        def hold(v, tau):
            held[0][0], held[1][0] = v, tau
    else:
        Pd, inputs = ca.DM(P), [0.0, 0.0] if plant else []

        def rhs(t, y, mode):
            return F(y, t, Pd, mode, *inputs)[0].full().ravel()

        def torques(t, y):
            _, tau_a, tau_s = F(y, t, Pd, 0, *inputs)
            return float(tau_a), float(tau_s)

        def hold(v, tau):
            inputs[:] = [v, tau]
    return (rhs, torques, hold) if plant else (rhs, torques)


def _continuous(model, x0, p, flags, segments, t_out, settings):
    X = np.full((3, t_out.size), np.nan)
    x = x0.copy()
    for t0, t1, held in segments:
        last = t1 >= segments[-1][1]
        inside = (t_out >= t0) & ((t_out <= t1) if last else (t_out < t1))
        grid = np.unique(np.r_[t0, t_out[inside], t1])
        if held:
            x[1] = 0.0  # the hand stops the link
        Xs = _integrate(model, x, grid, np.r_[p, flags, float(held)], settings)
        idx = np.searchsorted(grid, t_out[inside])
        X[:, inside] = Xs[:, idx]
        x = Xs[:, -1].copy()
    return X


class _SampledPlant:
    """The loop with the controller sampled every T_s (its output delayed and lagged by the
    valve as the settings say): the states at the sampling instants, and the plant's true
    motion under the held input at any time between them."""

    def __init__(self, model, x0, p, flags, segments, settings, duration):
        ts = settings.sample_time
        n = int(math.floor(duration / ts + 1e-9))
        self.ts, self.n = ts, n
        t_k = np.arange(n + 1) * ts
        self.held = np.zeros(n + 1)
        for t0, t1, h in segments:
            if h:
                self.held[(t_k >= t0 - 1e-12) & (t_k < t1 - 1e-12)] = 1.0
        d, self.frac = split_delay(settings.delay, ts)
        self.tau = settings.valve_tau
        # the plant's fastest rate: damping f_v/I plus the natural frequency sqrt(S_eff/I) at
        # the start, and the valve's 1/τ
        a2, a1 = (float(c) for c in model.evaluate("coeffs", x0[0], p, check=False)[:2, 0])
        self.rate = a2 + math.sqrt(max(a1, 0.0)) + (1.0 / self.tau if self.tau > 0 else 0.0)
        n_sub = _substeps(ts, self.rate)
        self.key, step = _sampled_functions(model, settings, d, self.frac > 0, n_sub)
        self.step, native_step = _kernel(model, ("sim_sampled", *self.key), step, n * n_sub)
        self.acc_key = ("sim_acc", *self.key, native_step)
        self.settings, self.structure = settings, (d, self.frac > 0)
        self.model, self.p, self.flags = model, p, flags
        # at rest: the valve, the integrator and the commands in flight all at u_eq
        self.X = self._samples(np.r_[x0[:2], np.full(2 + d + int(self.frac > 0), x0[2])])

    def _samples(self, s0):
        model, ts, n, held = self.model, self.ts, self.n, self.held
        # constant-flag pieces, so the parameters go in as one column (CasADi repeats it)
        bounds = np.r_[0, np.flatnonzero(np.diff(held[:n])) + 1, n]
        X = np.empty((s0.size, n + 1))
        X[:, 0] = s0
        x = s0.copy()
        for a, b in zip(bounds[:-1], bounds[1:]):
            if held[a]:
                x[1] = 0.0  # the hand stops the link
            P = np.r_[self.p, self.flags, held[a]]
            for c in range(a, b, _ACC_CHUNK):  # fixed-size chunks: a long mapaccum is slow
                m = int(min(_ACC_CHUNK, b - c))
                size = _ACC_CHUNK if m == _ACC_CHUNK else 1 << (m - 1).bit_length()
                acc = model.memo((*self.acc_key, size), lambda n=size: self.step.mapaccum(n))
                times = c * ts + np.arange(size)[None, :] * ts  # steps past b: unused
                Xs = acc(x, times, ts, self.frac, self.tau, P).full()
                X[:, c + 1:c + m + 1] = Xs[:, :m]
                x = Xs[:, m - 1].copy()
        return X

    def sample_index(self, t):
        """The controller sample held at each time: the last instant k T_s <= t."""
        return np.clip(np.floor(np.asarray(t) / self.ts * (1 + 1e-12) + 1e-9).astype(int), 0,
                       self.n)

    def states(self, t):
        """(θ, ω, u) at times t, u the control acting on the muscles: the plant integrated
        from the last sample, output time after output time, under the inputs of the period."""
        t = np.asarray(t, dtype=float)
        order = np.argsort(t, kind="stable")
        ts_sorted = t[order]
        k = self.sample_index(ts_sorted)
        h = np.maximum(ts_sorted - k * self.ts, 0.0)
        restart = np.r_[True, k[1:] != k[:-1]]
        h_prev = np.where(restart, 0.0, np.r_[0.0, h[:-1]])
        n_sub = _substeps(float(np.max(h - h_prev, initial=0.0)), self.rate)
        key, dense = _dense_function(self.model, self.settings, *self.structure, n_sub)
        dense, native_dense = _kernel(self.model, ("sim_dense", *key), dense, t.size * n_sub)
        flags = np.r_[self.p, self.flags]
        out = np.empty((3, t.size))
        y = self.X[:3, k[0]].copy() if t.size else np.zeros(3)
        for c in range(0, t.size, _ACC_CHUNK):
            m = int(min(_ACC_CHUNK, t.size - c))
            size = _ACC_CHUNK if m == _ACC_CHUNK else 1 << (m - 1).bit_length()
            acc = self.model.memo(("sim_dense_acc", *key, native_dense, size), lambda n=size:
                                  dense.mapaccum(n))
            idx = np.r_[np.arange(c, c + m), np.full(size - m, c + m - 1)]  # padded: unused
            P = np.vstack([np.tile(flags[:, None], (1, size)), self.held[k[idx]][None, :]])
            Y = acc(y, self.X[:, k[idx]], k[idx][None, :] * self.ts, h_prev[idx][None, :],
                    h[idx][None, :], restart[idx][None, :].astype(float), self.ts, self.frac,
                    self.tau, P).full()
            out[:, order[c:c + m]] = Y[:, :m]
            y = Y[:, m - 1].copy()
        return out

    def refine(self, t_a, t_b, x_a):
        """θ on a fine grid of [t_a, t_b] (``x_a`` is not needed: the samples are kept)."""
        grid = np.linspace(t_a, t_b, _REFINE_POINTS)
        return grid, self.states(grid)[0]


class _SampledStickSlip(_SampledPlant):
    """The sampled loop with dry friction: the controller's periods in Python (its command,
    delay in whole and fractional periods, Euler or Tustin integration, anti-windup, as
    ``_sampled_functions``), the plant through its stick and slip phases under each held
    input, through the valve's lag when it has one."""

    def __init__(self, model, x0, p, flags, segments, settings, duration):
        ts = settings.sample_time
        self.ts = ts
        self.n = n = int(math.floor(duration / ts + 1e-9))
        d, frac = split_delay(settings.delay, ts)
        tau, lags = settings.valve_tau, d + int(frac > 0)
        t_k = np.arange(n + 1) * ts
        held = np.zeros(n + 1)
        for t0, t1, h in segments:
            if h:
                held[(t_k >= t0 - 1e-12) & (t_k < t1 - 1e-12)] = 1.0
        ctrl = _controller(model)
        P = np.r_[p, flags, 0.0]
        rhs, torques, hold = stick_slip_callables(model, P, plant=True)
        k_i = flags[SETTINGS_COLUMNS.index("k_i")]
        y, z, buf = np.array(x0, dtype=float), float(x0[2]), [float(x0[2])] * lags
        self.X = np.empty((4 + lags, n + 1))
        self.trajectory = traj = StickSlipTrajectory()
        for k in range(n + 1):
            self.X[:, k] = np.r_[y, z, buf]
            end = min((k + 1) * ts, duration)
            if k == n and end <= t_k[k]:
                break
            Pk = np.r_[p, flags, held[k]]
            command, stop, e_k = (float(v) for v in ctrl(np.r_[y[:2], z], t_k[k], Pk))
            now = command if d == 0 else buf[d - 1]
            before = buf[d] if frac else now
            switch = min(t_k[k] + frac * ts, end)
            for a, b, v in ((t_k[k], switch, before), (switch, end, now)):
                if b <= a:
                    continue
                hold(v, tau)
                if tau == 0:
                    y[2] = v  # without a valve the muscles get the held command itself
                integrate_stick_slip(rhs, torques, y, [(a, b, bool(held[k]))],
                                     rtol=settings.rtol, atol=settings.atol, trajectory=traj)
                y = traj.state.copy()
            if settings.integrator == "euler":
                increment = ts * e_k
            else:
                e_next = float(ctrl(np.r_[y[:2], z], t_k[k] + ts, Pk)[2])
                increment = ts * (e_k + e_next) / 2
            z += 0.0 if stop else k_i * increment
            buf = ([command] + buf[:lags - 1]) if lags else []

    def states(self, t):
        """(θ, ω, u) at times t, u the control acting on the muscles."""
        return self.trajectory.states(t)


def step_metrics(run, *, dense=None):
    """Rise time (10-90 %), 2 % settling time, overshoot, steady-state error and IAE.

    Parameters
    ----------
    run : SimulationRun
        A step run.
    dense : tuple, optional
        ``(t, X, refine)``: a dense grid of times [s], the states there, and
        ``refine(t_a, t_b, x_a) -> (t, theta)``, the angle on a fine grid between two of its
        points. The crossings, the peak and the last exit from the 2 % band are located on
        it; without it they are read off the run's output grid.

    Returns
    -------
    StepMetrics
    """
    t, th = (run.t, run.theta) if dense is None else (dense[0], dense[1][0])
    target, start = run.theta_ref[-1], run.theta0
    span = target - start
    err_deg = np.rad2deg(target - th)
    iae = float(np.trapezoid(np.abs(err_deg), t))
    tail = t >= t[-1] * 0.95
    sse = float(np.mean(err_deg[tail]))
    if abs(span) < 1e-12:
        return StepMetrics(None, None, 0.0, sse, iae)
    frac = (th - start) / span

    def fine(j):  # the run between grid points j and j + 1, finer
        if dense is None:
            return t[j:j + 2], frac[j:j + 2]
        tt, theta = dense[2](t[j], t[j + 1], dense[1][:, j])
        return tt, (theta - start) / span
    t10, t90 = _first_crossing(t, frac, 0.1, fine), _first_crossing(t, frac, 0.9, fine)
    j = int(np.argmax(frac))
    peak = max(float(fine(i)[1].max()) for i in range(max(j - 1, 0), min(j + 1, t.size - 1)))
    outside = np.flatnonzero(np.abs(frac - 1.0) > 0.02)
    if outside.size == 0:
        settling = 0.0
    elif outside[-1] == t.size - 1:
        settling = None
    else:
        tt, ff = fine(int(outside[-1]))
        outs = np.flatnonzero(np.abs(ff - 1.0) > 0.02)
        if outs.size == 0:  # outside at the grid point only, and within rounding of the band
            settling = float(t[outside[-1]])
        else:
            last = outs[-1]
            settling = float(tt[last] + (tt[last + 1] - tt[last]) * _fraction(
                abs(ff[last] - 1.0) - 0.02, abs(ff[last + 1] - 1.0) - 0.02))
    return StepMetrics(None if t10 is None or t90 is None else float(t90 - t10), settling,
                       float(max(0.0, (peak - 1.0) * 100)), sse, iae)


def _fraction(a, b):
    """Where a linear function through a (at 0) and b (at 1) crosses zero."""
    return a / (a - b) if a != b else 0.0


def _first_crossing(t, y, level, fine):
    idx = np.flatnonzero(y >= level)
    if idx.size == 0:
        return None
    j = idx[0]
    if j == 0:
        return float(t[0])
    tt, yy = fine(j - 1)
    k = max(int(np.argmax(yy >= level)), 1)
    return float(tt[k - 1] + (tt[k] - tt[k - 1]) * _fraction(yy[k - 1] - level, yy[k] - level))


def tracking_metrics(run):
    """Max and RMS tracking error after the first period, IAE, and the return after a hold.

    Parameters
    ----------
    run : SimulationRun
        A sine run.

    Returns
    -------
    TrackingMetrics
        Errors after the first period; for a hold run, the return time from the release
        until abs(error) < 2 deg again after its largest excursion.
    """
    t = run.t
    err = np.rad2deg(run.theta_ref - run.theta)
    steady = t >= min(run.reference.period, t[-1] / 2)
    out = TrackingMetrics(float(np.max(np.abs(err[steady]))),
                          float(np.sqrt(np.mean(err[steady] ** 2))),
                          float(np.trapezoid(np.abs(err), t)))
    if run.hold is None:
        return out
    release = run.hold[0] + run.hold[1]
    post = np.flatnonzero(t >= release)
    back_time = None
    if post.size:
        peak = post[np.argmax(np.abs(err[post]))]
        back = np.flatnonzero((t > t[peak]) & (np.abs(err) < 2.0))
        back_time = None if back.size == 0 else float(t[back[0]] - release)
    after = float(np.max(np.abs(err[post]))) if post.size else 0.0
    return dataclasses.replace(out, return_time_s=back_time, max_error_after_release_deg=after)


@dataclass(frozen=True)
class ScenarioResult(Result):
    """The runs of one scenario.

    Attributes
    ----------
    scenario : str
        One of ``SCENARIOS``.
    k_i : float
        Integral gain [1/(rad s)].
    runs : list of SimulationRun
        One per target, payload or sine.
    notes : list of str
        What was assumed (initial state, duration chosen, runs that left the range).
    actuator : dict
        ``ActuatorParams.identity()`` of the actuator simulated.
    gain_scale : GainScale or None
        The gain's unit and pressure scale (``params.pressure.gain_scale``).
    """

    scenario: str
    k_i: float
    runs: list
    notes: list
    actuator: dict = dataclasses.field(default_factory=dict)
    gain_scale: GainScale | None = None

    @property
    def warnings(self):
        """Every run's warnings, each with the run's label."""
        return [f"{run.label}: {w}" for run in self.runs for w in run.warnings]

    def to_dict(self, *, series=True):
        """The scenario, gain, notes and every run (with or without its time series).

        Parameters
        ----------
        series : bool
            Include each run's time series.

        Returns
        -------
        dict
        """
        return {"actuator": self.actuator, "scenario": self.scenario,
                **gain_dict(self.k_i, self.gain_scale),
                "settings": self.runs[0].settings.to_dict() if self.runs else None,
                "notes": list(self.notes), "warnings": self.warnings,
                "runs": [r.to_dict(series=series) for r in self.runs],
                "units": with_gain_unit({"t": "s", "theta_deg": "deg", "theta_ref_deg": "deg",
                                         "u": "-", "k_i": "1/(rad s)", "payload_mass": "kg"},
                                        self.gain_scale)}


def default_duration(model, params, k_i, theta_ref, payload_mass=0.0):
    """Ten linear time constants at the reference, clipped to [5, 3600] s.

    Parameters
    ----------
    model : ActuatorModel
        The CasADi model.
    params : ActuatorParams
        The actuator.
    k_i : float
        Integral gain [1/(rad s)].
    theta_ref : float
        Reference angle [rad].
    payload_mass : float
        Tip payload [kg].

    Returns
    -------
    float
        Duration [s].
    """
    decay = model.evaluate("decay_rate", theta_ref, params, k_i=k_i,
                           vary={"payload_mass": payload_mass})
    if not decay > 0:
        return 10.0
    return float(min(3600.0, max(5.0, 10.0 / decay)))


#: The paper's experiments: step targets, tip loads and their target, sine ranges [deg, kg].
PAPER_TARGETS_DEG = (20.0, 40.0, 60.0, 80.0, 100.0)
PAPER_PAYLOADS = (0.0, 0.2, 0.4, 0.6, 0.8)
PAPER_PAYLOAD_TARGET_DEG = 90.0
PAPER_SINES_DEG = ((40.0, 80.0), (20.0, 100.0))


def run_scenario(model, params, scenario, k_i, *, theta0_deg=None, target_deg=None,
                 targets_deg=None, payloads=PAPER_PAYLOADS, payload_target_deg=None,
                 sines_deg=None, period=5.0, hold_start=None, hold_duration=2.0, duration=None,
                 output_rate=None, output_points=20000, settings=None):
    """Replay one of the paper's experiments on the model, with the loop as configured.

    What is not given is the paper's, fitted to the actuator: step targets and sine ranges
    outside the angles where this actuator can be tuned are left out (or moved inside), and
    the runs start at rest where the joint can be held and the loop is stable at ``k_i``; the
    result's notes say what was changed.

    Parameters
    ----------
    model : ActuatorModel
        The CasADi model.
    params : ActuatorParams
        The actuator.
    scenario : str
        ``step``, ``steps``, ``payload``, ``sine`` or ``hold``.
    k_i : float
        Integral gain [1/(rad s)].
    theta0_deg : float, optional
        Initial angle, at rest [deg]; default: steps start at 5 deg or, where the joint
        cannot be held there or is unstable at ``k_i``, the lowest angle above where it can;
        tracking starts at the sine's low end.
    target_deg : float, optional
        ``step`` target; default 60 deg, or the middle of the tunable range [deg].
    targets_deg : sequence of float, optional
        ``steps`` targets; default the paper's 20 .. 100 deg inside the tunable range [deg].
    payloads : sequence of float
        ``payload`` tip loads [kg].
    payload_target_deg : float, optional
        ``payload`` step target; default 90 deg, or the tunable range's top [deg].
    sines_deg : sequence of (float, float), optional
        ``sine`` (low, high) pairs; ``hold`` uses the first; default the paper's 40-80 and
        20-100 deg inside the tunable range [deg].
    period : float
        Sine period [s].
    hold_start : float, optional
        Start of the manual stop; default one period, where the reference is at its lowest
        (the link is held wherever it is then) [s].
    hold_duration : float
        Length of the manual stop [s].
    duration : float, optional
        Run length; default ten linear time constants (steps) or three periods [s].
    output_rate : float, optional
        Output samples per second; default min(1000, output_points/duration) [Hz].
    output_points : int
        Output samples of each run when ``output_rate`` is not given (the metrics are read
        off their own dense grid, whatever the output).
    settings : SimulationSettings, optional
        Saturation, anti-windup, sampling; default the rig's defaults under the
        actuator's own ``[controller]`` (``SimulationSettings.for_controller``), so that a
        config with a sampled controller runs that loop. The result's notes say which.

    Returns
    -------
    ScenarioResult
    """
    check_choice("scenario", scenario, SCENARIOS)
    if settings is None:
        settings = SimulationSettings.for_controller(params.controller)
    check_range("period", period, 0.0, None, "s", lo_open=True)
    notes = []
    if scenario in ("step", "steps", "payload"):
        plans = _step_plans(model, params, scenario, k_i, theta0_deg, target_deg, targets_deg,
                            payloads, payload_target_deg, notes)
    else:
        plans = _sine_plans(params, scenario, theta0_deg, sines_deg, period, hold_start,
                            hold_duration, notes)
    for _, ref, th0, _, _ in plans:  # before anything is evaluated there
        _check_angles(params, ref, th0)
    if duration is None:  # one duration for all runs, the longest any of them needs
        dur = max(default_duration(model, params, k_i, ref.target, mass) if ref.kind == "step"
                  else 3 * period for _, ref, _, mass, _ in plans)
    else:
        dur = duration
    rate = min(1000.0, output_points / dur) if output_rate is None else output_rate
    runs = [simulate_closed_loop(model, params, k_i, ref, duration=dur, output_rate=rate,
                                 theta0=th0, payload_mass=mass, hold=hold, settings=settings,
                                 label=label)
            for label, ref, th0, mass, hold in plans]
    if duration is None and runs:
        notes.append(f"duration {runs[0].t[-1]:.4g} s"
                     + (" (ten linear time constants at the target, within 5..3600 s)"
                        if scenario in ("step", "steps", "payload") else " (three periods)"))
    controller = settings.controller
    notes.append("saturation " + ("on" if settings.saturation else "off") + ", anti-windup "
                 + ("on" if settings.antiwindup and settings.saturation else "off")
                 + f", {friction_description(params)}, controller "
                 + (f"sampled at {controller.describe()}" if controller.sampled
                    else "continuous"))
    return ScenarioResult(scenario, float(k_i), runs, notes, params.identity(),
                          params.pressure.gain_scale)


def friction_description(params):
    """The dry friction as the parameters give it, in a phrase ("no dry friction", or its
    levels).

    Parameters
    ----------
    params : ActuatorParams
        The actuator.

    Returns
    -------
    str
    """
    if not params.dry_friction:
        return "no dry friction"
    dy = params.dynamics
    parts = [f"joint Coulomb {dy.coulomb or 0:g} N m"]
    if dy.stiction_ratio > 1:
        parts.append(f"stiction {dy.stiction:g} N m (x{dy.stiction_ratio:.4g}), Stribeck speed "
                     f"{dy.stribeck_speed:g} rad/s")
    for side in ("biceps", "triceps"):
        if getattr(params, side).dry_friction:
            parts.append(f"{side} {getattr(params, side).dry_friction:g} N at P_max")
    return "dry friction: " + ", ".join(parts) + " (stick-slip)"


def _fitted_targets(params, targets, notes):
    """The paper's targets inside the tunable range; a note for those left out."""
    tr = tunable_range(params)
    kept = [v for v in targets if tr.theta_lo_deg <= v <= tr.theta_hi_deg]
    if len(kept) < len(targets):
        left = ", ".join(f"{v:g}" for v in targets if v not in kept)
        notes.append(f"the paper's targets {left} deg lie outside the angles where this "
                     f"actuator can be tuned ({tr.theta_lo_deg:.1f} to {tr.theta_hi_deg:.1f} "
                     f"deg) and are left out")
    if not kept:
        raise PhysicalRangeError(f"none of the paper's step targets lies where this actuator "
                                 f"can be tuned ({tr.theta_lo_deg:.1f} to "
                                 f"{tr.theta_hi_deg:.1f} deg); give target_deg",
                                 arguments=("target_deg",))
    return kept


def _fitted_target(params, notes):
    """60 deg, or the middle of the tunable range when 60 deg lies outside it."""
    tr = tunable_range(params)
    if tr.theta_lo_deg <= 60.0 <= tr.theta_hi_deg:
        return 60.0
    target = round((tr.theta_lo_deg + tr.theta_hi_deg) / 2, 1)
    notes.append(f"60 deg lies outside the angles where this actuator can be tuned "
                 f"({tr.theta_lo_deg:.1f} to {tr.theta_hi_deg:.1f} deg): stepping to "
                 f"{target:g} deg, the middle")
    return target


def default_start(model, params, k_i, *, payloads=(0.0,)):
    """The lowest angle from 5 deg up (in 0.5 deg steps) where the joint can be held at rest
    (u_eq in the control range) and the loop is stable at ``k_i`` (k_i < k_lim) for every
    payload [rad].

    Parameters
    ----------
    model : ActuatorModel
        The CasADi model.
    params : ActuatorParams
        The actuator.
    k_i : float
        Integral gain [1/(rad s)].
    payloads : sequence of float
        Tip payloads the start must suit [kg].

    Returns
    -------
    float
        The start angle [rad].
    """
    grid = np.deg2rad(np.arange(5.0, reachable_range(params).theta_max_deg, 0.5))
    ok = np.ones(grid.size, dtype=bool)
    for mass in payloads:
        v = model.evaluate(["held", "k_lim_gravity"], grid, params,
                           vary={"payload_mass": np.full(grid.size, float(mass))})
        ok &= v["held"] & (v["k_lim_gravity"] > k_i)
    if not ok.any():
        raise PhysicalRangeError(f"no angle from 5 deg up can be held at rest with the loop "
                                 f"stable at k_i={format_value(k_i)} "
                                 f"{params.pressure.gain_scale.unit}; give "
                                 f"theta0_deg", arguments=("theta0_deg",))
    return float(grid[np.argmax(ok)])


def _step_plans(model, params, scenario, k_i, theta0_deg, target_deg, targets_deg, payloads,
                payload_target_deg, notes):
    """[(label, reference, theta0, payload, hold)] of a step scenario."""
    rad = math.radians
    masses = [float(m) for m in payloads] if scenario == "payload" else [0.0]
    if theta0_deg is None:
        th0 = default_start(model, params, k_i, payloads=masses)
        why = "" if math.isclose(th0, rad(5.0)) else (
            " (the lowest angle from 5 deg where the joint can be held and the loop is stable "
            "at this k_I)")
    else:
        th0, why = rad(theta0_deg), ""
    if scenario == "step":
        if target_deg is None:
            target_deg = _fitted_target(params, notes)
        plans = [(f"step to {target_deg:g} deg", Reference("step", target=rad(target_deg)),
                  th0, 0.0, None)]
    elif scenario == "steps":
        if targets_deg is None:
            targets_deg = _fitted_targets(params, PAPER_TARGETS_DEG, notes)
        plans = [(f"step to {v:g} deg", Reference("step", target=rad(v)), th0, 0.0, None)
                 for v in targets_deg]
    else:
        if payload_target_deg is None:
            top = tunable_range(params, payload_mass=max(masses)).theta_hi_deg
            payload_target_deg = min(PAPER_PAYLOAD_TARGET_DEG, math.floor(0.9 * top))
            if payload_target_deg != PAPER_PAYLOAD_TARGET_DEG:
                notes.append(f"the paper's 90 deg target lies beyond where this actuator can "
                             f"be tuned with {max(masses):g} kg: stepping to "
                             f"{payload_target_deg:g} deg")
        plans = [(f"payload {m:g} kg", Reference("step", target=rad(payload_target_deg)),
                  th0, m, None) for m in masses]
    notes.insert(0, f"each run starts at rest at theta0 = {math.degrees(th0):g} deg{why} with "
                    f"u(0) = u_eq(theta0)")
    return plans


def _sine_plans(params, scenario, theta0_deg, sines_deg, period, hold_start, hold_duration,
                notes):
    """[(label, reference, theta0, payload, hold)] of a tracking scenario."""
    rad = math.radians
    if sines_deg is None:
        tr = tunable_range(params)
        sines_deg = [(lo, hi) for lo, hi in PAPER_SINES_DEG
                     if tr.theta_lo_deg <= lo and hi <= tr.theta_hi_deg]
        if not sines_deg:
            span = tr.theta_hi_deg - tr.theta_lo_deg
            sines_deg = [(round(tr.theta_lo_deg + 0.25 * span, 1),
                          round(tr.theta_lo_deg + 0.75 * span, 1))]
            notes.append(f"the paper's sines lie outside the angles where this actuator can be "
                         f"tuned: tracking {sines_deg[0][0]:g}-{sines_deg[0][1]:g} deg instead")
    for lo, hi in sines_deg:
        check_interval("sine (low, high)", lo, hi, "deg")
    plans = []
    for lo, hi in (sines_deg if scenario == "sine" else sines_deg[:1]):
        hold = None
        if scenario == "hold":
            hold = (period if hold_start is None else hold_start, hold_duration)
        label = f"sine {lo:g}-{hi:g} deg" + (" with hold" if hold else "")
        plans.append((label, Reference("sine", low=rad(lo), high=rad(hi), period=period),
                      rad(lo if theta0_deg is None else theta0_deg), 0.0, hold))
    notes.insert(0, "each run starts at rest on the reference's low end, u(0) = u_eq")
    if scenario == "hold":
        h = plans[0][4]
        notes.append(f"the link is held still from t = {h[0]:g} s for {h[1]:g} s, then released")
    return plans


def linear_step_info(model, params, run):
    """python-control's step information of the loop linearised at a step run's target (with
    its payload), continuous or sampled as the run was: 10-90 % rise, 2 % settling, overshoot,
    peak; over the run, or over ten of the linear loop's time constants if that is longer.

    Parameters
    ----------
    model : ActuatorModel
        The CasADi model.
    params : ActuatorParams
        The actuator simulated.
    run : SimulationRun
        A step run.

    Returns
    -------
    dict
        ``rise_time_s``, ``settling_time_s`` [s], ``overshoot_pct`` [%], ``peak`` [-]; all
        None when the linear loop does not decay.
    """
    from ..analysis import lti as _lti
    from ..analysis import operating_loop
    controller = run.settings.controller
    op = operating_loop(model, params, run.reference.target, run.k_i,
                        payload_mass=run.payload_mass or None)
    if controller.sampled:
        from ..sampled import SampledLoop
        loop = SampledLoop.at(op, controller)
        ts = controller.sample_time
        decay = -math.log(max(loop.spectral_radius(), 1e-300)) / ts
        system = loop.python_control()[1]
    else:
        decay = -max(p.real for p in _lti.closed_loop_poles(op.loop))
        system = op.closed_loop
    if not decay > 0:
        return dict.fromkeys(("rise_time_s", "settling_time_s", "overshoot_pct", "peak"))
    end = max(run.t[-1], 10.0 / decay)
    t = (np.arange(int(math.ceil(end / ts)) + 1) * ts if controller.sampled
         else np.linspace(0.0, end, 4001))
    _, info = _lti.step_with_info(system, t)
    out = {"rise_time_s": info["RiseTime"], "settling_time_s": info["SettlingTime"],
           "overshoot_pct": info["Overshoot"], "peak": info["Peak"]}
    return {k: float(v) if np.isfinite(v) else None for k, v in out.items()}
