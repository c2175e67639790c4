"""Benchmark: every command's speed target of issue 22, end to end as a user runs it.

Each command runs in a fresh interpreter (best of ``--repeat``, default 2) and is set against
the imports it cannot avoid (``python -c "import kitune.reports.cli, casadi, control, numpy"``,
with matplotlib for the report), timed the same way in runs alternating with the command's
own: the speed of these machines drifts by up to 2x within minutes, so a baseline measured
once at the start can be off by seconds for a command run later. Printed are the command's
time, its imports', the difference ("beyond imports") against the target, and their ratio.
Targets: ``tune`` with its proof <= 2 s beyond imports on every preset, and with
``--sample-time`` <= 2 s; ``certify`` (defaults) <= 3 s on every preset; ``simulate`` (default
step) <= 1 s; ``report`` <= 5 s on the default preset and <= 8 s on the rig with
``--sample-time 0.01 --delay 0.01 --valve-tau 0.02``, with the report's progress lines, which
say where its time goes (each line's time is when that step starts; on two processes, a part
the second one computes is announced when the first hears of it, and ``bench_report.py`` times
the steps on one process). The fit's target is ``bench_fit.py``'s. Run:
``python benchmarks/bench_commands.py [--repeat N]``.
"""

import argparse
import subprocess
import sys
import tempfile
import time
from pathlib import Path

PRESETS = ("bonnaud2015-fig4", "bonnaud2015-fig6", "bonnaud2015-rig")
IMPORTS = "import kitune.reports.cli, casadi, control, numpy"


def wall(argv, baseline, repeat):
    """Best wall times of a command and of its baseline over ``repeat`` runs of each,
    alternating, and the command's last stderr [s]."""
    best, base, err = float("inf"), float("inf"), ""
    for _ in range(repeat):
        t0 = time.perf_counter()
        subprocess.run(baseline, check=True, capture_output=True)
        t1 = time.perf_counter()
        res = subprocess.run(argv, check=True, capture_output=True, text=True)
        t2 = time.perf_counter()
        base, best, err = min(base, t1 - t0), min(best, t2 - t1), res.stderr
    return best, base, err


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=2)
    repeat = parser.parse_args().repeat
    kitune = [sys.executable, "-m", "kitune"]
    base = [sys.executable, "-c", IMPORTS]
    base_mpl = [sys.executable, "-c", IMPORTS + ", matplotlib.pyplot"]
    print(f"imports: {IMPORTS} (with matplotlib.pyplot for the report)")
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        cases = [(f"tune --preset {p}", ["tune", "--preset", p], 2.0, base) for p in PRESETS]
        cases.append(("tune --preset bonnaud2015-rig --sample-time 0.01",
                      ["tune", "--preset", "bonnaud2015-rig", "--sample-time", "0.01"], 2.0,
                      base))
        cases += [(f"certify --preset {p}", ["certify", "--preset", p], 3.0, base)
                  for p in PRESETS]
        cases.append(("simulate", ["simulate"], 1.0, base))
        rig = ["--preset", "bonnaud2015-rig", "--sample-time", "0.01", "--delay", "0.01",
               "--valve-tau", "0.02"]
        cases += [("report", ["report", "-o", str(Path(tmp) / "a.pdf")], 5.0, base_mpl),
                  ("report " + " ".join(rig), ["report", *rig, "-o", str(Path(tmp) / "b.pdf")],
                   8.0, base_mpl)]
        for name, argv, target, imports in cases:
            seconds, imports, err = wall(kitune + argv, imports, repeat)
            beyond = seconds - imports
            rows.append((name, seconds, beyond, target, seconds / imports))
            print(f"kitune {name}: {seconds:.2f} s, imports {imports:.2f} s, beyond imports "
                  f"{beyond:.2f} s (target "
                  f"<= {target:g} s: {'met' if beyond <= target else 'NOT met'}), ratio to "
                  f"imports {seconds / imports:.2f}")
            if argv[0] == "report":
                print("  " + err.strip().replace("\n", "\n  "))
    missed = [r[0] for r in rows if r[2] > r[3]]
    print(f"{len(rows) - len(missed)} of {len(rows)} targets met"
          + (f"; not met: {', '.join(missed)}" if missed else ""))


if __name__ == "__main__":
    main()
