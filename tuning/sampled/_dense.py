"""The sampled loop verified densely: GM, PM, the delay margin and stability at 10⁴ points of
θ × load in one vectorised pass over the CasADi closed form, the tightest cross-checked."""

import math
from dataclasses import dataclass

import numpy as np

from ...symbolic.params import PARAM_NAMES, PARAMETERS
from ...symbolic.results import Result

__all__ = ["SampledVerification", "dense_sampled_margins", "grid_polynomials",
           "grid_sampled_margins", "grid_crossover_bounds", "verify_sampled_gain"]

#: θ × load points of the dense verification (10 010).
DENSE_GRID = (1001, 10)
#: Frequencies of the bracketing grid, logarithmic up to the Nyquist frequency.
_N_OMEGA = 500
#: Steps of each search: the golden-section search of a peak (0.618^50 of its bracket), and at
#: most this many in a crossover's root search, which ends sooner (``_refine``).
_BISECTIONS = 50
#: A crossover's bracket in log ω is narrow enough at this many units in the last place (of
#: log ω, or of 1 below it: ω to about 2e-15 relative).
_ROOT_ULPS = 8
#: Phase crossovers whose 1/abs(L) at the grid is more than this factor above a point's
#: smallest are not refined: they cannot hold its GM (abs(L) changes by a few per cent across
#: one step of the grid, 3 % in ω) [-].
_GM_SPAN = 4.0


@dataclass(frozen=True)
class SampledVerification(Result):
    """The sampled loop's margins at one gain over a dense θ × load grid.

    Attributes
    ----------
    grid_points : int
        θ × load points.
    min_gain_margin : float
        The smallest GM (the smallest 1/abs(L) over each point's phase crossovers) [-].
    min_phase_margin_deg : float
        The smallest 180° + ∠L over every point's gain crossovers [deg].
    min_delay_margin_s : float
        The smallest delay margin (0 where unstable) [s].
    max_spectral_radius : float
        Of the closed loop, over the grid [-].
    all_met : bool
        Stable, with GM, PM and the delay margin met, at every point.
    worst_theta_deg : float
        Where the requirement closest to failing is (of GM, PM and a required delay margin,
        relative to its level) [deg].
    worst_load : float
        The inertia [kg m^2] or payload [kg] there.
    cross_checked : int
        The tightest points recomputed by ``sampled_margins`` (scipy's matrix exponential and
        root-finding on the frequency response): an independent route.
    max_gain_margin_difference : float
        The largest relative GM difference between the two routes there [-].
    max_phase_margin_difference_deg : float
        The largest PM difference there [deg].
    """

    grid_points: int
    min_gain_margin: float
    min_phase_margin_deg: float
    min_delay_margin_s: float
    max_spectral_radius: float
    all_met: bool
    worst_theta_deg: float
    worst_load: float
    cross_checked: int
    max_gain_margin_difference: float
    max_phase_margin_difference_deg: float


def _horner(coeffs, x, grid):
    """Each row's polynomial (descending coefficients, (n, m)) at x: one value per row
    (x (n,) -> (n,)), or with ``grid`` every value for every row (x (k,) -> (n, k); as one
    matrix product with the powers of x, whose rounding error is bounded as Horner's)."""
    if grid:
        powers = np.ones((coeffs.shape[1], x.size), dtype=complex)
        for j in range(coeffs.shape[1] - 2, -1, -1):
            powers[j] = powers[j + 1] * x
        return coeffs.astype(complex) @ powers
    out = np.zeros(x.shape, dtype=complex)
    for j in range(coeffs.shape[1]):
        out *= x
        out += coeffs[:, j]
    return out


def _response(num, den, omega, ts, grid=False, stages=0):
    """L(e^{jωTs}) = num(δ)/(den(δ) z^D), δ = expm1(jωTs)/Ts, D = ``stages`` (the delay
    line's, z^-D = e^{-jωTs D}): each row at its own ω, or with ``grid`` every row on the
    same frequencies."""
    delta = np.expm1(1j * omega * ts) / ts
    L = _horner(num, delta, grid) / _horner(den, delta, grid)
    return L * np.exp(-1j * ts * stages * omega) if stages else L


