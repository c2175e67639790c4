"""Static force law of an artificial muscle (MODEL.md eq. 3-4), as CasADi expressions."""

__all__ = ["muscle_force", "eps_biceps", "eps_triceps"]


def muscle_force(u, eps, f_max, eps_max):
    """Static force F(u, ε) = u F_max (1 - ε/ε_max) [N]; u, ε [-], F_max [N], ε_max [-]."""
    return u * f_max * (1 - eps / eps_max)


def eps_biceps(shortening, l0):
    """Biceps contraction ratio ε_b = ΔL / l0_b [-]; ΔL, l0 [m]."""
    return shortening / l0


def eps_triceps(theta, r, l0, eps_max):
    """Triceps contraction ratio ε_t = ε_max,t - r θ / l0_t [-]; θ [rad], r, l0 [m]."""
    return eps_max - r * theta / l0
