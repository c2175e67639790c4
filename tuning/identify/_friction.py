"""Identification of a joint with dry friction: the fit on the stick-slip simulator.

The stick-slip loop is piecewise smooth: its response is continuous in the parameters, but it
has no single right-hand side whose derivatives multiple shooting could follow across a stick
or a break-away. So this fit is single shooting: every log is simulated from rest with
``integrate_stick_slip`` (the simulator's own events, sticks and slips), and a trust-region
Levenberg-Marquardt iteration (scipy's ``least_squares``, method ``trf``, within the valid
ranges) minimises the angles' residuals, its Jacobian by forward differences of whole
simulations. Unknowns: the scaled parameters and, per log, the angle it starts at rest at (and,
for a reference log, the integrator's control there: at rest it can be anywhere inside the
stiction band). The covariance is the Gauss-Newton one, s² (JᵀJ)⁻¹, from the difference
Jacobian at the estimate (docs/model.md, "Identification with dry friction").
"""

import math

import numpy as np

from ...symbolic import FitError, OptionError
from ...symbolic.errors import format_value
from ...symbolic.params import PARAM_NAMES, TOML_PARAMS
from ..simulate import STUCK, Constant, Reference, SimulationSettings, StickSlipTrajectory, \
    at_rest, integrate_stick_slip, simulation_flags, stick_slip_callables

__all__ = ["check_friction_logs", "fit_stick_slip"]
#: The simulations' tolerances: far below the forward differences' steps.
_RTOL, _ATOL = 1e-10, 1e-12
#: Forward-difference step, relative to each unknown (scaled to ~1) [-].
_DIFF_STEP = 1e-6
_COULOMB, _STICTION = PARAM_NAMES.index("coulomb"), PARAM_NAMES.index("stiction")
#: The fit's stages: the logs' first eighth, quarter, half, then all of them, each stage from
#: the last one's estimate. The residuals are rugged in the friction levels (the count of
#: sticks and slips changes along them) and smoother over a shorter horizon.
_HORIZONS = (0.125, 0.25, 0.5, 1.0)
#: (xtol, ftol, gtol) of the last stage, which gives the estimates, and of the shorter ones
#: before it, which only give the next stage its start: a start within 1e-8 of their optimum
#: lies in the same basin, and refining it to 1e-12 took most of a noisy fit's steps.
_TOLERANCES, _START_TOLERANCES = (1e-12, 1e-14, 1e-12), (1e-8, 1e-10, 1e-10)
#: The last stage's steps stop at this fraction of the smallest standard error of the unknowns
#: (the Gauss-Newton one of the stage before): on noisy logs the trust region otherwise shrinks
#: step after rejected step towards the relative 1e-12, against residuals rugged at rounding
#: (10 of a 19-simulation last stage, 0.02 deg of noise); noise-free, this fraction of the
#: standard errors is below 1e-12 and the stage runs to 1e-12.
_STEP_OF_SIGMA = 1e-4


