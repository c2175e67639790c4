"""Physical parameters as frozen, validated dataclasses; TOML configs, presets and overrides."""

import dataclasses
import functools
import hashlib
import math
import tomllib
from dataclasses import InitVar, dataclass, field, fields

import numpy as np

from .results import GainScale
from .errors import ConfigError, PhysicalRangeError, check_choice, check_range, did_you_mean, \
    format_value

__all__ = [
    "Geometry",
    "Muscle",
    "Dynamics",
    "Payload",
    "TuningDefaults",
    "Pressure",
    "Controller",
    "INTEGRATORS",
    "MUSCLE_LAWS",
    "PRESSURE_MODES",
    "NEUTRAL_BRAID_DEG",
    "ActuatorParams",
    "PARAM_NAMES",
    "PRESETS",
    "DEFAULT_PRESET",
    "preset",
    "preset_descriptions",
    "load_config",
    "resolve_params",
    "apply_overrides",
    "params_from_dict",
    "to_toml",
    "fitted_toml",
    "check_requirements",
    "check_parameter",
    "LIMITS",
    "INERTIA_FACTOR",
    "TOML_PARAMS",
]

#: Order of the entries of the numeric parameter vector ``ActuatorParams.vector()``.
#: ``payload_mass`` is the tip load currently carried [kg] (0 for the nominal link),
#: ``mount`` is the mounting angle φ [rad].
PARAM_NAMES = (
    "a", "b", "r",
    "l0_b", "f_max_b", "eps_max_b",
    "l0_t", "f_max_t", "eps_max_t",
    "inertia", "viscous", "mass", "l_g", "gravity", "mount",
    "payload_mass", "payload_distance",
    "h_a", "h_b", "count_b", "count_t", "viscous_b", "viscous_t",
    "law_b", "r0_b", "alpha0_b", "k_end_b", "law_t", "r0_t", "alpha0_t", "k_end_t", "p_max",
    "cocontraction", "p0",
)


#: The TOML names of the entries of ``PARAM_NAMES``: ``section.key`` -> (entry, factor from
#: the TOML unit to SI): what ``ActuatorModel.evaluate(vary=...)`` also accepts.
TOML_PARAMS = {
    "geometry.a": ("a", 1.0), "geometry.b": ("b", 1.0), "geometry.r": ("r", 1.0),
    "biceps.l0": ("l0_b", 1.0), "biceps.f_max": ("f_max_b", 1.0),
    "biceps.eps_max": ("eps_max_b", 1.0), "triceps.l0": ("l0_t", 1.0),
    "triceps.f_max": ("f_max_t", 1.0), "triceps.eps_max": ("eps_max_t", 1.0),
    "dynamics.inertia": ("inertia", 1.0), "dynamics.viscous": ("viscous", 1.0),
    "dynamics.mass": ("mass", 1.0), "dynamics.l_g": ("l_g", 1.0),
    "dynamics.gravity": ("gravity", 1.0), "dynamics.mount_deg": ("mount", math.pi / 180),
    "payload.distance": ("payload_distance", 1.0),
    "geometry.h_a": ("h_a", 1.0), "geometry.h_b": ("h_b", 1.0),
    "biceps.count": ("count_b", 1.0), "triceps.count": ("count_t", 1.0),
    "biceps.viscous": ("viscous_b", 1.0), "triceps.viscous": ("viscous_t", 1.0),
    "pressure.p0_bar": ("p0", 1e5),
    "biceps.r0": ("r0_b", 1.0), "triceps.r0": ("r0_t", 1.0),
    "biceps.k_end": ("k_end_b", 1.0), "triceps.k_end": ("k_end_t", 1.0),
}

#: Without ``tuning.inertia_max``, the loop is tuned for inertias up to this multiple of the
#: link's own (5: the paper's +400 % load experiment).
INERTIA_FACTOR = 5.0

#: The range kitune accepts for each parameter: key -> (low, high, unit, low end open).
#: Wide enough for any joint of this kind, narrow enough that no number in the model
#: overflows or underflows double precision.
LIMITS = {
    "a": (1e-4, 10.0, "m", False), "b": (1e-4, 10.0, "m", False),
    "r": (1e-4, 1.0, "m", False), "l0": (1e-4, 10.0, "m", False),
    "f_max": (1e-3, 1e6, "N", False),
    "inertia": (1e-6, 1e4, "kg m^2", False), "viscous": (1e-6, 1e6, "N m s/rad", False),
    "mass": (0.0, 1e3, "kg", False), "l_g": (0.0, 10.0, "m", False),
    "gravity": (0.0, 100.0, "m/s^2", False), "mount_deg": (-180.0, 180.0, "deg", False),
    "mass_max": (0.0, 1e3, "kg", False), "distance": (0.0, 10.0, "m", True),
    "inertia_max": (1e-6, 1e4, "kg m^2", False), "p_max_bar": (0.0, 1e3, "bar", True),
    "k_i": (1e-12, 1e12, "1/(rad s)", False),
    "h_a": (-0.5, 0.5, "m", False), "h_b": (-0.5, 0.5, "m", False),
    "count": (1.0, 100.0, "-", False), "muscle_viscous": (0.0, 1e5, "N s/m", False),
    "r0": (1e-4, 0.1, "m", False),
}
#: The muscle force laws.
MUSCLE_LAWS = ("linear", "mckibben")
#: The two drives of the pair.
PRESSURE_MODES = ("antagonistic", "co-contraction")
#: How the rig's computer integrates the error (``[controller] integrator``).
INTEGRATORS = ("euler", "tustin")
#: The braid angle at which a McKibben muscle neither contracts nor extends, atan(sqrt 2).
NEUTRAL_BRAID_DEG = math.degrees(math.atan(math.sqrt(2.0)))


