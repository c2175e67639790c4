"""Identification: fit parameters of kitune's own CasADi model to logged responses.

A log is a CSV of the joint's angle over time with either the control (``u``: held from one
sample to the next; with a sampled controller, the command sent at each sample, applied through
the controller's delay and valve lag by the simulator's plant) or the reference the
integral controller followed (``theta_ref_deg``; the controller is then part of the fitted
model, continuous or sampled, as ``kitune simulate`` runs it). The free parameters are named by
their TOML keys and scaled by their starting values; the fit is a multiple-shooting least
squares over the samples (the states at every sample are decision variables, the gaps between
one RK4-integrated interval and the next state are equality constraints), solved by a
Gauss-Newton (Bock) iteration with the intervals' exact derivatives, integrated beside them.
The covariance is the Gauss-Newton one, s² (JᵀJ)⁻¹, with J the sensitivity of the simulated
angles to the parameters and each log's initial state, and s² the
residual variance (docs/model.md, "Identification").
"""

import csv
import functools
import math
from dataclasses import dataclass, field

import casadi as ca
import numpy as np
from scipy.stats import chi2
from scipy.stats import t as student_t

from ...symbolic import Controller, DataError, FitError, OptionError, apply_overrides
from ...symbolic.errors import check_range, did_you_mean, format_value
from ...symbolic.params import PARAM_NAMES, PARAMETERS, TOML_PARAMS, parameter
from ...symbolic.results import Result, jsonable
from ...symbolic.statics import reachable_range
from ...symbolic.kernels import compiled
from ..sampled import split_delay
from ._friction import check_friction_logs, fit_stick_slip
from ..simulate import SETTINGS_COLUMNS, closed_loop_dynamics, loop_ode, plant_ode

#: Entries of the model's parameter vector (the simulator's settings follow them).
_N_P = len(PARAM_NAMES)

__all__ = ["Log", "read_log", "read_logs", "parameter_bounds", "Estimate", "FitResult",
           "fit_parameters", "residual_check", "RESIDUAL_FLOOR_DEG", "WHITENESS_LEVEL",
           "NOISE_RATIO", "MIN_SAMPLES_PER_PARAMETER", "MAX_SUBSTEPS"]

#: A fit needs at least this many samples per free parameter.
MIN_SAMPLES_PER_PARAMETER = 10
#: Integration steps per log interval at most (each one is compiled into the fit's kernel).
MAX_SUBSTEPS = 64
_COLUMNS = ("t", "theta_deg", "u", "theta_ref_deg")
_STATE_HINT = 0.05   # RK4 steps with h·rate <= this: errors far below any logged noise
_COLLINEAR = 0.999   # |correlation| beyond which two estimates are not separately determined
_CONDITION = 1e10    # condition number of the scaled sensitivity beyond which a fit is refused


@dataclass(frozen=True)
class Log(Result):
    """A logged response of the joint.

    Attributes
    ----------
    name : str
        Where it came from (the file name).
    t : ndarray, shape (n,)
        Sample times, strictly increasing [s].
    theta : ndarray, shape (n,)
        Measured angle [rad].
    u : ndarray or None
        The control applied from each sample to the next [-, or bar in co-contraction].
    theta_ref : ndarray or None
        The reference the controller followed, when ``u`` was not logged [rad].
    notes : tuple of str
        What was read and ignored.
    """

    name: str
    t: np.ndarray
    theta: np.ndarray
    u: np.ndarray | None = None
    theta_ref: np.ndarray | None = None
    notes: tuple = ()

    _UNITS = {"t": "s", "theta": "rad", "u": "-", "theta_ref": "rad"}

    def __post_init__(self):
        t = np.asarray(self.t, dtype=float)
        if t.ndim != 1 or t.size < 2:
            raise DataError(f"{self.name}: a log needs at least 2 samples, got {t.size}")
        for label, values in (("theta_deg", self.theta), ("u", self.u),
                              ("theta_ref_deg", self.theta_ref)):
            if values is not None and np.shape(values) != t.shape:
                raise DataError(f"{self.name}: column {label} has {np.size(values)} values for "
                                f"{t.size} times")
        bad = np.flatnonzero(np.diff(t) <= 0)
        if bad.size:
            k = int(bad[0]) + 1
            raise DataError(f"{self.name}: t must increase strictly; sample {k + 1} (t = "
                            f"{format_value(t[k])} s) does not come after sample {k} "
                            f"(t = {format_value(t[k - 1])} s)")
        if (self.u is None) == (self.theta_ref is None):
            raise DataError(f"{self.name}: give either u or theta_ref, not "
                            f"{'both' if self.u is not None else 'neither'}")

    @property
    def kind(self):
        """``"u"`` (the control was logged) or ``"reference"``."""
        return "u" if self.u is not None else "reference"

    def summary(self):
        """Name, samples, duration and kind, for JSON."""
        return {"name": self.name, "n_samples": int(self.t.size),
                "duration_s": float(self.t[-1] - self.t[0]), "kind": self.kind,
                "notes": list(self.notes)}


def read_log(path):
    """Read a logged response from a CSV file with a header line.

    Columns: ``t`` [s], ``theta_deg`` [deg], and ``u`` [the control's unit] or
    ``theta_ref_deg`` [deg]; other columns are ignored with a note. Cells must be numbers;
    times strictly increasing. A CSV that ``kitune simulate --out`` wrote reads too
    (``read_logs``), when it holds one run.

    Parameters
    ----------
    path : str or os.PathLike
        The CSV file.

    Returns
    -------
    Log

    Raises
    ------
    DataError
        A missing column, an empty or non-numeric cell, NaN, times out of order; the message
        names the file, the line and the column. A kitune CSV of several runs.
    """
    logs = read_logs(path)
    if len(logs) > 1:
        raise DataError(f"{path}: {len(logs)} runs (the run column); read_logs gives one log "
                        f"per run")
    return logs[0]


#: ``kitune simulate --out``'s columns, as the fit reads them: the sample's run, and the
#: controller's command as the held control u with a sampled controller (the muscles' u lags
#: it through the delay and the valve); with a continuous one, the reference (its u is not
#: held between the samples).
_KITUNE_COLUMNS = {"run [index]": "run", "t [s]": "t", "theta [deg]": "theta_deg",
                   "theta_ref [deg]": "theta_ref_deg", "command [-]": "command",
                   "command [bar]": "command", "u [-]": "u", "u [bar]": "u"}


