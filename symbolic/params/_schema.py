"""The parameter schema: one row per parameter, from which every table, check and list derives.

A row names the parameter by its TOML ``section.key``, gives its unit and the factor from that
unit to the SI entry of the parameter vector (``ActuatorParams.vector()``, in the order of
``PARAM_NAMES``), the range kitune accepts, what the parameter can be used for (varied per
point in ``ActuatorModel.evaluate(vary=...)``, fitted by ``kitune fit --free``, made uncertain
by ``--uncertain``), which actuators use it, and a one-line description. ``PARAM_NAMES``,
``TOML_PARAMS``, the units ``kitune show`` writes, the fittable and uncertain sets and the
documentation's parameter table are all read off ``SCHEMA``; nothing else lists parameters.

The McKibben law's derived quantities, ε_max and F_max (docs/model.md), are computed by
``mckibben_limits`` only, for the parameter sets and inside the CasADi graph alike.
"""

import math
from dataclasses import dataclass
from typing import Any
from types import MappingProxyType

import casadi as ca
import numpy as np

from ..results import Result
from ..errors import OptionError, PhysicalRangeError, check_choice, check_range, \
    did_you_mean, format_value

__all__ = ["Parameter", "SCHEMA", "PARAMETERS", "PARAM_NAMES", "TOML_PARAMS", "SECTION_KEYS",
           "NEUTRAL_BRAID_DEG", "MUSCLE_LAWS", "PRESSURE_MODES", "INTEGRATORS", "GAIN_RANGE",
           "check_gain", "mckibben_limits", "parameter", "fittable_keys", "uncertain_keys",
           "schema_table"]

#: The braid angle at which a McKibben muscle neither contracts nor extends, atan(sqrt 2).
NEUTRAL_BRAID_DEG = math.degrees(math.atan(math.sqrt(2.0)))
#: The muscle force laws.
MUSCLE_LAWS = ("linear", "mckibben")
#: The two drives of the pair.
PRESSURE_MODES = ("antagonistic", "co-contraction")
#: How the rig's computer integrates the error (``[controller] integrator``).
INTEGRATORS = ("euler", "tustin")
#: The integral gains kitune accepts: (low, high) [1/(rad s), or bar/(rad s) in co-contraction].
GAIN_RANGE = (1e-12, 1e12)

#: What a parameter can be used for: use -> (the verb of a message, the option that asks).
_USES = {"vary": ("vary per point", "vary"), "fit": ("fit", "free"),
         "uncertain": ("make uncertain", "uncertain")}


