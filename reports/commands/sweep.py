"""``kitune sweep``: thousands of joints drawn from distributions; yield and sensitivities."""

import json
import os
import sys

from ...symbolic import OptionError
from ...symbolic.model import build_actuator_model
from ...symbolic.results import format_gain
from ..export import FIGURE_SUFFIXES, check_output_path, write_figure
from ..options import add_domain, add_gain, add_requirements, add_sampling, controller_from, \
    domain_from, gain_or_tuned, requirements_from
from ..tables import format_number, format_table

__all__ = ["LOOP", "NAME", "HELP", "sweep_text"]

LOOP = "configured"  # the first output line says which loop (reports.cli)
NAME = "sweep"
HELP = "many joints drawn from distributions: the yield, quantiles and sensitivities"


def add_arguments(sub):
    """``--vary``, ``--from-fit``, ``--samples``, the execution and the output."""
    from ...tuning.sweep import SWEEP_QUANTITIES
    sub.add_argument("--vary", action="append", default=[], metavar="KEY=DIST",
                     help="a parameter (TOML name and unit) and its distribution: "
                     "uniform(lo,hi), normal(mean,sd), lognormal(mean,sd) (of the value), or "
                     "grid(lo,hi,n) (a design grid, crossed with the draws); repeatable")
    sub.add_argument("--from-fit", metavar="FIT.json",
                     help="also draw the parameters of a fit (kitune fit --out fit.json) from "
                     "its estimates and covariance, as a multivariate normal")
    sub.add_argument("--samples", type=int, required=True, metavar="N",
                     help="random draws (each at every point of the grids)")
    sub.add_argument("--seed", type=int, default=0, metavar="S",
                     help="of the draws (default 0); the same seed gives the same results "
                     "for any number of workers")
    add_gain(sub, what="the gain of the margins (default the gain kitune tune recommends for "
             "the nominal joint)")
    sub.add_argument("--compute", default="reach,gain,margins", metavar="LIST",
                     help="of " + ", ".join(SWEEP_QUANTITIES) + " (default reach,gain,margins; "
                     "certified proves each sample with certify, slowly)")
    where = sub.add_mutually_exclusive_group()
    where.add_argument("--workers", type=int, metavar="N",
                       help="local processes (default: one per core, at most one per batch; "
                       "1: in this process)")
    where.add_argument("--dask", metavar="ADDRESS",
                       help="a Dask scheduler's address, or local[:N] for a LocalCluster of N "
                       "workers kitune starts and stops (needs kitune[scale])")
    sub.add_argument("--out", metavar="DIR.parquet",
                     help="write the samples batch by batch into this folder (NAME.parquet: "
                     "Parquet files, needs kitune[scale]; NAME.csv: CSV files)")
    sub.add_argument("--resume", action="store_true",
                     help="complete the sweep in --out without recomputing its finished "
                     "batches")
    sub.add_argument("--figure", metavar="FILE",
                     help="histograms and the quantities against their most influential "
                     "parameter (.png .pdf .svg)")
    add_domain(sub, "where the margins are the smallest and the gain robust")
    add_requirements(sub, extended=True)
    add_sampling(sub)


def _vary(items):
    out = {}
    for item in items:
        key, sep, text = item.partition("=")
        if not sep or not text.strip():
            raise OptionError(f"--vary {item!r}: expected KEY=DIST, e.g. --vary "
                              f"geometry.b=normal(0.07,0.002)")
        if key.strip() in out:
            raise OptionError(f"--vary {key.strip()} is given twice")
        out[key.strip()] = text.strip()
    return out


def _fit(path):
    if path is None:
        return None
    try:
        with open(path, encoding="utf-8") as fh:
            return json.load(fh)
    except OSError as err:
        raise OptionError(f"--from-fit {path}: cannot be read ({err.strerror})") from None
    except json.JSONDecodeError:
        raise OptionError(f"--from-fit {path}: not JSON (write it with kitune fit --out "
                          f"fit.json)") from None