def check_parameter(name, value, key=None):
    """Check a value against its entry of ``LIMITS``.

    Parameters
    ----------
    name : str
        The name in messages, e.g. ``"geometry.a"`` or ``"--k-i"``.
    value : float or array_like
        The value [the unit of ``LIMITS[key]``].
    key : str, optional
        The entry of ``LIMITS``; default the part of ``name`` after the last dot.

    Returns
    -------
    float or ndarray
    """
    lo, hi, unit, lo_open = LIMITS[key or name.rsplit(".", 1)[-1]]
    return check_range(name, value, lo, hi, unit, lo_open=lo_open,
                       what="the range kitune accepts", positive=0 < lo <= 1e-3)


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
        Offset of the biceps origin A off the arm's line, towards flexion [m].
    h_b : float
        Offset of the biceps insertion B off the forearm's line, towards flexion [m].
    """

    a: float
    b: float
    r: float
    h_a: float = 0.0
    h_b: float = 0.0
    section: InitVar[str] = "geometry"

    def __post_init__(self, section):
        for name in ("a", "b", "r", "h_a", "h_b"):
            check_parameter(f"{section}.{name}", getattr(self, name))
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
    section: InitVar[str] = "muscle"

    @property
    def braid(self):
        """(α, β) = (3/tan² α0, 1/sin² α0) of the McKibben law [-]."""
        a0 = math.radians(self.alpha0_deg)
        return 3.0 / math.tan(a0)**2, 1.0 / math.sin(a0)**2

    @property
    def contraction_max(self):
        """ε where the force vanishes: ``eps_max``, or (1 - sqrt(β/α))/k for McKibben [-]."""
        if self.law == "linear":
            return self.eps_max
        alpha, beta = self.braid
        return (1.0 - math.sqrt(beta / alpha)) / self.k_end

    def force_max(self, p_max_bar):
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
            return self.f_max
        alpha, beta = self.braid
        return math.pi * self.r0**2 * p_max_bar * 1e5 * (alpha - beta)

    def __post_init__(self, section):
        check_choice(f"{section}.law", self.law, MUSCLE_LAWS)
        self._check_law(section)
        check_parameter(f"{section}.count", self.count)
        if self.count != int(self.count):
            raise PhysicalRangeError(f"{section}.count={format_value(self.count)} must be a whole "
                                     f"number of muscles, from 1")
        check_parameter(f"{section}.viscous", self.viscous, "muscle_viscous")
        check_parameter(f"{section}.l0", self.l0)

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
        if self.law == "linear":
            check_parameter(f"{section}.f_max", self.f_max)
            check_range(f"{section}.eps_max", self.eps_max, 0.0, 1.0, "", lo_open=True,
                        hi_open=True)
            return
        check_parameter(f"{section}.r0", self.r0)
        check_range(f"{section}.alpha0_deg", self.alpha0_deg, 0.0, NEUTRAL_BRAID_DEG, "deg",
                    lo_open=True, hi_open=True, what="the braid angles that contract",
                    hint="at the neutral angle 54.74 deg a McKibben muscle cannot contract")
        check_range(f"{section}.k_end", self.k_end, 1.0, 10.0, "",
                    hint="the end-effect factor k >= 1; 1 is the Chou-Hannaford law")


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
    """

    inertia: float
    viscous: float
    mass: float
    l_g: float
    gravity: float = 9.81
    mount_deg: float = 0.0
    section: InitVar[str] = "dynamics"

    def __post_init__(self, section):
        check_parameter(f"{section}.inertia", self.inertia)
        check_parameter(f"{section}.viscous", self.viscous)
        for name in ("mass", "l_g", "gravity", "mount_deg"):
            check_parameter(f"{section}.{name}", getattr(self, name))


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
        check_parameter(f"{section}.mass_max", self.mass_max)
        check_parameter(f"{section}.distance", self.distance)


def _law_entries(muscle):
    """(law flag, r0 [m], α0 [rad], k) of a muscle for the parameter vector; finite stand-ins
    for the linear law, whose McKibben branch the graph computes but never selects."""
    if muscle.law == "linear":
        return 0.0, 0.0, 0.5, 1.0
    return 1.0, muscle.r0, math.radians(muscle.alpha0_deg), muscle.k_end