class _Run:
    """One log simulated from rest on the stick-slip simulator: its inputs as held pieces
    (the commands through the controller's delay, or the reference held from each sample to
    the next), merged where they do not change."""

    def __init__(self, shots, model, k_i, controller):
        log = shots.log
        self.log, self.n, self.model, self.k_i = log, log.t.size, model, k_i
        t0, t1 = log.t[:-1], log.t[1:]
        if log.kind == "u":
            before, now = shots.drive[0], shots.drive[1]
            switch = t0 + shots.drive[2] * (t1 - t0)
            starts = np.ravel(np.column_stack([t0, switch]))
            ends = np.ravel(np.column_stack([switch, t1]))
            values = np.ravel(np.column_stack([before, now]))
            self.tau = float(controller.valve_tau or 0.0)
            self.first = float(before[0])   # the joint at rest under the first command
        else:
            starts, ends, values, self.tau = t0, t1, log.theta_ref[:-1], 0.0
            self.first = None
        keep = ends > starts
        starts, ends, values = starts[keep], ends[keep], values[keep]
        change = np.r_[True, values[1:] != values[:-1]]
        index = np.flatnonzero(change)
        self.pieces = list(zip(starts[index], np.r_[starts[index[1:]], ends[-1]],
                               values[index]))
        self.nx = 1 if log.kind == "u" else 2   # θ0 (and the integrator's z0)

    def initial(self, u_eq):
        """Starting unknowns: the first logged angle (and the control holding it)."""
        if self.log.kind == "u":
            return np.array([self.log.theta[0]])
        return np.array([self.log.theta[0], u_eq])

    def simulate(self, p, x0, n=None):
        """θ at the log's first n samples (all by default) for the parameter vector p and the
        starting unknowns."""
        n = self.n if n is None else n
        t_end = self.log.t[n - 1]
        y = np.array([x0[0], 0.0, self.first if self.log.kind == "u" else x0[1]])
        traj = StickSlipTrajectory()
        if self.log.kind == "u":
            rhs, torques, hold = stick_slip_callables(
                self.model, np.r_[p, [0.0] * len(_flags(0.0, 0.0)), 0.0], plant=True)
        for a, b, v in self.pieces:
            if a >= t_end:
                break
            b = min(b, t_end)
            if self.log.kind == "u":
                hold(v, self.tau)
                if self.tau == 0:
                    y[2] = v  # without a valve the muscles get the held command itself
                    if y[1] == 0.0 and at_rest(torques, a, y) == STUCK:
                        # stuck under a held command, nothing moves: the piece is exact
                        traj.pieces.append((a, b, STUCK, Constant(y)))
                        continue
                # the commands' pieces are a sample period long: DOP853 is faster there
                integrate_stick_slip(rhs, torques, y, [(a, b, False)], rtol=_RTOL, atol=_ATOL,
                                     trajectory=traj, method="DOP853")
            else:
                rhs, torques = stick_slip_callables(
                    self.model, np.r_[p, _flags(self.k_i, v), 0.0])
                integrate_stick_slip(rhs, torques, y, [(a, b, False)], rtol=_RTOL, atol=_ATOL,
                                     trajectory=traj)
            y = traj.state.copy()
        return traj.states(self.log.t[:n])[0]


def _samples(n, horizon):
    """A stage's samples of a log of n: the fraction ``horizon``, at least 10."""
    return min(n, max(10, math.ceil(horizon * n)))


def _flags(k_i, reference):
    """The loop's settings column under a constant reference [rad]: saturation and
    anti-windup on, as the smooth fit's controller."""
    return simulation_flags(k_i, Reference("step", float(reference)), SimulationSettings())


def _vector(base, params, keys, values):
    """The parameter vector with the free values [TOML units] in their slots; an unset
    stiction follows a free Coulomb level (no stiction peak), as the parameters define it."""
    p = base.copy()
    for key, value in zip(keys, values):
        entry, factor = TOML_PARAMS[key]
        p[PARAM_NAMES.index(entry)] = value * factor
    if params.dynamics.stiction is None and "dynamics.coulomb" in keys:
        p[_STICTION] = p[_COULOMB]
    return p


def _last_xtol(sol, floor):
    """The last stage's xtol: its steps stop at ``_STEP_OF_SIGMA`` of the smallest standard
    error the stage before found (scipy's test: step < xtol (xtol + |x|)), not below ``floor``
    nor above the shorter stages' own tolerance."""
    n, m = sol.jac.shape
    _, singular, vt = np.linalg.svd(sol.jac, full_matrices=False)
    if n <= m or singular[-1] <= singular[0] * 1e-12:
        return floor  # no residual left to estimate the noise, or an unknown undetermined
    # the Gauss-Newton standard errors, s² diag((JᵀJ)⁻¹) = s² Σ_j V_ij² / σ_j²
    sigma = np.sqrt(2 * sol.cost / (n - m) * ((vt.T / singular) ** 2).sum(axis=1))
    step = _STEP_OF_SIGMA * float(sigma.min()) / max(float(np.linalg.norm(sol.x)), 1.0)
    return min(max(step, floor), _START_TOLERANCES[0])


