"""Biceps geometry of the elbow-like joint (docs/model.md, paper eq. 1-2), as CasADi expressions."""

import math

import casadi as ca

__all__ = ["reach_limits", "length_ab", "shortening", "moment_arm"]


def length_ab(theta, a, b):
    """Biceps length L = |AB| = sqrt(a² + b² + 2ab cos θ).

    Parameters
    ----------
    theta : casadi.SX
        Joint angle, 0 at full extension [rad].
    a, b : casadi.SX
        Joint centre to the biceps origin and insertion [m].

    Returns
    -------
    casadi.SX
        L(θ) [m]; L(0) = a + b.
    """
    return ca.sqrt(a**2 + b**2 + 2 * a * b * ca.cos(theta))


def shortening(theta, a, b):
    """Biceps shortening from full extension, ΔL = a + b - L(θ).

    Parameters
    ----------
    theta : casadi.SX
        Joint angle [rad].
    a, b : casadi.SX
        Joint centre to the biceps origin and insertion [m].

    Returns
    -------
    casadi.SX
        ΔL(θ) [m].
    """
    return a + b - length_ab(theta, a, b)


def moment_arm(theta, a, b):
    """Biceps moment arm, the distance from E to the line AB, d = ab sin θ / L.

    Parameters
    ----------
    theta : casadi.SX
        Joint angle [rad].
    a, b : casadi.SX
        Joint centre to the biceps origin and insertion [m].

    Returns
    -------
    casadi.SX
        d(θ) [m].
    """
    return a * b * ca.sin(theta) / length_ab(theta, a, b)


def reach_limits(params):
    """Where each muscle stops the joint, in closed form (plain floats, not CasADi).

    ε_b = ε_max,b means L(θ) = a + b - l0_b ε_max,b, so
    cos θ_b = ((a + b - l0_b ε_max,b)² - a² - b²) / (2ab); ε_t = 0 at θ_t = ε_max,t l0_t / r.

    Parameters
    ----------
    params : ActuatorParams
        The actuator.

    Returns
    -------
    theta_biceps : float
        Angle of the biceps' full contraction; π if it is never reached [rad].
    theta_triceps : float
        Angle where the triceps is fully stretched [rad].
    """
    g, bi, tr = params.geometry, params.biceps, params.triceps
    length = g.a + g.b - bi.l0 * bi.eps_max
    cos_b = min(1.0, (length**2 - g.a**2 - g.b**2) / (2 * g.a * g.b))  # 1 + ulp for a tiny ε
    return (math.acos(cos_b) if cos_b > -1.0 else math.pi), tr.eps_max * tr.l0 / g.r