@dataclass(frozen=True)
class Parameter(Result):
    """One parameter of the schema.

    Attributes
    ----------
    key : str
        The TOML name, ``section.key`` (``"geometry.a"``).
    unit : str
        The unit of the TOML value (``"m"``, ``"deg"``, ``"bar"``, ``"-"``), or the choices.
    description : str
        One line: what it is.
    lo, hi : float or None
        The range kitune accepts [unit]; None: unbounded on that side.
    lo_open, hi_open : bool
        Whether the bound itself is excluded.
    slot : str or None
        Its entry of the parameter vector (``PARAM_NAMES``); None for settings that are not
        part of the model (``[tuning]``, ``[controller]``, ``payload.mass_max``).
    factor : float
        The TOML unit to the SI unit of the vector entry (deg -> rad: π/180; bar -> Pa: 1e5)
        [-].
    choices : tuple of str
        The allowed words, for a choice (``biceps.law``); empty for a number.
    whole : bool
        A whole number (a count of muscles).
    fit : bool
        ``kitune fit --free`` can estimate it.
    uncertain : bool
        ``tune`` and ``certify --uncertain`` can range over it.
    used_by : str or None
        The actuators that use it: ``"linear"`` or ``"mckibben"`` (a muscle's law),
        ``"co-contraction"`` (the drive), ``"sampled"`` (a controller with a sample time);
        None: every actuator.
    toml : bool
        Whether a config can set it (False for the tip load carried, ``payload.mass``, which
        the load studies set per point).
    hint : str
        Appended to an out-of-range message.
    what : str
        The range's name in an out-of-range message.
    """

    key: str
    unit: str
    description: str
    lo: float | None = None
    hi: float | None = None
    lo_open: bool = False
    hi_open: bool = False
    slot: str | None = None
    factor: float = 1.0
    choices: tuple[str, ...] = ()
    whole: bool = False
    fit: bool = False
    uncertain: bool = False
    used_by: str | None = None
    toml: bool = True
    hint: str = ""
    what: str = "the range kitune accepts"

    @property
    def section(self) -> str:
        """The TOML section (``"geometry"``)."""
        return self.key.split(".", 1)[0]

    @property
    def name(self) -> str:
        """The key inside its section (``"a"``)."""
        return self.key.split(".", 1)[1]

    @property
    def vary(self) -> bool:
        """Whether ``ActuatorModel.evaluate(vary=...)`` can set it per point: a number with an
        entry in the parameter vector."""
        return self.slot is not None and not self.choices

    def check(self, value: Any, name: str | None = None) -> Any:
        """Check a value against the row's range (or choices).

        Parameters
        ----------
        value : float, array_like or str
            The value [unit].
        name : str, optional
            The name in messages; default the TOML key.

        Returns
        -------
        float, ndarray or str
            ``value``, as floats for a number.

        Raises
        ------
        PhysicalRangeError
            A number out of range, or not whole where it must be.
        ConfigError
            A word that is not one of ``choices``.
        """
        name = name or self.key
        if self.choices:
            return check_choice(name, value, self.choices)
        values = check_range(name, value, self.lo, self.hi, self.unit if self.unit != "-" else "",
                             lo_open=self.lo_open, hi_open=self.hi_open,
                             what=self.what, hint=self.hint,
                             positive=self.lo is not None and 0 < self.lo <= 1e-3)
        if self.whole:
            flat = np.atleast_1d(values)
            bad = flat != np.round(flat)
            if bad.any():
                raise PhysicalRangeError(f"{name}={format_value(float(flat[bad][0]))} must be a "
                                         f"whole number, from {format_value(self.lo)}")
        return values

    def bounds(self) -> tuple[float, float]:
        """(low, high) inside the range, for a fit's or a design's variable: an open end
        moved inwards by a relative 1e-9 [unit].

        Returns
        -------
        tuple of float
        """
        lo = -math.inf if self.lo is None else self.lo
        hi = math.inf if self.hi is None else self.hi
        if self.lo_open:
            lo = lo + 1e-9 * max(abs(lo), 1e-3)
        if self.hi_open:
            hi = hi - 1e-9 * max(abs(hi), 1e-3)
        return lo, hi


def _length(key, description, lo=1e-4, hi=10.0, **kw):
    return Parameter(key, "m", description, lo, hi, **kw)


_DEG = math.pi / 180
_BRAID = "the braid angles that contract"
_K_END = "the end-effect factor k >= 1; 1 is the Chou-Hannaford law"
_FIT: dict[str, Any] = {"fit": True, "uncertain": True}

