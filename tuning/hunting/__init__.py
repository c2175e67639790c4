"""Hunting under integral action and stiction: the exact stick-to-stick return map's limit
cycles, the describing-function estimate, maps over target angle and gain."""

from ._hunting import LimitCycle, DescribingFunctionEstimate, HuntingPoint, HuntingMap, \
    HuntingFreeGain, hunting_point, hunting_map, hunting_free_gain, describing_function_estimate, \
    SCAN_POINTS, RUN_EVALUATIONS, POINT_EVALUATIONS

__all__ = ["LimitCycle", "DescribingFunctionEstimate", "HuntingPoint", "HuntingMap",
           "HuntingFreeGain", "hunting_point", "hunting_map", "hunting_free_gain",
           "describing_function_estimate", "SCAN_POINTS", "RUN_EVALUATIONS",
           "POINT_EVALUATIONS"]