def read_logs(path):
    """The logged responses of a CSV file: one, or one per run of a CSV that ``kitune
    simulate --out`` wrote (its ``run`` column; ``theta [deg]`` and ``theta_ref [deg]`` read
    as ``theta_deg`` and ``theta_ref_deg``; a sampled controller's ``command`` as the logged
    control ``u``, and a continuous controller's ``u``, which is not held between the
    samples, ignored: the reference is fitted).

    Parameters
    ----------
    path : str or os.PathLike
        The CSV file.

    Returns
    -------
    list of Log
        Named by the file, and the run's index where there are several.

    Raises
    ------
    DataError
        As ``read_log``.
    """
    name = str(path)
    try:
        with open(path, newline="", encoding="utf-8") as fh:
            rows = list(csv.reader(line for line in fh if not line.lstrip().startswith("#")))
    except OSError as err:
        raise DataError(f"cannot read log {name}: {err.strerror or err}") from err
    except UnicodeDecodeError as err:
        raise DataError(f"{name}: not a text CSV file ({err.reason})") from err
    if not rows:
        raise DataError(f"{name}: the file is empty; expected a header line t,theta_deg,u or "
                        f"t,theta_deg,theta_ref_deg")
    written = [h.strip() for h in rows[0]]
    notes = []
    kitune = "t [s]" in written and "theta [deg]" in written    # kitune simulate --out
    if kitune:
        header = [_KITUNE_COLUMNS.get(h, h) for h in written]
        if "command" in header:
            header = ["u" if h == "command" else "u (muscles)" if h == "u" else h
                      for h in header]
            notes.append("the controller's command read as u (the muscles' u lags it)")
        else:   # a continuous controller's u moves between the samples: not a held control
            header = ["u (continuous)" if h == "u" else h for h in header]
            notes.append("u ignored: a continuous controller's control is not held between "
                         "the samples; the reference is fitted, with the controller")
    else:
        header = written
    for need in ("t", "theta_deg"):
        if need not in header:
            # (a close name in the header is the likely one; the header is not a list of
            # what the fit takes)
            raise DataError(f"{name}: column {need!r} is missing: kitune fit reads t [s], "
                            f"theta_deg [deg] and u or theta_ref_deg [deg], or a CSV of kitune "
                            f"simulate --out (header: {', '.join(written)})"
                            f"{did_you_mean(need, header, listed=False)}")
    if "u" not in header and "theta_ref_deg" not in header:
        raise DataError(f"{name}: give the applied control 'u' or the reference "
                        f"'theta_ref_deg' as a column (header: {', '.join(written)})")
    runs_in = kitune and "run" in header     # a run column is kitune's own only
    extra = [w for w, h in zip(written, header)
             if h not in _COLUMNS and not (runs_in and h == "run")]
    if extra:
        notes.append(f"columns ignored: {', '.join(extra)}")
    use = ["t", "theta_deg", "u" if "u" in header else "theta_ref_deg"]
    if "u" in header and "theta_ref_deg" in header:
        notes.append("theta_ref_deg ignored: the applied control u is fitted directly")
    cols = use + (["run"] if runs_in else [])
    index = [header.index(c) for c in cols]
    shown = [written[j] for j in index]
    data = np.empty((len(rows) - 1, len(cols)))
    for r, row in enumerate(rows[1:]):
        line = r + 2
        for c, (col, j) in enumerate(zip(shown, index)):
            cell = row[j].strip() if j < len(row) else ""
            if not cell:
                raise DataError(f"{name}: line {line}, column {col} is empty")
            try:
                value = float(cell)
            except ValueError:
                raise DataError(f"{name}: line {line}, column {col}: {cell!r} is not a "
                                f"number") from None
            if not math.isfinite(value):
                raise DataError(f"{name}: line {line}, column {col} is {cell} (not finite)")
            data[r, c] = value
    runs = ([(0, data)] if not (runs_in and len(data)) else
            [(int(k), data[data[:, 3] == k]) for k in np.unique(data[:, 3])])
    logs = []
    for k, part in runs:   # the file's notes on its first log
        label = name if len(runs) == 1 else f"{name} (run {k})"
        t, theta = part[:, 0], np.deg2rad(part[:, 1])
        said = () if logs else tuple(notes)
        if use[2] == "u":
            logs.append(Log(label, t, theta, u=part[:, 2], notes=said))
        else:
            logs.append(Log(label, t, theta, theta_ref=np.deg2rad(part[:, 2]), notes=said))
    return logs


@dataclass(frozen=True)
class Estimate(Result):
    """One fitted parameter.

    Attributes
    ----------
    key : str
        Its TOML name.
    value : float
        The estimate [unit].
    stderr : float
        Gauss-Newton standard error [unit].
    ci95 : tuple of float
        95 % confidence interval (Student's t) [unit].
    unit : str
        The TOML unit.
    initial : float
        Where the fit started [unit].
    """

    key: str
    value: float
    stderr: float
    ci95: tuple
    unit: str
    initial: float

    def to_dict(self):
        """``{"value", "stderr", "ci95", "unit", "initial"}``."""
        return jsonable({"value": self.value, "stderr": self.stderr, "ci95": list(self.ci95),
                         "unit": self.unit, "initial": self.initial})


@dataclass(frozen=True)
class FitResult(Result):
    """What a fit found and how sure it is.

    Attributes
    ----------
    estimates : dict of str to Estimate
        By TOML key, in the order given.
    correlation : ndarray, shape (m, m)
        Correlation matrix of the estimates [-].
    rms_deg : list of float
        Residual RMS per log [deg].
    n_samples : int
        Samples used, all logs together.
    converged : bool
        IPOPT's verdict.
    message : str
        What the solver said.
    logs : list of dict
        Per log: name, samples, duration, kind, notes, the fitted initial angle and speed,
        and ``residuals``: whether the model describes it (``residual_check``).
    params : ActuatorParams
        The actuator with the fitted values.
    fitted : list of tuple
        Per log (t, θ measured, θ fitted) [s, rad, rad].
    actuator : dict
        ``identity()`` of the actuator the fit started from.
    k_i : float or None
        The controller gain of reference logs [1/(rad s), or bar/(rad s)].
    controller : Controller
        The controller the logs came from (continuous, or sampled with its delay, valve lag
        and integrator).
    """

    estimates: dict
    correlation: np.ndarray
    rms_deg: list
    n_samples: int
    converged: bool
    message: str
    logs: list
    params: object = field(repr=False)
    fitted: list = field(repr=False)
    actuator: dict = field(default_factory=dict)
    k_i: float | None = None
    controller: Controller = field(default_factory=Controller)

    @property
    def adequate(self) -> bool:
        """Whether the model describes every log (``residual_check``): otherwise the
        intervals, which assume white residuals of the logs' noise, are too narrow."""
        return all(lg["residuals"]["adequate"] for lg in self.logs)

    def to_dict(self):
        """The estimates as ``kitune fit --json`` prints them.

        Returns
        -------
        dict
        """
        return jsonable({"actuator": self.actuator,
                         "estimates": {k: e.to_dict() for k, e in self.estimates.items()},
                         "keys": list(self.estimates), "correlation": self.correlation,
                         "rms_deg": self.rms_deg, "n_samples": self.n_samples,
                         "adequate": self.adequate,
                         "converged": self.converged, "message": self.message,
                         "logs": self.logs, "k_i": self.k_i,
                         "loop": self.controller.loop()})

    def intervals(self):
        """``{key: (lo, hi)}``: the 95 % intervals, each clipped to the parameter's valid
        range, for a robust tuning [TOML units]."""
        out = {}
        for key, e in self.estimates.items():
            lo, hi = parameter_bounds(self.params, key)
            out[key] = (max(e.ci95[0], lo), min(e.ci95[1], hi))
        return out