def check_requirements(gain_margin, phase_margin_deg, damping_min, decay_rate_min, *,
                       prefix=""):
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
    check_range(f"{prefix}gain_margin", gain_margin, 1.0, None, "",
                hint="a ratio: 1 is the stability limit, 2 is 6 dB")
    check_range(f"{prefix}phase_margin_deg", phase_margin_deg, 0.0, 90.0, "deg", hi_open=True,
                hint="this loop's phase margin is always below 90 deg")
    check_range(f"{prefix}damping_min", damping_min, 0.0, 1.0, "", hi_open=True)
    check_range(f"{prefix}decay_rate_min", decay_rate_min, 0.0, None, "1/s")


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
        check_range(f"{section}.theta_min_deg", self.theta_min_deg, 0.0, 180.0, "deg")
        check_range(f"{section}.theta_max_deg", self.theta_max_deg, 0.0, 180.0, "deg")
        if self.theta_max_deg <= self.theta_min_deg:
            raise PhysicalRangeError(
                f"{section}.theta_max_deg={format_value(self.theta_max_deg)} deg must be larger "
                f"than "
                f"{section}.theta_min_deg={format_value(self.theta_min_deg)} deg")
        if self.inertia_max is not None:
            check_parameter(f"{section}.inertia_max", self.inertia_max)
        check_requirements(self.gain_margin, self.phase_margin_deg, self.damping_min,
                           self.decay_rate_min, prefix=f"{section}.")


