"""The integral loop as it runs on a rig: sampled at Ts behind a zero-order hold, with a
transport delay and a first-order valve lag, and its exact discrete margins.

Plant (u to θ, linearised at θ_d): b0 / (s² + a2 s + a1), times 1/(τ s + 1) for the valve.
With the input delayed by T_D = (d + f) Ts (d whole samples, 0 <= f < 1) and held between
samples, the sampled plant is exactly

    x[k+1] = Φ x[k] + Γ0 u[k-d] + Γ1 u[k-d-1],   Φ = e^{A Ts},
    Γ0 = ∫_0^{(1-f)Ts} e^{As} ds B,   Γ1 = e^{A(1-f)Ts} ∫_0^{f Ts} e^{As} ds B,

and the integrator as implemented is u[n+1] = u[n] + Ts k_I e[n] (forward Euler) or Tustin's.
The frequency response is evaluated in δ-form, δ = (z - 1)/Ts = expm1(jωTs)/Ts and
(zI - Φ)⁻¹ = (δI - (Φ - I)/Ts)⁻¹/Ts with (Φ - I)/Ts = A·(1/Ts)∫_0^{Ts} e^{As} ds from one
exponential of an augmented matrix: no cancellation as Ts → 0, where L tends to the continuous
loop's. Crossovers are located on a logarithmic grid up to the Nyquist frequency and refined by
Brent's method; stability is the spectral radius of the closed loop's state matrix.
"""

import functools
import math
from dataclasses import dataclass

import numpy as np

from ...symbolic.errors import check_choice, check_range
from ...symbolic.params import INTEGRATORS
from ...symbolic.results import Result
from ..analysis import delay_margin, reported_phase_margin
from ._dense import closed_loop_poles, crossover_bounds, unwrapped_phase

__all__ = ["SampledLoop", "SampledMargins", "sampled_margins", "SampledTuning", "sampled_gain",
           "sampled_check", "INTEGRATORS", "MAX_DELAY_STEPS", "split_delay", "loop_settings",
           "crossover_gain_bound", "slowest_time_constant", "check_sample_time",
           "SampledPolynomials", "sampled_polynomials", "SampledRootLocus", "sampled_root_locus"]


#: The longest delay, in sample times, that the sampled loop takes.
MAX_DELAY_STEPS = 1000


def split_delay(delay, sample_time):
    """T_D = (d + f) Ts: the whole samples d and the fraction f of the delay.

    Parameters
    ----------
    delay : float
        T_D [s].
    sample_time : float
        Ts [s].

    Returns
    -------
    d : int
    f : float
        In [0, 1), 0 within 1e-12 of a whole number of samples [-].
    """
    steps = delay / sample_time
    d = int(math.floor(steps + 1e-12))
    f = max(steps - d, 0.0)
    return d, (0.0 if f < 1e-12 else f)


def loop_settings(controller):
    """``sample_time``, ``delay``, ``valve_tau`` and ``integrator`` of a sampled controller, as
    ``SampledLoop`` and ``sampled_gain`` take them.

    Parameters
    ----------
    controller : Controller
        A controller with a sample time.

    Returns
    -------
    dict
    """
    d = controller.summary()
    return {"sample_time": d["sample_time_s"], "delay": d["delay_s"],
            "valve_tau": d["valve_tau_s"], "integrator": d["integrator"]}


def slowest_time_constant(loops):
    """The slowest time constant 1/min(decay rate) of continuous closed loops.

    Parameters
    ----------
    loops : sequence of OperatingLoop
        The loops.

    Returns
    -------
    float
        [s]; inf when a loop does not decay.
    """
    rates = [-np.max(np.roots([1.0, op.a2, op.a1, op.a0]).real) for op in loops]
    return math.inf if min(rates) <= 0 else 1.0 / min(rates)


def check_sample_time(controller, loops):
    """Refuse a sample time, or a valve lag, longer than 100 times the slowest time constant
    of ``loops`` (beyond, the sampled loop is another system, and its margins lose their
    digits).

    Parameters
    ----------
    controller : Controller
        The sampled controller.
    loops : sequence of OperatingLoop
        The continuous loops at the points analysed.

    Raises
    ------
    PhysicalRangeError
        Naming ``controller.sample_time`` or ``controller.valve_tau``, its value and the
        bound.
    """
    slowest = slowest_time_constant(loops)
    check_range("controller.sample_time", controller.sample_time, 0.0, 100 * slowest, "s",
                lo_open=True, what="100 times the slowest time constant of the loop")
    check_range("controller.valve_tau", controller.valve_tau or 0.0, 0.0, 100 * slowest, "s",
                what="100 times the slowest time constant of the loop")


def _integral_blocks(A, B, h):
    """(e^{Ah}, ∫_0^h e^{As} ds B) from the exponential of [[A, B], [0, 0]] h (B a vector or
    a matrix)."""
    from scipy.linalg import expm
    n = A.shape[0]
    B = np.asarray(B, dtype=float).reshape(n, -1)
    M = np.zeros((n + B.shape[1], n + B.shape[1]))
    M[:n, :n], M[:n, n:] = A * h, B * h
    E = expm(M)
    integral = E[:n, n:]
    return E[:n, :n], integral[:, 0] if B.shape[1] == 1 else integral


