"""Settings and requirement records for the tuning, frozen and self-checking."""

import math
from dataclasses import dataclass

from ...symbolic.errors import check_choice, check_count, check_interval, check_range
from ...symbolic.params import check_requirements
from ...symbolic.results import Result

__all__ = ["Requirements", "TuningDomain", "OptimiserSettings", "OBJECTIVES", "DOMAIN_KINDS"]

#: What ``choose_integral_gain`` optimises.
OBJECTIVES = ("max-gain", "max-decay")
#: The second axis of a tuning domain.
DOMAIN_KINDS = ("inertia", "payload")


@dataclass(frozen=True)
class Requirements(Result):
    """What the loop must satisfy at every point of the domain.

    Attributes
    ----------
    gain_margin : float
        Gain margin, a ratio >= 1 (2 is 6 dB) [-].
    phase_margin_deg : float
        Phase margin, in [0, 90) [deg].
    damping_min : float
        Damping ratio of the least-damped pole, in [0, 1) [-].
    decay_rate_min : float
        Decay rate -max Re(pole), >= 0 [1/s].
    """

    gain_margin: float = 2.0
    phase_margin_deg: float = 30.0
    damping_min: float = 0.0
    decay_rate_min: float = 0.0

    def __post_init__(self):
        check_requirements(*self.vector())

    @classmethod
    def from_params(cls, params, *, gain_margin=None, phase_margin_deg=None, damping_min=None,
                    decay_rate_min=None):
        """The requirements of ``params.tuning``, each replaced where an argument is given.

        Parameters
        ----------
        params : ActuatorParams
            The actuator, whose ``[tuning]`` section gives the defaults.
        gain_margin : float, optional
            Gain margin, a ratio [-].
        phase_margin_deg : float, optional
            Phase margin [deg].
        damping_min : float, optional
            Damping ratio [-].
        decay_rate_min : float, optional
            Decay rate [1/s].

        Returns
        -------
        Requirements
        """
        given = {"gain_margin": gain_margin, "phase_margin_deg": phase_margin_deg,
                 "damping_min": damping_min, "decay_rate_min": decay_rate_min}
        t = params.tuning
        return cls(**{k: getattr(t, k) if v is None else v for k, v in given.items()})

    def vector(self):
        """(G, P, ζ, α) as the model's ``requirements`` input."""
        return (self.gain_margin, self.phase_margin_deg, self.damping_min, self.decay_rate_min)

    def to_dict(self):
        """Plain dict with units in the keys."""
        return {"gain_margin": self.gain_margin,
                "gain_margin_db": 20 * math.log10(self.gain_margin),
                "phase_margin_deg": self.phase_margin_deg, "damping_min": self.damping_min,
                "decay_rate_min": self.decay_rate_min}


@dataclass(frozen=True)
class TuningDomain(Result):
    """Operating points the gain must be safe for: θ range × inertia or tip-payload range.

    Attributes
    ----------
    theta_lo, theta_hi : float
        Joint range [rad].
    kind : str
        ``"inertia"`` (link inertia varies, gravity at the nominal mass) or ``"payload"``
        (tip load at payload.distance: inertia and gravity both grow).
    y_lo, y_hi : float
        Range of the inertia [kg m^2] or of the payload [kg].
    notes : tuple of str
        Defaults that were fitted to the actuator, and what was used instead.
    """

    theta_lo: float
    theta_hi: float
    kind: str
    y_lo: float
    y_hi: float
    notes: tuple = ()

    def __post_init__(self):
        check_choice("kind", self.kind, DOMAIN_KINDS)
        check_interval("theta range", math.degrees(self.theta_lo), math.degrees(self.theta_hi),
                       "deg")
        if self.y_hi != self.y_lo:  # a single inertia or payload is a valid domain
            check_interval(f"{self.kind} range", self.y_lo, self.y_hi,
                           "kg m^2" if self.kind == "inertia" else "kg")

    @property
    def vary_name(self):
        """The parameter entry the second axis replaces."""
        return "inertia" if self.kind == "inertia" else "payload_mass"

    def to_dict(self):
        """Plain dict with units in the keys."""
        out = {"theta_min_deg": math.degrees(self.theta_lo),
               "theta_max_deg": math.degrees(self.theta_hi), "kind": self.kind}
        if self.kind == "inertia":
            out.update(inertia_min=self.y_lo, inertia_max=self.y_hi)
        else:
            out.update(payload_min=self.y_lo, payload_max=self.y_hi)
        out["notes"] = list(self.notes)
        return out


@dataclass(frozen=True)
class OptimiserSettings(Result):
    """Resolution and tolerances of ``choose_integral_gain``.

    Attributes
    ----------
    n_theta, n_y : int
        Coarse search grid (angles × second axis).
    n_starts : int
        Local refinements started from the best grid minima of each bound.
    verify_points : int
        Dense verification grid: closed-form margins and AD-Jacobian poles (>= 10^4 points).
    cross_check_points : int
        Of those, the points python-control's ``stability_margins`` re-checks (the corners
        and the tightest points of every requirement among them).
    ipopt_tol : float
        IPOPT convergence tolerance [-].
    log_gain_tol : float
        Tolerance in log k of the max-decay outer search [-].
    """

    n_theta: int = 41
    n_y: int = 9
    n_starts: int = 3
    verify_points: int = 10_000
    cross_check_points: int = 200
    ipopt_tol: float = 1e-12
    log_gain_tol: float = 1e-9

    def __post_init__(self):
        for name in ("n_theta", "n_y", "n_starts", "verify_points", "cross_check_points"):
            check_count(name, getattr(self, name))
        check_range("ipopt_tol", self.ipopt_tol, 0.0, 1e-3, "", lo_open=True)
        check_range("log_gain_tol", self.log_gain_tol, 0.0, 1.0, "", lo_open=True)