def _structure(m, sizes, rows):
    """Where the residuals' Jacobian can be non-zero: every log's rows in the m parameters'
    columns, and in its own starting unknowns' columns only."""
    structure = np.zeros((sum(rows), sizes[-1]), dtype=bool)
    structure[:, :m] = True
    for a, b, r0, r1 in zip(sizes[:-1], sizes[1:], np.cumsum([0, *rows[:-1]]), np.cumsum(rows)):
        structure[r0:r1, a:b] = True
    return structure


def _differenced(residuals, structure, bounds):
    """``residuals`` and their forward-difference Jacobian, scipy's own (``least_squares``'
    2-point one at ``_DIFF_STEP``, through the ``approx_derivative`` it calls: the same steps,
    the same bounds' adjustment, the same numbers), with the logs' starting unknowns perturbed
    together: a log's angles do not depend on another log's start, so one simulation of the
    logs gives every log's column for its k-th start (m + max(nx) simulations of the logs per
    Jacobian, not m + Σ nx). The Jacobian takes the residuals at its point from the last
    evaluation there, as ``least_squares`` does.

    Returns
    -------
    fun, jac : callable
        The residuals, and their Jacobian (dense, in the memory order of scipy's dense one).
    """
    from scipy.optimize._numdiff import approx_derivative, group_columns
    sparsity, last = (structure, group_columns(structure)), {}

    def fun(x):
        last["x"], last["r"] = x.copy(), residuals(x)
        return last["r"]

    def jac(x):
        f0 = last["r"] if "x" in last and np.array_equal(last["x"], x) else None
        sparse = approx_derivative(residuals, x, method="2-point", rel_step=_DIFF_STEP, f0=f0,
                                   bounds=bounds, sparsity=sparsity)
        # Fortran-ordered as the dense one: the trust region's and the covariance's products
        # sum in another order on a C-ordered copy
        return np.asfortranarray(sparse.toarray())
    return fun, jac


def check_friction_logs(logs, controller):
    """The logs this fit can simulate: a reference log only under the continuous controller
    (its reference held from each sample to the next).

    Parameters
    ----------
    logs : sequence of Log
        The logs.
    controller : Controller
        The controller they came from.

    Raises
    ------
    OptionError
        A reference log of a sampled controller.
    """
    for lg in logs:
        if lg.kind == "reference" and controller.sampled:
            raise OptionError(f"{lg.name} logs theta_ref_deg: with dry friction kitune fit "
                              f"simulates the continuous controller only; log the commands u "
                              f"the sampled controller sent instead", arguments=("sample_time",))