@dataclass(frozen=True)
class Pressure:
    """How the pair is driven (docs/model.md, "Pressures").

    ``mode = "antagonistic"`` (the paper's): P_b = u P_max, P_t = (1 - u) P_max with the
    normalised control u in [0, 1]. ``mode = "co-contraction"``: P_b = P0 + ΔP,
    P_t = P0 - ΔP with the control ΔP in bar, |ΔP| <= min(P0, P_max - P0).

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
        check_choice(f"{section}.mode", self.mode, PRESSURE_MODES)
        if self.p_max_bar is not None:
            check_parameter(f"{section}.p_max_bar", self.p_max_bar)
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
        if self.sample_time is not None:
            check_range(f"{section}.sample_time", self.sample_time, 0.0, None, "s",
                        lo_open=True)
        for key in ("delay", "valve_tau"):
            if getattr(self, key) is not None:
                check_range(f"{section}.{key}", getattr(self, key), 0.0, None, "s")
        if self.integrator is not None:
            check_choice(f"{section}.integrator", self.integrator, INTEGRATORS)
        if self.sample_time is None and (self.delay or self.valve_tau
                                         or self.integrator is not None):
            raise ConfigError(f"{section}.delay, valve_tau and integrator describe the sampled "
                              f"loop: set {section}.sample_time (s) too")

    @property
    def sampled(self):
        """True when the controller has a sample time."""
        return self.sample_time is not None

    def summary(self):
        """``{"sample_time_s", "delay_s", "valve_tau_s", "integrator"}``, the unset ones as
        their defaults.

        Returns
        -------
        dict
        """
        return {"sample_time_s": self.sample_time, "delay_s": self.delay or 0.0,
                "valve_tau_s": self.valve_tau or 0.0,
                "integrator": self.integrator or INTEGRATORS[0]}

    def describe(self):
        """One line: ``Ts = 0.01 s (euler), delay 0 s, valve lag 0 s``.

        Returns
        -------
        str
        """
        d = self.summary()
        return (f"Ts = {d['sample_time_s']:g} s ({d['integrator']}), delay {d['delay_s']:g} s, "
                f"valve lag {d['valve_tau_s']:g} s")


_SECTIONS = {
    "geometry": Geometry,
    "biceps": Muscle,
    "triceps": Muscle,
    "dynamics": Dynamics,
    "payload": Payload,
    "tuning": TuningDefaults,
    "pressure": Pressure,
    "controller": Controller,
}
_OPTIONAL_SECTIONS = ("payload", "tuning", "pressure", "controller")
_TOP_KEYS = ("preset", "name")


@dataclass(frozen=True)
class ActuatorParams:
    """A complete, validated parameter set of one actuator.

    Attributes
    ----------
    geometry : Geometry
        Joint geometry.
    biceps : Muscle
        The flexor, from A on the arm to B on the forearm.
    triceps : Muscle
        The extensor, wrapped around the joint at radius r.
    dynamics : Dynamics
        Link inertia, friction and gravity.
    payload : Payload
        Tip payload range.
    tuning : TuningDefaults
        Defaults for the gain tuning.
    pressure : Pressure
        How the muscles are pressurised.
    controller : Controller
        The controller as it runs: continuous, or sampled with delay and valve lag.
    name : str
        Label of the actuator (preset name or config file).
    explicit : frozenset of str
        The ``section.key`` names the user wrote (in a config or with ``--set``), as opposed
        to those that came from a preset or a default: a command may adapt a default that
        does not fit the actuator, never a value the user wrote.
    """

    geometry: Geometry
    biceps: Muscle
    triceps: Muscle
    dynamics: Dynamics
    payload: Payload = field(default_factory=Payload)
    tuning: TuningDefaults = field(default_factory=TuningDefaults)
    pressure: Pressure = field(default_factory=Pressure)
    controller: Controller = field(default_factory=Controller)
    name: str = "custom"
    explicit: frozenset = field(default=frozenset(), compare=False, repr=False)

    def __post_init__(self):
        reach = self.geometry.a + self.geometry.b
        if self.biceps.l0 > reach:
            raise PhysicalRangeError(
                f"biceps.l0={format_value(self.biceps.l0)} m must not exceed "
                f"geometry.a + geometry.b = "
                f"{format_value(reach)} m (the muscle must fit between A and B at full extension)")
        for name in ("biceps", "triceps"):
            if getattr(self, name).law == "mckibben" and self.pressure.p_max_bar is None:
                raise ConfigError(f"{name}.law = \"mckibben\" needs pressure.p_max_bar (the "
                                  f"pressure at u = 1, bar): its force is proportional to it")

    def check_inertia(self, value, name="inertia"):
        """Check inertias against the link's own: a load can only add inertia.

        Parameters
        ----------
        value : float or array_like
            Inertias about the joint [kg m^2].
        name : str
            The argument's name as the caller spelled it, e.g. ``"--inertia-max"``.

        Returns
        -------
        float or ndarray
            ``value`` as floats.

        Raises
        ------
        PhysicalRangeError
            A value below ``dynamics.inertia`` or not finite.
        """
        values = check_range(name, value, 0.0, None, "kg m^2", lo_open=True)
        lo = self.dynamics.inertia
        below = np.atleast_1d(values) < lo * (1 - 1e-12)
        if below.any():
            v = np.atleast_1d(values)[np.flatnonzero(below)[0]]
            raise PhysicalRangeError(
                f"{name}={format_value(float(v))} kg m^2 is below the link's own inertia "
                f"dynamics.inertia={format_value(lo)} kg m^2 (a load can only add inertia)")
        return values

    def inertia_max(self):
        """The largest inertia to tune for, and a note when it is not ``tuning.inertia_max``.

        Without ``tuning.inertia_max``, or when a preset's value no longer fits because the
        link's own inertia was raised above it, ``INERTIA_FACTOR`` × ``dynamics.inertia``;
        a value the user wrote is returned as it is (and checked where it is used).

        Returns
        -------
        inertia_max : float
            [kg m^2].
        note : str or None
            What was used instead, and why.
        """
        link, given = self.dynamics.inertia, self.tuning.inertia_max
        default = INERTIA_FACTOR * link
        if given is None:
            return default, (f"tuning.inertia_max is not set: tuning for inertias up to "
                             f"{INERTIA_FACTOR:g} × dynamics.inertia = {format_value(default)} "
                             f"kg m^2")
        if given < link and "tuning.inertia_max" not in self.explicit:
            return default, (f"tuning.inertia_max={format_value(given)} kg m^2 (from the "
                             f"preset) is below dynamics.inertia={format_value(link)} kg m^2: "
                             f"using {INERTIA_FACTOR:g} × dynamics.inertia = "
                             f"{format_value(default)} kg m^2")
        return given, None

    def vector(self, *, payload_mass=0.0):
        """The numeric parameter vector, ordered as ``PARAM_NAMES``.

        Parameters
        ----------
        payload_mass : float
            Tip load carried [kg].

        Returns
        -------
        p : ndarray, shape (len(PARAM_NAMES),)
        """
        g, bi, tr, dy, pl = self.geometry, self.biceps, self.triceps, self.dynamics, self.payload
        p_max = self.pressure.p_max_bar
        return np.array([
            g.a, g.b, g.r,
            bi.l0, bi.force_max(p_max), bi.contraction_max,
            tr.l0, tr.force_max(p_max), tr.contraction_max,
            dy.inertia, dy.viscous, dy.mass, dy.l_g, dy.gravity, math.radians(dy.mount_deg),
            payload_mass, pl.distance,
            g.h_a, g.h_b, bi.count, tr.count, bi.viscous, tr.viscous,
            *_law_entries(bi), *_law_entries(tr), 0.0 if p_max is None else p_max * 1e5,
            float(self.pressure.cocontraction), (self.pressure.p0_bar or 0.0) * 1e5,
        ], dtype=float)

    @property
    def digest(self):
        """Twelve hex digits of SHA-256 over the parameters (the name left out): same digits,
        same actuator."""
        text = to_toml(self).split("\n", 1)[1]  # the TOML without its name line
        return hashlib.sha256(text.encode()).hexdigest()[:12]

    def identity(self):
        """``{"name", "digest"}``: what a saved result names its actuator by.

        Returns
        -------
        dict
        """
        return {"name": self.name, "digest": self.digest}

    def to_dict(self):
        """The parameter set as nested plain dicts, in the TOML schema (``name`` included);
        unset values and empty sections are left out, as ``to_toml`` leaves them out."""
        out = {"name": self.name}
        for section in _SECTIONS:
            obj = getattr(self, section)
            values = {f.name: getattr(obj, f.name) for f in fields(obj)
                      if getattr(obj, f.name) is not None}
            if isinstance(obj, Muscle) and obj.law == "linear":
                values.pop("k_end")  # a McKibben parameter
            if values:
                out[section] = values
        return out


_PAPER = "Bonnaud et al. 2015"
_MASS_NOTE = "link mass 0.5 kg at l_g 0.25 m assumed (the paper gives none)"
_PAYLOAD_NOTE = ("tip loads to 0.8 kg at 0.474 m (+100 % inertia per 0.2 kg, as in the paper); "
                 "tuned for inertias up to 0.225 kg m^2 (+400 %)")


def _paper_dict(b):
    muscle = {"l0": 0.5, "f_max": 1000.0, "eps_max": 0.25}
    return {
        "geometry": {"a": 0.5, "b": b, "r": 0.025},
        "biceps": dict(muscle),
        "triceps": dict(muscle),
        "dynamics": {"inertia": 0.045, "viscous": 100.0, "mass": 0.5, "l_g": 0.25,
                     "gravity": 9.81, "mount_deg": 0.0},
        "payload": {"mass_max": 0.8, "distance": 0.474},
        "tuning": {"theta_min_deg": 20.0, "theta_max_deg": 140.0, "inertia_max": 0.225,
                   "gain_margin": 2.0, "phase_margin_deg": 30.0},
    }


#: The rig's McKibben muscles: 2 cm² section, and a braid and end effect chosen so that one
#: muscle gives F(P_max, 0) = 1000 N and ε_max = 0.25 at P_max = 4 bar (the paper's linear
#: law's numbers): (α - β) π r0² P_max = 1000 N and (1 - sqrt(β/α))/k = 0.25.
RIG_MUSCLE = {"r0": math.sqrt(2e-4 / math.pi), "alpha0_deg": math.degrees(math.acos(math.sqrt(
    (1000.0 / (2e-4 * 4e5) + 1) / (1000.0 / (2e-4 * 4e5) + 3)))), "p_max_bar": 4.0}
RIG_MUSCLE["k_end"] = (1 - math.sqrt(1 / (3 * math.cos(math.radians(RIG_MUSCLE["alpha0_deg"]))**2))
                       ) / 0.25
#: The rig's measured reach [deg], which the attachment offsets reproduce.
RIG_REACH_DEG = 120.0


def _rig_offset(a, b, l0, eps_max, reach_deg):
    """The hooks' offset h = h_a = h_b that puts the biceps' full contraction at
    ``reach_deg``: CasADi's Newton rootfinder on ε_b(reach) - ε_max = 0 in h [m]."""
    import casadi as ca
    h = ca.SX.sym("h")
    th = math.radians(reach_deg)
    length2 = (a**2 + b**2 + 2 * a * b * math.cos(th)
               + 2 * h**2 - 2 * h**2 * math.cos(th) - 2 * (a + b) * h * math.sin(th))
    gap = ((a + b) - ca.sqrt(length2)) / l0 - eps_max   # L(0) = a + b when h_a = h_b
    solve = ca.rootfinder("rig_offset", "newton", ca.Function("gap", [h], [gap]),
                          {"abstol": 1e-14})
    return float(solve(0.01))


