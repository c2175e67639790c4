"""kitune: analysis and integral-gain tuning of joints driven by antagonistic artificial muscles.

The public facade. The model and its parameters (``kitune.symbolic``) load with the package;
the analysis and tuning names (``kitune.tuning``) load on first use, so that ``import kitune``
stays as light as CasADi itself.

Examples
--------
>>> import kitune
>>> model = kitune.build_actuator_model()
>>> params = kitune.preset("bonnaud2015-fig6")
>>> round(float(model.evaluate("k_lim", [1.0], params)[0]), 2)
174.68
"""

import importlib
import pathlib
from importlib.metadata import PackageNotFoundError, version

# In a source checkout the three packages sit beside this folder; setuptools' package-dir
# mapping puts them inside it on installation. Let ``kitune.symbolic`` resolve in both.
_HERE = pathlib.Path(__file__).resolve().parent
if not (_HERE / "symbolic").is_dir() and (_HERE.parent / "symbolic" / "__init__.py").is_file():
    __path__.append(str(_HERE.parent))

from .symbolic import (DEFAULT_PRESET, PRESETS, ActuatorError, ActuatorParams,  # noqa: E402
                       ConfigError, ConvergenceWarning, InfeasibleError, ModelFrozenError,
                       OptionError, PhysicalRangeError, UnknownQuantityError, apply_overrides,
                       build_actuator_model, jsonable, load_config,
                       preset, resolve_params, to_toml)

try:
    __version__ = version("kitune")
except PackageNotFoundError:  # running from a source tree that was never installed
    __version__ = "unknown"

#: Names loaded from ``kitune.tuning`` on first use: name -> module.
_LAZY = {
    "Requirements": "tuning.design", "TuningDomain": "tuning.design",
    "OptimiserSettings": "tuning.design",
    "choose_integral_gain": "tuning.design", "tuning_domain": "tuning.design",
    "verify_gain": "tuning.design", "TuningResult": "tuning.design",
    "margin_sweep": "tuning.analysis", "operating_loop": "tuning.analysis",
    "root_locus_sweep": "tuning.analysis",
    "theta_k_map": "tuning.maps", "theta_inertia_map": "tuning.maps",
    "theta_payload_map": "tuning.maps",
    "simulate_closed_loop": "tuning.simulate", "run_scenario": "tuning.simulate",
    "SimulationSettings": "tuning.simulate", "Reference": "tuning.simulate",
    "Study": "tuning.studies", "compute_study": "tuning.studies",
    "paper_comparison": "tuning.studies", "PaperComparison": "tuning.studies",
    "explore": "reports.explore",
}

__all__ = [
    "__version__", "DEFAULT_PRESET", "PRESETS", "ActuatorError", "ActuatorParams", "ConfigError",
    "ConvergenceWarning", "InfeasibleError", "ModelFrozenError", "OptionError",
    "PhysicalRangeError", "UnknownQuantityError", "jsonable",
    "apply_overrides", "build_actuator_model", "load_config", "preset", "resolve_params",
    "to_toml", *_LAZY,
]


def __getattr__(name):
    if name in _LAZY:
        value = getattr(importlib.import_module(f".{_LAZY[name]}", __name__), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'kitune' has no attribute {name!r}")


def __dir__():
    return sorted(set(globals()) | set(_LAZY))
