"""Karnopp's stick-slip with a Stribeck curve, integrated exactly: events where ω reaches 0
and where the applied torque reaches the stiction level (docs/model.md, "Dry friction").

The numerics only: the loop's right-hand side in each mode and its torques come from the
simulator (``_simulate.stick_slip_function``), built from the model's own expressions.
"""

import warnings
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np

from ...symbolic.results import Result, jsonable

__all__ = ["StickSlipTrajectory", "integrate_stick_slip", "FORWARD", "BACKWARD", "STUCK", "HELD"]

#: The modes: slipping forward (ω > 0), backward (ω < 0), stuck (ω = 0 and |τ_a| <= τ_S),
#: held still by hand (ω = 0 whatever the torque).
FORWARD, BACKWARD, STUCK, HELD = 1, -1, 0, 2
#: The rounding band of the stick condition, relative to the stiction level: a joint at rest
#: with |τ_a| <= τ_S (1 + _BAND) is stuck, and breaks away at τ_S (1 + _BAND). Without it a
#: torque equal to τ_S but for rounding would slip for no time, stop, and slip again.
_BAND = 1e-10
#: The integrator of each phase (scipy's name): a stiff one, since a joint can creep at a
#: speed set by its damping (a slow drift against a fast relaxation of ω) for minutes.
_METHOD = "LSODA"
#: At most this many mode changes in a run: a friction model that chatters (slips of no
#: length) stops there with a clear message rather than looping.
_MAX_EVENTS = 200000
#: LSODA's evaluations of one phase at most, and the method that takes over when it needs more:
#: creeping onto its target for an hour (the heavily damped paper joint, its slow pole near
#: 0.002 1/s), LSODA can stay in its non-stiff mode at the fast mode's stability limit, 1.3
#: million evaluations in 30 s where BDF takes 1165 in 0.2 s; on lightly damped joints, where
#: a phase takes 2300 at most, BDF is 5 to 40 times slower. The rest of that run uses BDF too.
_LSODA_EVALS, _FALLBACK = 20000, "BDF"
#: ``solve_ivp`` locates an event by brentq to 4 of these (its xtol and rtol).
_EPS = np.finfo(float).eps


class _Overrun(Exception):
    """LSODA spent its evaluations on one phase (``_LSODA_EVALS``), or failed."""


def _budgeted(fun):
    """``fun`` raising ``_Overrun`` at its ``_LSODA_EVALS``-th call."""
    count = 0

    def wrapped(t, y):
        nonlocal count
        count += 1
        if count > _LSODA_EVALS:
            raise _Overrun
        return fun(t, y)
    return wrapped


@dataclass
class StickSlipTrajectory(Result):
    """One run of the stick-slip loop: its pieces between events, each with its dense output.

    Attributes
    ----------
    pieces : list of (t0, t1, mode, OdeSolution)
        The stretches between events, in order, with the integrator's interpolant.
    breakaways : list of (t, direction, tau_a, tau_s)
        Where a stuck joint started to slip: the time [s], the direction (±1), the applied
        torque and the stiction level there [N m].
    state : ndarray or None
        The state (θ, ω, z) where the integration stopped.
    method : str
        The ``solve_ivp`` method the run ended with: LSODA, or BDF where LSODA spent its
        budget on a phase (a run continued, or the next run of the same loop, can start
        with it).
    """

    pieces: list = field(default_factory=list)
    breakaways: list = field(default_factory=list)
    state: np.ndarray | None = None
    method: str = _METHOD

    def states(self, t):
        """The state (θ, ω, z) at some times inside the run.

        Parameters
        ----------
        t : array_like
            Sorted times [s].

        Returns
        -------
        ndarray, shape (3, n)
        """
        t = np.asarray(t, dtype=float)
        out = np.empty((3, t.size))
        ends = np.array([p[1] for p in self.pieces])
        # the piece that starts at or before t and ends after it: at a switch the one after
        # (a sampled controller's new input acts from its instant on)
        which = np.minimum(np.searchsorted(ends, t, side="right"), len(self.pieces) - 1)
        for i in np.unique(which):
            at = which == i
            _, _, mode, sol = self.pieces[i]
            x = sol(t[at])
            if mode in (STUCK, HELD):
                x[1] = 0.0  # exactly: the interpolant of a zero rate is zero to rounding
            out[:, at] = x
        return out

    def to_dict(self):
        """The stuck intervals [s] and the break-aways (time [s], direction, τ_a and τ_S
        [N m]), without the interpolants.

        Returns
        -------
        dict
        """
        return jsonable({"stuck_intervals_s": self.stuck_intervals(),
                         "breakaways": [{"t": t, "direction": d, "tau_a": a, "tau_s": b}
                                        for t, d, a, b in self.breakaways]})

    def stuck_intervals(self):
        """The intervals in which the joint was stuck (held stretches left out) [s].

        Returns
        -------
        ndarray, shape (n, 2)
        """
        spans = [(p[0], p[1]) for p in self.pieces if p[2] == STUCK and p[1] > p[0]]
        return np.array(spans, dtype=float).reshape(-1, 2)