def parameter_bounds(params, key):
    """(low, high) of a free parameter in its TOML unit: the schema's range, inside its open
    ends; co-contraction's p0_bar below the actuator's p_max_bar.

    Parameters
    ----------
    params : ActuatorParams
        The actuator (for co-contraction's p0_bar, bounded by p_max_bar).
    key : str
        A fittable TOML key (``kitune.symbolic.params.fittable_keys()``).

    Returns
    -------
    tuple of float
    """
    lo, hi = PARAMETERS[key].bounds()
    if key == "pressure.p0_bar":
        hi = min(hi, params.pressure.p_max_bar * (1 - 1e-9))
    return lo, hi


def _check_free(params, free, init):
    """The free keys, checked, and their starting values [TOML units]."""
    if not free:
        raise OptionError("free: name at least one parameter to fit, e.g. free = "
                          "dynamics.viscous,dynamics.inertia", arguments=("free",))
    if len(set(free)) < len(free):
        raise OptionError(f"free lists a parameter twice: {', '.join(free)}",
                          arguments=("free",))
    for key in list(free) + list(init):
        parameter(key, use="fit", option="free/init")
    for key in init:
        if key not in free:
            raise OptionError(f"init {key}: not in free ({', '.join(free)})",
                              arguments=("init", "free"))
    start = {}
    for key in free:
        section, name = key.split(".")
        value = init.get(key, getattr(getattr(params, section), name))
        if value is None:
            raise OptionError(f"free {key}: this actuator does not use it (e.g. a derived "
                              f"value of the McKibben law, or co-contraction's p0_bar in the "
                              f"antagonistic drive)", arguments=("free",))
        lo, hi = parameter_bounds(params, key)
        unit = PARAMETERS[key].unit
        check_range(f"{key} (start)", value, lo if lo > 0 else 0.0, hi, unit)
        if value == 0 or value <= lo or value >= hi:
            raise OptionError(f"free {key}: its start {format_value(value)} {unit} is at a "
                              f"bound of [{format_value(lo)}, {format_value(hi)}] {unit}; give "
                              f"init {key}=VALUE inside it", arguments=("free", "init"))
        start[key] = float(value)
    apply_overrides(params, start)  # the start must be a valid actuator
    return start


def _params_with(params, values):
    return apply_overrides(params, {k: float(v) for k, v in values.items()})


def _sim_flags(k_i, kind):
    """The simulator's settings column: gain, reference (set per interval), no friction,
    saturation and anti-windup on for the controller, off (and the gain 0) for logged u."""
    q = dict.fromkeys(SETTINGS_COLUMNS, 0.0)
    q.update(ref_period=1.0)
    if kind == "reference":
        q.update(k_i=float(k_i), saturation=1.0, antiwindup=1.0)
    return q


#: How a log's intervals are integrated: a reference log with the continuous or the sampled
#: controller inside, or a log of the controller's commands (through a valve lag or not, the
#: delay's switch inside the period or not).
_MODES = ("reference", "reference-sampled", "command", "command-valve", "command-split",
          "command-valve-split")


#: RK4 as CasADi's ``simpleRK`` forms it: each stage at y + Σ k_j A_ij, then y + Σ b_j k_j in
#: this order, so the fits' states are the simulator's (``plant_flow``, ``loop_flow``) bit for
#: bit.
_RK4_A = ((), (0.5,), (0.0, 0.5), (0.0, 0.0, 1.0))
_RK4_B = (1 / 6, 1 / 3, 1 / 3, 1 / 6)


def _rk4_sensitivity(rhs, nz, m):
    """One RK4 substep of ẏ = rhs(y, a, q) and its forward sensitivities: (y, Y, a, q, dt) ->
    (y', Y'), Y = ∂y/∂z for ``nz`` directions z whose last ``m`` are q's (a is data).

    The variational equation is integrated by the same stages, each stage's derivative being
    J_y Y_j + [0 J_q] with the right-hand side's Jacobian at the stage (a reverse sweep per
    row, and one row, ω̇, is the model): half the work of forward AD through the step in nz
    directions, and the same derivatives to rounding."""
    y, a, q = rhs.sx_in()
    f = rhs(y, a, q)
    jac = ca.jacobian(f, ca.vertcat(y, q))
    ny = y.shape[0]
    # a call, not inlined: the C source of one stage, not four (compiles in half the time)
    stage = ca.Function("stage", [y, a, q], [f, jac[:, :ny], jac[:, ny:]],
                        {"never_inline": True})
    ys, Y, As, qs, dt = (ca.SX.sym("y", ny), ca.SX.sym("Y", ny, nz), ca.SX.sym("a", a.shape[0]),
                         ca.SX.sym("q", m), ca.SX.sym("dt"))
    ks, Ks = [], []
    for coeffs in _RK4_A:
        yl, Yl = 0, 0
        for c, k, K in zip(coeffs, ks, Ks):
            yl, Yl = yl + k * c, Yl + K * c
        fj, jy, jq = stage(ys + yl, As, qs)
        ks.append(dt * fj)
        Ks.append(dt * (ca.mtimes(jy, Y + Yl) + ca.horzcat(ca.SX(ny, nz - m), jq)))
    y_end, Y_end = ys, Y
    for b, k, K in zip(_RK4_B, ks, Ks):
        y_end, Y_end = y_end + b * k, Y_end + b * K
    return ca.Function("substep", [ys, Y, As, qs, dt], [y_end, Y_end])


def _p_of(m):
    """The parameter vector of ``_kernel`` as an SX Function: (q, p, start, sel, keep) ->
    p·keep + sel·(q·start)."""
    q, start = ca.SX.sym("q", m), ca.SX.sym("start", m)
    pfix, keep = ca.SX.sym("p", _N_P), ca.SX.sym("keep", _N_P)
    sel = ca.SX.sym("sel", _N_P, m)
    return ca.Function("p_of", [q, pfix, start, sel, keep],
                       [pfix * keep + ca.mtimes(sel, q * start)])