def _at_rows(num, den, rows, ts, stages=0):
    """ω -> L(e^{jωTs}) of the rows ``rows``, each at its own frequency: the numerators and
    denominators in one Horner pass (the shorter padded with leading zeros, which gives the
    same values), half the passes of a search's many calls; z^-D as ``_response``."""
    n_, d_ = num[rows], den[rows]
    width = max(n_.shape[1], d_.shape[1])
    both = np.zeros((2 * n_.shape[0], width))
    both[:n_.shape[0], width - n_.shape[1]:] = n_
    both[n_.shape[0]:, width - d_.shape[1]:] = d_

    def respond(omega):
        delta = np.expm1(1j * omega * ts) / ts
        values = _horner(both, np.concatenate([delta, delta]), False)
        L = values[:n_.shape[0]] / values[n_.shape[0]:]
        return L * np.exp(-1j * ts * stages * omega) if stages else L
    return respond


def _refine(respond, lo, hi, f):
    """A root in log ω of f(L, ω) in each bracket (a sign change between lo and hi), L given by
    ``respond`` (ω -> L, one frequency per bracket).

    The Illinois variant of regula falsi: the root stays bracketed, a step that would leave
    the bracket (or not move) is a bisection, and the end kept twice has its value halved, so
    both ends close in superlinearly. It stops when every bracket is ``_ROOT_ULPS`` units in
    the last place wide, or has a root at one of its ends: 5-10 steps on a bracket of the
    grid, where bisection takes 50."""
    a, b = np.log(lo), np.log(hi)
    fa, fb = f(respond(lo), lo), f(respond(hi), hi)
    for _ in range(_BISECTIONS):
        ulp = np.spacing(np.maximum(1.0, np.maximum(np.abs(a), np.abs(b))))
        with np.errstate(divide="ignore", invalid="ignore"):
            step = -fb * (b - a) / (fb - fa)
        # at least half the final width towards the far end: where b already sits on the
        # root, this brackets it (a step that does not move would be a bisection)
        step = np.where(np.abs(step) < _ROOT_ULPS / 2 * ulp,
                        np.copysign(_ROOT_ULPS / 2 * ulp, a - b), step)
        c = b + step
        inside = (c > np.minimum(a, b)) & (c < np.maximum(a, b))   # False for nan
        c = np.where(inside, c, (a + b) / 2)
        w = np.exp(c)
        fc = f(respond(w), w)
        flip = np.sign(fc) != np.sign(fb)  # the root between b and c: b becomes the far end
        a, fa = np.where(flip, b, a), np.where(flip, fb, fa / 2)
        b, fb = c, fc
        if np.all((np.abs(b - a) <= _ROOT_ULPS * ulp) | (fb == 0) | (fa == 0)):
            break
    # the root of the chord across the final bracket (or the end that is one)
    with np.errstate(divide="ignore", invalid="ignore"):
        c = b - fb * (b - a) / (fb - fa)
    inside = (c >= np.minimum(a, b)) & (c <= np.maximum(a, b))
    return np.exp(np.where(fa == 0, a, np.where((fb == 0) | ~inside, b, c)))


def _peak(respond, lo, hi):
    """The largest log abs(L) in each (lo, hi) and where, by golden-section search in log ω."""
    g = (math.sqrt(5) - 1) / 2
    a, b = np.log(lo), np.log(hi)

    def f(x):
        return np.log(np.abs(respond(np.exp(x))))
    c, d = b - g * (b - a), a + g * (b - a)
    fc, fd = f(c), f(d)
    for _ in range(_BISECTIONS):
        left = fc > fd              # the maximum lies in (a, d): c becomes its upper point
        a, b = np.where(left, a, c), np.where(left, d, b)
        kept, f_kept = np.where(left, c, d), np.where(left, fc, fd)
        new = np.where(left, b - g * (b - a), a + g * (b - a))   # one evaluation a step
        f_new = f(new)
        c, fc = np.where(left, new, kept), np.where(left, f_new, f_kept)
        d, fd = np.where(left, kept, new), np.where(left, f_kept, f_new)
    x = np.where(fc > fd, c, d)
    return np.maximum(fc, fd), np.exp(x)


