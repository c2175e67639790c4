"""The complete parameter set of one actuator, and its numeric vector."""

import functools
import hashlib
import json
from dataclasses import dataclass, field, fields
from typing import Any

import numpy as np

from ..errors import ConfigError, PhysicalRangeError, check_range, format_value
from ._schema import SCHEMA
from ._sections import Controller, Dynamics, Geometry, Muscle, Payload, Pressure, TuningDefaults

__all__ = ["ActuatorParams", "SECTIONS", "OPTIONAL_SECTIONS", "INERTIA_FACTOR"]

#: Without ``tuning.inertia_max``, the loop is tuned for inertias up to this multiple of the
#: link's own (5: the paper's +400 % load experiment).
INERTIA_FACTOR = 5.0
#: The sections of a parameter set, in TOML order: name -> dataclass.
SECTIONS = {
    "geometry": Geometry,
    "biceps": Muscle,
    "triceps": Muscle,
    "dynamics": Dynamics,
    "payload": Payload,
    "tuning": TuningDefaults,
    "pressure": Pressure,
    "controller": Controller,
}
#: The sections a config may leave out.
OPTIONAL_SECTIONS = ("payload", "tuning", "pressure", "controller")


#: Where the tip payload sits in the vector (the one entry not fixed by the parameters).
_PAYLOAD_SLOT = [row.slot for row in SCHEMA if row.slot].index(
    next(row.slot for row in SCHEMA if row.key == "payload.mass"))
#: The McKibben entries of a linear muscle's vector slots [SI]: r0, α0 (rad) and k.
_LINEAR_STAND_INS = {"r0": 0.0, "alpha0_deg": 0.5, "k_end": 1.0}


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

    @property
    def dry_friction(self) -> bool:
        """Whether the joint has dry friction: ``dynamics.coulomb`` or a muscle's
        ``dry_friction`` above zero (the simulator then sticks and slips)."""
        return bool(self.dynamics.coulomb or self.biceps.dry_friction
                    or self.triceps.dry_friction)

    def check_inertia(self, value: Any, name: str = "inertia") -> Any:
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

    def inertia_max(self) -> tuple[float, str | None]:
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

    def vector(self, *, payload_mass: float = 0.0) -> np.ndarray:
        """The numeric parameter vector, ordered as ``PARAM_NAMES`` (the schema's slots).

        Parameters
        ----------
        payload_mass : float
            Tip load carried [kg].

        Returns
        -------
        p : ndarray, shape (len(PARAM_NAMES),)
        """
        p = self._vector.copy()
        p[_PAYLOAD_SLOT] = payload_mass
        return p

    @functools.cached_property
    def _vector(self):
        """The vector without a payload, built once (the parameters are frozen, and every
        evaluation of the model asks for it: 0.3 ms a time)."""
        return np.array([self._entry(row, 0.0) for row in SCHEMA if row.slot], dtype=float)

    def _entry(self, row, payload_mass):
        """One vector entry [SI]: the TOML value times its factor; the McKibben law's derived
        f_max and ε_max; a law or drive as a 0/1 flag; finite stand-ins for the McKibben
        entries of a linear muscle (the graph computes that branch but never selects it)."""
        if row.key == "payload.mass":
            return payload_mass
        obj = getattr(self, row.section)
        if isinstance(obj, Muscle):
            if row.name == "law":
                return float(obj.law == "mckibben")
            if row.name == "f_max":
                return obj.force_max(self.pressure.p_max_bar)
            if row.name == "eps_max":
                return obj.contraction_max
            if obj.law == "linear" and row.used_by == "mckibben":
                return _LINEAR_STAND_INS[row.name]
        if row.key == "pressure.mode":
            return float(obj.cocontraction)
        if row.key == "dynamics.stiction" and obj.stiction is None:
            return obj.coulomb or 0.0  # no stiction peak
        if row.key == "dynamics.stribeck_speed" and obj.stribeck_speed is None:
            return 1.0  # any: without a stiction peak the Stribeck curve is flat
        value = getattr(obj, row.name)
        return 0.0 if value is None else value * row.factor

    @property
    def digest(self) -> str:
        """Twelve hex digits of SHA-256 over the parameters (the name left out): same digits,
        same actuator."""
        values = {section: {k: v if isinstance(v, str) else float(v) for k, v in d.items()}
                  for section, d in self.to_dict().items() if section != "name"}
        return hashlib.sha256(json.dumps(values, sort_keys=True).encode()).hexdigest()[:12]

    def identity(self) -> dict[str, str]:
        """``{"name", "digest"}``: what a saved result names its actuator by.

        Returns
        -------
        dict
        """
        return {"name": self.name, "digest": self.digest}

    def to_dict(self) -> dict[str, Any]:
        """The parameter set as nested plain dicts, in the TOML schema (``name`` included);
        unset values and empty sections are left out, as ``to_toml`` leaves them out."""
        out: dict[str, Any] = {"name": self.name}
        for section in SECTIONS:
            obj = getattr(self, section)
            values = {f.name: getattr(obj, f.name) for f in fields(obj)
                      if getattr(obj, f.name) is not None}
            if isinstance(obj, Muscle) and obj.law == "linear":
                values.pop("k_end")  # a McKibben parameter
            if values:
                out[section] = values
        return out