def _plant(a2, a1, b0, valve_tau):
    """(A, B, C) of the plant with the valve, state (θ, ω[, valve output])."""
    if valve_tau > 0:
        A = np.array([[0.0, 1.0, 0.0], [-a1, -a2, b0], [0.0, 0.0, -1.0 / valve_tau]])
        B = np.array([0.0, 0.0, 1.0 / valve_tau])
    else:
        A = np.array([[0.0, 1.0], [-a1, -a2]])
        B = np.array([0.0, b0])
    C = np.zeros(A.shape[0])
    C[0] = 1.0
    return A, B, C


@functools.lru_cache(maxsize=16384)
def _discretised(a2, a1, b0, valve_tau, sample_time, delay):
    """The sampled plant of ``SampledLoop.discrete`` and its δ-polynomials, which do not depend
    on the gain: a gain search evaluates one plant at many gains."""
    A, B, C = _plant(a2, a1, b0, valve_tau)
    Ts = sample_time
    d, f = split_delay(delay, sample_time)
    # Φ and (Φ - I)/Ts = A ∫_0^Ts e^{As} ds / Ts, without the cancellation of Φ - I
    Phi, S = _integral_blocks(A, np.eye(A.shape[0]), Ts)
    E0, G0 = _integral_blocks(A, B, (1 - f) * Ts)
    _, Gf = _integral_blocks(A, B, f * Ts)
    G1 = E0 @ Gf
    Adelta = A @ S / Ts
    n = Adelta.shape[0]
    M, det, n0, n1 = np.eye(n), [1.0], [], []
    for k in range(1, n + 1):
        n0.append(C @ M @ G0)
        n1.append(C @ M @ G1)
        P = Adelta @ M
        det.append(-np.trace(P) / k)
        M = P + det[-1] * np.eye(n)
    for a in (Phi, G0, G1, C, Adelta):
        a.flags.writeable = False  # shared by every loop of this plant
    return (Phi, G0, G1, C, d, Adelta), (np.array(det), np.array(n0), np.array(n1), d)


@dataclass(frozen=True)
class SampledLoop(Result):
    """The sampled loop at one operating point.

    Attributes
    ----------
    a2, a1 : float
        f_v/I [1/s] and S_eff/I [1/s²] of the linearised joint.
    b0 : float
        f/I, the plant's gain [N m/(kg m²)].
    k_i : float
        Integral gain [1/(rad s)].
    sample_time : float
        Ts [s].
    delay : float
        Transport delay T_D in the control path [s].
    valve_tau : float
        Time constant of the valve's first-order lag; 0 for none [s].
    integrator : str
        ``"euler"`` (u[n+1] = u[n] + Ts k_I e[n]) or ``"tustin"``.
    """

    a2: float
    a1: float
    b0: float
    k_i: float
    sample_time: float
    delay: float = 0.0
    valve_tau: float = 0.0
    integrator: str = "euler"

    def __post_init__(self):
        check_range("sample_time", self.sample_time, 0.0, None, "s", lo_open=True)
        check_range("delay", self.delay, 0.0, MAX_DELAY_STEPS * self.sample_time, "s",
                    what=f"{MAX_DELAY_STEPS} sample times (the delay line is part of the "
                    f"loop's state)")
        check_range("valve_tau", self.valve_tau, 0.0, None, "s")
        check_choice("integrator", self.integrator, INTEGRATORS)

    @classmethod
    def at(cls, op, controller, k_i=None):
        """The sampled loop of a continuous operating loop under a sampled controller.

        Parameters
        ----------
        op : OperatingLoop
            The loop linearised at one angle.
        controller : Controller
            The controller, with a sample time.
        k_i : float, optional
            The gain instead of ``op.k_i`` [1/(rad s)].

        Returns
        -------
        SampledLoop
        """
        return cls(op.a2, op.a1, op.b0, op.k_i if k_i is None else k_i,
                   **loop_settings(controller))

    def split_delay(self):
        """(d, f): the delay as d whole sample times and a fraction f of one.

        Returns
        -------
        d : int
        f : float
            In [0, 1) [-].
        """
        return split_delay(self.delay, self.sample_time)

    def discrete(self):
        """Φ, Γ0, Γ1, C, d and (Φ - I)/Ts of the sampled plant (see the module's notes); the
        plant's, so the same for every gain (computed once per plant and controller)."""
        return _discretised(self.a2, self.a1, self.b0, self.valve_tau, self.sample_time,
                            self.delay)[0]

    @property
    def _delta_polynomials(self):
        """det(δI - A_δ) and C adj(δI - A_δ) Γ0, Γ1 as polynomials in δ (Faddeev–LeVerrier)."""
        return _discretised(self.a2, self.a1, self.b0, self.valve_tau, self.sample_time,
                            self.delay)[1]

    def frequency_response(self, omega):
        """L(e^{jωTs}) of the loop broken at the controller's output.

        Parameters
        ----------
        omega : array_like
            Frequencies, below the Nyquist frequency π/Ts [rad/s].

        Returns
        -------
        ndarray, complex
        """
        omega = np.atleast_1d(np.asarray(omega, dtype=float))
        det, n0, n1, d = self._delta_polynomials
        Ts = self.sample_time
        z = np.exp(1j * omega * Ts)
        delta = np.expm1(1j * omega * Ts) / Ts
        # C (δI - A_δ)⁻¹ (Γ0 + Γ1/z) / Ts = (N0(δ) + N1(δ)/z) / (det(δI - A_δ) Ts)
        plant = (np.polyval(n0, delta) + np.polyval(n1, delta) / z) \
            / (np.polyval(det, delta) * Ts) * z ** (-d)
        if self.integrator == "euler":
            ctrl = self.k_i / delta                     # Ts k/(z - 1)
        else:
            ctrl = self.k_i * (z + 1) / (2 * delta)     # Ts k (z + 1)/(2 (z - 1))
        return ctrl * plant

    def python_control(self):
        """The open loop L(z) and the closed loop θ/θ_d as python-control discrete systems.

        Returns
        -------
        loop, closed_loop : control.StateSpace
            dt = Ts; the delay line and the valve are states.
        """
        from ..analysis import lti as _lti
        Phi, G0, G1, C, d, _ = self.discrete()
        loop = _lti.sampled_loop(Phi, G0, G1, C, d, self.sample_time, self.k_i, self.integrator)
        return loop, _lti.closed_loop(loop)

    def closed_loop_matrix(self, gain=None):
        """State matrix of the sampled closed loop (plant, delay line, integrator).

        Parameters
        ----------
        gain : float, optional
            Integral gain instead of ``k_i`` [1/(rad s)].

        Returns
        -------
        ndarray, shape (m, m)
        """
        k = self.k_i if gain is None else gain
        Phi, G0, G1, C, d, _ = self.discrete()
        Ts, n = self.sample_time, Phi.shape[0]
        # state: x (n), the integrator u, and the last d + 1 applied controls v[k-1..k-d-1]
        m = n + 1 + d + 1
        M = np.zeros((m, m))
        iu = n
        lag = list(range(n + 1, m))    # lag[j] holds u[k-1-j]
        # the control applied now is u[k-d] (lag[d-1] when d > 0, else the integrator itself)
        now = iu if d == 0 else lag[d - 1]
        before = lag[d]
        M[:n, :n] = Phi
        M[:n, now] += G0
        M[:n, before] += G1
        # integrator: u[k+1] = u[k] - Ts k θ[k] (the reference is a constant: left out)
        if self.integrator == "euler":
            M[iu, :n] = -Ts * k * C
            M[iu, iu] = 1.0
        else:
            # u[k+1] = u[k] - Ts k (θ[k] + θ[k+1]) / 2, θ[k+1] = C (Φ x + Γ0 v_now + Γ1 v_before)
            M[iu, :n] = -Ts * k / 2 * (C + C @ Phi)
            M[iu, iu] = 1.0
            M[iu, now] += -Ts * k / 2 * (C @ G0)
            M[iu, before] += -Ts * k / 2 * (C @ G1)
        M[lag[0], iu] = 1.0
        for j in range(1, len(lag)):
            M[lag[j], lag[j - 1]] = 1.0
        return M

    def spectral_radius(self, gain=None):
        """max abs(eigenvalue) of the closed loop's state matrix (< 1: stable).

        Parameters
        ----------
        gain : float, optional
            Integral gain instead of ``k_i`` [1/(rad s)].

        Returns
        -------
        float
        """
        return float(np.max(np.abs(np.linalg.eigvals(self.closed_loop_matrix(gain)))))


