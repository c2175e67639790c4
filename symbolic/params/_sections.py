"""The sections of a parameter set: frozen dataclasses that check themselves against the schema."""

import math
from dataclasses import InitVar, dataclass
from typing import Any

from ..errors import ConfigError, PhysicalRangeError, check_range, format_value
from ..results import GainScale
from ._schema import INTEGRATORS, PARAMETERS, mckibben_limits

__all__ = ["Geometry", "Muscle", "Dynamics", "Payload", "TuningDefaults", "Pressure",
           "Controller", "check_requirements", "check_field"]


def check_field(section: str, name: str, value: Any) -> Any:
    """Check one value of a section against its schema row.

    Parameters
    ----------
    section : str
        The section's name in messages (``"biceps"``; a muscle built outside a parameter set
        is checked as a biceps).
    name : str
        The key in the section.
    value : float, array_like or str
        The value [the row's unit].

    Returns
    -------
    float, ndarray or str
    """
    row = PARAMETERS.get(f"{section}.{name}") or PARAMETERS[f"biceps.{name}"]
    return row.check(value, f"{section}.{name}")


@dataclass(frozen=True)
class Geometry:
    """Joint geometry (docs/model.md, paper eq. 1-2).

    Attributes
    ----------
    a : float
        Joint centre E to the biceps origin A on the arm [m].
    b : float
        Joint centre E to the biceps insertion B on the forearm [m].
    r : float
        Triceps tendon radius at the joint [m].
    h_a : float
        Offset of the biceps origin A off the arm's line, towards flexion;
        ``abs(h_a) < a`` [m].
    h_b : float
        Offset of the biceps insertion B off the forearm's line, towards flexion;
        ``abs(h_b) < b`` [m].
    """

    a: float
    b: float
    r: float
    h_a: float = 0.0
    h_b: float = 0.0
    section: InitVar[str] = "geometry"

    def __post_init__(self, section):
        for name in ("a", "b", "r", "h_a", "h_b"):
            check_field(section, name, getattr(self, name))
        for offset, length in (("h_a", "a"), ("h_b", "b")):
            h, ell = getattr(self, offset), getattr(self, length)
            if abs(h) >= ell:
                raise PhysicalRangeError(
                    f"{section}.{offset}={format_value(h)} m is outside (-{section}.{length}, "
                    f"{section}.{length}) = ({format_value(-ell)}, {format_value(ell)}) m: the "
                    f"offset of an attachment off its link must be shorter than the link's "
                    f"length to it")
        lever = self.a * self.h_b + self.b * self.h_a
        if lever < 0:
            raise PhysicalRangeError(
                f"{section}.h_a={format_value(self.h_a)} m, "
                f"{section}.h_b={format_value(self.h_b)} m "
                f"put the biceps line behind the joint at full extension: a·h_b + b·h_a = "
                f"{format_value(lever)} m^2 must be >= 0 (the biceps would extend the joint)")


