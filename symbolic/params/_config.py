"""Reading parameters: dicts in the TOML schema, config files, presets and overrides."""

import dataclasses
import math
import os
import tomllib
from collections.abc import Iterable, Mapping, Sequence
from typing import Any
from dataclasses import fields

from ..errors import ConfigError, OptionError, did_you_mean
from ._actuator import OPTIONAL_SECTIONS, SECTIONS, ActuatorParams
from ._presets import DEFAULT_PRESET, PRESETS, preset_dict
from ._schema import PARAMETERS, SECTION_KEYS
from ._toml import toml_value, to_toml

__all__ = ["preset", "params_from_dict", "load_config", "apply_overrides", "resolve_params",
           "fitted_toml", "parse_key_range"]

#: The top-level keys of a config besides its sections.
_TOP_KEYS = ("preset", "name")


def preset(name: str = DEFAULT_PRESET) -> ActuatorParams:
    """The parameter set of a named preset.

    Parameters
    ----------
    name : str
        One of ``PRESETS``.

    Returns
    -------
    ActuatorParams
    """
    return params_from_dict(preset_dict(name), name=name, explicit=())


def _merge(base, doc, origin):
    """Merge a TOML-like document into a base dict of sections, checking names and types."""
    out = {k: dict(v) for k, v in base.items()}
    for key, value in doc.items():
        if key in _TOP_KEYS:
            continue
        if key not in SECTIONS:
            raise ConfigError(f"{origin}: unknown section [{key}]"
                              f"{did_you_mean(key, list(SECTIONS) + list(_TOP_KEYS))}")
        if not isinstance(value, dict):
            raise ConfigError(f"{origin}: '{key}' must be a section [{key}], got {value!r}")
        allowed = SECTION_KEYS[key]
        section = out.setdefault(key, {})
        for sub, v in value.items():
            if sub not in allowed:
                raise ConfigError(f"{origin}: unknown key {key}.{sub}{did_you_mean(sub, allowed)}")
            section[sub] = _as_value(f"{key}.{sub}", v)
    return out


def _as_value(name, value):
    if PARAMETERS[name].choices and isinstance(value, str):
        return value
    return _as_number(name, value)


def _as_number(name, value):
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ConfigError(f"{name}={value!r} must be a number, got {type(value).__name__}")
    return float(value)


def params_from_dict(doc: dict, *, name: str | None = None, origin: str = "config",
                     explicit: Iterable[str] | None = None) -> ActuatorParams:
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
        base = preset_dict(doc["preset"])
    if "name" in doc and not isinstance(doc["name"], str):
        raise ConfigError(f"{origin}: name={doc['name']!r} must be a string")
    merged = _merge(base, doc, origin)
    label = name or doc.get("name") or doc.get("preset") or "custom"
    if explicit is None:
        explicit = {f"{sec}.{key}" for sec, values in doc.items() if isinstance(values, dict)
                    for key in values}
    _drop_other_law(merged, explicit)
    parts = {}
    for section, cls in SECTIONS.items():
        values = merged.get(section)
        if values is None:
            if section in OPTIONAL_SECTIONS:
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


def load_config(path: str | os.PathLike, overrides: Sequence[str] = ()) -> ActuatorParams:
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
        raise ConfigError(f"config {path}: cannot read the file ({err.strerror})",
                          arguments=("config",)) from err
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as err:
        raise ConfigError(f"config {path}: not valid TOML ({err})",
                          arguments=("config",)) from err
    doc = _overridden(doc, overrides)
    return params_from_dict(doc, name=doc.get("name") or str(path), origin=str(path))


#: The argument an override error names (the command line says ``--set``).
_SET = ("overrides",)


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
            if section not in SECTIONS:
                raise ConfigError(f"overrides {item}: unknown section '{section}'"
                                  f"{did_you_mean(section, SECTIONS)}", arguments=_SET)
            allowed = SECTION_KEYS[section]
            if sub not in allowed:
                raise ConfigError(f"overrides {item}: unknown key {section}.{sub}"
                                  f"{did_you_mean(sub, allowed)}", arguments=_SET)
            target = doc.setdefault(section, {})
            if not isinstance(target, dict):
                raise ConfigError(f"overrides {item}: '{section}' is not a section",
                                  arguments=_SET)
            target[sub] = value
        elif key == "preset":
            raise ConfigError(f"overrides {item}: the preset is chosen with preset_name, or "
                              f"with preset = \"NAME\" at the top of a config, not with "
                              f"overrides", arguments=(*_SET, "preset_name"))
        elif key in _TOP_KEYS:
            doc[key] = value
        else:
            raise ConfigError(f"overrides {item}: expected section.key=value"
                              f"{did_you_mean(key, list(_TOP_KEYS))}", arguments=_SET)
    return doc


