"""Biceps geometry of the elbow-like joint (docs/model.md, paper eq. 1-2), as CasADi expressions."""

import math

import casadi as ca

__all__ = ["reach_limits", "reach_expressions", "length_ab", "shortening", "moment_arm"]


def length_ab(theta, a, b, h_a=0, h_b=0):
    """Biceps length L = |AB|, A = (-a, h_a) on the arm, B = b(cos θ, sin θ) + h_b(-sin θ, cos θ).

    L² = a² + b² + 2ab cos θ + h_a² + h_b² - 2 h_a h_b cos θ - 2(a h_b + b h_a) sin θ, written
    with the offset terms last, so that without offsets it is the paper's eq. 1 to the bit.

    Parameters
    ----------
    theta : casadi.SX
        Joint angle, 0 at full extension [rad].
    a, b : casadi.SX
        Joint centre to the biceps origin and insertion along the links [m].
    h_a, h_b : casadi.SX or float
        Offsets of A and B off the links, towards flexion [m].

    Returns
    -------
    casadi.SX
        L(θ) [m]; without offsets L(0) = a + b.
    """
    offsets = (h_a**2 + h_b**2 - 2 * h_a * h_b * ca.cos(theta)
               - 2 * (a * h_b + b * h_a) * ca.sin(theta))
    return ca.sqrt(a**2 + b**2 + 2 * a * b * ca.cos(theta) + offsets)


def shortening(theta, a, b, h_a=0, h_b=0):
    """Biceps shortening from full extension, ΔL = L(0) - L(θ).

    Parameters
    ----------
    theta : casadi.SX
        Joint angle [rad].
    a, b : casadi.SX
        Joint centre to the biceps origin and insertion along the links [m].
    h_a, h_b : casadi.SX or float
        Offsets of A and B off the links [m].

    Returns
    -------
    casadi.SX
        ΔL(θ) [m]; L(0) = sqrt((a + b)² + (h_b - h_a)²), a + b without offsets.
    """
    return ca.sqrt((a + b)**2 + (h_b - h_a)**2) - length_ab(theta, a, b, h_a, h_b)


def moment_arm(theta, a, b, h_a=0, h_b=0):
    """Signed biceps moment arm, the distance from E to the line AB (flexion > 0).

    d = (B_x A_y - B_y A_x) / L = (ab sin θ + (a h_b + b h_a) cos θ - h_a h_b sin θ) / L; the
    paper's ab sin θ / L without offsets, and d(0) = (a h_b + b h_a) / L(0) with them.

    Parameters
    ----------
    theta : casadi.SX
        Joint angle [rad].
    a, b : casadi.SX
        Joint centre to the biceps origin and insertion along the links [m].
    h_a, h_b : casadi.SX or float
        Offsets of A and B off the links [m].

    Returns
    -------
    casadi.SX
        d(θ) [m].
    """
    offsets = (a * h_b + b * h_a) * ca.cos(theta) - h_a * h_b * ca.sin(theta)
    return (a * b * ca.sin(theta) + offsets) / length_ab(theta, a, b, h_a, h_b)


def reach_expressions(a, b, h_a, h_b, l0_b, eps_max_b, r, l0_t, eps_max_t):
    """``reach_limits`` in the CasADi graph (the general form with offsets, which without them
    equals the paper's to rounding): the biceps' and the triceps' limiting angles and the
    reachable range min(θ_b, θ_t, π), as expressions of the parameters (for the design
    optimiser, whose variables move them).

    Parameters
    ----------
    a, b, h_a, h_b : casadi.SX
        The insertion geometry [m].
    l0_b, eps_max_b : casadi.SX
        The biceps' rest length [m] and its (derived, for a McKibben muscle) ε_max [-].
    r : casadi.SX
        The triceps' pulley radius [m].
    l0_t, eps_max_t : casadi.SX
        The triceps' rest length [m] and ε_max [-].

    Returns
    -------
    theta_biceps, theta_triceps, theta_max : casadi.SX
        [rad]; θ_b is π where the biceps never fully contracts before the links fold.
    shortest : casadi.SX
        π - ψ, where the biceps is shortest (its length falls from full extension up to there):
        θ_b is the smaller of it and the angle of full contraction, so that a smooth problem
        can state θ <= θ_b as θ <= π - ψ and ε_b(θ) <= ε_max,b [rad].
    """
    length = ca.sqrt((a + b)**2 + (h_b - h_a)**2) - l0_b * eps_max_b
    c = a**2 + b**2 + h_a**2 + h_b**2
    p, q = 2 * (a * b - h_a * h_b), 2 * (a * h_b + b * h_a)
    cos_s = (length**2 - c) / ca.sqrt(p**2 + q**2)
    psi = ca.atan2(q, p)
    # as reach_limits, cos_s clipped to [-1, 1] (beyond -1 the biceps cannot fully contract:
    # it is shortest at π - ψ); acos taken on [-1 + δ, 1 - δ] only, so that the derivatives
    # stay finite in every branch
    theta_b = ca.if_else(cos_s <= -1.0, math.pi - psi, ca.if_else(
        cos_s >= 1.0, -psi, ca.acos(ca.fmax(-1.0 + 1e-15, ca.fmin(1.0 - 1e-15, cos_s))) - psi))
    theta_b = ca.if_else(theta_b > 0, ca.fmin(theta_b, math.pi), math.pi)  # continuous at π
    theta_t = eps_max_t * l0_t / r
    return theta_b, theta_t, ca.fmin(ca.fmin(theta_b, theta_t), math.pi), math.pi - psi


def reach_limits(params):
    """Where each muscle stops the joint, in closed form (plain floats, not CasADi).

    The biceps is fully contracted where L(θ) = L(0) - l0_b ε_max,b. Without offsets
    cos θ_b = (L² - a² - b²) / (2ab); with them L² = C + P cos θ - Q sin θ, C = a² + b² + h_a²
    + h_b², P = 2(ab - h_a h_b), Q = 2(a h_b + b h_a), so θ_b = acos((L² - C)/R) - ψ with
    R = sqrt(P² + Q²), ψ = atan2(Q, P). The triceps: ε_t = 0 at θ_t = ε_max,t l0_t / r.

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
    theta_t = tr.contraction_max * tr.l0 / g.r
    if g.h_a == 0 and g.h_b == 0:  # the paper's formula, to the bit
        length = g.a + g.b - bi.l0 * bi.contraction_max
        cos_b = min(1.0, (length**2 - g.a**2 - g.b**2) / (2 * g.a * g.b))  # 1 + ulp, tiny ε
        return (math.acos(cos_b) if cos_b > -1.0 else math.pi), theta_t
    length = math.hypot(g.a + g.b, g.h_b - g.h_a) - bi.l0 * bi.contraction_max
    c = g.a**2 + g.b**2 + g.h_a**2 + g.h_b**2
    p, q = 2 * (g.a * g.b - g.h_a * g.h_b), 2 * (g.a * g.h_b + g.b * g.h_a)
    cos_s = max(-1.0, min(1.0, (length**2 - c) / math.hypot(p, q)))
    theta_b = math.acos(cos_s) - math.atan2(q, p)
    return (theta_b if 0 < theta_b < math.pi else math.pi), theta_t