def run(args, params):
    """Plan, evaluate and summarise the sweep."""
    from ...tuning.sweep import BATCH_SIZE, plan_sweep, run_sweep
    if args.resume and args.out is None:
        raise OptionError("--resume completes the sweep in --out: give --out")
    if args.workers is not None and not 1 <= args.workers <= 256:
        raise OptionError(f"--workers {args.workers}: allowed 1 to 256")
    figure = None if args.figure is None else check_output_path(args.figure, FIGURE_SUFFIXES,
                                                                option="--figure")
    compute = tuple(c.strip() for c in args.compute.split(",") if c.strip())
    domain = domain_from(args, params)
    requirements = requirements_from(args, params)
    vary, fit = _vary(args.vary), _fit(args.from_fit)
    model = build_actuator_model()
    controller = controller_from(args, params)
    k_i, notes = gain_or_tuned(args, model, params, "sweep the margins", controller=controller,
                               prove=False)
    plan = plan_sweep(params, vary, samples=args.samples, seed=args.seed, from_fit=fit,
                      k_i=k_i, compute=compute, controller=controller)

    def progress(text):
        if not args.json:
            sys.stderr.write(f"{text}\n")
    workers = args.workers or min(os.cpu_count() or 1, -(-plan.n // BATCH_SIZE))
    res = run_sweep(params, plan, domain, requirements, workers=workers, dask=args.dask,
                    out=args.out, resume=args.resume, progress=progress)
    data = res.to_dict()
    if figure is not None:
        from ..figures import plot_sweep
        write_figure(plot_sweep(res)[0].figure, figure)
        data["figure"] = str(figure)
    text = sweep_text(res, params, notes)
    if figure is not None:
        text += f"\nwrote {figure}"
    return data, text


def sweep_text(res, params, notes=()):
    """The text of ``kitune sweep`` from a SweepResult.

    Parameters
    ----------
    res : SweepResult
        The result.
    params : ActuatorParams
        The nominal actuator.
    notes : sequence of str
        Where the gain came from.

    Returns
    -------
    str
    """
    plan, s = res.plan, res.summary
    loop = "the continuous loop" if plan.sampling is None else "the sampled loop"
    lines = [f"sweep of {params.name}: {plan.n} joints of {loop}, margins at "
             f"{format_gain(plan.k_i, params.pressure.gain_scale)}, on {res.backend} "
             f"({res.computed} batches computed, {res.resumed} resumed)", *notes,
             "varied: " + ", ".join(f"{k} ~ {d}" for k, d in zip(plan.keys,
                                                               plan.distributions))]
    if "yield" in s:
        lo, hi = s["yield_ci95"]
        what = ("meets every requirement" if plan.sampling is None
                else "stable, GM and PM met, as the sampled tuning requires")
        lines.append(f"yield ({what} over the range): {100 * s['yield']:.2f} "
                     f"% (95 % interval {100 * lo:.2f} to {100 * hi:.2f} %)")
    if "certified_fraction" in s:
        lines.append(f"certified: {100 * s['certified_fraction']:.2f} %")
    rows = [[name, q["quantiles"][5], q["quantiles"][50], q["quantiles"][95], q["mean"]]
            for name, q in s["quantities"].items()]
    if rows:
        lines += ["", format_table(["quantity", "5 %", "median", "95 %", "mean"], rows)]
    if s["sensitivity"]:
        lines += ["", format_table(
            ["quantity", "parameter", "rank correlation", "first-order Sobol"],
            [[r["quantity"], r["parameter"], r["rank_correlation"], r["sobol_first"]]
             for r in s["sensitivity"]])]
    if res.out:
        lines.append(f"\nsamples written to {res.out} (one file per batch of "
                     f"{format_number(min(plan.n, 1000))})")
    return "\n".join(lines)