def _parse_override(item):
    if "=" not in item:
        raise ConfigError(f"overrides {item!r}: expected section.key=value, e.g. "
                          f"dynamics.viscous=0.5", arguments=_SET)
    key, text = (s.strip() for s in item.split("=", 1))
    if not key or not text:
        raise ConfigError(f"overrides {item!r}: expected section.key=value, e.g. "
                          f"dynamics.viscous=0.5", arguments=_SET)
    try:
        value = tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        value = text
    return key, value


def parse_key_range(item: str, option: str, example: str) -> tuple[str, float, float]:
    """``KEY=LO:HI`` as (key, lo, hi), two finite numbers with lo < hi (the key unchecked).

    Parameters
    ----------
    item : str
        The text the user gave.
    option : str
        The option's name, for the message (``"uncertain"``, ``"bound"``).
    example : str
        A valid item, for the message.

    Returns
    -------
    tuple
    """
    key, sep, span = item.partition("=")
    lo_text, colon, hi_text = span.partition(":")
    try:
        lo, hi = float(lo_text), float(hi_text)
    except ValueError:
        lo = hi = math.nan
    if not sep or not colon or not (math.isfinite(lo) and math.isfinite(hi)):
        raise OptionError(f"{option} {item!r}: expected KEY=LO:HI, e.g. {example}",
                          arguments=(option,))
    if not lo < hi:
        raise OptionError(f"{option} {item}: need LO < HI", arguments=(option,))
    return key.strip(), lo, hi


def apply_overrides(params: ActuatorParams,
                    overrides: Sequence[str] | Mapping[str, Any]) -> ActuatorParams:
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
    return params_from_dict(doc, origin="overrides",
                            explicit=params.explicit | _override_keys(overrides))


def _override_keys(overrides):
    return {key for _, key, _ in _override_items(overrides) if "." in key}


def resolve_params(preset_name: str | None = None, config: str | os.PathLike | None = None,
                   overrides: Sequence[str] = ()) -> ActuatorParams:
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
        raise ConfigError("give either preset_name or config, not both (a TOML file may "
                          "start from a preset with preset = \"...\")",
                          arguments=("preset_name", "config"))
    if config is not None:
        return load_config(config, overrides)
    name = DEFAULT_PRESET if preset_name is None else preset_name
    doc = _overridden(preset_dict(name), overrides)
    return params_from_dict(doc, name=doc.get("name") or name, origin=f"preset {name}",
                            explicit=_override_keys(overrides))


def fitted_toml(params: ActuatorParams, values: Mapping[str, float],
                comments: Mapping[str, str], header: Sequence[str] = ()) -> str:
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
        lines.append(f"preset = {toml_value(params.name)}")
        sections: dict[str, list[str]] = {}
        for key in keys:
            section, name = key.split(".")
            sections.setdefault(section, []).append(name)
        for section, names in sections.items():
            lines += ["", f"[{section}]"]
            for name in names:
                value = getattr(getattr(fitted, section), name)
                text = f"{name} = {toml_value(value, name)}"
                note = comments.get(f"{section}.{name}", "")
                unit = PARAMETERS[f"{section}.{name}"].unit
                lines.append(f"{text.ljust(36)}  # {unit}" + (f"; {note}" if note else ""))
        return "\n".join(lines) + "\n"
    body = to_toml(fitted).splitlines()
    out, section = [], ""
    for line in body:
        if line.startswith("["):
            section = line.strip("[]")
        key = line.split("=", 1)[0].strip() if "=" in line and section else None
        said = comments.get(f"{section}.{key}") if key else None
        out.append(line + (f"; {said}" if said else ""))
    return "\n".join(lines + out) + "\n"
