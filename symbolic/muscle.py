"""Static force law of an artificial muscle (docs/model.md, paper eq. 3-4), in CasADi."""

__all__ = ["muscle_force", "eps_biceps", "eps_triceps"]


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