@dataclass(frozen=True)
class SampledMargins(Result):
    """Margins of the sampled loop.

    Attributes
    ----------
    gain_margin : float
        The smallest 1/abs(L) over the phase crossovers, where a pole reaches the unit circle
        first as k_I grows; inf without one [-].
    phase_crossover_rad_s : float
        Where that is [rad/s].
    phase_margin_deg : float
        180° + ∠L at the gain crossover where it is smallest in magnitude, as python-control
        reports it (``reported_phase_margin``); inf without a crossover [deg].
    gain_crossovers_rad_s : list of float
        Every ω < π/Ts with abs(L) = 1 [rad/s].
    phase_margins_deg : list of float
        180° + ∠L at each gain crossover, in (-180, 180] [deg].
    phase_crossovers_rad_s : list of float
        Every ω < π/Ts with ∠L = -180° (mod 360°) [rad/s].
    gain_margins : list of float
        1/abs(L) at each phase crossover [-].
    delay_margin_s : float
        0 where the closed loop is unstable, else the smallest extra delay that puts a gain
        crossover on -180° (``delay_margin``) [s].
    spectral_radius : float
        Of the closed loop at k_I [-].
    stable : bool
        spectral radius < 1.
    stability_margin : float
        sm = min abs(1 + L(e^{jωTs})) over 0 < ω < π/Ts, the distance of the Nyquist curve to -1
        [-].
    ms : float
        The sensitivity peak 1/sm [-].
    """

    gain_margin: float
    phase_crossover_rad_s: float
    phase_margin_deg: float
    gain_crossovers_rad_s: list
    phase_margins_deg: list
    phase_crossovers_rad_s: list
    gain_margins: list
    delay_margin_s: float
    spectral_radius: float
    stable: bool
    stability_margin: float
    ms: float


def _sweep(loop, n_grid):
    """The loop on a logarithmic grid up to the Nyquist frequency: ω, L, log abs(L), the phase
    unwrapped from -90° at low frequency, and pointwise log abs(L) and phase near a reference."""
    nyquist = math.pi / loop.sample_time
    scale = [v for v in (math.sqrt(abs(loop.a1)), abs(loop.a2), abs(loop.k_i * loop.b0)
                         ** (1 / 3)) if v > 0] or [1.0]
    w = np.geomspace(min(1e-4 * min(scale), 1e-3 * nyquist), nyquist * (1 - 1e-9), n_grid)
    L = loop.frequency_response(w)
    mag = np.log(np.abs(L))
    phase = unwrapped_phase(L)

    def logmag(x):
        return math.log(abs(loop.frequency_response(x)[0]))

    def phase_at(x, ref):
        p = np.angle(loop.frequency_response(x)[0])
        return p + 2 * np.pi * np.round((ref - p) / (2 * np.pi))
    return w, L, mag, phase, logmag, phase_at


