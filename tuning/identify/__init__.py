"""Identification: logged responses, and the fit of the model's parameters to them."""

from ._fit import Log, read_log, read_logs, parameter_bounds, Estimate, FitResult, fit_parameters, \
    residual_check, RESIDUAL_FLOOR_DEG, WHITENESS_LEVEL, NOISE_RATIO, \
    MIN_SAMPLES_PER_PARAMETER, MAX_SUBSTEPS

__all__ = ["Log", "read_log", "read_logs", "parameter_bounds", "Estimate", "FitResult",
           "fit_parameters", "residual_check", "RESIDUAL_FLOOR_DEG", "WHITENESS_LEVEL",
           "NOISE_RATIO", "MIN_SAMPLES_PER_PARAMETER", "MAX_SUBSTEPS"]