@dataclass(frozen=True)
class Muscle:
    """Static force law of one artificial muscle: the paper's linear law
    F = u F_max (1 - ε/ε_max), or the McKibben (Tondu-Lopez) law
    F = π r0² P [α (1 - k ε)² - β], α = 3/tan² α0, β = 1/sin² α0 (docs/model.md).

    Attributes
    ----------
    l0 : float
        Initial active length [m].
    f_max : float or None
        Linear law: maximum force at zero contraction and full activation; derived (None
        here) for the McKibben law [N].
    eps_max : float or None
        Linear law: maximum contraction ratio, in (0, 1); derived for the McKibben law [-].
    count : float
        Identical muscles in parallel (the rig's two lateral triceps): the forces scale with
        it; a whole number from 1 [-].
    viscous : float
        Viscous coefficient c of the whole section along its length, F = c dL/dt; it adds
        c d(θ)² (biceps) or c r² (triceps) to the joint's damping [N s/m].
    law : str
        ``"linear"`` (the paper's) or ``"mckibben"``.
    r0 : float or None
        McKibben law: initial radius of the muscle [m].
    alpha0_deg : float or None
        McKibben law: initial braid angle, below the neutral 54.74 deg [deg].
    k_end : float
        McKibben law: end-effect factor, >= 1 [-].
    dry_friction : float or None
        Dry friction force of one muscle at P_max, proportional to its pressure (the braid's
        friction); it acts through the muscle's moment arm against the motion. None: none [N].
    """

    l0: float
    f_max: float | None = None
    eps_max: float | None = None
    count: float = 1
    viscous: float = 0.0
    law: str = "linear"
    r0: float | None = None
    alpha0_deg: float | None = None
    k_end: float = 1.0
    dry_friction: float | None = None
    section: InitVar[str] = "muscle"

    @property
    def contraction_max(self) -> float:
        """ε where the force vanishes: ``eps_max``, or McKibben's derived one
        (``mckibben_limits``) [-]."""
        if self.law == "linear":
            assert self.eps_max is not None  # __post_init__ requires it for this law
            return self.eps_max
        return self._mckibben(0.0)[0]

    def force_max(self, p_max_bar: float | None) -> float:
        """One muscle's force at zero contraction and full pressure [N].

        Parameters
        ----------
        p_max_bar : float or None
            Pressure at u = 1; needed by the McKibben law only [bar].

        Returns
        -------
        float
        """
        if self.law == "linear":
            assert self.f_max is not None  # __post_init__ requires it for this law
            return self.f_max
        if p_max_bar is None:
            raise ConfigError("the McKibben law needs pressure.p_max_bar (bar)")
        return self._mckibben(p_max_bar * 1e5)[1]

    def _mckibben(self, pressure):
        """(ε_max, F_max) of the McKibben law at a pressure [Pa]."""
        assert self.alpha0_deg is not None and self.r0 is not None  # required for this law
        return mckibben_limits(math.radians(self.alpha0_deg), self.k_end, self.r0, pressure)

    def __post_init__(self, section):
        check_field(section, "law", self.law)
        self._check_law(section)
        for name in ("count", "viscous", "l0"):
            check_field(section, name, getattr(self, name))
        if self.dry_friction is not None:
            check_field(section, "dry_friction", self.dry_friction)

    def _check_law(self, section):
        given = {k: getattr(self, k) is not None for k in ("f_max", "eps_max", "r0", "alpha0_deg")}
        needs, derived = ((("f_max", "eps_max"), ("r0", "alpha0_deg")) if self.law == "linear"
                          else (("r0", "alpha0_deg"), ("f_max", "eps_max")))
        for key in needs:
            if not given[key]:
                raise ConfigError(f"key {section}.{key} is missing (law = \"{self.law}\" needs "
                                  f"{' and '.join(needs)})")
        for key in derived:
            if given[key]:
                raise ConfigError(f"{section}.{key} is not used by law = \"{self.law}\""
                                  + ("; the McKibben law derives it, leave it out"
                                     if self.law == "mckibben" else ""))
        for name in needs + (("k_end",) if self.law == "mckibben" else ()):
            check_field(section, name, getattr(self, name))


