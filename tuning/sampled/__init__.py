"""The sampled loop: the exact discrete model, its margins, root loci and tuning."""

from ._loop import SampledLoop, SampledMargins, sampled_margins, SampledTuning, sampled_gain, \
    sampled_check, INTEGRATORS, MAX_DELAY_STEPS, split_delay, loop_settings, \
    crossover_gain_bound, slowest_time_constant, check_sample_time, SampledPolynomials, \
    sampled_polynomials, SampledRootLocus, sampled_root_locus
from ._dense import SampledVerification, dense_sampled_margins, grid_sampled_margins, \
    grid_polynomials, grid_crossover_bounds, verify_sampled_gain

__all__ = ["SampledLoop", "SampledMargins", "sampled_margins", "SampledTuning", "sampled_gain",
           "sampled_check", "INTEGRATORS", "MAX_DELAY_STEPS", "split_delay", "loop_settings",
           "crossover_gain_bound", "slowest_time_constant", "check_sample_time",
           "SampledPolynomials", "sampled_polynomials", "SampledRootLocus", "sampled_root_locus",
           "SampledVerification", "dense_sampled_margins", "grid_sampled_margins",
           "grid_polynomials", "grid_crossover_bounds", "verify_sampled_gain"]
