"""Identification: logged responses, and the fit of the model's parameters to them."""

from ._fit import Log, read_log, parameter_bounds, Estimate, FitResult, fit_parameters, \
    MIN_SAMPLES_PER_PARAMETER, MAX_SUBSTEPS

__all__ = ["Log", "read_log", "parameter_bounds", "Estimate", "FitResult", "fit_parameters",
           "MIN_SAMPLES_PER_PARAMETER", "MAX_SUBSTEPS"]