def crossover_gain_bound(loop, phase_margin_deg=0.0, delay_margin_s=0.0, n_grid=4000):
    """The largest k_I at which every gain crossover keeps PM >= P and the delay margin
    >= S, in closed form: L is linear in k_I, so the crossovers of k L1 are where
    abs(L1) = 1/k.

    With ψ(ω) = min(π + ∠L1 - P, π + ∠L1 - S ω), a crossover first violates a requirement
    either by moving onto a root of ψ (at k = 1/abs(L1(ω_root))) or by being born where ψ < 0,
    at a local maximum of abs(L1) or at the Nyquist frequency when abs(L1) rises into it
    (k = 1/abs(L1(ω_peak))): the bound is the smallest of these.

    Parameters
    ----------
    loop : SampledLoop
        The loop; its ``k_i`` is ignored.
    phase_margin_deg : float
        P [deg].
    delay_margin_s : float
        S [s].
    n_grid : int
        Points of the bracketing grid.

    Returns
    -------
    float
        [1/(rad s)]; inf when no gain violates them below the Nyquist frequency.
    """
    from dataclasses import replace
    unit = replace(loop, k_i=1.0)
    w, L, *_ = _sweep(unit, n_grid)
    return float(crossover_bounds(w, L[None, :], lambda rows: unit.frequency_response,
                                  phase_margin_deg, delay_margin_s)[0])


def sampled_margins(loop, n_grid=4000):
    """Exact crossovers of the sampled loop by root-finding on its frequency response.

    Parameters
    ----------
    loop : SampledLoop
        The loop.
    n_grid : int
        Points of the logarithmic bracketing grid up to the Nyquist frequency.

    Returns
    -------
    SampledMargins
    """
    from scipy.optimize import brentq
    w, L, mag, phase, logmag, phase_at = _sweep(loop, n_grid)

    gains, pms = [], []
    for i in np.flatnonzero(np.sign(mag[:-1]) * np.sign(mag[1:]) < 0):
        wc = brentq(logmag, w[i], w[i + 1], xtol=1e-14 * w[i], rtol=1e-14)
        gains.append(wc)
        pms.append(math.degrees(phase_at(wc, phase[i]) + np.pi))
    phases, gms = [], []
    for k in range(-8, 1):
        target = -np.pi + 2 * np.pi * k
        s = phase - target
        for i in np.flatnonzero(np.sign(s[:-1]) * np.sign(s[1:]) < 0):
            wp = brentq(lambda x, i=i, target=target: phase_at(x, phase[i]) - target, w[i],
                        w[i + 1],
                        xtol=1e-14 * w[i], rtol=1e-14)
            phases.append(wp)
            gms.append(1.0 / abs(loop.frequency_response(wp)[0]))
    order = np.argsort(phases)
    phases = [float(phases[j]) for j in order]
    gms = [float(gms[j]) for j in order]
    rho = loop.spectral_radius()
    first = int(np.argmin(gms)) if gms else None
    sm = _stability_margin(loop, w, L)
    return SampledMargins(gms[first] if gms else math.inf,
                          phases[first] if gms else math.nan,
                          reported_phase_margin(pms), [float(g) for g in gains],
                          [float(p) for p in pms], phases, gms, delay_margin(pms, gains, rho < 1),
                          rho, rho < 1,
                          sm, 1.0 / sm if sm > 0 else math.inf)


def _stability_margin(loop, w, L):
    """min abs(1 + L) on the grid, refined between the neighbours of its smallest point."""
    from scipy.optimize import minimize_scalar
    i = int(np.argmin(np.abs(1 + L)))
    best = float(np.abs(1 + L[i]))
    if 0 < i < w.size - 1:
        found = minimize_scalar(lambda x: abs(1 + loop.frequency_response(x)[0]),
                                bounds=(w[i - 1], w[i + 1]), method="bounded",
                                options={"xatol": 1e-12 * w[i]})
        best = min(best, float(found.fun))
    return best


@dataclass(frozen=True)
class SampledTuning(Result):
    """The largest gain meeting GM and PM on the sampled loop over a θ × load grid.

    Attributes
    ----------
    k_i : float
        The gain [1/(rad s), or bar/(rad s)].
    k_i_continuous : float
        The continuous loop's tuned gain it started from [same unit].
    binding : str
        ``"gain_margin"``, ``"phase_margin"`` or ``"delay_margin"`` (as the continuous
        tuning names its binding requirement).
    worst_theta_deg : float
        Where it binds [deg].
    worst_load : float
        The inertia [kg m^2] or payload [kg] there.
    min_gain_margin, min_phase_margin_deg : float
        Over the grid at ``k_i`` [-], [deg].
    continuous_min_gain_margin : float
        The continuous gain's smallest sampled GM over the grid (< 1: unstable sampled) [-].
    continuous_max_spectral_radius : float
        The continuous gain's largest sampled spectral radius over the grid [-].
    min_delay_margin_s : float
        Over the grid at ``k_i`` [s].
    stable : bool
        Every grid point's spectral radius is below 1 at ``k_i``.
    all_met : bool
        Stable, and GM and PM met at every grid point at ``k_i``.
    grid_points : int
        θ × load points checked.
    sampling : dict
        ``sample_time_s``, ``delay_s``, ``valve_tau_s``, ``integrator``.
    required : dict
        The levels applied: ``gain_margin`` [-], ``phase_margin_deg`` [deg],
        ``delay_margin_min_s`` [s] (0: none).
    verified : SampledVerification or None
        The dense verification at ``k_i`` (``verify_sampled_gain``: 10⁴ points, the tightest
        cross-checked); ``all_met`` is then its answer, and ``k_i`` was lowered to where the
        dense grid's points bind when the tuning grid missed them.
    """

    k_i: float
    k_i_continuous: float
    binding: str
    worst_theta_deg: float
    worst_load: float
    min_gain_margin: float
    min_phase_margin_deg: float
    continuous_min_gain_margin: float
    continuous_max_spectral_radius: float
    min_delay_margin_s: float
    stable: bool
    all_met: bool
    grid_points: int
    sampling: dict
    required: dict
    verified: object = None


