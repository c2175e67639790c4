"""kitune.symbolic: the actuator model as CasADi expressions, and its parameters."""

from .errors import ActuatorError, ConfigError, ConvergenceWarning, DataError, FitError, \
    InfeasibleError, ModelFrozenError, OptionError, OutputError, PhysicalRangeError, \
    UnknownQuantityError
from .model import MAX_POINTS, POINT_QUANTITIES, ActuatorModel, build_actuator_model, \
    param_matrix
from .params import DEFAULT_PRESET, PARAM_NAMES, PRESETS, ActuatorParams, Controller, Pressure, \
    Dynamics, Geometry, Muscle, Payload, TuningDefaults, apply_overrides, load_config, \
    params_from_dict, preset, preset_descriptions, resolve_params, to_toml
from .results import Result, jsonable

__all__ = [
    "ActuatorError", "ConfigError", "ConvergenceWarning", "DataError", "FitError",
    "InfeasibleError", "ModelFrozenError",
    "OptionError", "OutputError", "PhysicalRangeError", "UnknownQuantityError", "MAX_POINTS",
    "POINT_QUANTITIES", "ActuatorModel", "build_actuator_model", "param_matrix",
    "DEFAULT_PRESET", "PARAM_NAMES", "PRESETS", "ActuatorParams", "Controller", "Pressure",
    "Dynamics",
    "Geometry", "Muscle", "Payload", "TuningDefaults", "apply_overrides", "load_config",
    "params_from_dict", "preset", "preset_descriptions", "resolve_params", "to_toml", "Result",
    "jsonable",
]