def fit_stick_slip(model, params, shots, keys, start, bounds, k_i, controller, max_iter):
    """Fit ``keys`` (scaled by ``start``, within ``bounds``) to the logs of ``shots`` on the
    stick-slip simulator.

    Parameters
    ----------
    model : ActuatorModel
        The CasADi model.
    params : ActuatorParams
        The actuator the fit starts from (every other parameter from it).
    shots : list of _Shots
        The logs, with their inputs as the smooth fit reads them.
    keys : list of str
        The free TOML keys.
    start : ndarray
        Their starting values [TOML units].
    bounds : ndarray, shape (m, 2)
        Their valid ranges, scaled by ``start``.
    k_i : float or None
        The continuous controller's gain, for reference logs [1/(rad s)].
    controller : Controller
        The controller the logs came from.
    max_iter : int
        Steps at most (each difference Jacobian simulates the logs once per parameter and once
        per starting unknown a log has at most).

    Returns
    -------
    q : ndarray
        The scaled estimates.
    J : ndarray
        The residuals' Jacobian in deg per unknown: the scaled parameters, then each log's
        starting unknowns.
    residuals : ndarray
        Measured minus fitted angles, all logs [deg].
    fitted : list of ndarray
        Per log, the fitted θ at its samples [rad].
    starts : list of ndarray
        Per log, the fitted starting unknowns: θ0 [rad] (and z0).
    message : str
        How the iteration ended.
    """
    from scipy.optimize import least_squares
    runs = [_Run(sh, model, k_i, controller) for sh in shots]
    m = len(keys)
    base = params.vector()
    x0 = [np.ones(m)]
    for run, sh in zip(runs, shots):
        x0.append(run.initial(float(sh.X[2, 0]) if sh.X.shape[0] > 2 else 0.0))
    sizes = np.cumsum([m] + [run.nx for run in runs])

    def simulate(x, horizon=1.0):
        p = _vector(base, params, keys, x[:m] * start)
        return [run.simulate(p, x[a:b], _samples(run.n, horizon))
                for run, a, b in zip(runs, sizes[:-1], sizes[1:])]

    lo = np.r_[bounds[:, 0], np.full(sizes[-1] - m, -np.inf)]
    hi = np.r_[bounds[:, 1], np.full(sizes[-1] - m, np.inf)]
    x, steps, jacobians, sol = np.concatenate(x0), 0, 0, None
    for horizon in _HORIZONS:  # the logs' first parts, then longer ones from there
        rows = [_samples(run.n, horizon) for run in runs]
        measured = np.concatenate([run.log.theta[:n] for run, n in zip(runs, rows)])

        def residuals(x, horizon=horizon, measured=measured):
            return np.rad2deg(np.concatenate(simulate(x, horizon)) - measured)
        fun, jac = _differenced(residuals, _structure(m, sizes, rows), (lo, hi))
        xtol, ftol, gtol = _TOLERANCES if horizon == _HORIZONS[-1] else _START_TOLERANCES
        if horizon == _HORIZONS[-1] and sol is not None:  # the stage before's errors
            xtol = _last_xtol(sol, xtol)
        try:
            sol = least_squares(fun, x, jac=jac, bounds=(lo, hi), method="trf",
                                x_scale="jac", xtol=xtol, ftol=ftol, gtol=gtol,
                                max_nfev=max_iter)
        except RuntimeError as err:  # the simulator failed at a trial point
            raise FitError(f"the stick-slip simulation failed during the fit ({err}); give "
                           f"other starts (init)", arguments=("init",)) from err
        if sol.status <= 0:
            raise FitError(f"the fit of {', '.join(keys)} on the stick-slip simulator did not "
                           f"converge in {sol.nfev} steps over the logs' first "
                           f"{100 * horizon:.3g} % ({sol.message}); try other init values, or "
                           f"fewer free parameters", arguments=("init", "free"))
        x, steps, jacobians = sol.x, steps + sol.nfev, jacobians + sol.njev
    q = sol.x[:m]
    values = q * start
    if "dynamics.stiction" in keys:
        coulomb = (values[keys.index("dynamics.coulomb")] if "dynamics.coulomb" in keys
                   else params.dynamics.coulomb or 0.0)
        stiction = values[keys.index("dynamics.stiction")]
        if stiction < coulomb:
            raise FitError(f"the fit ends with dynamics.stiction = {format_value(stiction)} N m "
                           f"below dynamics.coulomb = {format_value(coulomb)} N m: the logs "
                           f"show no stiction peak; leave dynamics.stiction out of free")
    fitted = simulate(sol.x)
    starts = [sol.x[a:b] for a, b in zip(sizes[:-1], sizes[1:])]
    message = (f"converged in {steps} Levenberg-Marquardt steps on the stick-slip simulator "
               f"(single shooting over {len(_HORIZONS)} growing horizons, {jacobians} "
               f"difference Jacobians)")
    return q, sol.jac, -sol.fun, fitted, starts, message