def integrate_stick_slip(rhs, torques, y0, segments, *, rtol, atol, trajectory=None,
                         sticks=None, method=_METHOD):
    """Integrate the loop through its stick and slip phases.

    Parameters
    ----------
    rhs : callable
        (t, y, mode) -> ẏ: the loop in one mode (a stuck or held joint has θ̇ = ω̇ = 0).
    torques : callable
        (t, y) -> (τ_a, τ_S): the applied torque without dry friction at ω = 0 and the
        stiction level [N m].
    y0 : array_like
        The state (θ, ω, z) at the start [rad, rad/s, the control's unit].
    segments : list of (t0, t1, held)
        Consecutive stretches; ``held``: the link is held still in it.
    rtol, atol : float
        The integrator's tolerances (LSODA; the events are located on its dense output) [-].
    trajectory : StickSlipTrajectory, optional
        Append to this one (a run continued).
    sticks : int, optional
        Stop when a slip has ended stuck this many times (the stick-to-stick map); default
        at the last segment's end.
    method : str
        The ``solve_ivp`` method: LSODA by default (a joint creeping for minutes just past
        break-away is stiff), handing a phase to BDF when it spends 20 000 evaluations on it
        or fails (the rest of the run then uses BDF: ``StickSlipTrajectory.method``); DOP853
        is faster on segments as short as a sample period.

    Returns
    -------
    StickSlipTrajectory
    """
    traj = trajectory or StickSlipTrajectory()
    y = np.array(y0, dtype=float)
    mode = None if not traj.pieces else traj.pieces[-1][2]
    if mode is not None and y[1] != 0.0:  # a run continued while slipping
        mode = FORWARD if y[1] > 0 else BACKWARD
    count = 0
    for t0, t1, held in segments:
        t = t0
        before = traj.pieces[-1][2] if traj.pieces else None
        if held:
            y[1] = 0.0  # the hand stops the link
            mode = HELD
        elif mode in (None, HELD, STUCK) and y[1] == 0.0:
            mode = at_rest(torques, t, y)
            if before == STUCK and mode != STUCK:  # freed by a new input (a sample)
                traj.breakaways.append((t, mode, *torques(t, y)))
        elif mode is None:
            mode = FORWARD if y[1] > 0 else BACKWARD
        blocked = 0
        while t < t1:
            count += 1
            if count > _MAX_EVENTS:
                raise RuntimeError(f"more than {_MAX_EVENTS} stick-slip events by t = {t:.6g} s")
            events = _events(torques, mode, blocked)
            fun = lambda s, v, m=mode: rhs(s, v, m)  # noqa: E731
            options = {"rtol": rtol, "atol": atol}
            try:
                sol = _phase(fun, (t, t1), y, method, events, options)
            except _Overrun:  # LSODA spent its budget, or failed: BDF from here on
                method = _FALLBACK
                sol = _phase(fun, (t, t1), y, method, events, options)
            if sol.status < 0:
                raise RuntimeError(f"the stick-slip integration failed at t = {sol.t[-1]:.6g} s: "
                                   f"{sol.message}")
            t_end, y = float(sol.t[-1]), sol.y[:, -1].copy()
            if t_end == t and mode in (FORWARD, BACKWARD) and traj.pieces and \
                    traj.pieces[-1][2] == STUCK:
                # a break-away whose slip stopped in its first step: the acceleration is below
                # the integrator's resolution (a joint creeping onto its rest point). It stays
                # stuck, and only the torque's reaching the other stiction level frees it.
                traj.breakaways.pop()
                blocked, mode = mode, STUCK
                continue
            blocked = 0
            traj.pieces.append((t, t_end, mode, sol.sol))
            if sol.status == 0:  # the segment's end
                t = t1
                break
            t = t_end
            y[1] = 0.0
            if mode == STUCK:      # the torque reached the stiction level: it breaks away
                mode = events[0].direction if sol.t_events[0].size else events[-1].direction
                mode = FORWARD if mode > 0 else BACKWARD
                tau_a, tau_s = torques(t, y)
                traj.breakaways.append((t, mode, float(tau_a), float(tau_s)))
            else:                  # ω reached 0: it sticks, or slips back
                mode = at_rest(torques, t, y)
                # the stick-to-stick map: a slip whose speed never rose above the integrator's
                # resolution (atol) is no motion it can tell from rest (a joint creeping onto
                # its target at 1e-26 rad/s, the torque at the stiction level, slipping back
                # and forth for hours): a stick. (Not in a simulation, where a joint starting
                # from rest under a torque near zero slips that slowly at first.)
                unresolved = bool(np.max(np.abs(sol.y[1])) <= atol)
                if (mode == STUCK or unresolved) and sticks is not None:
                    sticks -= 1
                    if sticks == 0:
                        traj.pieces.append((t, t, STUCK, Constant(y)))
                        traj.state, traj.method = y, method
                        return traj
    traj.state, traj.method = y, method
    return traj


