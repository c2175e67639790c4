"""Designing the joint itself: geometry, muscles and pressures chosen by IPOPT on the model's
CasADi graph, for the reach, the torque, the robust safe gain or the decay rate."""

from ._design import DESIGN_KEYS, DESIGN_OBJECTIVES, N_STARTS, JointDesign, design_joint, \
    parse_bounds

__all__ = ["DESIGN_KEYS", "DESIGN_OBJECTIVES", "N_STARTS", "JointDesign", "design_joint",
           "parse_bounds"]