@dataclass(frozen=True)
class Dynamics:
    """Mobile link dynamics and gravity.

    Attributes
    ----------
    inertia : float
        Inertia of the mobile link about the joint [kg m^2].
    viscous : float
        Viscous friction coefficient f_v [N m s/rad].
    mass : float
        Mass of the mobile link, for gravity [kg].
    l_g : float
        Joint to the link's centre of mass [m].
    gravity : float
        Gravitational acceleration; 0 turns gravity off [m/s^2].
    mount_deg : float
        Mounting angle φ: 0 = the forearm hangs down at θ = 0, 90 = horizontal [deg].
    coulomb : float or None
        The joint's own Coulomb friction torque τ_C0; None: none [N m].
    stiction : float or None
        The joint's static friction torque, >= ``coulomb``; the ratio stiction/coulomb scales
        the muscles' dry friction too. None: ``coulomb`` (no stiction peak) [N m].
    stribeck_speed : float or None
        ω_s of the Stribeck curve exp(-(ω/ω_s)²); needed when ``stiction`` > ``coulomb``
        [rad/s].
    """

    inertia: float
    viscous: float
    mass: float
    l_g: float
    gravity: float = 9.81
    mount_deg: float = 0.0
    coulomb: float | None = None
    stiction: float | None = None
    stribeck_speed: float | None = None
    section: InitVar[str] = "dynamics"

    def __post_init__(self, section):
        for name in ("inertia", "viscous", "mass", "l_g", "gravity", "mount_deg", "coulomb",
                     "stiction", "stribeck_speed"):
            if getattr(self, name) is not None:
                check_field(section, name, getattr(self, name))
        coulomb = self.coulomb or 0.0
        if self.stiction is not None and self.stiction < coulomb:
            raise PhysicalRangeError(
                f"{section}.stiction={format_value(self.stiction)} N m is below "
                f"{section}.coulomb={format_value(coulomb)} N m: the static friction is at "
                f"least the Coulomb level", arguments=(f"{section}.stiction",))
        if self.stiction and not coulomb:
            raise PhysicalRangeError(
                f"{section}.stiction={format_value(self.stiction)} N m needs {section}.coulomb "
                f"> 0 N m: the stiction is the ratio stiction/coulomb of the Coulomb level, for "
                f"the joint's and the muscles' friction alike", arguments=(f"{section}.coulomb",))
        if self.stiction_ratio > 1 and self.stribeck_speed is None:
            raise ConfigError(f"key {section}.stribeck_speed is missing ({section}.stiction > "
                              f"{section}.coulomb needs it: the speed over which the friction "
                              f"falls from the one to the other, rad/s)")

    @property
    def stiction_ratio(self) -> float:
        """σ = stiction/coulomb, >= 1; 1 without a stiction peak [-]."""
        if not self.coulomb or self.stiction is None:
            return 1.0
        return self.stiction / self.coulomb


@dataclass(frozen=True)
class Payload:
    """Tip payload range for robustness studies.

    Attributes
    ----------
    mass_max : float
        Largest tip load considered; 0 means no payload study [kg].
    distance : float
        Joint to the payload's position on the forearm [m].
    """

    mass_max: float = 0.0
    distance: float = 0.5
    section: InitVar[str] = "payload"

    def __post_init__(self, section):
        check_field(section, "mass_max", self.mass_max)
        check_field(section, "distance", self.distance)


def check_requirements(gain_margin: float, phase_margin_deg: float, damping_min: float,
                       decay_rate_min: float, *, prefix: str = "") -> None:
    """The one check of the loop requirements, for ``[tuning]`` and ``Requirements`` alike.

    Parameters
    ----------
    gain_margin : float
        Gain margin, a ratio >= 1 (2 is 6 dB) [-].
    phase_margin_deg : float
        Phase margin, in [0, 90) [deg].
    damping_min : float
        Damping ratio of the least-damped pole, in [0, 1) [-].
    decay_rate_min : float
        Decay rate -max Re(pole), >= 0 [1/s].
    prefix : str
        Prepended to the names in messages, e.g. ``"tuning."``.

    Raises
    ------
    PhysicalRangeError
        Naming the first value out of range.
    """
    for name, value in (("gain_margin", gain_margin), ("phase_margin_deg", phase_margin_deg),
                        ("damping_min", damping_min), ("decay_rate_min", decay_rate_min)):
        PARAMETERS[f"tuning.{name}"].check(value, f"{prefix}{name}")