def _rig_dict():
    d = _paper_dict(0.07)
    mck = {k: RIG_MUSCLE[k] for k in ("r0", "alpha0_deg", "k_end")}
    d["biceps"] = {"l0": 0.5, "law": "mckibben", **mck, "viscous": 100.0}
    d["triceps"] = {"l0": 0.33, "law": "mckibben", **mck, "count": 2, "viscous": 100.0}
    h = _rig_offset(0.5, 0.07, 0.5, 0.25, RIG_REACH_DEG)
    d["geometry"].update(h_a=h, h_b=h)
    d["dynamics"]["viscous"] = 0.01
    d["pressure"] = {"p_max_bar": RIG_MUSCLE["p_max_bar"]}
    return d


#: Named presets: name -> (one-line description, a function giving the parameter dict in the
#: TOML schema; the rig's solves for its offsets, so it is built when first asked for).
PRESETS = {
    "bonnaud2015-fig4": (
        f"{_PAPER} Fig. 4: identical muscles l0 0.5 m, 1000 N, eps_max 0.25; a 0.5 m, b 0.05 m, "
        f"r 0.025 m; I 0.045 kg m^2, f_v 100 N m s/rad; {_MASS_NOTE}",
        functools.partial(_paper_dict, 0.05)),
    "bonnaud2015-fig6": (
        f"{_PAPER} Fig. 6 (the default): as Fig. 4 but b = 0.14a = 0.07 m; {_MASS_NOTE}; "
        f"{_PAYLOAD_NOTE}",
        functools.partial(_paper_dict, 0.07)),
    "bonnaud2015-rig": (
        f"{_PAPER} test rig, as physical joint: McKibben biceps l0 0.50 m and two lateral "
        f"triceps l0 0.33 m, 2 cm^2 section, braid {RIG_MUSCLE['alpha0_deg']:.1f} deg and end "
        f"effect k {RIG_MUSCLE['k_end']:.3f} chosen for F(P_max, 0) = 1000 N and eps_max 0.25 at "
        f"p_max 4 bar (assumed); equal hook offsets h_a = h_b found by a CasADi rootfinder so "
        f"that the reach is the measured 120 deg; muscle damping c = 100 N s/m per section, a "
        f"reading of the paper's f_v (not a measurement), joint f_v 0.01 N m s/rad assumed; "
        f"geometry and link of Fig. 6; {_MASS_NOTE}",
        functools.cache(_rig_dict)),
}
DEFAULT_PRESET = "bonnaud2015-fig6"


