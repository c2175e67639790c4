"""Roots of real cubics as CasADi expressions, robust to widely spread root magnitudes."""

import math

import casadi as ca

__all__ = ["cubic_roots"]


_TINY = 1e-300


def _sqrt0(x):
    """sqrt(max(x, 0)) whose derivative stays finite (0) where x <= 0."""
    return ca.sqrt(ca.fmax(x, _TINY))


def _value(x, b, c, d):
    return ((x + b) * x + c) * x + d


def _polish(x, b, c, d, steps=2):
    """Newton steps on x³ + b x² + c x + d, each kept only if it reduces the residual."""
    for _ in range(steps):
        val = _value(x, b, c, d)
        slope = (3 * x + 2 * b) * x + c
        nonzero = ca.fabs(slope) > 0
        trial = x - val / ca.if_else(nonzero, slope, 1)
        better = ca.logic_and(nonzero, ca.fabs(_value(trial, b, c, d)) < ca.fabs(val))
        x = ca.if_else(better, trial, x)
    return x


def _largest_real_root(b, c, d):
    """A real root of largest magnitude: Cardano's if there is one real root, else the
    largest of the three trigonometric ones."""
    p = c - b**2 / 3
    q = 2 * b**3 / 27 - b * c / 3 + d
    disc = (q / 2) ** 2 + (p / 3) ** 3
    # one real root: stable Cardano form u - p/(3u)
    sq = _sqrt0(disc)
    big = -q / 2 - ca.if_else(q >= 0, 1, -1) * sq
    u = ca.sign(big) * ca.fmax(ca.fabs(big), _TINY) ** (1.0 / 3.0)
    nz = ca.fabs(u) > 0
    single = ca.if_else(nz, u - p / (3 * ca.if_else(nz, u, 1)), 0) - b / 3
    # three real roots: trigonometric form
    m = 2 * _sqrt0(-p / 3)
    safe_p = ca.if_else(p < 0, p, -1)
    arg = ca.fmin(ca.fmax(3 * q / (2 * safe_p) * ca.sqrt(-3 / safe_p), -1 + 1e-16), 1 - 1e-16)
    phi = ca.acos(arg) / 3
    best = None
    for k in range(3):
        root = m * ca.cos(phi - 2 * math.pi * k / 3) - b / 3
        best = root if best is None else ca.if_else(ca.fabs(root) > ca.fabs(best), root, best)
    return ca.if_else(disc > 0, single, best)


def cubic_roots(b, c, d):
    """All roots of x³ + b x² + c x + d as real and imaginary parts.

    A real root of largest magnitude is found first (Cardano or trigonometric) and
    Newton-polished; the cubic is deflated by it with the better-conditioned Vieta form,
    and the remaining quadratic is solved without cancellation. This keeps small roots
    accurate next to very large ones (a stiff viscous joint has poles 10^6 apart).

    Parameters
    ----------
    b, c, d : casadi.SX
        Coefficients (any consistent unit).

    Returns
    -------
    re, im : list of 3 casadi.SX
        Real and imaginary parts; a complex pair is returned as (re, +im), (re, -im).
    """
    r = _polish(_largest_real_root(b, c, d), b, c, d)
    # x³ + b x² + c x + d = (x - r)(x² + s x + t)
    nz = ca.fabs(r) > 0
    r_safe = ca.if_else(nz, r, 1)
    t = ca.if_else(nz, -d / r_safe, c)
    s_sum = b + r
    s_vieta = (t - c) / r_safe
    use_sum = ca.logic_or(
        ca.logic_not(nz),
        (ca.fabs(b) + ca.fabs(r)) * ca.fabs(t - c) <= (ca.fabs(t) + ca.fabs(c)) * ca.fabs(s_sum))
    s = ca.if_else(use_sum, s_sum, s_vieta)
    disc = s**2 - 4 * t
    real_pair = disc >= 0
    root = _sqrt0(ca.fabs(disc))
    qq = -(s + ca.if_else(s >= 0, 1, -1) * root) / 2
    qnz = ca.fabs(qq) > 0
    x1 = qq
    x2 = ca.if_else(qnz, t / ca.if_else(qnz, qq, 1), 0)
    re = [r, ca.if_else(real_pair, x1, -s / 2), ca.if_else(real_pair, x2, -s / 2)]
    im = [ca.SX(0), ca.if_else(real_pair, 0, root / 2), ca.if_else(real_pair, 0, -root / 2)]
    return re, im