def _phase(fun, span, y, method, events, options):
    """One phase: LSODA within its budget of evaluations (``_Overrun`` beyond it, or when it
    fails); and, when an event's root is not found on one very long step's interpolant, again
    in shorter steps."""
    budgeted = method == "LSODA"
    if budgeted:
        fun = _budgeted(fun)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            sol = _solve(fun, span, y, method, events, options)
        except RuntimeError:
            sol = _solve(fun, span, y, method, events,
                         dict(options, max_step=(span[1] - span[0]) * 1e-4))
    if budgeted and sol.status < 0:
        raise _Overrun  # LSODA's warning says why it failed; BDF takes the phase over
    for w in caught:
        warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)
    return sol


class _Phase(NamedTuple):
    """What ``_solve`` returns: ``solve_ivp``'s fields that the phases read."""
    t: np.ndarray
    y: np.ndarray
    sol: object
    t_events: list
    status: int
    message: str | None


def _solve(fun, span, y0, method, events, options):
    """``solve_ivp(fun, span, y0, method=method, events=events, dense_output=True,
    **options)``, step for step and root for root, for terminal events of one direction each
    (the phases' own). Its loop, with the events' signs compared as floats: numpy's
    comparisons of one or two events' arrays at every step were a fifth of a phase's time,
    profiled (``tests/tuning/test_friction.py`` checks the two agree bit for bit)."""
    from scipy import integrate  # here: `kitune model` does not load scipy
    from scipy.optimize import brentq
    solver_class = getattr(integrate, method)
    t0, t_end = float(span[0]), float(span[1])
    solver = solver_class(fun, t0, y0, t_end, **options)
    if method == "BDF":
        _lapack_lu(solver)
    ts, ys, interpolants = [t0], [y0], []
    g = [event(t0, y0) for event in events]
    directions = [event.direction for event in events]
    t_events = [[] for _ in events]
    status, message = None, ""
    while status is None:
        message = solver.step()
        if solver.status == "finished":
            status = 0
        elif solver.status == "failed":
            status = -1
            break
        t_old, t, y = solver.t_old, solver.t, solver.y
        sol = solver.dense_output()
        interpolants.append(sol)
        if events:
            g_new = [event(t, y) for event in events]
            active = [i for i, (a, b, d) in enumerate(zip(g, g_new, directions))
                      if (d > 0 and a <= 0 <= b) or (d < 0 and b <= 0 <= a)]
            if active:  # every event is terminal: the first root ends the phase
                roots = [(brentq(lambda s, e=events[i], f=sol: e(s, f(s)), t_old, t,
                                 xtol=4 * _EPS, rtol=4 * _EPS), i) for i in active]
                root, first = min(roots)
                t_events[first].append(root)
                status, t = 1, root
                y = sol(t)
            g = g_new
        if len(ts) > 1 and ts[-1] == t:
            interpolants.pop()
        else:
            ts.append(t)
            ys.append(y)
    return _Phase(np.array(ts), np.vstack(ys).T,
                  integrate.OdeSolution(ts, interpolants,
                                        alt_segment=method in ("BDF", "LSODA")),
                  [np.asarray(te) for te in t_events], status, message)


