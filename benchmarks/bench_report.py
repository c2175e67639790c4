"""Benchmark: wall time of ``kitune report``, beyond its imports, and where it goes.

Two configurations, the targets of issue 22: the default preset (<= 5 s beyond imports) and
the rig under a sampled controller, ``--preset bonnaud2015-rig --sample-time 0.01 --delay 0.01
--valve-tau 0.02`` (<= 8 s beyond imports). For each: the command's wall time (best of
``--runs``) against a baseline timed in runs alternating with the command's, ``python -c``
importing what the command imports (kitune's CLI, python-control, scipy.signal, matplotlib's
PDF backend), and the same command on one process (``kitune.tuning.studies.default_workers``
set to 1: what the command does where it cannot fork a second process); then, in this
process, where the time goes: each step of the study computed on one process, timed from its
progress lines (the first step holds the lazy import of python-control, which the baseline
also counts), and the time each page takes to draw and write (``matplotlib``'s ``savefig``
into a PDF).
Run: ``python benchmarks/bench_report.py [--runs 3]``.
"""

import argparse
import subprocess
import sys
import tempfile
import time
from pathlib import Path

CONFIGS = {
    "default preset": ([], 5.0),
    "rig, Ts 10 ms, delay 10 ms, valve lag 20 ms": (
        ["--preset", "bonnaud2015-rig", "--sample-time", "0.01", "--delay", "0.01",
         "--valve-tau", "0.02"], 8.0),
}
IMPORTS = ("import kitune.reports.cli, control, scipy.signal, "
           "matplotlib.backends.backend_pdf")


#: ``python -m kitune`` with the study on one process.
ONE_PROCESS = ("import sys, kitune.tuning.studies as s; s.default_workers = lambda: 1; "
               "from kitune.reports.cli import entry; sys.exit(entry())")


def wall(argv, runs):
    """The best wall times of the baseline's imports, of ``python -m kitune *argv`` and of the
    same on one process, the runs interleaved (these machines' speed drifts by up to 2x within
    minutes: a baseline timed once, apart from the runs, is not theirs)."""
    best = [float("inf")] * 3
    for _ in range(runs):
        for k, head in enumerate((["-c", IMPORTS], ["-m", "kitune", *argv],
                                  ["-c", ONE_PROCESS, *argv])):
            t0 = time.perf_counter()
            subprocess.run([sys.executable, *head], capture_output=True, text=True, check=True)
            best[k] = min(best[k], time.perf_counter() - t0)
    return best


def profile(argv):
    """(seconds, step) of each step of the study on one process, and (seconds, title) of each
    page's savefig."""
    from matplotlib.backends.backend_pdf import PdfPages

    from kitune.reports.cli import COMMANDS
    from kitune.reports.options import controller_from
    from kitune.reports.parsing import build_parser
    from kitune.reports.pdf import build_report
    from kitune.symbolic import build_actuator_model
    from kitune.symbolic.params import resolve_params
    from kitune.tuning.studies import compute_study
    args = build_parser(COMMANDS, "bench").parse_args(["report", *argv])
    params = resolve_params(args.preset_name, args.config, args.overrides)
    marks, t0 = [], time.perf_counter()
    study = compute_study(build_actuator_model(), params, workers=1,
                          controller=controller_from(args, params),
                          progress=lambda text: marks.append((time.perf_counter() - t0, text)))
    total = time.perf_counter() - t0
    ends = [t for t, _ in marks[1:]] + [total]
    out = []
    with tempfile.TemporaryDirectory() as tmp, PdfPages(Path(tmp) / "p.pdf") as pdf:
        for page in build_report(study, version="bench"):
            t0 = time.perf_counter()
            pdf.savefig(page.figure)
            out.append((time.perf_counter() - t0, page.title))
    return [(end - t, text) for (t, text), end in zip(marks, ends)], out


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=3)
    args = ap.parse_args()
    print(f"baseline: python -c '{IMPORTS}', timed alongside each command's runs")
    with tempfile.TemporaryDirectory() as tmp:
        for name, (argv, target) in CONFIGS.items():
            t_import, total, one = wall(["report", *argv, "-o", str(Path(tmp) / "r.pdf")],
                                        args.runs)
            beyond = total - t_import
            print(f"\nkitune report, {name}: {total:.2f} s, imports {t_import:.2f} s, "
                  f"{beyond:.2f} s beyond the imports (target <= {target:g} s: ratio "
                  f"{beyond / target:.2f}, {'met' if beyond <= target else 'NOT met'}); on one "
                  f"process {one:.2f} s, {one - t_import:.2f} s beyond the imports")
            study_steps, page_times = profile(argv)
            print("  the study's steps on one process (in this process):")
            for dt, text in study_steps:
                print(f"    {dt:6.2f} s  {text}")
            print("  per page (draw and write, in this process):")
            for dt, title in page_times:
                print(f"    {dt:5.2f} s  {title}")

if __name__ == "__main__":
    main()
