"""Static joint torque, its affine split f·u + g, stiffness and gravity (MODEL.md eq. 5-6)."""

import casadi as ca

from .geometry import moment_arm, shortening
from .muscle import eps_biceps, eps_triceps, muscle_force

__all__ = ["muscle_forces", "joint_torque", "affine_split", "stiffness", "gravity_torque",
           "total_inertia"]


def muscle_forces(theta, u, p):
    """Biceps and triceps forces (F_b, F_t) [N] for activation u (biceps u, triceps 1 - u).

    Parameters
    ----------
    theta : casadi.SX
        Joint angle [rad].
    u : casadi.SX
        Normalised activation of the biceps [-].
    p : dict of casadi.SX
        Named parameter symbols (see ``symbolic.params.PARAM_NAMES``).
    """
    eb = eps_biceps(shortening(theta, p["a"], p["b"]), p["l0_b"])
    et = eps_triceps(theta, p["r"], p["l0_t"], p["eps_max_t"])
    f_b = muscle_force(u, eb, p["f_max_b"], p["eps_max_b"])
    f_t = muscle_force(1 - u, et, p["f_max_t"], p["eps_max_t"])
    return f_b, f_t


def joint_torque(theta, u, p):
    """Static muscle torque T = d(θ) F_b - r F_t [N m] (no gravity)."""
    f_b, f_t = muscle_forces(theta, u, p)
    return moment_arm(theta, p["a"], p["b"]) * f_b - p["r"] * f_t


def affine_split(torque, u):
    """Split a torque affine in u into (f, g) with T = f·u + g, by AD and substitution.

    Parameters
    ----------
    torque : casadi.SX
        Torque expression, affine in ``u`` [N m].
    u : casadi.SX
        The activation symbol [-].

    Returns
    -------
    f, g : casadi.SX
        Torque gain ∂T/∂u [N m] and bias T(u = 0) [N m].
    """
    f = ca.jacobian(torque, u)
    g = ca.substitute(torque, u, ca.SX(0))
    return f, g


def stiffness(f, df, g, dg):
    """Joint stiffness S = f'·g/f - g' at the static equilibrium [N m/rad] (paper eq. 6)."""
    return df * g / f - dg


def total_inertia(p):
    """Link inertia plus the tip payload's m·l_p² [kg m²]."""
    return p["inertia"] + p["payload_mass"] * p["payload_distance"] ** 2


def gravity_torque(theta, p):
    """Gravity torque τ_g = -(M l_G + m l_p) g sin(θ + φ) [N m]."""
    moment = p["mass"] * p["l_g"] + p["payload_mass"] * p["payload_distance"]
    return -moment * p["gravity"] * ca.sin(theta + p["mount"])