def _lapack_lu(solver):
    """BDF's factorisations and solves of its 3x3 Newton systems straight through LAPACK's
    getrf and getrs, the routines scipy's ``lu_factor`` and ``lu_solve`` call (the same
    numbers), without the checks and batching those wrap every call in: 58 µs of each solve, a
    fifth of a creeping BDF phase's time (profiled). A singular or non-finite matrix gives a
    failed Newton iteration, and a shorter step, instead of a warning or an error."""
    from scipy.linalg.lapack import dgetrf, dgetrs
    if not hasattr(solver, "solve_lu") or solver.y.dtype != np.float64:
        return

    def lu(a):
        solver.nlu += 1
        factors, pivots, _ = dgetrf(a, overwrite_a=True)
        return factors, pivots

    def solve_lu(factors, b):
        return dgetrs(*factors, b, overwrite_b=True)[0]
    solver.lu, solver.solve_lu = lu, solve_lu


def at_rest(torques, t, y):
    """The mode of a joint at rest: stuck while abs(τ_a) <= τ_S, else slipping along τ_a.

    Parameters
    ----------
    torques : callable
        (t, y) -> (τ_a, τ_S) [N m].
    t : float
        Time [s].
    y : ndarray
        The state, at rest [rad, rad/s, the control's unit].

    Returns
    -------
    int
        ``STUCK``, ``FORWARD`` or ``BACKWARD``.
    """
    tau_a, tau_s = torques(t, y)
    if abs(tau_a) <= tau_s * (1 + _BAND):
        return STUCK
    return FORWARD if tau_a > 0 else BACKWARD


def _events(torques, mode, blocked=0):
    """The events that end a phase: ω back to 0 (slipping); τ_a reaching ±τ_S (stuck), but
    in the ``blocked`` direction."""
    if mode == HELD:
        return []
    if mode == STUCK:
        def forward(t, y):
            tau_a, tau_s = torques(t, y)
            return tau_a - tau_s * (1 + _BAND)

        def backward(t, y):
            tau_a, tau_s = torques(t, y)
            return tau_a + tau_s * (1 + _BAND)
        forward.terminal, forward.direction = True, 1.0
        backward.terminal, backward.direction = True, -1.0
        return [fn for fn, side in ((forward, FORWARD), (backward, BACKWARD)) if side != blocked]

    def stops(t, y):
        return y[1]
    stops.terminal, stops.direction = True, -float(mode)
    return [stops]


class Constant:
    """The interpolant of a piece that does not move (of no length, or stuck under a held
    input): the state itself at any time.

    Parameters
    ----------
    y : array_like
        The state [rad, rad/s, the control's unit].
    """

    def __init__(self, y):
        self.y = np.array(y, dtype=float)

    def __call__(self, t):
        return np.repeat(self.y[:, None], np.size(t), axis=1)
