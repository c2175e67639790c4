"""Studies: the paper's claims against the model, and the report's whole study."""

from ._parts import PartBatch, default_workers
from ._paper import PAPER_GAINS_BAR, Sensitivity, PaperClaim, PaperComparison, paper_comparison
from ._study import Skipped, Study, compute_study, CertificateStudy, certificate_study, \
    REPORT_CERTIFICATE_BOXES, REPORT_REGION_BOXES, SamplingStudy, sampling_study, SAMPLING_GRID

__all__ = ["PAPER_GAINS_BAR", "Sensitivity", "PaperClaim", "PaperComparison", "paper_comparison",
           "Skipped", "Study", "compute_study", "CertificateStudy", "certificate_study",
           "REPORT_CERTIFICATE_BOXES", "REPORT_REGION_BOXES", "SamplingStudy", "sampling_study",
           "SAMPLING_GRID", "PartBatch", "default_workers"]