def preset_descriptions():
    """List of ``(name, description)`` for every preset."""
    return [(name, desc) for name, (desc, _) in PRESETS.items()]


def _preset_dict(name):
    if not isinstance(name, str) or name not in PRESETS:
        raise ConfigError(f"preset={name!r} is not a known preset{did_you_mean(name, PRESETS)}")
    return {k: dict(v) for k, v in PRESETS[name][1]().items()}


def preset(name=DEFAULT_PRESET):
    """The parameter set of a named preset.

    Parameters
    ----------
    name : str
        One of ``PRESETS``.

    Returns
    -------
    ActuatorParams
    """
    return params_from_dict(_preset_dict(name), name=name, explicit=())


def _merge(base, doc, origin):
    """Merge a TOML-like document into a base dict of sections, checking names and types."""
    out = {k: dict(v) for k, v in base.items()}
    for key, value in doc.items():
        if key in _TOP_KEYS:
            continue
        if key not in _SECTIONS:
            raise ConfigError(f"{origin}: unknown section [{key}]"
                              f"{did_you_mean(key, list(_SECTIONS) + list(_TOP_KEYS))}")
        if not isinstance(value, dict):
            raise ConfigError(f"{origin}: '{key}' must be a section [{key}], got {value!r}")
        allowed = [f.name for f in fields(_SECTIONS[key])]
        section = out.setdefault(key, {})
        for sub, v in value.items():
            if sub not in allowed:
                raise ConfigError(f"{origin}: unknown key {key}.{sub}{did_you_mean(sub, allowed)}")
            section[sub] = _as_value(f"{key}.{sub}", v)
    return out


def _as_value(name, value):
    if name.endswith((".law", ".mode", ".integrator")) and isinstance(value, str):
        return value
    return _as_number(name, value)


def _as_number(name, value):
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ConfigError(f"{name}={value!r} must be a number, got {type(value).__name__}")
    return float(value)


def params_from_dict(doc, *, name=None, origin="config", explicit=None):
    """Build validated parameters from a dict in the TOML schema.

    Parameters
    ----------
    doc : dict
        Sections ``geometry``, ``biceps``, ``triceps``, ``dynamics`` (required unless a
        ``preset`` key supplies them), ``payload``, ``tuning``, ``controller`` (optional),
        and optional top-level ``preset`` and ``name``.
    name : str, optional
        Label of the actuator; defaults to the document's ``name``, else its preset.
    origin : str
        Where the document came from, for messages.
    explicit : iterable of str, optional
        The ``section.key`` names the user wrote; default: every key of ``doc``'s sections
        (those a ``preset`` base supplies are not).

    Returns
    -------
    ActuatorParams

    Raises
    ------
    ConfigError
        Unknown sections or keys, wrong types, a missing section or key.
    PhysicalRangeError
        A value outside its admissible range.
    """
    if not isinstance(doc, dict):
        raise ConfigError(f"{origin}: expected a table of sections, got {type(doc).__name__}")
    base = {}
    if "preset" in doc:
        base = _preset_dict(doc["preset"])
    if "name" in doc and not isinstance(doc["name"], str):
        raise ConfigError(f"{origin}: name={doc['name']!r} must be a string")
    merged = _merge(base, doc, origin)
    label = name or doc.get("name") or doc.get("preset") or "custom"
    if explicit is None:
        explicit = {f"{sec}.{key}" for sec, values in doc.items() if isinstance(values, dict)
                    for key in values}
    _drop_other_law(merged, explicit)
    parts = {}
    for section, cls in _SECTIONS.items():
        values = merged.get(section)
        if values is None:
            if section in _OPTIONAL_SECTIONS:
                parts[section] = cls(section=section)
                continue
            raise ConfigError(f"{origin}: section [{section}] is missing (or start from a preset, "
                              f"e.g. preset = \"{DEFAULT_PRESET}\")")
        required = [f.name for f in fields(cls) if f.default is dataclasses.MISSING
                    and f.default_factory is dataclasses.MISSING]
        missing = [k for k in required if k not in values]
        if missing:
            raise ConfigError(f"{origin}: key {section}.{missing[0]} is missing")
        parts[section] = cls(**values, section=section)
    return ActuatorParams(**parts, name=label, explicit=frozenset(explicit))