@dataclass(frozen=True)
class TuningDefaults:
    """Default domain and requirements for the integral-gain tuning.

    Attributes
    ----------
    theta_min_deg : float
        Lower end of the joint range to tune for [deg].
    theta_max_deg : float
        Upper end of the joint range to tune for [deg].
    inertia_max : float or None
        Largest inertia the loop must tolerate; None: ``INERTIA_FACTOR`` × the link's own
        inertia [kg m^2].
    gain_margin : float
        Required gain margin, as a ratio (2 = 6 dB) [-].
    phase_margin_deg : float
        Required phase margin [deg].
    damping_min : float
        Required damping ratio of the least-damped closed-loop pole [-].
    decay_rate_min : float
        Required decay rate, -max Re(pole) [1/s].
    """

    theta_min_deg: float = 20.0
    theta_max_deg: float = 140.0
    inertia_max: float | None = None
    gain_margin: float = 2.0
    phase_margin_deg: float = 30.0
    damping_min: float = 0.0
    decay_rate_min: float = 0.0
    section: InitVar[str] = "tuning"

    def __post_init__(self, section):
        check_field(section, "theta_min_deg", self.theta_min_deg)
        check_field(section, "theta_max_deg", self.theta_max_deg)
        if self.theta_max_deg <= self.theta_min_deg:
            raise PhysicalRangeError(
                f"{section}.theta_max_deg={format_value(self.theta_max_deg)} deg must be larger "
                f"than "
                f"{section}.theta_min_deg={format_value(self.theta_min_deg)} deg")
        if self.inertia_max is not None:
            check_field(section, "inertia_max", self.inertia_max)
        check_requirements(self.gain_margin, self.phase_margin_deg, self.damping_min,
                           self.decay_rate_min, prefix=f"{section}.")


@dataclass(frozen=True)
class Pressure:
    """How the pair is driven (docs/model.md, "Pressures").

    ``mode = "antagonistic"`` (the paper's): P_b = u P_max, P_t = (1 - u) P_max with the
    normalised control u in [0, 1]. ``mode = "co-contraction"``: P_b = P0 + ΔP,
    P_t = P0 - ΔP with the control ΔP in bar, abs(ΔP) <= min(P0, P_max - P0).

    Attributes
    ----------
    p_max_bar : float or None
        Largest pressure: the McKibben law and co-contraction need it; with it every gain
        is also given in bar/(rad s); None if unknown [bar].
    mode : str
        ``"antagonistic"`` or ``"co-contraction"``.
    p0_bar : float or None
        Co-contraction only: the pressure in both muscles at ΔP = 0, in (0, p_max_bar) [bar].
    """

    p_max_bar: float | None = None
    mode: str = "antagonistic"
    p0_bar: float | None = None
    section: InitVar[str] = "pressure"

    def __post_init__(self, section):
        check_field(section, "mode", self.mode)
        if self.p_max_bar is not None:
            check_field(section, "p_max_bar", self.p_max_bar)
        if self.mode == "antagonistic":
            if self.p0_bar is not None:
                raise ConfigError(f"{section}.p0_bar is used by mode = \"co-contraction\" "
                                  f"only; leave it out, or set {section}.mode = \"co-contraction\"")
            return
        if self.p_max_bar is None:
            raise ConfigError(f"{section}.mode = \"co-contraction\" needs {section}.p_max_bar "
                              f"(bar): the control ΔP is bounded by min(P0, P_max - P0)")
        if self.p0_bar is None:
            raise ConfigError(f"key {section}.p0_bar is missing (mode = \"co-contraction\" "
                              f"needs the pressure P0 of both muscles at ΔP = 0, bar)")
        check_range(f"{section}.p0_bar", self.p0_bar, 0.0, self.p_max_bar, "bar", lo_open=True,
                    hi_open=True, what=f"the range between 0 and {section}.p_max_bar",
                    hint="at P0 = 0 or P0 = P_max the control has no room: |ΔP| <= "
                         "min(P0, P_max - P0)")

    @property
    def cocontraction(self):
        """True for ``mode = "co-contraction"``."""
        return self.mode == "co-contraction"

    @property
    def control_range(self):
        """(lowest, highest) control: (0, 1) antagonistic, ±min(P0, P_max - P0) bar
        co-contraction."""
        if not self.cocontraction:
            return 0.0, 1.0
        half = min(self.p0_bar, self.p_max_bar - self.p0_bar)
        return -half, half

    @property
    def control_unit(self):
        """The control's unit: ``"-"`` (normalised u) or ``"bar"`` (ΔP)."""
        return "bar" if self.cocontraction else "-"

    @property
    def control_name(self):
        """The control's symbol in messages: ``"u"`` or ``"ΔP"``."""
        return "ΔP" if self.cocontraction else "u"

    @property
    def gain_scale(self):
        """How k_I reads: its unit and its value in bar/(rad s) per unit of k_I."""
        if self.cocontraction:
            return GainScale("bar/(rad s)", 1.0)
        return GainScale("1/(rad s)", self.p_max_bar)

    def check_control(self, name, value):
        """Check controls against ``control_range``.

        Parameters
        ----------
        name : str
            The name in messages.
        value : float or array_like
            Controls [``control_unit``].

        Returns
        -------
        float or ndarray
        """
        lo, hi = self.control_range
        what = ("the activation range" if not self.cocontraction else
                "the control range ±min(p0_bar, p_max_bar - p0_bar)")
        return check_range(name, value, lo, hi, "" if not self.cocontraction else "bar",
                           what=what)


