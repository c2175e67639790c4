"""Root loci of the integral loop in k_I, across joint angle (python-control)."""

import math
from dataclasses import dataclass, field

import numpy as np

from ...symbolic.results import GainScale, Result, gain_dict, jsonable

from ._margins import point_columns

__all__ = ["RootLocusSweep", "root_locus_sweep", "breakaway_points"]


@dataclass(frozen=True)
class RootLocusSweep(Result):
    """Closed-loop poles as k_I grows from 0, one locus family per angle.

    Attributes
    ----------
    theta : ndarray, shape (n,)
        Reference angles [rad].
    gains : ndarray, shape (n, m)
        Gains along each locus, from 0 to about 3 k_lim, dense near k_lim [1/(rad s)].
    loci : ndarray, complex, shape (n, m, 3)
        Closed-loop poles at each gain [1/s].
    k_lim : ndarray, shape (n,)
        Routh bound (gravity as configured) [1/(rad s)].
    k_cross : ndarray, shape (n,)
        Gain where the locus crosses the imaginary axis, read off the loci by linear
        interpolation; nan where it never does [1/(rad s)].
    unstable_for_all : ndarray of bool, shape (n,)
        True where no k_I > 0 stabilises (f <= 0 or S_eff <= 0).
    k_i : float or None
        The gain to mark on the loci [1/(rad s)].
    marked : ndarray, complex, shape (n, 3) or None
        Poles at ``k_i`` [1/s].
    actuator : dict
        ``ActuatorParams.identity()`` of the actuator analysed.
    gain_scale : GainScale or None
        The gain's unit and pressure scale (``params.pressure.gain_scale``).
    breakaway : list of list of tuple
        Per angle, the break-away and break-in points (k, s) on the real axis: where two
        closed-loop poles meet, dk/ds = 0 [1/(rad s), 1/s].
    crossings : list of list of tuple
        Per angle, the imaginary-axis crossings (k, ω) in closed form: k = a2 a1/b0 at
        ω = sqrt(a1) [1/(rad s), rad/s].
    """

    theta: np.ndarray
    gains: np.ndarray
    loci: np.ndarray
    k_lim: np.ndarray
    k_cross: np.ndarray
    unstable_for_all: np.ndarray
    k_i: float | None = None
    marked: np.ndarray | None = None
    actuator: dict = field(default_factory=dict)
    gain_scale: GainScale | None = None
    breakaway: list = field(default_factory=list)
    crossings: list = field(default_factory=list)

    _UNITS = {"theta_deg": "deg", "k_lim": "1/(rad s)", "k_cross": "1/(rad s)",
             "poles_at_k_i": "1/s, [re, im]", "k_i": "1/(rad s)", "re": "1/s", "im": "rad/s"}

    @property
    def theta_deg(self):
        """Reference angles [deg]."""
        return np.rad2deg(self.theta)

    def angles(self):
        """One summary dict per angle: k_lim, the crossing, the poles at ``k_i``.

        Returns
        -------
        list of dict
        """
        items = []
        for j, deg in enumerate(np.round(self.theta_deg, 10)):  # the degrees typed
            item = {"theta_deg": float(deg), "k_lim": float(self.k_lim[j]),
                    "k_cross": None if np.isnan(self.k_cross[j]) else float(self.k_cross[j]),
                    "unstable_for_all": bool(self.unstable_for_all[j]),
                    "n_gains": int(self.gains.shape[1])}
            if self.marked is not None:
                item["poles_at_k_i"] = jsonable(self.marked[j])
            if self.breakaway:
                item["breakaway"] = [{"k_i": k, "s": p} for k, p in self.breakaway[j]]
                item["crossings"] = [{"k_i": k, "omega_rad_s": w} for k, w in self.crossings[j]]
            items.append(item)
        return items

    def locus_rows(self):
        """Long format of every locus: columns theta_deg, k_i, branch, re, im.

        Returns
        -------
        ndarray, shape (n * m * 3, 5)
        """
        n, m, b = self.loci.shape
        return np.column_stack([
            np.repeat(self.theta_deg, m * b), np.repeat(self.gains.ravel(), b),
            np.tile(np.arange(b), n * m), self.loci.ravel().real, self.loci.ravel().imag])

    def to_dict(self, *, loci=False):
        """The actuator, the marked gain and the per-angle summary; the loci themselves with
        ``loci=True`` (the ``--out .json`` file).

        Parameters
        ----------
        loci : bool
            Include every locus point as rows of (theta_deg, k_i, branch, re, im).

        Returns
        -------
        dict
        """
        out = {"actuator": self.actuator, **gain_dict(self.k_i, self.gain_scale),
               "angles": jsonable(self.angles()),
               "units": self.units}
        if loci:
            out["columns"] = ["theta_deg", "k_i", "branch", "re", "im"]
            out["rows"] = jsonable(self.locus_rows())
        return out