def _grid(domain, n_theta, n_load):
    """The θ × load grid of a domain (θ the outer loop), and which load it is."""
    th = np.linspace(domain.theta_lo, domain.theta_hi, n_theta)
    loads = np.linspace(domain.y_lo, domain.y_hi, n_load if domain.y_hi > domain.y_lo else 1)
    key = "inertia" if domain.kind == "inertia" else "payload_mass"
    return np.repeat(th, loads.size), np.tile(loads, th.size), key


def _met(m, requirements, delay_margin_min):
    """Per point: stable with GM, PM (and the delay margin) met."""
    return ((m["spectral_radius"] < 1)
            & (m["gain_margin"] >= requirements.gain_margin * (1 - 1e-9))
            & (m["phase_margin_deg"] >= requirements.phase_margin_deg - 1e-6)
            & (m["delay_margin_s"] >= delay_margin_min * (1 - 1e-6)))


def sampled_check(model, params, domain, requirements, k_i, *, sample_time, delay=0.0,
                  valve_tau=0.0, integrator="euler", delay_margin_min=0.0, n_theta=25,
                  n_load=3):
    """The sampled loop's margins at one gain over ``sampled_gain``'s θ × load grid.

    Parameters
    ----------
    model : ActuatorModel
        The CasADi model.
    params : ActuatorParams
        The actuator.
    domain : TuningDomain
        θ × load.
    requirements : Requirements
        GM [-] and PM [deg].
    k_i : float
        The gain [1/(rad s), or bar/(rad s)].
    sample_time, delay, valve_tau : float
        Ts, T_D and the valve's time constant [s].
    integrator : str
        ``"euler"`` or ``"tustin"``.
    delay_margin_min : float
        The smallest delay margin allowed; 0: none [s].
    n_theta, n_load : int
        Grid size.

    Returns
    -------
    dict
        ``min_gain_margin`` [-], ``min_phase_margin_deg`` [deg], ``min_delay_margin_s`` [s],
        ``all_met``.
    """
    from ._dense import grid_sampled_margins
    theta, loads, key = _grid(domain, n_theta, n_load)
    m, _ = grid_sampled_margins(model, params, theta, k_i,
                                {"sample_time": sample_time, "delay": delay,
                                 "valve_tau": valve_tau, "integrator": integrator},
                                **{key: loads})
    return {"min_gain_margin": float(m["gain_margin"].min()),
            "min_phase_margin_deg": float(m["phase_margin_deg"].min()),
            "min_delay_margin_s": float(m["delay_margin_s"].min()),
            "all_met": bool(_met(m, requirements, delay_margin_min).all())}


