"""Sweeps of many joints: sampled parameters evaluated in batches by the closed-form path,
serially, on local processes or on a Dask cluster; the yield and the sensitivities."""

from ._sweep import SWEEP_QUANTITIES, BATCH_SIZE, N_THETA, Distribution, parse_distribution, \
    SweepPlan, plan_sweep, evaluate_batch, SweepResult, run_sweep, summarise, MissingScaleError

__all__ = ["SWEEP_QUANTITIES", "BATCH_SIZE", "N_THETA", "Distribution", "parse_distribution",
           "SweepPlan", "plan_sweep", "evaluate_batch", "SweepResult", "run_sweep", "summarise",
           "MissingScaleError"]