def _flows(model, n_sub, m, nz):
    """The RK4 flows with sensitivities over an interval (``n_sub`` substeps, as one loop):
    ``plant(valve)``: (y, Y, (v, h, τ, data), q) -> (y', Y') of ``plant_ode``; ``loop``: (y, Y,
    data, q, h) -> (y', Y') of ``loop_ode``; data = (p, keep, sel, start, cols), and the
    parameter vector p·keep + sel·(q·start) with the settings columns."""
    q, start = ca.SX.sym("q", m), ca.SX.sym("start", m)
    pfix, keep = ca.SX.sym("p", _N_P), ca.SX.sym("keep", _N_P)
    sel, cols = ca.SX.sym("sel", _N_P, m), ca.SX.sym("cols", len(SETTINGS_COLUMNS))
    data = ca.vertcat(pfix, keep, ca.vec(sel), start, cols)
    P = ca.vertcat(_p_of(m)(q, pfix, start, sel, keep), cols)

    def plant(valve):
        ode = plant_ode(model, valve)
        y, v, h, tau = ca.SX.sym("y", 3), ca.SX.sym("v"), ca.SX.sym("h"), ca.SX.sym("tau")
        a = ca.vertcat(v, h, tau, data)
        rhs = ca.Function("plant", [y, a, q], [ode(y, ca.vertcat(v, h, tau, P))])
        steps = _rk4_sensitivity(rhs, nz, m).mapaccum("plant", n_sub, 2, {})

        def flow(y0, Y0, v0, h0, tau0, data0, q0):
            ys, Ys = steps(y0, Y0, ca.vertcat(v0, h0, tau0, data0), q0, 1.0 / n_sub)
            return ys[:, -1], Ys[:, -nz:]
        return flow

    def loop(y0, Y0, data0, q0, h0):
        y = ca.SX.sym("y", 4)
        rhs = ca.Function("loop", [y, data, q], [loop_ode(model)(y, P)])
        steps = _rk4_sensitivity(rhs, nz, m).mapaccum("loop", n_sub, 2, {})
        ys, Ys = steps(y0, Y0, data0, q0, h0 / n_sub)
        return ys[:, -1], Ys[:, -nz:]
    return plant, loop


def _interval(model, n_sub, mode, m):
    """One interval [t_k, t_k + h] and its derivatives: (x, t_k, h, q, p, start, sel, keep,
    cols, drive) -> (x_next, ∂x_next/∂(x[:nx], q)), by RK4 in ``n_sub`` substeps.

    ``reference``: the loop with the continuous controller (the simulator's ``loop_flow``);
    ``reference-sampled``: the simulator's plant (``plant_flow``) under the held u, then the
    controller's update u += h k_I (θ_ref - θ) at t_k, as ``kitune simulate`` steps it;
    ``command`` and ``command-valve``: the simulator's plant (``plant_flow``) under the logged
    commands as the rig applies them, drive = (c[k-d-1], c[k-d], f, τ): the command before the
    delay's switch for f h (``-split`` modes: a delay of a fraction of Ts), then the one after
    it, through the valve's lag τ (``-valve``: x[2] its output) or not. nx is 2 for the
    command modes without a valve (the held command is data), 3 otherwise."""
    if mode not in _MODES:
        raise ValueError(f"unknown interval mode {mode!r}; one of {', '.join(_MODES)}")
    nx = _state_count(mode)
    nz = nx + m
    plant, loop = _flows(model, n_sub, m, nz)
    x, t0, h = ca.MX.sym("x", 3), ca.MX.sym("t0"), ca.MX.sym("h")
    q, start = ca.MX.sym("q", m), ca.MX.sym("start", m)
    pfix, keep, sel = ca.MX.sym("p", _N_P), ca.MX.sym("keep", _N_P), ca.MX.sym("sel", _N_P, m)
    cols, drive = ca.MX.sym("cols", len(SETTINGS_COLUMNS)), ca.MX.sym("drive", 4)
    data = ca.vertcat(pfix, keep, ca.vec(sel), start, cols)
    seed = ca.horzcat(ca.DM.eye(nx), ca.DM(nx, m))     # ∂(x[:nx], q)/∂z at t_k
    if mode.startswith("command"):
        valve = "-valve" in mode
        flow = plant(valve)
        before, now, frac, tau = ca.vertsplit(drive)

        def start_of(y, Y, command):  # without a valve, w is the command itself (data)
            if valve:
                return y, Y
            return ca.vertcat(y[0], y[1], command), ca.vertcat(Y[:2, :], ca.DM(1, nz))
        y, Y = start_of(x, seed, now)
        if mode.endswith("-split"):
            y, Y = start_of(*flow(*start_of(x, seed, before), before, frac * h, tau, data, q),
                            now)
            y, Y = flow(y, Y, now, (1 - frac) * h, tau, data, q)
        else:
            y, Y = flow(y, Y, now, h, tau, data, q)
    elif mode == "reference-sampled":  # the plant under the held u, then the controller's
        # update at t_k
        xs, ts, P, *_, windup, err, _ = closed_loop_dynamics(model)
        k_i = P[_N_P + SETTINGS_COLUMNS.index("k_i")]
        update = ca.Function("update", [xs, ts, P], [ca.if_else(windup, 0, k_i * err)])
        y, Y = plant(False)(x, seed, x[2], h, 0.0, data, q)
        du = h * update(x, t0, ca.vertcat(_p_of(m)(q, pfix, start, sel, keep), cols))
        y = ca.vertcat(y[:2], x[2] + du)
        Y = ca.vertcat(Y[:2, :], seed[2, :] + ca.horzcat(ca.jacobian(du, x), ca.jacobian(du, q)))
    else:
        y, Y = loop(ca.vertcat(x, t0), ca.vertcat(seed, ca.DM(1, nz)), data, q, h)
    return ca.Function("fit_interval", [x, t0, h, q, pfix, start, sel, keep, cols, drive],
                       [y[:3], Y[:3, :]])


def _state_count(mode):
    """The states of an interval mode: (θ, ω) for the command modes without a valve (its output
    is the command), (θ, ω, u or the valve's output) otherwise."""
    return 2 if mode.startswith("command") and "-valve" not in mode else 3


def _kernel(model, m, n_sub, mode):
    """``_interval`` compiled: (x, t_k, h, q, p, start, sel, keep, cols, drive) ->
    (x_next, ∂x_next/∂(x[:nx], q)), the parameter vector being p·keep + sel·(q·start): the
    ``m`` free entries replaced by q·start (q ~ 1, start in TOML units, sel's columns the
    one-hot slots times each TOML factor; see ``_selection``). Which parameters are free is
    data, like p's fixed entries, the starts and each interval's reference or control, so the
    C source depends only on how many are free: the disk cache serves every fit of as many."""
    def build():
        fn = _interval(model, n_sub, mode, m)
        return compiled(fn) or fn
    return model.memo(("fit_kernel", m, n_sub, mode), build)


