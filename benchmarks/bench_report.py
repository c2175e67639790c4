"""Benchmark: wall time of the default ``kitune report`` (target <= 5 s on 2 cores).

Prints the end-to-end time of the command (best of three) next to ``python -c "import
control"``, its ratio to the 5 s target, and the report's own progress lines, which show where
the time goes. Run: ``python benchmarks/bench_report.py``.
"""

import subprocess
import sys
import tempfile
import time
from pathlib import Path


def main():
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "report.pdf"
        t_report = float("inf")
        for _ in range(3):
            t0 = time.perf_counter()
            res = subprocess.run([sys.executable, "-m", "kitune", "report", "-o", str(out)],
                                 capture_output=True, text=True, check=True)
            t_report = min(t_report, time.perf_counter() - t0)
    t0 = time.perf_counter()
    subprocess.run([sys.executable, "-c", "import control"], check=True)
    t_import = time.perf_counter() - t0
    print(res.stderr.strip())
    print(f"kitune report: {t_report:.2f} s (target <= 5 s, ratio {t_report / 5.0:.2f}); "
          f"import control: {t_import:.2f} s")


if __name__ == "__main__":
    main()