#: Every parameter. The rows with a ``slot`` come first, in the order of the parameter vector.
SCHEMA = (
    _length("geometry.a", "joint centre E to the biceps origin A on the arm", slot="a", **_FIT),
    _length("geometry.b", "joint centre E to the biceps insertion B on the forearm", slot="b",
            **_FIT),
    _length("geometry.r", "triceps tendon radius at the joint", hi=1.0, slot="r", **_FIT),
    _length("biceps.l0", "biceps initial active length", slot="l0_b", **_FIT),
    Parameter("biceps.f_max", "N", "biceps force at zero contraction and full activation "
              "(linear law)", 1e-3, 1e6, slot="f_max_b", used_by="linear", **_FIT),
    Parameter("biceps.eps_max", "-", "biceps maximum contraction ratio (linear law)", 0.0, 1.0,
              lo_open=True, hi_open=True, slot="eps_max_b", used_by="linear", **_FIT),
    _length("triceps.l0", "triceps initial active length", slot="l0_t", **_FIT),
    Parameter("triceps.f_max", "N", "triceps force at zero contraction and full activation, "
              "per muscle (linear law)", 1e-3, 1e6, slot="f_max_t", used_by="linear", **_FIT),
    Parameter("triceps.eps_max", "-", "triceps maximum contraction ratio (linear law)", 0.0,
              1.0, lo_open=True, hi_open=True, slot="eps_max_t", used_by="linear", **_FIT),
    Parameter("dynamics.inertia", "kg m^2", "inertia of the mobile link about the joint", 1e-6,
              1e4, slot="inertia", **_FIT),
    Parameter("dynamics.viscous", "N m s/rad", "viscous friction coefficient f_v at the joint",
              1e-6, 1e6, slot="viscous", **_FIT),
    Parameter("dynamics.mass", "kg", "mass of the mobile link, for gravity", 0.0, 1e3,
              slot="mass", **_FIT),
    _length("dynamics.l_g", "joint to the link's centre of mass", 0.0, slot="l_g", **_FIT),
    Parameter("dynamics.gravity", "m/s^2", "gravitational acceleration; 0 turns gravity off",
              0.0, 100.0, slot="gravity", **_FIT),
    Parameter("dynamics.mount_deg", "deg", "mounting angle: 0 = the forearm hangs down at "
              "theta = 0, 90 = horizontal", -180.0, 180.0, slot="mount", factor=_DEG, **_FIT),
    Parameter("payload.mass", "kg", "tip load carried (set per point by the load studies)",
              0.0, 1e3, slot="payload_mass", toml=False),
    _length("payload.distance", "joint to the payload's position on the forearm", 0.0,
            lo_open=True, slot="payload_distance", **_FIT),
    _length("geometry.h_a", "offset of the biceps origin A off the arm's line, towards flexion",
            -0.5, 0.5, slot="h_a", **_FIT),
    _length("geometry.h_b", "offset of the biceps insertion B off the forearm's line, towards "
            "flexion", -0.5, 0.5, slot="h_b", **_FIT),
    Parameter("biceps.count", "-", "identical biceps muscles in parallel", 1.0, 100.0,
              slot="count_b", whole=True),
    Parameter("triceps.count", "-", "identical triceps muscles in parallel", 1.0, 100.0,
              slot="count_t", whole=True),
    Parameter("biceps.viscous", "N s/m", "viscous coefficient of the biceps section along its "
              "length", 0.0, 1e5, slot="viscous_b", **_FIT),
    Parameter("triceps.viscous", "N s/m", "viscous coefficient of the triceps section along its "
              "length", 0.0, 1e5, slot="viscous_t", **_FIT),
    Parameter("biceps.law", "linear | mckibben", "the biceps' force law", slot="law_b",
              choices=MUSCLE_LAWS),
    _length("biceps.r0", "biceps initial radius (McKibben law)", hi=0.1, slot="r0_b",
            used_by="mckibben", **_FIT),
    Parameter("biceps.alpha0_deg", "deg", "biceps initial braid angle (McKibben law)", 0.0,
              NEUTRAL_BRAID_DEG, lo_open=True, hi_open=True, slot="alpha0_b", factor=_DEG,
              used_by="mckibben", what=_BRAID, hint="at the neutral angle 54.74 deg a McKibben "
              "muscle cannot contract", **_FIT),
    Parameter("biceps.k_end", "-", "biceps end-effect factor (McKibben law; 1: Chou-Hannaford)",
              1.0, 10.0, slot="k_end_b", used_by="mckibben", hint=_K_END, **_FIT),
    Parameter("triceps.law", "linear | mckibben", "the triceps' force law", slot="law_t",
              choices=MUSCLE_LAWS),
    _length("triceps.r0", "triceps initial radius (McKibben law)", hi=0.1, slot="r0_t",
            used_by="mckibben", **_FIT),
    Parameter("triceps.alpha0_deg", "deg", "triceps initial braid angle (McKibben law)", 0.0,
              NEUTRAL_BRAID_DEG, lo_open=True, hi_open=True, slot="alpha0_t", factor=_DEG,
              used_by="mckibben", what=_BRAID, hint="at the neutral angle 54.74 deg a McKibben "
              "muscle cannot contract", **_FIT),
    Parameter("triceps.k_end", "-", "triceps end-effect factor (McKibben law; 1: "
              "Chou-Hannaford)", 1.0, 10.0, slot="k_end_t", used_by="mckibben", hint=_K_END,
              **_FIT),
    Parameter("pressure.p_max_bar", "bar", "largest pressure (u = 1): the McKibben law and "
              "co-contraction need it; with it every gain is also given in bar/(rad s)", 0.0,
              1e3, lo_open=True, slot="p_max", factor=1e5),
    Parameter("pressure.mode", "antagonistic | co-contraction", "how the pair is driven",
              slot="cocontraction", choices=PRESSURE_MODES),
    Parameter("pressure.p0_bar", "bar", "pressure in both muscles at zero control "
              "(co-contraction), below pressure.p_max_bar", 0.0, 1e3, lo_open=True, slot="p0",
              factor=1e5, used_by="co-contraction", **_FIT),
    Parameter("dynamics.coulomb", "N m", "the joint's own Coulomb (dry) friction torque tau_C0; "
              "unset: none", 0.0, 1e4, slot="coulomb", fit=True),
    Parameter("dynamics.stiction", "N m", "the joint's static (break-away) friction torque, at "
              "least dynamics.coulomb; the muscles' dry friction is scaled by the same ratio "
              "(unset: dynamics.coulomb, no stiction peak)", 0.0, 1e4, slot="stiction", fit=True),
    Parameter("dynamics.stribeck_speed", "rad/s", "Stribeck speed: the friction falls from the "
              "stiction to the Coulomb level as exp(-(omega/omega_s)^2)", 0.0, 1e3,
              lo_open=True, slot="stribeck_speed", fit=True),
    Parameter("biceps.dry_friction", "N", "dry friction force of one biceps muscle at "
              "pressure.p_max_bar, proportional to its pressure; unset: none", 0.0, 1e5,
              slot="dry_friction_b", fit=True),
    Parameter("triceps.dry_friction", "N", "dry friction force of one triceps muscle at "
              "pressure.p_max_bar, proportional to its pressure; unset: none", 0.0, 1e5,
              slot="dry_friction_t", fit=True),
    Parameter("payload.mass_max", "kg", "largest tip load of the load studies; 0: none", 0.0,
              1e3),
    Parameter("tuning.theta_min_deg", "deg", "lower end of the joint range to tune for", 0.0,
              180.0),
    Parameter("tuning.theta_max_deg", "deg", "upper end of the joint range to tune for", 0.0,
              180.0),
    Parameter("tuning.inertia_max", "kg m^2", "largest inertia the loop must tolerate (default "
              "5 x dynamics.inertia)", 1e-6, 1e4),
    Parameter("tuning.gain_margin", "-", "required gain margin, a ratio (2 = 6 dB)", 1.0,
              hint="a ratio: 1 is the stability limit, 2 is 6 dB"),
    Parameter("tuning.phase_margin_deg", "deg", "required phase margin", 0.0, 90.0,
              hi_open=True, hint="this loop's phase margin is always below 90 deg"),
    Parameter("tuning.damping_min", "-", "required damping ratio of the least-damped pole", 0.0,
              1.0, hi_open=True),
    Parameter("tuning.decay_rate_min", "1/s", "required decay rate -max Re(pole)", 0.0),
    Parameter("controller.sample_time", "s", "the controller's period Ts (zero-order hold); "
              "unset: continuous", 1e-9,
              hint="a shorter period is the continuous loop to rounding: leave it unset"),
    Parameter("controller.delay", "s", "transport delay in the control path, any fraction of "
              "Ts", 0.0, used_by="sampled"),
    Parameter("controller.valve_tau", "s", "time constant of the pressure valve's first-order "
              "lag", 0.0, used_by="sampled"),
    Parameter("controller.integrator", "euler | tustin", "how the controller integrates the "
              "error (euler: u[n+1] = u[n] + Ts k_I e[n])", choices=INTEGRATORS,
              used_by="sampled"),
)

