"""The joint under single integral action: right-hand side, AD Jacobian, cubic coefficients."""

import math

import casadi as ca

from .cubic import cubic_roots

__all__ = ["closed_loop_rhs", "characteristic_coefficients", "loop_margins", "gain_bounds"]


def closed_loop_rhs(x, theta_ref, k_i, f, g, tau_g, inertia, viscous, tau_ext=0):
    """State derivative of the closed loop, x = (θ, ω, u).

    Parameters
    ----------
    x : casadi.SX, shape (3, 1)
        State: angle [rad], angular velocity [rad/s], activation [-].
    theta_ref : casadi.SX
        Reference angle θ_d [rad].
    k_i : casadi.SX
        Integral gain [1/(rad s)].
    f, g, tau_g : casadi.SX
        Torque gain, bias and gravity torque as expressions of ``x[0]`` [N m].
    inertia : casadi.SX
        Total inertia [kg m²].
    viscous : casadi.SX
        Viscous friction f_v [N m s/rad].
    tau_ext : casadi.SX or float
        External torque [N m].

    Returns
    -------
    casadi.SX, shape (3, 1)
        (ω, θ̈, u̇) with I θ̈ = f u + g - f_v ω + τ_g + τ_ext and u̇ = k_i (θ_d - θ).
    """
    theta, omega, u = ca.vertsplit(x)
    accel = (f * u + g - viscous * omega + tau_g + tau_ext) / inertia
    return ca.vertcat(omega, accel, k_i * (theta_ref - theta))


def characteristic_coefficients(jac):
    """Monic characteristic coefficients of a 3×3 matrix: s³ + a2 s² + a1 s + a0.

    Parameters
    ----------
    jac : casadi.SX, shape (3, 3)
        The closed-loop Jacobian.

    Returns
    -------
    a2, a1, a0 : casadi.SX
        a2 = -trace(J) [1/s], a1 = the sum of the principal 2×2 minors [1/s²],
        a0 = -det(J) [1/s³].
    """
    a2 = -ca.trace(jac)
    a1 = (jac[0, 0] * jac[1, 1] - jac[0, 1] * jac[1, 0]
          + jac[0, 0] * jac[2, 2] - jac[0, 2] * jac[2, 0]
          + jac[1, 1] * jac[2, 2] - jac[1, 2] * jac[2, 1])
    a0 = -ca.det(jac)
    return a2, a1, a0


def loop_margins(a2, a1, b0, k_i):
    """Closed-form margins and poles of L(s) = k_i b0 / (s (s² + a2 s + a1)).

    Parameters
    ----------
    a2, a1 : casadi.SX
        Monic closed-loop coefficients f_v/I [1/s] and S_eff/I [1/s²].
    b0 : casadi.SX
        Loop numerator per unit gain, f/I [N m/(kg m²)].
    k_i : casadi.SX
        Integral gain [1/(rad s)].

    Returns
    -------
    dict of casadi.SX
        ``gain_margin`` (ratio; a2·a1/(k_i b0), inf where no k_i > 0 is stable: there the
        phase never crosses -180°, as python-control reports it),
        ``phase_margin_deg`` (at the gain crossover closest to -180°, as python-control
        picks it), ``crossover`` [rad/s], ``delay_margin`` (0 where the closed loop is
        unstable, else the smallest PM_i/ω_i over the crossovers, each PM_i in (0, 360] deg:
        docs/model.md, "Margin conventions") [s], ``poles_re``, ``poles_im``
        (3×1) [1/s], ``damping_min`` [-], ``decay_rate`` (-max Re) [1/s], ``stable``
        (1 or 0) and ``unstable_for_all`` (1 where k_lim <= 0).

    Notes
    -----
    |L(jω)| = 1 is the cubic x³ + (a2² - 2a1) x² + a1² x - (k_i b0)² = 0 in x = ω², which
    has at least one positive root. The phase there is -90° - atan2(a2 ω, a1 - ω²), so
    PM = 90° - atan2(a2 ω, a1 - ω²). The phase crosses -180° at ω² = a1 (if a1 > 0), where
    |L| = k_i b0/(a2 a1).
    """
    gain = k_i * b0
    k_lim = a2 * a1 / b0
    unstable_all = ca.logic_or(a1 <= 0, b0 <= 0)
    out = {"unstable_for_all": ca.if_else(unstable_all, 1, 0)}
    # no phase crossover where no k_i > 0 is stable: python-control's convention, GM = inf
    out["gain_margin"] = ca.if_else(unstable_all, ca.inf, k_lim / k_i)

    xs, xs_im = cubic_roots(a2**2 - 2 * a1, a1**2, -gain**2)
    big = 1e300
    best_abs, best_pm, best_w, delay = big, big, 0, big
    for x, x_im in zip(xs, xs_im):
        valid = ca.logic_and(x > 0, x_im == 0)
        w = ca.sqrt(ca.fmax(x, 1e-300))
        pm = 90 - ca.atan2(a2 * w, a1 - x) * 180 / math.pi
        better = ca.logic_and(valid, ca.fabs(pm) < best_abs)
        best_abs = ca.if_else(better, ca.fabs(pm), best_abs)
        best_pm = ca.if_else(better, pm, best_pm)
        best_w = ca.if_else(better, w, best_w)
        lag = ca.if_else(pm > 0, pm, pm + 360)  # the further lag that reaches -180° there
        d_i = ca.if_else(ca.logic_and(valid, w > 0), lag * math.pi / 180 / ca.if_else(w > 0, w, 1),
                         big)
        delay = ca.fmin(delay, d_i)
    out["phase_margin_deg"] = best_pm
    out["crossover"] = best_w
    stable = ca.logic_and(ca.logic_and(a2 > 0, a1 > 0), ca.logic_and(gain > 0, a2 * a1 > gain))
    out["delay_margin"] = ca.if_else(stable, delay, 0)

    re, im = cubic_roots(a2, a1, gain)
    out["poles_re"] = ca.vertcat(*re)
    out["poles_im"] = ca.vertcat(*im)
    damping = [-r / ca.sqrt(ca.fmax(r**2 + i**2, 1e-300)) for r, i in zip(re, im)]
    out["damping_min"] = ca.fmin(ca.fmin(damping[0], damping[1]), damping[2])
    max_re = ca.fmax(ca.fmax(re[0], re[1]), re[2])
    out["decay_rate"] = -max_re
    out["stable"] = ca.if_else(max_re < 0, 1, 0)
    return out