def _selection(keys):
    """(sel, keep) of ``_kernel`` for the free TOML keys: sel[slot, j] = the factor of key j
    from its TOML unit to SI, keep = 0 at the free slots and 1 elsewhere."""
    sel = np.zeros((_N_P, len(keys)))
    for j, key in enumerate(keys):
        entry, factor = TOML_PARAMS[key]
        sel[PARAM_NAMES.index(entry), j] = factor
    return sel, (~sel.any(axis=1)).astype(float)


def _substeps(model, params, logs, valve_tau=0.0):
    """RK4 substeps per interval: h·f_v,tot/I <= 1 (RK4 stays stable and accurate on the
    damped mode), h·sqrt(S_eff/I) <= _STATE_HINT (the oscillatory mode to ~1e-6) and, with a
    valve lag, h/τ <= _STATE_HINT."""
    theta = np.concatenate([lg.theta for lg in logs])
    grid = np.linspace(max(theta.min(), 1e-3), max(theta.max(), 2e-3), 9)
    c = model.evaluate("coeffs", grid, params, check=False)[:, :2, 0]
    h = max(float(np.max(np.diff(lg.t))) for lg in logs)
    n = max(h * float(np.max(c[:, 0])), h * float(np.sqrt(np.max(np.maximum(c[:, 1], 0.0))))
            / _STATE_HINT, h / valve_tau / _STATE_HINT if valve_tau else 0.0)
    n_sub = max(1, int(math.ceil(n)))
    if n_sub > MAX_SUBSTEPS:
        raise DataError(f"the logs' longest interval, {format_value(h)} s, is too long for "
                        f"this actuator's fastest rate ({float(np.max(c[:, 0])):.3g} 1/s): it "
                        f"would need {n_sub} integration steps per interval (at most "
                        f"{MAX_SUBSTEPS}); log at least every "
                        f"{format_value(h * MAX_SUBSTEPS / n_sub)} s")
    return n_sub


def _check_units(lg, params):
    """Refuse a log in the wrong unit before any fitting: θ in radians, a control outside its
    range (a pressure in Pa), an angle the joint cannot reach."""
    theta_max = math.degrees(reachable_range(params).theta_max)
    for column, values in (("theta_deg", lg.theta), ("theta_ref_deg", lg.theta_ref)):
        if values is None:
            continue
        deg = np.rad2deg(values)
        if np.ptp(deg) > 0 and np.max(np.abs(deg)) <= math.pi and theta_max > 10.0:
            raise DataError(f"{lg.name}: {column} stays within +-pi ({format_value(deg.min())} "
                            f"to {format_value(deg.max())}): is it in radians? kitune reads "
                            f"degrees")
        if deg.min() < 0 or deg.max() > theta_max + 1e-6:
            raise DataError(f"{lg.name}: {column} runs from {format_value(deg.min())} to "
                            f"{format_value(deg.max())} deg, outside the reachable range "
                            f"(0, {format_value(theta_max)}] deg of this actuator")
    if lg.u is not None:
        lo, hi = params.pressure.control_range
        unit = params.pressure.control_unit
        if lg.u.min() < lo - 1e-9 or lg.u.max() > hi + 1e-9:
            hint = (" (a pressure in Pa? u is in bar)" if unit == "bar" and lg.u.max() > 1e3
                    else " (a pressure? u is the normalised control, 0 to 1)"
                    if unit == "-" and lg.u.max() > 1 else "")
            raise DataError(f"{lg.name}: u runs from {format_value(lg.u.min())} to "
                            f"{format_value(lg.u.max())}, outside the control's range "
                            f"[{format_value(lo)}, {format_value(hi)}] {unit}{hint}")


def _check_logs(logs, n_free, k_i, controller, params):
    if not logs:
        raise DataError("give at least one log (a CSV file)")
    if k_i is not None and all(lg.kind == "u" for lg in logs):
        raise OptionError("k_i is the gain of a simulated controller, for logs of "
                          "theta_ref_deg; these logs give u, the control applied: leave k_i "
                          "out", arguments=("k_i",))
    n = sum(lg.t.size for lg in logs)
    if n < MIN_SAMPLES_PER_PARAMETER * n_free:
        raise DataError(f"{n} samples for {n_free} free parameters: a fit needs at least "
                        f"{MIN_SAMPLES_PER_PARAMETER} samples per parameter "
                        f"({MIN_SAMPLES_PER_PARAMETER * n_free})")
    for lg in logs:
        _check_units(lg, params)
        drive = lg.u if lg.u is not None else lg.theta_ref
        if np.ptp(drive) == 0 and np.ptp(lg.theta) < 1e-9:
            column = "u" if lg.u is not None else "theta_ref_deg"
            raise DataError(f"{lg.name}: no excitation: {column} and theta_deg are constant, "
                            f"so the log says nothing about the dynamics")
        if lg.kind == "reference" and k_i is None:
            raise OptionError(f"{lg.name} logs theta_ref_deg: the controller is simulated, give "
                              f"its gain with k_i", arguments=("k_i",))
        if lg.kind == "reference" and controller.sampled and (
                controller.delay or controller.valve_tau or controller.integrator == "tustin"):
            raise OptionError(f"{lg.name} logs theta_ref_deg: kitune fit simulates a sampled "
                              f"controller with the Euler integrator and without delay or valve "
                              f"lag only; log the commands u instead (then the delay and valve "
                              f"lag are part of the fitted loop)")
        if controller.sampled:
            ts, dt = controller.sample_time, np.diff(lg.t)
            if np.max(np.abs(dt - ts)) > 1e-6 * ts:
                raise DataError(f"{lg.name}: with the sample time {format_value(ts)} s the "
                                f"samples must be the controller's, one every "
                                f"{format_value(ts)} s (found {format_value(dt.min())}"
                                f" to {format_value(dt.max())} s)")
    return n


