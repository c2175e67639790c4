"""Choosing the gain: requirements and domains, the k_I optimiser and its verification, robust
tuning, and the gain for the loop as configured."""

from ._settings import Requirements, TuningDomain, OptimiserSettings, OBJECTIVES, DOMAIN_KINDS
from ._optimise import PointMargins, Verification, TuningResult, choose_integral_gain, \
    tuning_domain, verify_gain
from ._robust import UncertainBox, RobustTuning, robust_gain, parse_uncertain
from ._loop_tuning import LoopTuning, tune_loop

__all__ = ["Requirements", "TuningDomain", "OptimiserSettings", "OBJECTIVES", "DOMAIN_KINDS",
           "PointMargins", "Verification", "TuningResult", "choose_integral_gain",
           "tuning_domain", "verify_gain", "UncertainBox", "RobustTuning", "robust_gain",
           "parse_uncertain", "LoopTuning", "tune_loop"]
