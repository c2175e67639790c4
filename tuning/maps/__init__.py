"""Stability maps over the joint angle and the gain, inertia or tip payload, continuous and
sampled (above ``analysis`` and ``sampled``, which they draw on)."""

from ._maps import MapAxis, StabilityMap, theta_k_map, theta_inertia_map, theta_payload_map, \
    sampled_k_cross, SAMPLED_LOADS, MAP_KINDS

__all__ = ["MapAxis", "StabilityMap", "theta_k_map", "theta_inertia_map", "theta_payload_map",
           "sampled_k_cross", "SAMPLED_LOADS", "MAP_KINDS"]