#: The rows by TOML key.
PARAMETERS = MappingProxyType({row.key: row for row in SCHEMA})
#: Order of the entries of the numeric parameter vector ``ActuatorParams.vector()``.
PARAM_NAMES = tuple(row.slot for row in SCHEMA if row.slot is not None)
#: The TOML names of the numeric vector entries: ``section.key`` -> (entry, factor from the
#: TOML unit to SI); what ``ActuatorModel.evaluate(vary=...)`` accepts besides the entries.
TOML_PARAMS = MappingProxyType({row.key: (row.slot, row.factor) for row in SCHEMA if row.vary})
#: The keys each TOML section accepts, in schema order.
SECTION_KEYS = MappingProxyType({
    section: tuple(r.name for r in SCHEMA if r.section == section and r.toml)
    for section in dict.fromkeys(r.section for r in SCHEMA)})


if [i for i, row in enumerate(SCHEMA) if row.slot] != list(range(len(PARAM_NAMES))):
    raise RuntimeError("SCHEMA: the rows with a vector slot come first, in the vector's order")


def parameter(key: str, *, use: str | None = None, option: str | None = None) -> Parameter:
    """The schema row of a TOML key, checked for a use.

    Parameters
    ----------
    key : str
        ``section.key``.
    use : str, optional
        ``"vary"``, ``"fit"`` or ``"uncertain"``: refuse a row that cannot be used so.
    option : str, optional
        The argument that asks, named in messages (``"free"``; ``"free/init"`` for either);
        default the use's own. A front end says it its own way (the command line: ``--free``).

    Returns
    -------
    Parameter

    Raises
    ------
    OptionError
        An unknown key (with a did-you-mean hint), or one that cannot be used as asked.
    """
    verb, default = _USES[use] if use else ("use", "parameter")
    where = option or default
    pool = [r.key for r in SCHEMA if r.toml and (use is None or getattr(r, use))]
    row = PARAMETERS.get(key)
    if row is None or not row.toml:
        raise OptionError(f"{where} {key!r} is not a parameter kitune can {verb}"
                          f"{did_you_mean(key, pool)}; these can: {', '.join(pool)}",
                          arguments=tuple(where.split("/")))
    if use is not None and not getattr(row, use):
        why = ("a choice, not a number" if row.choices else "a whole number" if row.whole
               else "a setting, not part of the model" if row.slot is None
               else "not estimable from the model")
        raise OptionError(f"{where} {key}: kitune cannot {verb} it ({why}); these can: "
                          f"{', '.join(pool)}", arguments=tuple(where.split("/")))
    return row