def fit_parameters(model, params, logs, free, *, init=None, k_i=None, controller=None,
                   max_iter=100):
    """Fit parameters of the model to logged responses.

    Multiple shooting with a Gauss-Newton (Bock) iteration: the states at every sample are
    unknowns beside the parameters; each iteration linearises the intervals (one compiled
    call for all of them), condenses the linear system onto the parameters and each log's
    initial state by a forward recursion, solves that small least-squares problem and updates
    every state, so the gaps between intervals close as the fit converges.

    Parameters
    ----------
    model : ActuatorModel
        The CasADi model.
    params : ActuatorParams
        The actuator: every parameter not in ``free`` is taken from it, and the free ones
        start from it (or from ``init``).
    logs : sequence of Log
        The responses, fitted jointly.
    free : sequence of str
        TOML names of the parameters to estimate (``fittable_keys()``).
    init : dict of str to float, optional
        Starting values of some free parameters [TOML units].
    k_i : float, optional
        The controller's gain, for logs with a reference [1/(rad s), or bar/(rad s) in
        co-contraction].
    controller : Controller, optional
        The controller the logs come from; default continuous. Sampled: every log has one
        sample per period; a log of ``u`` holds the commands the controller sent, which the
        fitted loop applies through the controller's delay (any fraction of Ts) and valve lag,
        as ``kitune simulate`` runs it (the joint at rest under the first command before the
        log starts); a reference log is simulated with the Euler integrator, no delay or lag.
    max_iter : int
        Gauss-Newton iterations at most.

    Returns
    -------
    FitResult

    Raises
    ------
    DataError, OptionError
        Unusable logs or parameter names.
    FitError
        The iteration did not converge, an estimate ended at a bound of the valid set, or the
        data do not determine the free parameters (the message names the correlated ones).
    """
    free, init = list(free), dict(init or {})
    controller = controller or Controller()
    if k_i is not None:
        k_i = check_range("k_i", k_i, 0.0, None, "1/(rad s)", lo_open=True)
    start = _check_free(params, free, init)
    n_total = _check_logs(logs, len(free), k_i, controller, params)
    keys = list(start)
    s0 = np.array([start[k] for k in keys])
    m = len(keys)
    bounds = np.sort(np.array([parameter_bounds(params, k) for k in keys]) / s0[:, None],
                     axis=1)
    first = _params_with(params, start)
    if first.dry_friction:
        check_friction_logs(logs, controller)
        shots = [_Shots(lg, first, model, k_i, controller) for lg in logs]
        q, J, res, thetas, states, message = fit_stick_slip(
            model, params, shots, keys, s0, bounds, k_i, controller, max_iter)
        fits, failure = [(th, x[0], 0.0) for th, x in zip(thetas, states)], None
    else:
        q, J, r, shots, failure, message = _gauss_newton(model, params, logs, keys, s0, bounds,
                                                         first, k_i, controller, max_iter,
                                                         n_total)
        res = np.concatenate([np.rad2deg(sh.log.theta - sh.X[0]) for sh in shots])
        fits = [(sh.X[0].copy(), sh.X[0, 0], sh.X[1, 0]) for sh in shots]
    values = dict(zip(keys, q * s0))
    for j, key in enumerate(keys):  # at a bound: the data push it out (converged or not)
        span = bounds[j, 1] - bounds[j, 0]
        if q[j] <= bounds[j, 0] + 1e-9 * span or q[j] >= bounds[j, 1] - 1e-9 * span:
            lo, hi = sorted(bounds[j] * s0[j])
            raise FitError(f"{key} ended at a bound of its valid range [{format_value(lo)}, "
                           f"{format_value(hi)}] {PARAMETERS[key].unit} "
                           f"({format_value(values[key])}): the data push it out of the valid "
                           f"set; the model may not describe this joint")
    if failure is not None:
        _raise_if_vague(J, r, n_total, m, keys)
        raise FitError(failure, arguments=("init", "free"))
    fitted_params = _params_with(params, values)
    n_par = J.shape[1]
    dof = n_total - n_par
    if dof <= 0:
        raise DataError(f"{n_total} samples leave no degree of freedom for {n_par} unknowns "
                        f"({m} parameters and each log's initial state)")
    s2 = float(res @ res) / dof
    vague = _undetermined(J, s2, m, keys)
    if vague:
        raise FitError(f"the logs do not determine {vague}: fix it (leave it out of free), "
                       f"or log a response that excites it", arguments=("free",))
    cov_q = _covariance(J, s2, m, keys)
    se = np.sqrt(np.diag(cov_q)) * np.abs(s0)
    corr = cov_q / np.sqrt(np.outer(np.diag(cov_q), np.diag(cov_q)))
    tq = float(student_t.ppf(0.975, dof))
    estimates = {k: Estimate(k, values[k], float(se[j]),
                             (values[k] - tq * float(se[j]), values[k] + tq * float(se[j])),
                             PARAMETERS[k].unit, start[k]) for j, k in enumerate(keys)}
    rms, fitted, per_log, a = [], [], [], 0
    for sh, (theta, theta0, omega0) in zip(shots, fits):
        b = a + sh.n
        rms.append(float(np.sqrt(np.mean(res[a:b] ** 2))))
        fitted.append((sh.log.t, sh.log.theta, theta))
        per_log.append({**sh.log.summary(), "rms_deg": rms[-1],
                        "theta0_deg": math.degrees(theta0),
                        "omega0_deg_s": math.degrees(omega0),
                        "residuals": residual_check(res[a:b], np.rad2deg(sh.log.theta))})
        a = b
    return FitResult(estimates, corr, rms, n_total, True, message, per_log, fitted_params,
                     fitted, params.identity(), k_i, controller)


def _gauss_newton(model, params, logs, keys, s0, bounds, first, k_i, controller, max_iter,
                  n_total):
    """The multiple-shooting Gauss-Newton (Bock) iteration of ``fit_parameters``: (q, J, r,
    shots, failure, message), ``failure`` the error's text when it did not converge (None
    when it did), J and r the last condensed system [deg]."""
    m = len(keys)
    n_sub = _substeps(model, first, logs, controller.valve_tau or 0.0)
    pfix, (sel, keep) = params.vector(), _selection(keys)
    shots = [_Shots(lg, first, model, k_i, controller) for lg in logs]
    kernels = {mode: _kernel(model, m, n_sub, mode) for mode in {sh.mode for sh in shots}}
    q, last = np.ones(m), None
    # columns of the condensed system: q, then each log's initial state
    offsets = m + np.cumsum([0] + [sh.nx for sh in shots])
    for it in range(max_iter):
        rows, rhs = [], []
        for sh, off, (S, s) in zip(shots, offsets,
                                   _linearise(shots, kernels, q, pfix, s0, sel, keep)):
            block = np.zeros((sh.n, offsets[-1]))
            block[:, :m] = np.rad2deg(S[0][:, sh.nx:])
            block[:, off:off + sh.nx] = np.rad2deg(S[0][:, :sh.nx])
            rows.append(block)
            rhs.append(np.rad2deg(sh.log.theta - sh.X[0] - s[0]))
        J, r = np.vstack(rows), np.concatenate(rhs)
        if not (np.isfinite(J).all() and np.isfinite(r).all()):
            at = ", ".join(f"{k} = {format_value(v)}" for k, v in zip(keys, q * s0))
            raise FitError(f"the model's response is not finite at {at} (iteration {it + 1}): "
                           f"the logs cannot be integrated there; give other starts (init)",
                           arguments=("init",))
        if it == 10:  # slow: is a parameter the data hardly see drifting?
            _raise_if_vague(J, r, n_total, m, keys)
        z = np.linalg.lstsq(J, r, rcond=None)[0]
        step = min(1.0, 0.5 / max(float(np.max(np.abs(z[:m]))), 1e-300))  # q moves <= 0.5
        q_new = np.clip(q + step * z[:m], bounds[:, 0], bounds[:, 1])
        for sh, off in zip(shots, offsets):
            sh.update(step * z[off:off + sh.nx], q_new - q, step)
        step_q, q = q_new - q, q_new
        gap = max(sh.gap_max() for sh in shots)
        size = float(np.max(np.abs(step_q)))
        if step == 1.0 and _converged(size, gap, last):
            return q, J, r, shots, None, f"converged in {it + 1} Gauss-Newton iterations"
        last = (size, gap) if step == 1.0 else None
    return q, J, r, shots, (
        f"the fit of {', '.join(keys)} did not converge in {max_iter} Gauss-Newton iterations "
        f"(last step {float(np.max(np.abs(step_q))):.2g}, largest gap between intervals "
        f"{gap:.2g} rad); try other init values, or fewer free parameters"), ""