@dataclass(frozen=True)
class Controller:
    """The integral controller as it runs on the rig (docs/model.md, "The sampled loop").

    Without ``sample_time`` the controller is continuous and instantaneous, as in the paper;
    with it, every command analyses and simulates the sampled loop too.

    Attributes
    ----------
    sample_time : float or None
        The controller's period Ts, zero-order hold; None: continuous [s].
    delay : float or None
        Transport delay in the control path, any fraction of Ts; None: none [s].
    valve_tau : float or None
        Time constant of the pressure valve's first-order lag; None: none [s].
    integrator : str or None
        ``"euler"`` (u[n+1] = u[n] + Ts k_I e[n], the default) or ``"tustin"``.
    """

    sample_time: float | None = None
    delay: float | None = None
    valve_tau: float | None = None
    integrator: str | None = None
    section: InitVar[str] = "controller"

    def __post_init__(self, section):
        for key in ("sample_time", "delay", "valve_tau", "integrator"):
            if getattr(self, key) is not None:
                check_field(section, key, getattr(self, key))
        if self.sample_time is None and (self.delay or self.valve_tau
                                         or self.integrator is not None):
            raise ConfigError(f"{section}.delay, valve_tau and integrator describe the sampled "
                              f"loop: set {section}.sample_time (s) too")

    @property
    def sampled(self):
        """True when the controller has a sample time."""
        return self.sample_time is not None

    def summary(self) -> dict[str, Any]:
        """``{"sample_time_s", "delay_s", "valve_tau_s", "integrator"}``, the unset ones as
        their defaults.

        Returns
        -------
        dict
        """
        return {"sample_time_s": self.sample_time, "delay_s": self.delay or 0.0,
                "valve_tau_s": self.valve_tau or 0.0,
                "integrator": self.integrator or INTEGRATORS[0]}

    def describe(self) -> str:
        """One line: ``Ts = 0.01 s (euler), delay 0 s, valve lag 0 s``.

        Returns
        -------
        str
        """
        d = self.summary()
        return (f"Ts = {d['sample_time_s']:g} s ({d['integrator']}), delay {d['delay_s']:g} s, "
                f"valve lag {d['valve_tau_s']:g} s")

    def loop(self) -> dict[str, Any]:
        """Which loop a command analyses: ``{"kind": "continuous"}``, or ``{"kind":
        "sampled"}`` with ``summary()``'s fields.

        Returns
        -------
        dict
        """
        return {"kind": "sampled", **self.summary()} if self.sampled else {"kind": "continuous"}

    def loop_line(self) -> str:
        """The first line of a command that analyses the loop: which loop it is.

        Returns
        -------
        str
        """
        if not self.sampled:
            return "loop: continuous (no sampling, delay or valve lag)"
        return f"loop: sampled, {self.describe()}"


