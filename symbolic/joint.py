"""Joint torque, its split f·u + g, stiffness, gravity and damping (docs/model.md, eq. 5-6)."""

import casadi as ca

from .geometry import moment_arm, shortening
from .muscle import eps_biceps, eps_triceps, section_force

__all__ = ["pressure_shares", "control_bounds", "muscle_forces", "joint_torque", "affine_split",
           "stiffness", "gravity_torque",
           "total_inertia", "viscous_total", "friction_levels"]


def pressure_shares(u, p):
    """Each muscle's pressure as a fraction of P_max, for the control u.

    Antagonistic (the paper's): u and 1 - u, u normalised. Co-contraction:
    (P0 + ΔP)/P_max and (P0 - ΔP)/P_max, the control u = ΔP in bar.

    Parameters
    ----------
    u : casadi.SX
        The control [-, or bar in co-contraction].
    p : dict of casadi.SX
        Named parameter symbols (``cocontraction``, ``p0`` and ``p_max`` in Pa).

    Returns
    -------
    share_b, share_t : casadi.SX
        [-]; exactly u and 1 - u when ``cocontraction`` is 0.
    """
    delta = u * 1e5 / p["p_max"]
    mid = p["p0"] / p["p_max"]
    co = p["cocontraction"] > 0.5
    return ca.if_else(co, mid + delta, u), ca.if_else(co, mid - delta, 1 - u)


def control_bounds(p):
    """The control's range: [0, 1] antagonistic, ±min(P0, P_max - P0) in bar co-contraction.

    Parameters
    ----------
    p : dict of casadi.SX
        Named parameter symbols.

    Returns
    -------
    u_min, u_max : casadi.SX
        [-, or bar].
    """
    half = ca.fmin(p["p0"], p["p_max"] - p["p0"]) / 1e5
    co = p["cocontraction"] > 0.5
    return ca.if_else(co, -half, 0), ca.if_else(co, half, 1)


def muscle_forces(theta, u, p):
    """Biceps and triceps forces for the control u (``pressure_shares``), each section's
    force times its number of muscles in parallel.

    Parameters
    ----------
    theta : casadi.SX
        Joint angle [rad].
    u : casadi.SX
        The control: normalised activation of the biceps, or ΔP in bar [-, or bar].
    p : dict of casadi.SX
        Named parameter symbols (see ``symbolic.params.PARAM_NAMES``).

    Returns
    -------
    f_b, f_t : casadi.SX
        Biceps and triceps forces [N].
    """
    eb = eps_biceps(shortening(theta, p["a"], p["b"], p["h_a"], p["h_b"]), p["l0_b"])
    et = eps_triceps(theta, p["r"], p["l0_t"], p["eps_max_t"])
    share_b, share_t = pressure_shares(u, p)
    f_b = section_force(share_b, eb, p, "b")
    f_t = section_force(share_t, et, p, "t")
    return f_b, f_t


def joint_torque(theta, u, p):
    """Static muscle torque T = d(θ) F_b - r F_t (no gravity).

    Parameters
    ----------
    theta : casadi.SX
        Joint angle [rad].
    u : casadi.SX
        Normalised activation of the biceps [-].
    p : dict of casadi.SX
        Named parameter symbols.

    Returns
    -------
    casadi.SX
        Torque [N m], positive in flexion.
    """
    f_b, f_t = muscle_forces(theta, u, p)
    return moment_arm(theta, p["a"], p["b"], p["h_a"], p["h_b"]) * f_b - p["r"] * f_t


def viscous_total(theta, p):
    """The joint's damping with the muscles': f_v,tot = f_v + c_b d(θ)² + c_t r².

    Parameters
    ----------
    theta : casadi.SX
        Joint angle [rad].
    p : dict of casadi.SX
        Named parameter symbols.

    Returns
    -------
    casadi.SX
        f_v,tot [N m s/rad]; f_v without muscle damping.
    """
    d = moment_arm(theta, p["a"], p["b"], p["h_a"], p["h_b"])
    return p["viscous"] + p["viscous_b"] * d**2 + p["viscous_t"] * p["r"]**2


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
    """Joint stiffness at the static equilibrium, S = f'·g/f - g' (paper eq. 6).

    Parameters
    ----------
    f, g : casadi.SX
        Torque gain and bias [N m].
    df, dg : casadi.SX
        Their derivatives with respect to θ, from AD [N m/rad].

    Returns
    -------
    casadi.SX
        S [N m/rad].
    """
    return df * g / f - dg


def total_inertia(p):
    """Link inertia plus the tip payload's m·l_p².

    Parameters
    ----------
    p : dict of casadi.SX
        Named parameter symbols.

    Returns
    -------
    casadi.SX
        Inertia about the joint [kg m²].
    """
    return p["inertia"] + p["payload_mass"] * p["payload_distance"] ** 2


def gravity_torque(theta, p):
    """Gravity torque τ_g = -(M l_G + m l_p) g sin(θ + φ).

    Parameters
    ----------
    theta : casadi.SX
        Joint angle [rad].
    p : dict of casadi.SX
        Named parameter symbols (link mass and l_G, payload, gravity, mount angle φ).

    Returns
    -------
    casadi.SX
        τ_g [N m].
    """
    moment = p["mass"] * p["l_g"] + p["payload_mass"] * p["payload_distance"]
    return -moment * p["gravity"] * ca.sin(theta + p["mount"])


def friction_levels(theta, u, p):
    """The dry friction's Coulomb and static levels (docs/model.md, "Dry friction"):
    τ_C = τ_C0 + |d(θ)| n_b φ_b P_b/P_max + r n_t φ_t P_t/P_max and τ_S = σ τ_C, with σ the
    joint's stiction/coulomb ratio (1 without a stiction peak).

    Parameters
    ----------
    theta : casadi.SX
        Joint angle [rad].
    u : casadi.SX
        The control [-, or bar in co-contraction].
    p : dict of casadi.SX
        Named parameter symbols.

    Returns
    -------
    tau_c, tau_s : casadi.SX
        Coulomb and stiction torques [N m].
    """
    share_b, share_t = pressure_shares(u, p)
    d = moment_arm(theta, p["a"], p["b"], p["h_a"], p["h_b"])
    tau_c = (p["coulomb"] + ca.fabs(d) * p["count_b"] * p["dry_friction_b"] * share_b
             + p["r"] * p["count_t"] * p["dry_friction_t"] * share_t)
    ratio = ca.if_else(p["coulomb"] > 0, p["stiction"] / p["coulomb"], 1)
    return tau_c, ratio * tau_c
