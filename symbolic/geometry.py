"""Biceps geometry of the elbow-like joint (docs/model.md, paper eq. 1-2), as CasADi expressions."""

import casadi as ca

__all__ = ["length_ab", "shortening", "moment_arm"]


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