def gain_bounds(a2, a1, b0, gain_margin, phase_margin_deg, damping_min, decay_rate_min):
    """The interval of k_i meeting margin, damping and decay requirements, in closed form.

    Parameters
    ----------
    a2, a1 : casadi.SX
        Monic closed-loop coefficients f_v/I [1/s] and S_eff/I [1/s²].
    b0 : casadi.SX
        Loop numerator per unit gain, f/I [N m/(kg m²)].
    gain_margin : casadi.SX
        Required gain margin G >= 1, a ratio [-].
    phase_margin_deg : casadi.SX
        Required phase margin P in [0, 90) [deg].
    damping_min : casadi.SX
        Required damping ratio ζ of every closed-loop pole, in [0, 1) [-].
    decay_rate_min : casadi.SX
        Required decay rate α: every pole has Re <= -α [1/s].

    Returns
    -------
    dict of casadi.SX
        ``k_gain`` = k_lim/G, ``k_phase``, ``k_damping``, ``k_decay_hi`` (upper bounds),
        ``k_damping_lo``, ``k_decay_lo`` (lower bounds) [1/(rad s)]; ``k_max`` = the smallest
        upper bound (0 where no k_i > 0 is stable) and ``k_min`` the largest lower bound
        [1/(rad s)]; ``damping_possible`` and ``decay_possible`` (1 where some k_i meets that
        requirement at all), ``phase_binds`` (1 where the phase bound is the smallest upper
        bound), ``binding`` (which upper bound: 0 gain, 1 phase, 2 damping, 3 decay) and
        ``lower_binding`` (2 damping, 3 decay, -1 none).

    Notes
    -----
    *Phase.* PM at a crossover ω is 90° - atan2(a2 ω, a1 - ω²), decreasing in ω, so PM = P
    at ω_P = (-a2 tan P + sqrt(a2² tan² P + 4 a1)) / 2. With h(ω) = |ω (a1 - ω² + j a2 ω)|
    the highest crossover stays below ω_P exactly while k_i b0 < min over ω >= ω_P of
    h(ω): h(ω_P), or h's local minimum if it lies above ω_P (a resonant joint).

    *Damping.* A pole s = ω e^{jφ}, cos φ = -ζ, solves the cubic when
    (4ζ² - 1) ω² - 2ζ a2 ω + a1 = 0 and k_i b0 = ω (ω² (4ζ³ - 3ζ) + a2 ω (1 - 2ζ²) + a1 ζ).
    These (at most two) gains cut (0, k_lim) into segments on which the least damping is
    either above or below ζ throughout; a midpoint test of each segment gives the first
    admissible run. A lightly damped joint (a2² < 4ζ² a1) is outside the cone for small
    gains, so damping can set a lower bound too.

    *Decay.* Re(s) <= -α for all poles iff the cubic in z = s + α is Hurwitz:
    a2 - 3α > 0, 3α² - 2 a2 α + a1 > 0 and k_lo < k_i < k_hi with
    k_lo b0 = α (α² - a2 α + a1), k_hi b0 = (a2 - 3α)(3α² - 2 a2 α + a1) + k_lo b0.
    """
    unstable_all = ca.logic_or(a1 <= 0, b0 <= 0)
    k_lim = a2 * a1 / b0
    k_phase = _phase_bound(a2, a1, b0, phase_margin_deg)
    k_damp_lo, k_damp_hi, damp_possible = _damping_bounds(a2, a1, b0, k_lim, damping_min)
    k_lo, k_hi, decay_possible = _decay_bounds(a2, a1, b0, decay_rate_min)
    uppers = [a2 * a1 / b0 / gain_margin, k_phase, k_damp_hi, k_hi]
    uppers = [ca.if_else(unstable_all, 0, v) for v in uppers]
    k_max = ca.fmin(ca.fmin(uppers[0], uppers[1]), ca.fmin(uppers[2], uppers[3]))
    binding = ca.if_else(uppers[0] <= k_max, 0, ca.if_else(
        uppers[1] <= k_max, 1, ca.if_else(uppers[2] <= k_max, 2, 3)))
    k_min = ca.fmax(ca.fmax(k_lo, 0), k_damp_lo)
    lower_binding = ca.if_else(k_damp_lo >= ca.fmax(k_lo, 0), 2, 3)
    return {"k_gain": uppers[0], "k_phase": uppers[1], "k_damping": uppers[2],
            "k_damping_lo": k_damp_lo, "k_decay_hi": uppers[3], "k_decay_lo": k_lo,
            "k_max": k_max, "k_min": k_min,
            "damping_possible": ca.if_else(damp_possible, 1, 0),
            "decay_possible": ca.if_else(decay_possible, 1, 0),
            "phase_binds": ca.if_else(binding == 1, 1, 0), "binding": binding,
            "lower_binding": ca.if_else(k_min > 0, lower_binding, -1)}


