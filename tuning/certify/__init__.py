"""Proofs: certificates of the requirements over continuous boxes, and regions of attraction."""

from ._certificate import REQUIREMENTS, RequirementCertificate, Certificate, certify, \
    requirement_levels, point_margins, certified_gain, CertifiedGain, evaluation_error, \
    EVALUATION_ULPS, EDGE
from ._region import RegionOfAttraction, region_of_attraction, boundary_trajectories, Q_CANDIDATES

__all__ = ["REQUIREMENTS", "RequirementCertificate", "Certificate", "certify",
           "requirement_levels", "point_margins", "certified_gain", "CertifiedGain",
           "evaluation_error", "EVALUATION_ULPS", "EDGE", "RegionOfAttraction",
           "region_of_attraction", "boundary_trajectories", "Q_CANDIDATES"]
