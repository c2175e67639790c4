"""Dimensioning of the biceps insertion for a wanted joint range (paper §III.B, Fig. 5)."""

import math
from dataclasses import dataclass

import numpy as np

from .errors import PhysicalRangeError, check_range, format_value
from .model import build_actuator_model, param_matrix
from .params import ActuatorParams, Dynamics, Geometry, Muscle
from .results import Result
from .statics import bisect_roots

__all__ = ["Dimensioning", "dimension_insertion", "dimensioning_chart"]


@dataclass(frozen=True)
class Dimensioning(Result):
    """Insertion ratio and peak torque for muscles of given relative length.

    Attributes
    ----------
    l0a : ndarray, shape (n,)
        Biceps initial length over a, l0/a [-].
    eps_max : float
        Maximum contraction ratio [-].
    theta_max : float
        Joint angle reached with the biceps fully contracted [rad].
    ba : ndarray, shape (n,)
        Insertion ratio b/a that makes ΔL(θ_max) = l0 ε_max [-].
    theta_ext : ndarray, shape (n,)
        Angle of the largest torque at u = 1 [rad].
    tmax_norm : ndarray, shape (n,)
        That largest torque over a·F_max [-].
    """

    l0a: np.ndarray
    eps_max: float
    theta_max: float
    ba: np.ndarray
    theta_ext: np.ndarray
    tmax_norm: np.ndarray

    @property
    def theta_ext_deg(self):
        """Angle of the largest torque [deg]."""
        return np.rad2deg(self.theta_ext)

    def to_dict(self):
        """The inputs and one ``{"l0a", "ba", "theta_ext_deg", "tmax_norm"}`` per length.

        Returns
        -------
        dict
        """
        rows = [{"l0a": float(a), "ba": float(b), "theta_ext_deg": float(t),
                 "tmax_norm": float(m)}
                for a, b, t, m in zip(self.l0a, self.ba, self.theta_ext_deg, self.tmax_norm)]
        return {"eps_max": self.eps_max, "theta_max_deg": math.degrees(self.theta_max),
                "rows": rows, "units": {"l0a": "-", "ba": "-", "theta_ext_deg": "deg",
                                        "tmax_norm": "-", "theta_max_deg": "deg"}}


def _normalised(ba, l0a, eps_max):
    """Unit-a, unit-force actuator; at u = 1 the triceps carries no force."""
    muscle = Muscle(l0=l0a, f_max=1.0, eps_max=eps_max)
    return ActuatorParams(Geometry(a=1.0, b=ba, r=0.01), muscle, muscle,
                          Dynamics(inertia=1.0, viscous=1.0, mass=0.0, l_g=0.0, gravity=0.0))


def dimension_insertion(l0a, eps_max=0.25, theta_max_deg=145.0, *, n_grid=400):
    """b/a, θ_ext and T_max/(a F_max) for biceps lengths l0/a (paper Fig. 5).

    Parameters
    ----------
    l0a : float or array_like
        Biceps initial length over a, each > 0 [-].
    eps_max : float
        Maximum contraction ratio, in (0, 1) [-].
    theta_max_deg : float
        Wanted joint range, reached with the biceps fully contracted, in (0, 180) [deg].
    n_grid : int
        Grid points used to bracket the torque maximum before refinement.

    Returns
    -------
    Dimensioning

    Raises
    ------
    PhysicalRangeError
        When 1 - cos θ_max <= λ = (l0/a) ε_max (no insertion reaches θ_max) or when the
        resulting l0 > a + b (the muscle does not fit).

    Notes
    -----
    ΔL(θ_max) = l0 ε_max gives b/a = λ(1 - λ/2) / (1 - cos θ_max - λ). The torque at u = 1,
    d(θ) F_b(1, θ), is maximised over [0, θ_max] by bracketing the zero of its AD slope
    on a grid and bisecting.

    Examples
    --------
    >>> rows = dimension_insertion([1.0], 0.25, 145.0)
    >>> round(float(rows.ba[0]), 3)
    0.139
    """
    l0a = np.atleast_1d(check_range("l0a", l0a, 0.0, None, "", lo_open=True))
    eps_max = check_range("eps_max", eps_max, 0.0, 1.0, "", lo_open=True, hi_open=True)
    theta_max_deg = check_range("theta_max_deg", theta_max_deg, 0.0, 180.0, "deg",
                                 lo_open=True, hi_open=True)
    theta_max = math.radians(theta_max_deg)
    lam = l0a * eps_max
    den = 1.0 - math.cos(theta_max) - lam
    for k in np.flatnonzero(den <= 0):
        raise PhysicalRangeError(
            f"l0a={format_value(l0a[k])} with eps_max={format_value(eps_max)} cannot reach "
            f"theta_max_deg={format_value(theta_max_deg)} deg: 1 - cos(theta_max) = "
            f"{format_value(1 - math.cos(theta_max))} must exceed (l0/a)·eps_max = "
            f"{format_value(lam[k])}; "
            f"use a shorter muscle or a larger theta_max_deg")
    ba = lam * (1.0 - lam / 2.0) / den
    for k in np.flatnonzero(l0a > 1.0 + ba):
        raise PhysicalRangeError(
            f"l0a={format_value(l0a[k])} exceeds 1 + b/a = {format_value(1 + ba[k])} for "
            f"eps_max={format_value(eps_max)}, theta_max_deg={format_value(theta_max_deg)} deg: "
            f"the biceps would not fit between A and B "
            f"at full extension")
    model = build_actuator_model()
    base = _normalised(float(ba[0]), float(l0a[0]), eps_max)
    n = l0a.size
    P = param_matrix(base, n, b=ba, l0_b=l0a)
    grid = np.linspace(0.0, theta_max, n_grid)
    Pg = np.repeat(P, n_grid, axis=0)
    slope = model.evaluate("torque_slope", np.tile(grid, n), Pg).reshape(n, n_grid)
    # the slope is positive at 0 and falls through zero once before θ_max
    j = np.maximum(np.argmax(slope <= 0, axis=1), 1)
    theta_ext = bisect_roots(lambda th: model.evaluate("torque_slope", th, P),
                        grid[j - 1], grid[j])
    tmax = model.evaluate("torque", theta_ext, P)
    return Dimensioning(l0a, eps_max, theta_max, ba, theta_ext, tmax)


def dimensioning_chart(eps_max=0.25, theta_max_deg=145.0, l0a=None):
    """``dimension_insertion`` over the feasible part of an l0/a grid (the paper's Fig. 5).

    Parameters
    ----------
    eps_max : float
        Maximum contraction ratio [-].
    theta_max_deg : float
        Wanted joint range [deg].
    l0a : array_like, optional
        Candidate l0/a values [-]; default 0.2 to 1.6 in steps of 0.01. Values that cannot
        reach θ_max or whose muscle would not fit are left out.

    Returns
    -------
    Dimensioning
    """
    grid = np.arange(0.2, 1.6001, 0.01) if l0a is None else np.asarray(l0a, dtype=float)
    lam = grid * eps_max
    den = 1.0 - math.cos(math.radians(theta_max_deg)) - lam
    ok = den > 0
    ba = np.where(ok, lam * (1 - lam / 2) / np.where(ok, den, 1), np.inf)
    ok &= grid <= 1.0 + ba
    if not ok.any():
        raise PhysicalRangeError(f"no l0/a in [{format_value(grid.min())}, "
                                 f"{format_value(grid.max())}] reaches "
                                 f"theta_max_deg={format_value(theta_max_deg)} deg with "
                                 f"eps_max={format_value(eps_max)}")
    return dimension_insertion(grid[ok], eps_max, theta_max_deg)
