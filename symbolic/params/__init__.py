"""Physical parameters: the schema (one row per parameter), the validated sections, the actuator,
presets, config reading and overrides, and TOML writing."""

from ._actuator import INERTIA_FACTOR, SECTIONS, ActuatorParams
from ._config import apply_overrides, fitted_toml, load_config, params_from_dict, \
    parse_key_range, preset, resolve_params
from ._presets import DEFAULT_PRESET, PRESETS, RIG_MUSCLE, RIG_REACH_DEG, preset_descriptions
from ._schema import GAIN_RANGE, INTEGRATORS, MUSCLE_LAWS, NEUTRAL_BRAID_DEG, PARAM_NAMES, \
    PARAMETERS, PRESSURE_MODES, SCHEMA, SECTION_KEYS, TOML_PARAMS, Parameter, check_gain, \
    fittable_keys, mckibben_limits, parameter, schema_table, uncertain_keys
from ._sections import Controller, Dynamics, Geometry, Muscle, Payload, Pressure, \
    TuningDefaults, check_requirements
from ._toml import to_toml

__all__ = [
    "SCHEMA", "PARAMETERS", "Parameter", "parameter", "PARAM_NAMES", "TOML_PARAMS",
    "SECTION_KEYS", "fittable_keys", "uncertain_keys", "schema_table", "check_gain",
    "GAIN_RANGE", "mckibben_limits",
    "Geometry", "Muscle", "Dynamics", "Payload", "TuningDefaults", "Pressure", "Controller",
    "check_requirements", "INTEGRATORS", "MUSCLE_LAWS", "PRESSURE_MODES", "NEUTRAL_BRAID_DEG",
    "ActuatorParams", "SECTIONS", "INERTIA_FACTOR",
    "PRESETS", "DEFAULT_PRESET", "RIG_MUSCLE", "RIG_REACH_DEG", "preset_descriptions",
    "preset", "params_from_dict", "load_config", "apply_overrides", "resolve_params",
    "fitted_toml", "parse_key_range", "to_toml",
]