def unwrapped_phase(L):
    """The phase of each row of L on an increasing frequency grid, unwrapped from the low
    frequency end, where the integrator gives -90° [rad]."""
    start = np.angle(L[..., :1])
    # each step's increment, the angle of L's ratio between neighbours (in (-π, π], as
    # numpy's unwrap takes it), summed
    phase = np.concatenate([start, start + np.cumsum(np.angle(L[..., 1:] / L[..., :-1]),
                                                     axis=-1)], axis=-1)
    return phase - 2 * np.pi * np.round((start + np.pi / 2) / (2 * np.pi))


def crossover_bounds(w, L, at_rows, phase_margin_deg=0.0, delay_margin_s=0.0):
    """The largest gain k at which every gain crossover of k L1 keeps PM >= P and the delay
    margin >= S, for many loops at once (``crossover_gain_bound``'s closed form).

    With ψ(ω) = min(π + ∠L1 - P, π + ∠L1 - S ω), a crossover first violates a requirement
    either by moving onto a root of ψ (at k = 1/abs(L1(ω_root))) or by being born where ψ < 0,
    at a local maximum of abs(L1) or at the Nyquist frequency when abs(L1) rises into it
    (k = 1/abs(L1(ω_peak))): the bound is the smallest of these.

    Parameters
    ----------
    w : ndarray, shape (m,)
        The bracketing grid, increasing, below every crossover up to the Nyquist frequency
        [rad/s].
    L : ndarray, complex, shape (n, m)
        L1, the loops at unit gain, on ``w`` [-].
    at_rows : callable
        ``at_rows(rows)`` -> (ω -> L1 of those rows, each at its own ω).
    phase_margin_deg : float
        P [deg].
    delay_margin_s : float
        S [s].

    Returns
    -------
    ndarray, shape (n,)
        The bounds [the gain's unit]; inf where no gain violates them below the Nyquist
        frequency.
    """
    p_rad, s = math.radians(phase_margin_deg), delay_margin_s
    mag, phase = np.log(np.abs(L)), unwrapped_phase(L)
    values = np.minimum(np.pi + phase - p_rad, np.pi + phase - s * w)
    log_k = np.full(L.shape[0], math.inf)
    rows, cols = np.nonzero(np.sign(values[:, :-1]) * np.sign(values[:, 1:]) < 0)
    if rows.size:
        ref = phase[rows, cols]

        def psi(L_, x):
            p = np.angle(L_)
            margin = np.pi + p + 2 * np.pi * np.round((ref - p) / (2 * np.pi))
            return np.minimum(margin - p_rad, margin - s * x)
        respond = at_rows(rows)
        root = _refine(respond, w[cols], w[cols + 1], psi)
        np.minimum.at(log_k, rows, -np.log(np.abs(respond(root))))
    # crossover pairs born where ψ < 0: at a peak of abs(L1), or at the Nyquist frequency
    prow, pcol = np.nonzero((mag[:, 1:-1] > mag[:, :-2]) & (mag[:, 1:-1] >= mag[:, 2:])
                            & (values[:, 1:-1] < 0))
    if prow.size:
        top, _ = _peak(at_rows(prow), w[pcol], w[pcol + 2])
        np.minimum.at(log_k, prow, -np.maximum(top, mag[prow, pcol + 1]))
    end = (mag[:, -1] > mag[:, -2]) & (values[:, -1] < 0)
    log_k[end] = np.minimum(log_k[end], -mag[end, -1])
    return np.exp(log_k)


