"""Settings and requirement records for the tuning, frozen and self-checking."""

import math
from dataclasses import dataclass

from ..symbolic import PhysicalRangeError
from ..symbolic.errors import _check_range, _fmt

__all__ = ["Requirements", "TuningDomain", "OptimiserSettings", "OBJECTIVES"]

OBJECTIVES = ("max-gain", "max-decay")


@dataclass(frozen=True)
class Requirements:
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
        _check_range("gain_margin", self.gain_margin, 1.0, None, "",
                     hint="a ratio: 1 is the stability limit, 2 is 6 dB")
        _check_range("phase_margin_deg", self.phase_margin_deg, 0.0, 90.0, "deg",
                     hi_open=True, hint="this loop's phase margin is always below 90 deg")
        _check_range("damping_min", self.damping_min, 0.0, 1.0, "", hi_open=True)
        _check_range("decay_rate_min", self.decay_rate_min, 0.0, None, "1/s")

    def vector(self):
        """(G, P, ζ, α) as the model's ``requirements`` input."""
        return (self.gain_margin, self.phase_margin_deg, self.damping_min, self.decay_rate_min)

    def as_dict(self):
        """Plain dict with units in the keys."""
        return {"gain_margin": self.gain_margin,
                "gain_margin_db": 20 * math.log10(self.gain_margin),
                "phase_margin_deg": self.phase_margin_deg, "damping_min": self.damping_min,
                "decay_rate_min": self.decay_rate_min}


@dataclass(frozen=True)
class TuningDomain:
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
    """

    theta_lo: float
    theta_hi: float
    kind: str
    y_lo: float
    y_hi: float

    def __post_init__(self):
        if self.kind not in ("inertia", "payload"):
            raise PhysicalRangeError(f"domain kind={self.kind!r} must be 'inertia' or 'payload'")
        if not self.theta_lo < self.theta_hi:
            raise PhysicalRangeError(
                f"theta range [{_fmt(math.degrees(self.theta_lo))}, "
                f"{_fmt(math.degrees(self.theta_hi))}] deg is empty or inverted")
        if not self.y_lo <= self.y_hi:
            raise PhysicalRangeError(f"{self.kind} range [{_fmt(self.y_lo)}, {_fmt(self.y_hi)}] "
                                     f"is inverted")

    @property
    def vary_name(self):
        """The parameter entry the second axis replaces."""
        return "inertia" if self.kind == "inertia" else "payload_mass"

    def as_dict(self):
        """Plain dict with units in the keys."""
        out = {"theta_min_deg": math.degrees(self.theta_lo),
               "theta_max_deg": math.degrees(self.theta_hi), "kind": self.kind}
        if self.kind == "inertia":
            out.update(inertia_min=self.y_lo, inertia_max=self.y_hi)
        else:
            out.update(payload_min=self.y_lo, payload_max=self.y_hi)
        return out


@dataclass(frozen=True)
class OptimiserSettings:
    """Resolution and tolerances of ``choose_integral_gain``.

    Attributes
    ----------
    n_theta, n_y : int
        Coarse search grid (angles × second axis).
    n_starts : int
        Local refinements started from the best grid minima of each bound.
    verify_theta, verify_y : int
        Independent python-control verification grid (>= 2000 points by default).
    ipopt_tol : float
        IPOPT convergence tolerance [-].
    golden_iterations : int
        Golden-section steps of the max-decay outer search.
    """

    n_theta: int = 41
    n_y: int = 9
    n_starts: int = 3
    verify_theta: int = 71
    verify_y: int = 31
    ipopt_tol: float = 1e-12
    golden_iterations: int = 60

    def __post_init__(self):
        for name in ("n_theta", "n_y", "n_starts", "verify_theta", "verify_y",
                     "golden_iterations"):
            if getattr(self, name) < 1:
                raise PhysicalRangeError(f"{name}={getattr(self, name)} must be at least 1")
        _check_range("ipopt_tol", self.ipopt_tol, 0.0, 1e-3, "", lo_open=True)
