"""The joint under single integral action: right-hand side, AD Jacobian, cubic coefficients."""

import casadi as ca

__all__ = ["closed_loop_rhs", "characteristic_coefficients"]


def closed_loop_rhs(x, theta_ref, k_i, f, g, tau_g, inertia, viscous, tau_ext=0):
    """State derivative of the closed loop, x = (θ, ω, u).

    Parameters
    ----------
    x : casadi.SX, shape (3, 1)
        State: angle [rad], angular velocity [rad/s], activation [-].
    theta_ref : casadi.SX
        Reference angle θ_d [rad].
    k_i : casadi.SX
        Integral gain [1/(rad s)].
    f, g, tau_g : casadi.SX
        Torque gain, bias and gravity torque as expressions of ``x[0]`` [N m].
    inertia : casadi.SX
        Total inertia [kg m²].
    viscous : casadi.SX
        Viscous friction f_v [N m s/rad].
    tau_ext : casadi.SX or float
        External torque [N m].

    Returns
    -------
    casadi.SX, shape (3, 1)
        (ω, θ̈, u̇) with I θ̈ = f u + g - f_v ω + τ_g + τ_ext and u̇ = k_i (θ_d - θ).
    """
    theta, omega, u = ca.vertsplit(x)
    accel = (f * u + g - viscous * omega + tau_g + tau_ext) / inertia
    return ca.vertcat(omega, accel, k_i * (theta_ref - theta))


def characteristic_coefficients(jac):
    """Monic characteristic coefficients of a 3×3 matrix: s³ + a2 s² + a1 s + a0.

    Parameters
    ----------
    jac : casadi.SX, shape (3, 3)
        The closed-loop Jacobian.

    Returns
    -------
    a2, a1, a0 : casadi.SX
        a2 = -trace(J) [1/s], a1 = the sum of the principal 2×2 minors [1/s²],
        a0 = -det(J) [1/s³].
    """
    a2 = -ca.trace(jac)
    a1 = (jac[0, 0] * jac[1, 1] - jac[0, 1] * jac[1, 0]
          + jac[0, 0] * jac[2, 2] - jac[0, 2] * jac[2, 0]
          + jac[1, 1] * jac[2, 2] - jac[1, 2] * jac[2, 1])
    a0 = -ca.det(jac)
    return a2, a1, a0
