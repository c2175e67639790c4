"""``kitune report``: one PDF from the geometry to the tuned, simulated loop."""

import sys
import time

from ...symbolic.model import build_actuator_model
from ..export import check_output_path, version
from ..options import add_sampling, controller_from

__all__ = ["NAME", "HELP"]

NAME = "report"
HELP = "one PDF from the geometry to the tuned, simulated loop"


def add_arguments(sub):
    """``-o FILE.pdf``, ``--no-simulation`` and ``--quiet``."""
    sub.add_argument("-o", "--output", default="report.pdf", metavar="FILE.pdf",
                     help="where to write the PDF (default report.pdf)")
    sub.add_argument("--no-simulation", action="store_true",
                     help="leave out the simulated responses")
    sub.add_argument("--quiet", action="store_true", help="no progress lines on stderr")
    add_sampling(sub)


def run(args, params):
    """Compute the study, draw its pages, write the PDF; the study's summary as data."""
    from ...tuning.design import tuning_domain
    from ...tuning.studies import compute_study
    from ..pdf import build_report, write_report
    out = check_output_path(args.output, (".pdf",), option="-o")
    tuning_domain(params)  # refuse a bad [tuning] section before any work
    controller = controller_from(args, params)
    start = time.perf_counter()

    def progress(text):
        if not args.quiet:
            sys.stderr.write(f"[{time.perf_counter() - start:5.1f} s] {text}\n")
    study = compute_study(build_actuator_model(), params, simulate=not args.no_simulation,
                          progress=progress, controller=controller)
    pages = build_report(study, version=version(), progress=progress)
    progress(f"writing {len(pages)} pages")
    write_report(out, pages, title=f"kitune report: {params.name}",
                 subject="Static model, stability, robust integral gain and simulated responses "
                 "of an antagonistic artificial-muscle joint", version=version())
    return {"file": str(out), "pages": len(pages), **study.to_dict()}, str(out)