def _phase_bound(a2, a1, b0, phase_margin_deg):
    """Largest k_i with PM >= P (the Notes of ``gain_bounds``)."""
    tan_p = ca.tan(phase_margin_deg * math.pi / 180)
    w_p = (-a2 * tan_p + ca.sqrt(ca.fmax(a2**2 * tan_p**2 + 4 * a1, 1e-300))) / 2
    x_p = w_p**2
    B = a2**2 - 2 * a1
    C = a1**2

    def h(x):
        return ca.sqrt(ca.fmax(x * (x * (x + B) + C), 1e-300))

    disc = B**2 - 3 * C
    x_m = (-B + ca.sqrt(ca.fmax(disc, 1e-300))) / 3
    resonant = ca.logic_and(ca.logic_and(B < 0, disc > 0), x_m > x_p)
    return ca.if_else(resonant, ca.fmin(h(x_p), h(x_m)), h(x_p)) / b0


def _damping_bounds(a2, a1, b0, k_lim, z):
    """(lowest, highest, possible) k_i with every pole's damping >= z: the gains where a pole
    sits on the ray of damping z cut (0, k_lim) into segments, and the first admissible run of
    them is taken."""
    quad = 4 * z**2 - 1
    has_root = z**2 * a2**2 - quad * a1 >= 0
    root = ca.sqrt(ca.fmax(z**2 * a2**2 - quad * a1, 1e-300))
    cuts = []
    for w in ((z * a2 + root), (z * a2 - root)):
        w = ca.if_else(ca.fabs(quad) > 1e-12, w / ca.if_else(ca.fabs(quad) > 1e-12, quad, 1),
                       a1 / (2 * z * a2 + 1e-300))
        k_w = w * (w**2 * (4 * z**3 - 3 * z) + a2 * w * (1 - 2 * z**2) + a1 * z) / b0
        ok = ca.logic_and(ca.logic_and(has_root, w > 0), ca.logic_and(k_w > 0, k_w < k_lim))
        cuts.append(ca.if_else(ok, k_w, k_lim))
    c1, c2 = ca.fmin(cuts[0], cuts[1]), ca.fmax(cuts[0], cuts[1])
    edges = [ca.SX(0), c1, c2, k_lim]
    admissible = []
    for lo, hi in zip(edges[:-1], edges[1:]):
        mid = (lo + hi) / 2
        re, im = cubic_roots(a2, a1, mid * b0)
        zeta = [-r / ca.sqrt(ca.fmax(r**2 + i**2, 1e-300)) for r, i in zip(re, im)]
        zmin = ca.fmin(ca.fmin(zeta[0], zeta[1]), zeta[2])
        admissible.append(ca.logic_and(hi > lo, zmin >= z))
    s0, s1, s2 = admissible
    k_lo = ca.if_else(s0, 0, ca.if_else(s1, c1, c2))
    k_hi = ca.if_else(s0, ca.if_else(s1, ca.if_else(s2, k_lim, c2), c1),
                      ca.if_else(s1, ca.if_else(s2, k_lim, c2), k_lim))
    return k_lo, k_hi, ca.logic_or(ca.logic_or(s0, s1), s2)


def _decay_bounds(a2, a1, b0, al):
    """(lowest, highest, possible) k_i with every pole's real part <= -al (shifted Routh)."""
    c2 = a2 - 3 * al
    c1 = 3 * al**2 - 2 * a2 * al + a1
    k_lo = al * (al**2 - a2 * al + a1) / b0
    k_hi = (c2 * c1) / b0 + k_lo
    return k_lo, k_hi, ca.logic_and(ca.logic_and(c2 > 0, c1 > 0), k_hi > ca.fmax(k_lo, 0))