def _scan(num, den, w, ts, rows_per_pass=256, stages=0):
    """The brackets on the grid ``w`` of every row's crossovers, a few hundred rows a pass
    (their arrays stay in the cache): where abs(L) passes 1, the local maxima of abs(L)
    below 1 (where a crossover pair may be born), and where L crosses the negative real axis
    (its imaginary part changes sign where the chord between neighbours meets the axis left
    of 0; with the increments below π that an unwrapped phase assumes too, the chord's
    directions sweep the short arc: no angle over the grid is needed).

    Returns
    -------
    gain, peaks, phase : tuple of ndarray
        (rows, columns) of each: the brackets' low ends (a peak's is one column before it).
    phase_mag : ndarray
        The larger log abs(L) of each phase crossover's two ends (its coarse 1/GM, in log).
    phase_low : ndarray, complex
        L at each phase crossover's low end.
    """
    found = []

    def where(mask, start):
        """(rows, columns) of a chunk's True entries, in row-major order."""
        rows, cols = np.divmod(np.flatnonzero(mask), mask.shape[1])
        return rows + start, cols
    # passes of equal size (a pass of one row is a matrix-vector product in _horner, whose
    # rounding can differ from the matrix product's); one pass when there are no rows, so
    # the results are empty arrays
    n = num.shape[0]
    size = max(-(-n // max(-(-n // rows_per_pass), 1)), 1)
    for start in range(0, max(n, 1), size):
        L = _response(num[start:start + size], den[start:start + size], w, ts, grid=True,
                      stages=stages)
        modulus = np.abs(L)
        up, down = modulus > 1, modulus < 1
        gain = where((up[:, :-1] & down[:, 1:]) | (down[:, :-1] & up[:, 1:]), start)
        peaks = where((modulus[:, 1:-1] > modulus[:, :-2]) & (modulus[:, 1:-1] >= modulus[:, 2:])
                      & down[:, 1:-1], start)
        upper = L.imag >= 0
        r, c = where(upper[:, :-1] != upper[:, 1:], 0)
        a, b = L[r, c], L[r, c + 1]
        left = (a.real * b.imag - a.imag * b.real) * (b.imag - a.imag) < 0
        r, c, a = r[left], c[left], a[left]
        found.append((*gain, *peaks, r + start, c,
                      np.log(np.maximum(modulus[r, c], modulus[r, c + 1])), a))
    parts = [np.concatenate(column) for column in zip(*found)]
    return tuple(parts[0:2]), tuple(parts[2:4]), tuple(parts[4:6]), parts[6], parts[7]


#: Entries of the closed-loop state matrices in one batch of ``closed_loop_poles`` (32 MB).
_BATCH_ENTRIES = 1 << 22


def closed_loop_poles(num, den, stages, ts):
    """The poles in z of the loops L = num(δ)/(den(δ) z^D) closed by unit negative feedback,
    per row: 1 + Ts × the eigenvalues of the closed loop's state matrix in δ.

    Without a delay line (D = 0) that matrix is the companion of den + num, the characteristic
    polynomial. With one, it is den's companion form (numerator num) in series with the D
    samples of delay as D first-order lags, δ s = (input - s)/Ts (z^-1 each), fed back: every
    entry is one of L's low-degree coefficients or ±1/Ts. The expanded characteristic
    polynomial's companion is not used there: its coefficients carry (1 + Ts δ)^D, D-fold
    roots at z = 0 that the rounding of the expansion scatters (rig, 20°, Ts = 10 ms: a
    spectral radius of 1.06 at 35 samples of delay and 2.49 at 60, where the closed loop's
    state matrix has 0.9926 and 0.9922).

    Parameters
    ----------
    num, den : ndarray, shape (n, q + 1)
        Descending powers of δ, den of degree q, num of degree q at most.
    stages : int
        D, the delay line's samples.
    ts : float
        Ts [s].

    Returns
    -------
    ndarray, complex, shape (n, q + D)
    """
    n, q = den.shape[0], den.shape[1] - 1
    m = q + stages
    batch = max(1, _BATCH_ENTRIES // (m * m))
    eig = np.empty((n, m), dtype=complex)
    for start in range(0, n, batch):
        rows = slice(start, start + batch)
        eig[rows] = np.linalg.eigvals(_closed_loop_matrices(num[rows], den[rows], stages, ts))
    return 1.0 + ts * eig


def _closed_loop_matrices(num, den, stages, ts):
    """``closed_loop_poles``' state matrices in δ, one per row."""
    n, q = den.shape[0], den.shape[1] - 1
    m = q + stages
    M = np.zeros((n, m, m))
    if stages == 0:
        char = den + num
        M[:, 0, :] = -char[:, 1:] / char[:, :1]
    else:
        a = den[:, 1:] / den[:, :1]
        b = num / den[:, :1]
        c0 = b[:, 0]                      # the feedthrough of num/den (num of degree q)
        M[:, 0, :q] = -a
        M[:, 0, m - 1] = -1.0             # the fed-back output, the last lag's state
        M[:, q, :q] = (b[:, 1:] - c0[:, None] * a) / ts
        M[:, q, m - 1] -= c0 / ts
        M[:, np.arange(q, m), np.arange(q, m)] -= 1.0 / ts
        M[:, np.arange(q + 1, m), np.arange(q, m - 1)] = 1.0 / ts
    M[:, np.arange(1, q), np.arange(q - 1)] = 1.0
    return M


def dense_sampled_margins(polynomials, sample_time, omega_min):
    """GM, PM, the delay margin and the spectral radius of sampled loops given in δ.

    Parameters
    ----------
    polynomials : tuple
        As ``grid_polynomials`` gives them: L's numerator and its denominator without the
        delay line per point (rows, descending powers of δ, of equal width), and D, the delay
        line's samples: L = num(δ)/(den(δ) z^D).
    sample_time : float
        Ts [s].
    omega_min : float
        The bracketing grid's lowest frequency, below every crossover [rad/s].

    Returns
    -------
    dict of ndarray
        ``gain_margin`` [-], ``phase_margin_deg`` (the smallest over each point's gain
        crossovers; inf without one) [deg], ``delay_margin_s`` [s], ``spectral_radius`` [-].
    """
    num, den = (np.asarray(p, dtype=float) for p in polynomials[:2])
    stages = polynomials[2]
    n, ts = num.shape[0], sample_time
    nyquist = math.pi / ts
    w = np.geomspace(min(omega_min, 1e-3 * nyquist), nyquist * (1 - 1e-9), _N_OMEGA)
    # gain crossovers: log abs(L) changes sign between grid points, or twice about a peak
    # of abs(L) that only its refinement shows above 1 (a crossover pair being born)
    (rows, cols), (prow, pcol), crossings, x_mag, x_low = _scan(num, den, w, ts,
                                                                stages=stages)
    lo, hi = w[cols], w[cols + 1]
    if prow.size:
        top, peak = _peak(_at_rows(num, den, prow, ts, stages), w[pcol], w[pcol + 2])
        born = top > 0
        rows = np.concatenate([rows, prow[born], prow[born]])
        lo = np.concatenate([lo, w[pcol][born], peak[born]])
        hi = np.concatenate([hi, peak[born], w[pcol + 2][born]])
    wc = _refine(_at_rows(num, den, rows, ts, stages), lo, hi,
                 lambda L_, _: np.log(np.abs(L_)))
    pm = np.degrees(np.angle(-_response(num[rows], den[rows], wc, ts, stages=stages)))
    pm_min = np.full(n, math.inf)
    np.minimum.at(pm_min, rows, pm)
    delay = np.full(n, math.inf)
    np.minimum.at(delay, rows, np.radians(np.where(pm > 0, pm, pm + 360.0)) / wc)
    # phase crossovers: only those that can hold a point's smallest GM are refined, 1/abs(L)
    # at the bracket's ends within a factor _GM_SPAN of that point's smallest (a long delay
    # wraps the phase many times where abs(L) is already small)
    rows, cols = crossings
    coarse = -x_mag
    best = np.full(n, math.inf)
    np.minimum.at(best, rows, coarse)
    keep = coarse <= best[rows] + math.log(_GM_SPAN)
    rows, cols, x_low = rows[keep], cols[keep], x_low[keep]
    # the phase at the bracket's low end, and the odd multiple of π it passes on the same
    # branch: +π from the upper half-plane (rising), -π from the lower
    ref = np.angle(x_low)
    target = np.where(x_low.imag >= 0, np.pi, -np.pi)

    def above(L_, _):
        p = np.angle(L_)
        return p + 2 * np.pi * np.round((ref - p) / (2 * np.pi)) - target
    wp = _refine(_at_rows(num, den, rows, ts, stages), w[cols], w[cols + 1], above)
    gm = np.full(n, math.inf)
    np.minimum.at(gm, rows, 1.0 / np.abs(_response(num[rows], den[rows], wp, ts,
                                                    stages=stages)))
    rho = np.max(np.abs(closed_loop_poles(num, den, stages, ts)), axis=1, initial=0.0)
    delay = np.where(rho < 1, delay, 0.0)
    return {"gain_margin": gm, "phase_margin_deg": pm_min, "delay_margin_s": delay,
            "spectral_radius": rho}


def grid_polynomials(model, params, theta, k_i, settings, *, inertia=None, payload_mass=None,
                     vary=None):
    """The sampled loop's δ polynomials at given points, in one mapped call of the CasADi
    closed form (``symbolic.sampled``), and the lowest frequency of their bracketing grid.

    Parameters
    ----------
    model : ActuatorModel
        The CasADi model.
    params : ActuatorParams
        The actuator.
    theta : ndarray
        The points' angles [rad].
    k_i : float
        The gain [1/(rad s), or bar/(rad s)].
    settings : dict
        ``sample_time``, ``delay``, ``valve_tau``, ``integrator`` (``loop_settings``).
    inertia, payload_mass : ndarray, optional
        The points' link inertias [kg m^2] and tip payloads [kg].
    vary : dict of str to ndarray, optional
        Other parameters per point, by their TOML names [TOML units] (a sweep's samples).

    Returns
    -------
    polynomials : tuple
        L's numerator and its denominator without the delay line per point (rows, descending
        powers of δ, ``symbolic.sampled``'s ``num_delta`` and ``den_loop_delta``), and D, the
        delay line's samples: L = num(δ)/(den(δ) z^D); num is proportional to k_i, den does
        not depend on it.
    omega_min : float
        Four decades below the slowest of the loops' own scales, as ``sampled_margins``'
        sweep [rad/s].
    coefficients : tuple of ndarray
        a2, a1, b0 at each point.
    """
    from ...symbolic.sampled import sampled_kernel, squarings_for
    from ..analysis import point_columns
    from ._loop import split_delay
    ts, tau = settings["sample_time"], settings["valve_tau"]
    d, f = split_delay(settings["delay"], ts)
    cols = point_columns(params, theta.size, inertia=inertia, payload_mass=payload_mass)
    vary = dict(vary or {})
    v = model.evaluate(["a2", "a1", "b0"], theta, params, k_i=k_i, vary={**cols, **vary},
                       check=not vary)
    a2, a1, b0 = (np.asarray(v[q], dtype=float).ravel() for q in ("a2", "a1", "b0"))
    norm = ts * np.max(np.maximum(1.0 + np.abs(a2) + (1.0 if tau > 0 else 0.0),
                                  np.abs(a1) + (2.0 / tau if tau > 0 else 0.0)))
    fn = sampled_kernel(model, delay_steps=d, fractional=f > 0, valve=tau > 0,
                        integrator=settings["integrator"], squarings=squarings_for(norm),
                        expanded=False)
    inertia = cols.get("inertia", np.full(theta.size, params.dynamics.inertia))
    payload = cols.get("payload_mass", np.zeros(theta.size))
    p = params.vector()
    if vary:   # one parameter vector per point
        p = np.tile(p[:, None], (1, theta.size))
        for key, values in vary.items():
            row = PARAMETERS[key]
            p[PARAM_NAMES.index(row.slot)] = np.asarray(values, dtype=float) * row.factor
    out = fn.map(theta.size)(theta, k_i, p, np.vstack([inertia, payload]), ts, f, tau)
    scales = np.concatenate([np.sqrt(np.abs(a1)), np.abs(a2), np.cbrt(np.abs(k_i * b0))])
    return ((*(np.asarray(o).T for o in out), d + int(f > 0)),
            1e-4 * float(np.min(scales[scales > 0])), (a2, a1, b0))


def grid_sampled_margins(model, params, theta, k_i, settings, *, inertia=None,
                         payload_mass=None):
    """The sampled loop's margins at given points, in one vectorised pass: the CasADi closed
    form's δ polynomials in one mapped call (``grid_polynomials``), then
    ``dense_sampled_margins``.

    Parameters
    ----------
    model, params, theta, k_i, settings, inertia, payload_mass
        As ``grid_polynomials``.

    Returns
    -------
    margins : dict of ndarray
        ``dense_sampled_margins``' arrays.
    coefficients : tuple of ndarray
        a2, a1, b0 at each point.
    """
    polys, omega_min, coefficients = grid_polynomials(
        model, params, theta, k_i, settings, inertia=inertia, payload_mass=payload_mass)
    return dense_sampled_margins(polys, settings["sample_time"], omega_min), coefficients


def grid_crossover_bounds(polynomials, k_i, sample_time, omega_min, phase_margin_deg=0.0,
                          delay_margin_s=0.0, n_omega=4000):
    """``crossover_bounds`` of loops given by their δ polynomials at the gain ``k_i``.

    Parameters
    ----------
    polynomials : tuple of ndarray
        As ``grid_polynomials`` gives them at ``k_i``.
    k_i : float
        Their gain [1/(rad s), or bar/(rad s)].
    sample_time : float
        Ts [s].
    omega_min : float
        The bracketing grid's lowest frequency [rad/s].
    phase_margin_deg, delay_margin_s : float
        P [deg] and S [s].
    n_omega : int
        Points of the logarithmic bracketing grid up to the Nyquist frequency (as many as
        ``crossover_gain_bound``'s).

    Returns
    -------
    ndarray
        The bounds [the gain's unit].
    """
    num, den = (np.asarray(p, dtype=float) for p in polynomials[:2])
    stages = polynomials[2]
    num = num / k_i
    nyquist = math.pi / sample_time
    w = np.geomspace(min(omega_min, 1e-3 * nyquist), nyquist * (1 - 1e-9), n_omega)
    return crossover_bounds(w, _response(num, den, w, sample_time, grid=True, stages=stages),
                            lambda rows: _at_rows(num, den, rows, sample_time, stages),
                            phase_margin_deg, delay_margin_s)


def verify_sampled_gain(model, params, domain, requirements, k_i, *, sample_time, delay=0.0,
                        valve_tau=0.0, integrator="euler", delay_margin_min=0.0,
                        grid=DENSE_GRID, n_cross_check=10):
    """The sampled loop's GM, PM and delay margin at ``k_i`` on a dense θ × load grid, the
    tightest points recomputed by an independent route.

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
    grid : tuple of int
        θ × load points.
    n_cross_check : int
        Tightest points (half by GM, half by PM) recomputed by ``sampled_margins``.

    Returns
    -------
    verification : SampledVerification
    margins : dict of ndarray
        Per point: ``theta``, ``load`` and ``dense_sampled_margins``' arrays.
    """
    from ._loop import SampledLoop, _grid, _met, sampled_margins
    settings = {"sample_time": sample_time, "delay": delay, "valve_tau": valve_tau,
                "integrator": integrator}
    theta, loads, key = _grid(domain, *grid)
    m, (a2, a1, b0) = grid_sampled_margins(model, params, theta, k_i, settings,
                                           **{key: loads})
    gm, pm, dm, rho = (m[q] for q in ("gain_margin", "phase_margin_deg", "delay_margin_s",
                                     "spectral_radius"))
    G, P = requirements.gain_margin, requirements.phase_margin_deg
    met = _met(m, requirements, delay_margin_min)
    closeness = np.minimum(gm / G, (pm + 180.0) / (P + 180.0))
    if delay_margin_min > 0:
        closeness = np.minimum(closeness, dm / delay_margin_min)
    worst = int(np.argmin(closeness))
    half = max(n_cross_check // 2, 1)
    picks = list(dict.fromkeys(np.argsort(gm)[:half].tolist() + np.argsort(pm)[:half].tolist()))
    d_gm = d_pm = 0.0
    for i in picks:
        exact = sampled_margins(SampledLoop(a2[i], a1[i], b0[i], k_i, **settings))
        if math.isfinite(gm[i]) or math.isfinite(exact.gain_margin):
            d_gm = max(d_gm, abs(exact.gain_margin - gm[i]) / exact.gain_margin)
        ref = min(exact.phase_margins_deg, default=math.inf)
        if math.isfinite(pm[i]) or math.isfinite(ref):
            d_pm = max(d_pm, abs(ref - pm[i]))
    return SampledVerification(
        int(theta.size), float(gm.min()), float(pm.min()), float(dm.min()), float(rho.max()),
        bool(met.all()), math.degrees(theta[worst]), float(loads[worst]), len(picks),
        float(d_gm), float(d_pm)), {"theta": theta, "load": loads, **m}