def _gains(scale, n_gains, breaks=()):
    """Evenly spaced gains to 3 scale, dense within ±3 % of it and, where the poles move
    fastest, around each break-away gain (the poles move as sqrt(k - k_b) there)."""
    coarse = np.linspace(0.0, 3.0 * scale, n_gains)
    fine = scale * (1.0 + np.linspace(-0.03, 0.03, 61))
    near = [k_b * (1.0 + np.r_[-np.geomspace(0.3, 1e-6, 25), 0.0, np.geomspace(1e-6, 0.3, 25)])
            for k_b in breaks if 0 < k_b <= 3.0 * scale]
    return np.unique(np.concatenate([coarse, fine, *near]))


def breakaway_points(a2, a1, b0):
    """Break-away and break-in points of the locus of s³ + a2 s² + a1 s + k b0 = 0 in k.

    On the real axis k(s) = -(s³ + a2 s² + a1 s)/b0; two poles meet where dk/ds = 0, i.e.
    3 s² + 2 a2 s + a1 = 0, at the real roots with k > 0.

    Parameters
    ----------
    a2, a1 : float
        f_v/I [1/s] and S_eff/I [1/s²].
    b0 : float
        f/I [N m/(kg m²)].

    Returns
    -------
    list of tuple
        (k, s) [1/(rad s), 1/s], by increasing k.
    """
    disc = a2**2 - 3 * a1
    if disc < 0 or b0 <= 0:
        return []
    out = []
    for sign in (1.0, -1.0):
        s_b = (-a2 + sign * math.sqrt(disc)) / 3
        k_b = -(s_b**3 + a2 * s_b**2 + a1 * s_b) / b0
        if k_b > 0:
            out.append((float(k_b), float(s_b)))
    return sorted(out)


def _crossing(gains, loci):
    re = loci.real.max(axis=1)
    idx = np.flatnonzero((re[:-1] < 0) & (re[1:] >= 0))
    if idx.size == 0:
        return np.nan
    j = idx[0]
    return gains[j] + (gains[j + 1] - gains[j]) * (-re[j]) / (re[j + 1] - re[j])


def root_locus_sweep(model, params, theta, *, k_i=None, n_gains=240, inertia=None,
                     payload_mass=None):
    """python-control root loci in k_I at each angle.

    Parameters
    ----------
    model : ActuatorModel
        The CasADi model.
    params : ActuatorParams
        The actuator.
    theta : array_like, shape (n,)
        Reference angles [rad].
    k_i : float, optional
        Gain to mark [1/(rad s)].
    n_gains : int
        Evenly spaced gains from 0 to 3 k_lim, to which 61 gains within ±3 % of k_lim are
        added.
    inertia : float, optional
        Link inertia instead of ``dynamics.inertia`` [kg m^2].
    payload_mass : float, optional
        Tip payload [kg].

    Returns
    -------
    RootLocusSweep
    """
    from . import lti as _lti
    theta = np.atleast_1d(np.asarray(theta, dtype=float))
    n = theta.size
    vary = point_columns(params, n, inertia=inertia, payload_mass=payload_mass)
    v = model.evaluate(["coeffs", "b0", "k_lim_gravity", "unstable_for_all"], theta, params,
                       vary=vary)
    unstable = v["unstable_for_all"]
    k_lim = v["k_lim_gravity"]
    positive = k_lim[~unstable]
    fallback = k_i if k_i is not None else (positive.max() if positive.size else 1.0)
    gain_rows, loci_rows, k_cross, marked = [], [], np.full(n, np.nan), []
    breakaway, crossings = [], []
    for j in range(n):
        a2, a1, _ = v["coeffs"][j, :, 0]
        unit = _lti.loop_from_coefficients(a2, a1, v["b0"][j], 1.0)
        breaks = breakaway_points(a2, a1, v["b0"][j])
        breakaway.append(breaks)
        crossings.append([(float(a2 * a1 / v["b0"][j]), math.sqrt(a1))]
                         if a1 > 0 and a2 > 0 and v["b0"][j] > 0 else [])
        gains = _gains(k_lim[j] if not unstable[j] else fallback, n_gains,
                       [k for k, _ in breaks])
        loci = _lti.root_locus_loci(unit, gains)
        gain_rows.append(gains)
        loci_rows.append(loci)
        if not unstable[j]:
            k_cross[j] = _crossing(gains, loci)
        if k_i is not None:
            marked.append(_lti.closed_loop_poles(
                _lti.loop_from_coefficients(a2, a1, v["b0"][j], k_i)))
    width = max(len(g) for g in gain_rows)
    gains = np.array([np.pad(g, (0, width - len(g)), mode="edge") for g in gain_rows])
    loci = np.array([np.pad(lc, ((0, width - len(lc)), (0, 0)), mode="edge") for lc in loci_rows])
    return RootLocusSweep(theta, gains, loci, k_lim, k_cross, unstable,
                          None if k_i is None else float(k_i),
                          np.array(marked) if k_i is not None else None, params.identity(),
                          params.pressure.gain_scale, breakaway, crossings)