#: The keys only one force law uses.
_LAW_KEYS = {"linear": ("f_max", "eps_max"), "mckibben": ("r0", "alpha0_deg", "k_end")}


def _drop_other_law(merged, explicit):
    """Leave out the other law's keys that a muscle section inherited from its preset (a config
    that switches a preset's muscle to the McKibben law does not have to unset f_max)."""
    for section in ("biceps", "triceps"):
        values = merged.get(section, {})
        law = values.get("law", "linear")
        for other, keys in _LAW_KEYS.items():
            if other != law:
                for key in keys:
                    if key in values and f"{section}.{key}" not in explicit:
                        del values[key]
    pressure = merged.get("pressure", {})
    if (pressure.get("mode", "antagonistic") == "antagonistic" and "p0_bar" in pressure
            and "pressure.p0_bar" not in explicit):
        del pressure["p0_bar"]


def load_config(path, overrides=()):
    """Read a TOML config file, apply ``section.key=value`` overrides and validate.

    Parameters
    ----------
    path : str or os.PathLike
        The TOML file.
    overrides : sequence of str
        Overrides such as ``"dynamics.viscous=0.5"``.

    Returns
    -------
    ActuatorParams

    Raises
    ------
    ConfigError
        An unreadable or malformed file, unknown keys, wrong types.
    PhysicalRangeError
        A value outside its admissible range.
    """
    try:
        with open(path, "rb") as fh:
            raw = fh.read()
        doc = tomllib.loads(raw.decode("utf-8").removeprefix("\ufeff"))  # a BOM is no TOML
    except OSError as err:
        raise ConfigError(f"--config {path}: cannot read the file ({err.strerror})") from err
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as err:
        raise ConfigError(f"--config {path}: not valid TOML ({err})") from err
    doc = _overridden(doc, overrides)
    return params_from_dict(doc, name=doc.get("name") or str(path), origin=str(path))


def _override_items(overrides):
    """``section.key=value`` strings, or a mapping of ``section.key`` to Python values, as
    (text, key, value) triples."""
    if isinstance(overrides, dict):
        return [(f"{k}={v!r}", str(k), v) for k, v in overrides.items()]
    return [(item, *_parse_override(item)) for item in overrides]


def _overridden(doc, overrides):
    doc = {k: (dict(v) if isinstance(v, dict) else v) for k, v in doc.items()}
    for item, key, value in _override_items(overrides):
        if "." in key:
            section, sub = key.split(".", 1)
            if section not in _SECTIONS:
                raise ConfigError(f"--set {item}: unknown section '{section}'"
                                  f"{did_you_mean(section, _SECTIONS)}")
            allowed = [f.name for f in fields(_SECTIONS[section])]
            if sub not in allowed:
                raise ConfigError(f"--set {item}: unknown key {section}.{sub}"
                                  f"{did_you_mean(sub, allowed)}")
            target = doc.setdefault(section, {})
            if not isinstance(target, dict):
                raise ConfigError(f"--set {item}: '{section}' is not a section")
            target[sub] = value
        elif key == "preset":
            raise ConfigError(f"--set {item}: the preset is chosen with --preset NAME, or with "
                              f"preset = \"NAME\" at the top of a config, not with --set")
        elif key in _TOP_KEYS:
            doc[key] = value
        else:
            raise ConfigError(f"--set {item}: expected section.key=value"
                              f"{did_you_mean(key, list(_TOP_KEYS))}")
    return doc


def _parse_override(item):
    if "=" not in item:
        raise ConfigError(f"--set {item!r}: expected section.key=value, "
                          f"e.g. --set dynamics.viscous=0.5")
    key, text = (s.strip() for s in item.split("=", 1))
    if not key or not text:
        raise ConfigError(f"--set {item!r}: expected section.key=value, "
                          f"e.g. --set dynamics.viscous=0.5")
    try:
        value = tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        value = text
    return key, value


def apply_overrides(params, overrides):
    """A copy of ``params`` with ``section.key=value`` overrides applied and re-validated.

    Parameters
    ----------
    params : ActuatorParams
        The base parameter set.
    overrides : sequence of str, or mapping of str to object
        ``["dynamics.viscous=0.5"]``, or ``{"dynamics.viscous": 0.5}`` with Python values.

    Returns
    -------
    ActuatorParams

    Examples
    --------
    >>> light = apply_overrides(preset(), {"dynamics.viscous": 0.5})
    >>> light.dynamics.viscous, "dynamics.viscous" in light.explicit
    (0.5, True)
    """
    if not overrides:
        return params
    doc = _overridden(params.to_dict(), overrides)
    return params_from_dict(doc, origin="--set",
                            explicit=params.explicit | _override_keys(overrides))


def _override_keys(overrides):
    return {key for _, key, _ in _override_items(overrides) if "." in key}


