"""Biceps geometry of the elbow-like joint (MODEL.md eq. 1-2), as CasADi expressions."""

import casadi as ca

__all__ = ["length_ab", "shortening", "moment_arm"]


def length_ab(theta, a, b):
    """Biceps length L = |AB| = sqrt(a² + b² + 2ab cos θ) [m]; θ [rad], a, b [m]."""
    return ca.sqrt(a**2 + b**2 + 2 * a * b * ca.cos(theta))


def shortening(theta, a, b):
    """Biceps shortening from full extension, ΔL = a + b - L(θ) [m]; θ [rad], a, b [m]."""
    return a + b - length_ab(theta, a, b)


def moment_arm(theta, a, b):
    """Biceps moment arm, the distance from E to the line AB, d = ab sin θ / L [m]."""
    return a * b * ca.sin(theta) / length_ab(theta, a, b)