def sampled_gain(model, params, domain, requirements, k_start, *, sample_time, delay=0.0,
                 valve_tau=0.0, integrator="euler", delay_margin_min=0.0, n_theta=25,
                 n_load=3, verify=False):
    """The largest k_I whose sampled loop meets GM, PM (and a delay margin) at every point of
    a θ × load grid.

    The loop is linear in k_I, so at each point the sampled GM scales as 1/k_I: the gain-margin
    bound is k · GM(k)/G in closed form, and the phase- and delay-margin bound is
    ``crossover_gain_bound``'s, for every point at once (``grid_crossover_bounds``). The
    result is checked on the whole grid.

    Parameters
    ----------
    model : ActuatorModel
        The CasADi model.
    params : ActuatorParams
        The actuator.
    domain : TuningDomain
        θ × load.
    requirements : Requirements
        GM [-] and PM [deg] (damping and decay are not applied to the sampled loop).
    k_start : float
        The continuous tuned gain [1/(rad s), or bar/(rad s)].
    sample_time, delay, valve_tau : float
        Ts, T_D and the valve's time constant [s].
    integrator : str
        ``"euler"`` or ``"tustin"``.
    delay_margin_min : float
        The smallest delay margin allowed; 0: none [s].
    n_theta, n_load : int
        Grid size.
    verify : bool
        Verify the gain on the dense grid (``verify_sampled_gain``), lowering it to the
        dense grid's binding points (the same closed-form bounds) where the tuning grid
        missed them.

    Returns
    -------
    SampledTuning
    """
    from ._dense import dense_sampled_margins, grid_crossover_bounds, grid_polynomials, \
        grid_sampled_margins
    settings = {"sample_time": sample_time, "delay": delay, "valve_tau": valve_tau,
                "integrator": integrator}
    theta, loads, key = _grid(domain, n_theta, n_load)
    polys, omega_min, (a2, a1, b0) = grid_polynomials(model, params, theta, k_start, settings,
                                                      **{key: loads})
    at_start = dense_sampled_margins(polys, sample_time, omega_min)

    def loop_at(i, k):
        return SampledLoop(a2[i], a1[i], b0[i], k, **settings)
    # the GM bound: k GM(k)/G; the PM and delay-margin bound from the crossovers
    k_gm = k_start * at_start["gain_margin"] / requirements.gain_margin
    k_req = grid_crossover_bounds(polys, k_start, sample_time, omega_min,
                                  requirements.phase_margin_deg, delay_margin_min)
    # a crossover requirement's bound is where a crossover reaches it, or where a pair of
    # crossovers that violates it is born (abs(L) touching 1 at a peak): 1e-9 below it
    bounds = np.minimum(k_gm, k_req * (1 - 1e-9))
    j = int(np.argmin(bounds))
    k_i = float(bounds[j])
    binding = "gain_margin" if k_gm[j] <= k_req[j] else (
        "phase_margin" if delay_margin_min == 0 or min(sampled_margins(loop_at(j, k_i))
                                                       .phase_margins_deg, default=math.inf)
        <= requirements.phase_margin_deg + 1e-6 else "delay_margin")
    verified, worst = None, (math.degrees(theta[j]), float(loads[j]))
    if verify:
        k_i, verified, lowered = _densely_verified(model, params, domain, requirements, k_i,
                                                   delay_margin_min, settings)
        if lowered is not None:  # a dense point binds, not the tuning grid's
            binding, worst = lowered[0], lowered[1:]
    final, _ = grid_sampled_margins(model, params, theta, k_i, settings, **{key: loads})
    return SampledTuning(float(k_i), float(k_start), binding, *worst,
                         float(final["gain_margin"].min()),
                         float(final["phase_margin_deg"].min()),
                         float(at_start["gain_margin"].min()),
                         float(at_start["spectral_radius"].max()),
                         float(final["delay_margin_s"].min()),
                         bool(np.all(final["spectral_radius"] < 1)),
                         bool(_met(final, requirements, delay_margin_min).all())
                         and (verified is None or verified.all_met),
                         int(theta.size),
                         {"sample_time_s": sample_time, "delay_s": delay,
                          "valve_tau_s": valve_tau, "integrator": integrator},
                         {"gain_margin": requirements.gain_margin,
                          "phase_margin_deg": requirements.phase_margin_deg,
                          "delay_margin_min_s": float(delay_margin_min)}, verified)


def _densely_verified(model, params, domain, requirements, k_i, delay_margin_min, settings,
                      rounds=3):
    """The gain checked on the dense grid, lowered where its points bind: GM scales as 1/k_I
    (k GM/G), the crossovers' requirements by ``crossover_gain_bound`` at the worst failing
    points; checked again, at most ``rounds`` times. Also what bound it last, and where
    (requirement, θ [deg], load), or None where the gain was not lowered."""
    from ._dense import verify_sampled_gain
    G, P = requirements.gain_margin, requirements.phase_margin_deg

    def check(k):
        return verify_sampled_gain(model, params, domain, requirements, k,
                                   delay_margin_min=delay_margin_min, **settings)
    lowered = None
    for _ in range(rounds):
        verified, m = check(k_i)
        if verified.all_met:
            return float(k_i), verified, lowered
        bounds = [(k_i * verified.min_gain_margin / G, "gain_margin",
                   int(np.argmin(m["gain_margin"])))]
        low_pm = m["phase_margin_deg"] < P - 1e-6
        failing = np.flatnonzero(low_pm | (m["delay_margin_s"] < delay_margin_min * (1 - 1e-6)))
        if failing.size:
            key = "inertia" if domain.kind == "inertia" else "payload_mass"
            from ..analysis import operating_loop
            for i in failing[np.argsort(m["phase_margin_deg"][failing])][:10]:
                op = operating_loop(model, params, m["theta"][i], k_i, **{key: m["load"][i]})
                bounds.append((crossover_gain_bound(SampledLoop(op.a2, op.a1, op.b0, k_i,
                                                                **settings), P,
                                                    delay_margin_min),
                               "phase_margin" if low_pm[i] else "delay_margin", int(i)))
        bound, name, i = min(bounds)
        if bound < k_i:
            lowered = (name, math.degrees(m["theta"][i]), float(m["load"][i]))
        k_i = min(k_i, bound) * (1 - 1e-12)
    return float(k_i), check(k_i)[0], lowered


