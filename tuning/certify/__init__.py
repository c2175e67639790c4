"""Proofs: certificates of the requirements over continuous boxes, the recommended gain proven,
and regions of attraction."""

from ._certificate import REQUIREMENTS, RequirementCertificate, Certificate, certify, \
    requirement_levels, point_margins, evaluation_error, EVALUATION_ULPS, EDGE
from ._proven import PROOF_STEP, ProvenGain, proven_gain
from ._region import RegionOfAttraction, region_of_attraction, boundary_trajectories, Q_CANDIDATES

__all__ = ["REQUIREMENTS", "RequirementCertificate", "Certificate", "certify",
           "requirement_levels", "point_margins", "evaluation_error", "EVALUATION_ULPS", "EDGE",
           "PROOF_STEP", "ProvenGain", "proven_gain", "RegionOfAttraction",
           "region_of_attraction", "boundary_trajectories", "Q_CANDIDATES"]