#: The iteration has converged when q is within this of its limit (relative to the start) and
#: the gaps between intervals are below this [rad].
_Q_TOL, _GAP_TOL = 1e-10, 1e-9
#: ... measured, or predicted from a contraction by at least this factor per full step [-].
_CONTRACTION = 0.1


def _converged(size, gap, last):
    """Whether a full Gauss-Newton step that moved q by ``size`` from a point with gaps of up
    to ``gap`` [rad] leaves q within ``_Q_TOL`` of its limit and the gaps below ``_GAP_TOL``.

    Either measured (the step and the gaps it closed below them), or predicted from the
    contraction since the last full step ``last`` = (size, gap), when both shrank by
    ``_CONTRACTION`` at least: q then moves by ρ/(1 - ρ)·size at most (ρ the step's ratio) and
    the gaps after the step are below ρ_gap·gap. Near the solution each step contracts by far
    more (1e-3 to 1e-4 on the benchmark's fit), so this saves the last iteration, whose only
    outcome was to confirm it."""
    if size < _Q_TOL and gap < _GAP_TOL:
        return True
    if last is None:
        return False
    rho, rho_gap = size / max(last[0], 1e-300), gap / max(last[1], 1e-300)
    return (rho < _CONTRACTION and rho_gap < _CONTRACTION and rho / (1 - rho) * size < _Q_TOL
            and rho_gap * gap < _GAP_TOL)


def _linearise(shots, kernels, q, pfix, s0, sel, keep):
    """Every log's condensed linearisation (``_Shots.condense``), in the order of ``shots``:
    the intervals of all logs of a mode in one compiled call, on two threads."""
    out = {}
    for mode in dict.fromkeys(sh.mode for sh in shots):
        group = [sh for sh in shots if sh.mode == mode]
        x, t0, h, cols, drive = (np.hstack(c) for c in zip(*(sh.intervals() for sh in group)))
        xn, J = (v.full() for v in _mapped(kernels[mode], x.shape[1])(
            x, t0, h, q, pfix, s0, sel, keep, cols, drive))
        w, a = J.shape[1] // x.shape[1], 0
        for sh in group:
            b = a + sh.n - 1
            out[id(sh)] = sh.condense(xn[:, a:b], J[:, a * w:b * w], q.size)
            a = b
    return [out[id(sh)] for sh in shots]


@functools.lru_cache(maxsize=16)
def _mapped(kernel, n):
    """``kernel`` mapped over n intervals on two threads (building the map takes 25 ms)."""
    return kernel.map(n, "thread", 2)


#: Residuals are judged only above this RMS [deg]: below it they are the integration's digits.
RESIDUAL_FLOOR_DEG = 1e-4
#: A log's residuals are white unless Ljung-Box rejects it at this level [-].
WHITENESS_LEVEL = 1e-3
#: ... and their RMS within this multiple of the noise the log shows [-].
NOISE_RATIO = 3.0