@dataclass(frozen=True)
class SampledPolynomials(Result):
    """The sampled loop at each angle from the CasADi closed form (``symbolic.sampled``).

    Attributes
    ----------
    theta_deg : ndarray, shape (n,)
        Angles [deg].
    num, den : ndarray, shape (n, m)
        L(z) = num/den, descending powers of z (num padded with leading zeros, den monic,
        its last ``delay_stages`` coefficients 0) [-].
    num_delta, den_delta : ndarray, shape (n, m)
        The same in δ = (z - 1)/Ts, well conditioned as Ts → 0 (not normalised; the delay
        line's z^D expanded as (1 + Ts δ)^D) [-].
    char_delta : ndarray, shape (n, m)
        The closed loop's characteristic polynomial in δ, den_delta + num_delta [-].
    poles : ndarray, complex, shape (n, m - 1)
        The sampled closed loop's poles in z, the roots of ``char_delta`` (``closed_loop_poles``:
        a state matrix of the loop in δ, not the expanded polynomial's companion) [-].
    sample_time : float
        Ts [s].
    den_loop_delta : ndarray, shape (n, m - delay_stages)
        den_delta without the delay line: den_delta = den_loop_delta (1 + Ts δ)^D [-].
    delay_stages : int
        D, the delay line's samples (d, + 1 with a fraction of a sample).
    """

    theta_deg: np.ndarray
    num: np.ndarray
    den: np.ndarray
    num_delta: np.ndarray
    den_delta: np.ndarray
    char_delta: np.ndarray
    poles: np.ndarray
    sample_time: float
    den_loop_delta: np.ndarray
    delay_stages: int

    def frequency_response(self, omega):
        """L(e^{jωTs}) at each angle, evaluated in δ: num_delta/den_loop_delta times
        z^-D = e^{-jωTs D} (the expanded delay line would lose Horner's accuracy towards the
        Nyquist frequency).

        Parameters
        ----------
        omega : array_like
            Frequencies below π/Ts [rad/s].

        Returns
        -------
        ndarray, complex, shape (n, len(omega))
        """
        omega = np.asarray(omega, dtype=float)
        delta = np.expm1(1j * omega * self.sample_time) / self.sample_time
        width = self.den_loop_delta.shape[1]
        shift = np.exp(-1j * self.sample_time * self.delay_stages * omega)
        return np.array([np.polyval(n[-width:], delta) / np.polyval(d, delta) * shift
                         for n, d in zip(self.num_delta, self.den_loop_delta)])


def sampled_polynomials(model, params, theta, k_i, controller, *, inertia=None,
                        payload_mass=None):
    """L(z) and the closed loop's poles at each angle, from one CasADi graph.

    The independent route to ``SampledLoop`` (whose Φ, Γ come from scipy's ``expm`` and
    whose poles are the eigenvalues of the closed loop's state matrix).

    Parameters
    ----------
    model : ActuatorModel
        The CasADi model.
    params : ActuatorParams
        The actuator.
    theta : array_like
        Angles [rad].
    k_i : float
        Integral gain [1/(rad s)].
    controller : Controller
        The sampled controller.
    inertia : float, optional
        Link inertia instead of ``dynamics.inertia`` [kg m^2].
    payload_mass : float, optional
        Tip payload [kg].

    Returns
    -------
    SampledPolynomials
    """
    from ...symbolic.sampled import sampled_kernel, squarings_for
    theta = np.atleast_1d(np.asarray(theta, dtype=float))
    cfg = loop_settings(controller)
    ts, tau = cfg["sample_time"], cfg["valve_tau"]
    d, f = split_delay(cfg["delay"], ts)
    vary = {"inertia": params.dynamics.inertia if inertia is None else inertia,
            "payload_mass": 0.0 if payload_mass is None else payload_mass}
    from ..analysis import point_columns
    cols = point_columns(params, theta.size, **vary)
    v = model.evaluate(["a2", "a1", "b0"], theta, params, k_i=k_i, vary=cols)
    a2, a1, b0 = (np.asarray(v[q], dtype=float) for q in ("a2", "a1", "b0"))
    # the augmented matrix's 1-norm times Ts bounds what the squarings must scale down
    norm = ts * np.max(np.maximum(1.0 + np.abs(a2) + (1.0 if tau > 0 else 0.0),
                                  np.abs(a1) + (2.0 / tau if tau > 0 else 0.0)))
    fn = sampled_kernel(model, delay_steps=d, fractional=f > 0, valve=tau > 0,
                        integrator=cfg["integrator"], squarings=squarings_for(norm))
    p = params.vector()
    rows = [fn(t, k_i, p, [cols["inertia"][j], cols["payload_mass"][j]], ts, f, tau)
            for j, t in enumerate(theta)]
    num_d, den_d, char_d, num, den, den_loop = (
        np.array([np.asarray(r[i]).ravel() for r in rows]) for i in range(6))
    # num_d is padded to den_d's width: to den_loop's, its leading zeros dropped
    stages = d + int(f > 0)
    poles = closed_loop_poles(num_d[:, -den_loop.shape[1]:], den_loop, stages, ts)
    return SampledPolynomials(np.degrees(theta), num, den, num_d, den_d, char_d, poles, ts,
                              den_loop, stages)