def resolve_params(preset_name=None, config=None, overrides=()):
    """Parameters from a preset name or a config file (not both), with overrides.

    Parameters
    ----------
    preset_name : str, optional
        A preset name; the default preset when neither this nor ``config`` is given.
    config : str or os.PathLike, optional
        A TOML config file.
    overrides : sequence of str
        ``section.key=value`` overrides.

    Returns
    -------
    ActuatorParams
    """
    if preset_name is not None and config is not None:
        raise ConfigError("give either --preset or --config, not both "
                          "(a config may start from a preset with preset = \"...\")")
    if config is not None:
        return load_config(config, overrides)
    name = DEFAULT_PRESET if preset_name is None else preset_name
    doc = _overridden(_preset_dict(name), overrides)
    return params_from_dict(doc, name=doc.get("name") or name, origin=f"preset {name}",
                            explicit=_override_keys(overrides))


def _toml_value(v, key=""):
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if key == "count":
        return str(int(v))
    return repr(float(v))


_UNITS = {
    "a": "m", "b": "m", "r": "m", "l0": "m", "f_max": "N", "eps_max": "-",
    "inertia": "kg m^2", "viscous": "N m s/rad", "mass": "kg", "l_g": "m", "gravity": "m/s^2",
    "mount_deg": "deg", "mass_max": "kg", "distance": "m", "theta_min_deg": "deg",
    "theta_max_deg": "deg", "inertia_max": "kg m^2", "gain_margin": "ratio",
    "phase_margin_deg": "deg", "damping_min": "-", "decay_rate_min": "1/s", "p_max_bar": "bar",
    "mode": "antagonistic | co-contraction", "p0_bar": "bar",
    "h_a": "m", "h_b": "m", "count": "muscles in parallel", "law": "linear | mckibben",
    "r0": "m", "alpha0_deg": "deg", "k_end": "-",
    "sample_time": "s", "delay": "s", "valve_tau": "s", "integrator": "euler | tustin",
}
#: Units that differ by section: a muscle's viscous is along its length.
_SECTION_UNITS = {("biceps", "viscous"): "N s/m", ("triceps", "viscous"): "N s/m"}


def to_toml(params):
    """The parameter set as a TOML document that ``load_config`` reads back unchanged.

    Parameters
    ----------
    params : ActuatorParams
        The parameter set.

    Returns
    -------
    str
    """
    d = params.to_dict()
    lines = [f"name = {_toml_value(d.pop('name'))}"]
    for section, values in d.items():
        if not values:
            continue
        lines += ["", f"[{section}]"]
        width = max(len(k) for k in values)
        for key, value in values.items():
            text = f"{key.ljust(width)} = {_toml_value(value, key)}"
            unit = _SECTION_UNITS.get((section, key), _UNITS[key])
            lines.append(f"{text.ljust(36)}  # {unit}")
        muscle = getattr(params, section)
        if isinstance(muscle, Muscle) and muscle.law == "mckibben":
            f_max = muscle.force_max(params.pressure.p_max_bar)
            lines += [f"# eps_max = {muscle.contraction_max:.6g}  (derived: the force vanishes)",
                      f"# f_max = {f_max:.6g} N  (derived: one muscle at p_max_bar, no "
                      f"contraction)"]
    return "\n".join(lines) + "\n"


def fitted_toml(params, values, comments, header=()):
    """A config that starts from the preset ``params`` came from (or, for a config file, all
    of ``params``) and sets the fitted ``values``, each with a comment.

    Parameters
    ----------
    params : ActuatorParams
        The actuator the fit started from.
    values : dict of str to float
        Fitted values by TOML key [TOML units].
    comments : dict of str to str
        What to say after each fitted value (its interval).
    header : sequence of str
        Comment lines at the top.

    Returns
    -------
    str
        TOML that ``load_config`` reads back as ``params`` with the fitted values.
    """
    fitted = apply_overrides(params, values)
    lines = [f"# {h}" for h in header]
    if params.name in PRESETS:
        keys = sorted(set(params.explicit) | set(values))
        lines.append(f"preset = {_toml_value(params.name)}")
        sections = {}
        for key in keys:
            section, name = key.split(".")
            sections.setdefault(section, []).append(name)
        for section, names in sections.items():
            lines += ["", f"[{section}]"]
            for name in names:
                value = getattr(getattr(fitted, section), name)
                text = f"{name} = {_toml_value(value, name)}"
                note = comments.get(f"{section}.{name}", "")
                unit = _SECTION_UNITS.get((section, name), _UNITS[name])
                lines.append(f"{text.ljust(36)}  # {unit}" + (f"; {note}" if note else ""))
        return "\n".join(lines) + "\n"
    body = to_toml(fitted).splitlines()
    out, section = [], None
    for line in body:
        if line.startswith("["):
            section = line.strip("[]")
        key = line.split("=", 1)[0].strip() if "=" in line and section else None
        note = comments.get(f"{section}.{key}") if key else None
        out.append(line + (f"; {note}" if note else ""))
    return "\n".join(lines + out) + "\n"
