"""kitune.tuning: numbers from the model — python-control analysis, maps, tuning, simulation."""

__all__ = []