def fittable_keys() -> tuple[str, ...]:
    """The TOML keys ``kitune fit --free`` accepts, in schema order.

    Returns
    -------
    tuple of str
    """
    return tuple(r.key for r in SCHEMA if r.fit)


def uncertain_keys() -> tuple[str, ...]:
    """The TOML keys ``--uncertain`` accepts, in schema order.

    Returns
    -------
    tuple of str
    """
    return tuple(r.key for r in SCHEMA if r.uncertain)


def check_gain(name: str, value: Any) -> Any:
    """Check integral gains against ``GAIN_RANGE``.

    Parameters
    ----------
    name : str
        The name in messages (``"k_i"``, or the option the user typed).
    value : float or array_like
        Gains [1/(rad s), or bar/(rad s) in co-contraction].

    Returns
    -------
    float or ndarray
    """
    return check_range(name, value, *GAIN_RANGE, "1/(rad s)", what="the range kitune accepts",
                       positive=True)


def mckibben_limits(alpha0: Any, k_end: Any, r0: Any, pressure: Any) -> tuple[Any, Any]:
    """The McKibben law's derived ε_max and F_max (docs/model.md), for floats and CasADi SX.

    With α = 3/tan² α0 and β = 1/sin² α0, the force π r0² P [α (1 - k ε)² - β] vanishes at
    ε_max = (1 - sqrt(β/α))/k and is F_max = π r0² P (α - β) at ε = 0.

    Parameters
    ----------
    alpha0 : float or casadi.SX
        Initial braid angle [rad].
    k_end : float or casadi.SX
        End-effect factor [-].
    r0 : float or casadi.SX
        Initial radius [m].
    pressure : float or casadi.SX
        Gauge pressure [Pa].

    Returns
    -------
    eps_max : float or casadi.SX
        [-].
    f_max : float or casadi.SX
        [N].
    """
    alpha, beta = 3.0 / ca.tan(alpha0)**2, 1.0 / ca.sin(alpha0)**2
    return (1.0 - ca.sqrt(beta / alpha)) / k_end, math.pi * r0**2 * pressure * (alpha - beta)


def _range_text(row):
    if row.choices:
        return " \\| ".join(f"`{c}`" for c in row.choices)
    lo = "-inf" if row.lo is None else format_value(row.lo)
    hi = "inf" if row.hi is None else format_value(row.hi)
    return f"{'(' if row.lo_open or row.lo is None else '['}{lo}, {hi}" \
           f"{')' if row.hi_open or row.hi is None else ']'}"


def schema_table() -> str:
    """The schema as a Markdown table (docs/parameters.md is this text).

    Returns
    -------
    str
    """
    lines = ["| key | unit | range | vary | fit | uncertain | used by | description |",
             "|---|---|---|---|---|---|---|---|"]
    for row in SCHEMA:
        if not row.toml:
            continue
        unit = "" if row.choices else row.unit
        marks = ["yes" if getattr(row, use) else "" for use in ("vary", "fit", "uncertain")]
        lines.append(f"| `{row.key}` | {unit} | {_range_text(row)} | {' | '.join(marks)} | "
                     f"{row.used_by or 'all'} | {row.description} |")
    return "\n".join(lines) + "\n"
