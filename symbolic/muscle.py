"""Static force law of an artificial muscle (docs/model.md, paper eq. 3-4), in CasADi."""

import math

import casadi as ca

__all__ = ["muscle_force", "mckibben_force", "section_force", "eps_biceps", "eps_triceps"]


def muscle_force(u, eps, f_max, eps_max):
    """Static force F(u, ε) = u F_max (1 - ε/ε_max).

    Parameters
    ----------
    u : casadi.SX
        Normalised activation [-].
    eps : casadi.SX
        Contraction ratio [-].
    f_max : casadi.SX
        Force at zero contraction and full activation [N].
    eps_max : casadi.SX
        Maximum contraction ratio [-].

    Returns
    -------
    casadi.SX
        Force [N].
    """
    return u * f_max * (1 - eps / eps_max)


def mckibben_force(pressure, eps, r0, alpha0, k_end):
    """Tondu-Lopez force of a McKibben muscle, F = π r0² P [α (1 - k ε)² - β].

    Parameters
    ----------
    pressure : casadi.SX
        Gauge pressure [Pa].
    eps : casadi.SX
        Contraction ratio [-].
    r0 : casadi.SX
        Initial radius [m].
    alpha0 : casadi.SX
        Initial braid angle [rad].
    k_end : casadi.SX
        End-effect factor, >= 1 (1: Chou-Hannaford) [-].

    Returns
    -------
    casadi.SX
        Force [N]; with α = 3/tan² α0 and β = 1/sin² α0 it vanishes at
        ε_max = (1 - sqrt(β/α))/k.
    """
    alpha = 3 / ca.tan(alpha0)**2
    beta = 1 / ca.sin(alpha0)**2
    return math.pi * r0**2 * pressure * (alpha * (1 - k_end * eps)**2 - beta)


def section_force(u, eps, p, side):
    """A muscle section's force under the control share u: the law it is configured with,
    times its number of muscles.

    Parameters
    ----------
    u : casadi.SX
        Its share of the control: u for the biceps, 1 - u for the triceps [-].
    eps : casadi.SX
        Contraction ratio [-].
    p : dict of casadi.SX
        Named parameter symbols.
    side : str
        ``"b"`` (biceps) or ``"t"`` (triceps), the suffix of its entries.

    Returns
    -------
    casadi.SX
        Force [N]. The linear branch is exactly the paper's when ``law`` is 0.
    """
    linear = muscle_force(u, eps, p[f"f_max_{side}"], p[f"eps_max_{side}"])
    mck = mckibben_force(u * p["p_max"], eps, p[f"r0_{side}"], p[f"alpha0_{side}"],
                         p[f"k_end_{side}"])
    return ca.if_else(p[f"law_{side}"] > 0.5, mck, linear) * p[f"count_{side}"]


def eps_biceps(shortening, l0):
    """Biceps contraction ratio ε_b = ΔL / l0_b.

    Parameters
    ----------
    shortening : casadi.SX
        Biceps shortening ΔL from full extension [m].
    l0 : casadi.SX
        Biceps initial active length [m].

    Returns
    -------
    casadi.SX
        ε_b [-].
    """
    return shortening / l0


def eps_triceps(theta, r, l0, eps_max):
    """Triceps contraction ratio ε_t = ε_max,t - r θ / l0_t (fully contracted at θ = 0).

    Parameters
    ----------
    theta : casadi.SX
        Joint angle [rad].
    r : casadi.SX
        Tendon radius at the joint [m].
    l0 : casadi.SX
        Triceps initial active length [m].
    eps_max : casadi.SX
        Triceps maximum contraction ratio [-].

    Returns
    -------
    casadi.SX
        ε_t [-].
    """
    return eps_max - r * theta / l0