@dataclass(frozen=True)
class SampledRootLocus(Result):
    """The sampled closed loop's poles in z as k_I grows from 0, one family per angle.

    Attributes
    ----------
    theta_deg : ndarray, shape (n,)
        Angles [deg].
    gains : list of ndarray
        Per angle, the gains from 0 to 3 k_cross, refined where the poles move fast (near
        k_cross and the break-away gains) [1/(rad s)].
    loci : list of ndarray, complex, shape (m, q)
        Per angle, the closed loop's eigenvalues at each gain, in z [-].
    k_cross : ndarray, shape (n,)
        The smallest gain where a pole leaves the unit circle: k_I × GM of the sampled loop
        [1/(rad s)].
    crossings : list of list of tuple
        Per angle, (k, ω) where the loci cross the unit circle at z = e^{jωTs}: the sampled
        loop's phase crossovers, at k = k_I × 1/abs(L) [1/(rad s), rad/s].
    breakaway : list of list of tuple
        Per angle, (k, z) where two real poles meet and leave the real axis, or meet on it
        again (break-in), located by bisection on the number of real poles [1/(rad s), -].
    marked : ndarray, complex, shape (n, q) or None
        The poles at ``k_i`` [-].
    k_i : float or None
        The marked gain [1/(rad s)].
    sampling : dict
        ``sample_time_s``, ``delay_s``, ``valve_tau_s``, ``integrator``.
    """

    theta_deg: np.ndarray
    gains: list
    loci: list
    k_cross: np.ndarray
    crossings: list
    breakaway: list
    marked: np.ndarray | None
    k_i: float | None
    sampling: dict

    def angles(self):
        """One summary dict per angle.

        Returns
        -------
        list of dict
        """
        out = []
        for j, deg in enumerate(self.theta_deg):
            item = {"theta_deg": float(round(deg, 10)), "k_cross": float(self.k_cross[j]),
                    "crossings": [{"k_i": k, "omega_rad_s": w} for k, w in self.crossings[j]],
                    "breakaway": [{"k_i": k, "z": z} for k, z in self.breakaway[j]],
                    "n_gains": int(len(self.gains[j]))}
            if self.marked is not None:
                item["poles_at_k_i"] = self.marked[j]
                item["spectral_radius_at_k_i"] = float(np.max(np.abs(self.marked[j])))
            out.append(item)
        return out

    def to_dict(self):
        """The sampling, the marked gain and the per-angle summary.

        Returns
        -------
        dict
        """
        from ...symbolic.results import jsonable
        return jsonable({"sampling": self.sampling, "k_i": self.k_i, "angles": self.angles()})

    def locus_rows(self):
        """Every locus point: columns theta_deg, k_i, branch, re, im (of z).

        Returns
        -------
        ndarray, shape (N, 5)
        """
        rows = []
        for deg, g, lc in zip(self.theta_deg, self.gains, self.loci):
            q = lc.shape[1]
            rows.append(np.column_stack([np.full(g.size * q, deg), np.repeat(g, q),
                                         np.tile(np.arange(q), g.size), lc.ravel().real,
                                         lc.ravel().imag]))
        return np.vstack(rows)


def _tracked_eigenvalues(loop, gains):
    """Eigenvalues along the gains, each branch continued from the nearest one before."""
    from scipy.optimize import linear_sum_assignment
    out = []
    for k in gains:
        ev = np.linalg.eigvals(loop.closed_loop_matrix(k))
        if out:
            prev = out[-1]
            rows, cols = linear_sum_assignment(np.abs(prev[:, None] - ev[None, :]))
            ev = ev[cols[np.argsort(rows)]]
        out.append(ev)
    return np.array(out)


def _real_count(loop, k, tol=1e-9):
    ev = np.linalg.eigvals(loop.closed_loop_matrix(k))
    return int(np.sum(np.abs(ev.imag) <= tol * np.maximum(np.abs(ev), 1e-300)))


def sampled_root_locus(loops, controller, *, k_i=None, n_gains=240):
    """Root loci in z of the sampled loop at each operating point.

    Parameters
    ----------
    loops : sequence of OperatingLoop
        The continuous loops (their a2, a1, b0 and angle).
    controller : Controller
        The sampled controller.
    k_i : float, optional
        The gain to mark [1/(rad s)].
    n_gains : int
        Evenly spaced gains from 0 to 3 k_cross, before refinement.

    Returns
    -------
    SampledRootLocus
    """
    gains_all, loci_all, k_cross, crossings, breakaway, marked = [], [], [], [], [], []
    for op in loops:
        loop = SampledLoop.at(op, controller, k_i=1.0)
        m = sampled_margins(loop)
        # L is linear in k_I: the loci reach the unit circle at 1/|L(e^{jωTs})| of each
        # phase crossover
        cross = sorted((1.0 / abs(loop.frequency_response(w)[0]), float(w))
                       for w in m.phase_crossovers_rad_s)
        kc = m.gain_margin
        top = 3.0 * kc if math.isfinite(kc) else 3.0 * (k_i or 1.0)
        coarse = np.linspace(0.0, top, n_gains)
        # break-away: where the number of real poles changes, bisected
        counts = [_real_count(loop, k) for k in coarse[1:]]
        breaks = []
        for i in np.flatnonzero(np.diff(counts)):
            lo, hi = coarse[i + 1], coarse[i + 2]
            for _ in range(60):
                mid = (lo + hi) / 2
                lo, hi = (mid, hi) if _real_count(loop, mid) == counts[i] else (lo, mid)
            ev = np.linalg.eigvals(loop.closed_loop_matrix(hi))
            gap = np.abs(ev[:, None] - ev[None, :]) + np.diag(np.full(ev.size, np.inf))
            a, b = np.unravel_index(np.argmin(gap), gap.shape)   # the two poles that meet
            breaks.append((float(hi), float((ev[a].real + ev[b].real) / 2)))
        near = [k_b * (1.0 + np.r_[-np.geomspace(0.3, 1e-6, 25), 0.0,
                                   np.geomspace(1e-6, 0.3, 25)])
                for k_b in [kc] + [k for k, _ in breaks] if 0 < k_b <= top]
        gains = np.unique(np.concatenate([coarse, *near]))
        gains_all.append(gains)
        loci_all.append(_tracked_eigenvalues(loop, gains))
        k_cross.append(kc)
        crossings.append(cross)
        breakaway.append(breaks)
        if k_i is not None:
            marked.append(np.linalg.eigvals(loop.closed_loop_matrix(k_i)))
    return SampledRootLocus(np.degrees([op.theta for op in loops]), gains_all, loci_all,
                            np.array(k_cross), crossings, breakaway,
                            np.array(marked) if k_i is not None else None,
                            None if k_i is None else float(k_i), controller.summary())
