"""The loop as configured at a set of operating points: one result (continuous margins in one
vectorised pass, every crossover, the sampled loop's margins) for every command."""

from ._analysis import HEADLINE, LoopAnalysis, loop_analysis

__all__ = ["LoopAnalysis", "loop_analysis", "HEADLINE"]