def residual_check(residuals_deg, theta_deg):
    """Whether a fitted model describes a log, as system identification tests it: residuals
    white (Ljung-Box over ``min(20, n/5)`` lags) and no larger than the log's own noise
    (``NOISE_RATIO`` times the noise of θ, estimated from its third differences, robustly).

    Parameters
    ----------
    residuals_deg : ndarray
        Measured minus fitted θ at each sample [deg].
    theta_deg : ndarray
        The measured θ [deg].

    Returns
    -------
    dict
        ``ljung_box_q`` [-], ``lags`` [count], ``p_value`` [-], ``noise_deg`` [deg],
        ``rms_over_noise`` [-] and ``adequate`` (always True below ``RESIDUAL_FLOOR_DEG``).
    """
    r = np.asarray(residuals_deg, dtype=float)
    n = r.size
    lags = int(min(20, max(1, n // 5)))
    c = r - r.mean()
    denom = float(c @ c)
    k = np.arange(1, lags + 1)
    rho = (np.array([c[:-j] @ c[j:] for j in k]) / denom if denom > 0 else np.zeros(lags))
    q = float(n * (n + 2) * np.sum(rho**2 / (n - k)))
    p = float(chi2.sf(q, lags))
    d3 = np.diff(np.asarray(theta_deg, dtype=float), 3)
    noise = float(1.4826 * np.median(np.abs(d3 - np.median(d3))) / math.sqrt(20.0))
    rms = float(np.sqrt(np.mean(r**2)))
    ratio = rms / noise if noise > 0 else math.inf
    judged = rms > RESIDUAL_FLOOR_DEG
    return {"ljung_box_q": q, "lags": lags, "p_value": p, "noise_deg": noise,
            "rms_over_noise": ratio,
            "adequate": bool(not judged or (p >= WHITENESS_LEVEL and ratio <= NOISE_RATIO))}


def _hermite(t, y):
    """Per interval: (t_k, a, b, c, d) of the cubic a + b τ + c τ² + d τ³ (τ = t - t_k) through
    the samples, with the slopes of the three-point (second-order) differences at them."""
    slope = np.gradient(y, t, edge_order=2)
    h = np.diff(t)
    dy = np.diff(y)
    m0, m1 = slope[:-1], slope[1:]
    c = (3 * dy / h - 2 * m0 - m1) / h
    d = (m0 + m1 - 2 * dy / h) / h**2
    return t[:-1], y[:-1], m0, c, d


class _Shots:
    """One log's shooting nodes: the states at every sample, initialised from the data."""

    def __init__(self, log, params, model, k_i, controller):
        self.log, self.n = log, log.t.size
        valve = bool(controller.sampled and controller.valve_tau)
        split = bool(controller.sampled and split_delay(controller.delay or 0.0,
                                                        controller.sample_time)[1] > 0)
        if log.kind == "u":
            self.mode = "command" + ("-valve" if valve else "") + ("-split" if split else "")
        else:
            self.mode = "reference-sampled" if controller.sampled else "reference"
        self.nx = _state_count(self.mode)
        omega = np.gradient(log.theta, log.t)
        self.drive = np.zeros((4, self.n - 1))
        if log.kind == "u":
            self.drive[:2], self.drive[2] = self._commands(controller), 0.0
            if controller.sampled:
                self.drive[2] = split_delay(controller.delay or 0.0, controller.sample_time)[1]
            self.drive[3] = controller.valve_tau or 0.0
            # the valve's output starts from the command acting at each sample
            self.X = np.vstack([log.theta, omega, np.r_[self.drive[1], self.drive[1, -1]]]
                               [:self.nx])
        else:
            lo, hi = params.pressure.control_range
            u = model.evaluate("u_eq_gravity", log.theta, params, check=False)
            self.X = np.vstack([log.theta, omega, np.clip(u, lo, hi)])
        flags = _sim_flags(k_i, log.kind)
        cols = np.tile(np.array([flags[k] for k in SETTINGS_COLUMNS]).reshape(-1, 1),
                       (1, self.n - 1))
        if log.kind == "reference":
            ref = log.theta_ref
            if controller.sampled:
                cols[SETTINGS_COLUMNS.index("ref_a")] = ref[:-1]
            else:  # the logged reference between its samples: a cubic Hermite curve
                cols[SETTINGS_COLUMNS.index("ref_kind")] = 2.0
                for name, coef in zip(("ref_period", "ref_a", "ref_b", "ref_c", "ref_d"),
                                      _hermite(log.t, ref)):
                    cols[SETTINGS_COLUMNS.index(name)] = coef
        self.cols = cols
        self.t0 = log.t[:-1]
        self.h = np.diff(log.t)

    def _commands(self, controller):
        """(before, after) the delay's switch in each interval: the commands c[k-d-1] and
        c[k-d] of a delay d Ts + f Ts, the first one repeated before the log's start (the
        joint at rest under it); without a sample time, u as held."""
        u = self.log.u[:-1]
        if not controller.sampled:
            return u, u
        d, _ = split_delay(controller.delay or 0.0, controller.sample_time)
        k = np.arange(u.size)
        return u[np.clip(k - d - 1, 0, None)], u[np.clip(k - d, 0, None)]

    def intervals(self):
        """The kernel's per-interval inputs: (x, t_k, h, cols, drive), one column each."""
        x = self.X[:, :-1] if self.nx == 3 else np.vstack([self.X[:, :-1], self.drive[1]])
        return x, self.t0[None, :], self.h[None, :], self.cols, self.drive

    def condense(self, xn, J, m):
        """The condensed linearisation from the kernel's outputs at this log's intervals (x_next
        and its Jacobian, call k's columns side by side): S_k = ∂ΔX_k/∂(ΔX_0, Δq) and the
        offsets s_k."""
        n, nx = self.n, self.nx
        J = J.reshape(3, n - 1, nx + m)[:nx]      # (row, k, col): call k's columns
        A, B = J[:, :, :nx], J[:, :, nx:]
        c = xn[:nx] - self.X[:, 1:]
        # [S_k | s_k] in one matrix: [S_k+1 | s_k+1] = A_k [S_k | s_k] + [0 B_k | c_k], the
        # recurrence run by CasADi over the whole log (a Python loop took 0.3 s a fit)
        w = nx + m + 1
        D = np.zeros((nx, n - 1, w))
        D[:, :, nx:nx + m] = B
        D[:, :, -1] = c
        M0 = np.zeros((nx, w))
        M0[:, :nx] = np.eye(nx)
        M = _condensation(nx, w, n - 1)(M0, A.reshape(nx, -1), D.reshape(nx, -1)).full()
        M = np.concatenate([M0[None], M.reshape(nx, n - 1, w).transpose(1, 0, 2)])
        S, s = M[:, :, :-1], M[:, :, -1]
        self._S, self._s, self._gap = S, s, c
        return np.moveaxis(S, 1, 0), s.T

    def update(self, dx0, dq, step):
        """The states after a step: ΔX_k = S_k (ΔX_0, Δq) + step·s_k."""
        self.X = self.X + (self._S @ np.r_[dx0, dq] + step * self._s).T

    def gap_max(self):
        return float(np.max(np.abs(self._gap)))


@functools.lru_cache(maxsize=64)
def _condensation(nx, w, steps):
    """The condensing recurrence over ``steps`` intervals, built once per shape (10 ms): one
    step (M, A, D) -> A M + D, M and D nx × w, accumulated."""
    M, A, D = ca.SX.sym("M", nx, w), ca.SX.sym("A", nx, nx), ca.SX.sym("D", nx, w)
    return ca.Function("condense", [M, A, D], [ca.mtimes(A, M) + D]).mapaccum(steps)


#: A relative standard error above this means the data do not determine a parameter.
_VAGUE = 0.5


def _undetermined(jac, s2, m, keys):
    """The parameters whose relative standard error exceeds ``_VAGUE``, in words ('' if none):
    q is scaled by the start, so its standard error is relative."""
    cov = np.linalg.pinv(jac.T @ jac) * s2
    rel = np.sqrt(np.abs(np.diag(cov)[:m]))
    return ", ".join(f"{keys[j]} (its standard error would be {100 * rel[j]:.3g} % of it)"
                     for j in range(m) if rel[j] > _VAGUE)


def _raise_if_vague(J, r, n_total, m, keys):
    vague = _undetermined(J, float(r @ r) / max(n_total - J.shape[1], 1), m, keys)
    if vague:
        raise FitError(f"the logs hardly depend on {vague}: the fit wanders instead of "
                       f"converging; fix it (leave it out of free), or log a response that "
                       f"excites it", arguments=("free",))


def _covariance(jac, s2, m, keys):
    """The parameters' block of s² (JᵀJ)⁻¹, refused when J is (nearly) rank deficient, with
    the parameters that cannot be told apart named."""
    norms = np.linalg.norm(jac, axis=0)
    if np.any(norms[:m] == 0):
        dead = [keys[j] for j in range(m) if norms[j] == 0]
        raise FitError(f"the logs do not depend on {', '.join(dead)} at all: it cannot be "
                       f"fitted from them")
    scaled = jac / np.where(norms > 0, norms, 1.0)
    sv = np.linalg.svd(scaled, compute_uv=False)
    cov = np.linalg.pinv(scaled.T @ scaled) / np.outer(norms, norms) * s2
    cov_q = cov[:m, :m]
    d = np.sqrt(np.abs(np.diag(cov_q)))
    corr = cov_q / np.outer(d, d)
    pairs = [(keys[i], keys[j], corr[i, j]) for i in range(m) for j in range(i + 1, m)
             if abs(corr[i, j]) > _COLLINEAR]
    cond = sv[0] / sv[-1] if sv[-1] > 0 else math.inf
    if pairs or cond > _CONDITION:
        named = "; ".join(f"{a} and {b} (correlation {c:+.4f})" for a, b, c in pairs)
        raise FitError("the logs do not determine the free parameters separately: "
                       + (named if named else f"the sensitivity matrix is nearly singular "
                          f"(condition number {cond:.3g})")
                       + "; fix one of them, or log a response that excites them differently")
    return cov_q
