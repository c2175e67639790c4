"""Sweeps of many joints: sampled parameters, the closed-form quantities of each, the yield
and the sensitivities, serial, on local processes or on a Dask cluster.

The samples are drawn once, up front, from the seed, so a sweep's numbers do not depend on how
many workers evaluate it; they are evaluated in batches by the vectorised closed-form path of
the model (``ActuatorModel.evaluate`` with each sample's parameters as columns: one mapped
CasADi call per batch). With an output folder every batch is written as it completes (one file
per batch, atomically), beside a manifest of the sweep, so an interrupted run loses nothing and
``resume`` computes only the missing batches.
"""

import dataclasses
import json
import math
import os
import pathlib
import tempfile
from dataclasses import dataclass, field

import numpy as np

from ...symbolic import ActuatorError, OptionError
from ...symbolic.errors import format_value
from ...symbolic.params import PARAMETERS, parameter
from ...symbolic.results import Result, jsonable

__all__ = ["SWEEP_QUANTITIES", "BATCH_SIZE", "Distribution", "parse_distribution",
           "SweepPlan", "plan_sweep", "evaluate_batch", "SweepResult", "run_sweep",
           "MissingScaleError", "N_THETA", "summarise"]

#: What a sweep can compute per sample.
SWEEP_QUANTITIES = ("reach", "gain", "margins", "certified")
#: Samples per batch (one mapped evaluation, one output file).
BATCH_SIZE = 1000
#: Angles of each sample's grid over the required range (× the load's two ends).
N_THETA = 41
#: The distributions a parameter can follow.
_KINDS = {"uniform": 2, "normal": 2, "lognormal": 2, "grid": 3}
#: Equal-count bins of the given-data estimate of a first-order Sobol index.
_SOBOL_BINS = 20


class MissingScaleError(ActuatorError, ImportError):
    """Dask or pyarrow, which a command asked for, is not installed."""


def _need(module, what):
    try:
        return __import__(module)
    except ImportError:
        raise MissingScaleError(f"{what} needs {module}, which is not installed: pip install "
                                f"'kitune[scale]'") from None


@dataclass(frozen=True)
class Distribution(Result):
    """One varied parameter's distribution, in its TOML unit.

    Attributes
    ----------
    key : str
        The TOML name.
    kind : str
        ``uniform`` (lo, hi), ``normal`` (mean, sd), ``lognormal`` (mean, sd of the value
        itself, not of its log) or ``grid`` (lo, hi, n: a design grid).
    args : tuple of float
        As the kind takes them.
    """

    key: str
    kind: str
    args: tuple

    @property
    def text(self):
        """As the user writes it, ``normal(0.07,0.005)``."""
        return f"{self.kind}({','.join(format_value(a) for a in self.args)})"

    def sample(self, rng, n):
        """n draws (not for a grid).

        Parameters
        ----------
        rng : numpy.random.Generator
        n : int

        Returns
        -------
        ndarray
        """
        a, b = self.args[:2]
        if self.kind == "uniform":
            return rng.uniform(a, b, n)
        if self.kind == "normal":
            return rng.normal(a, b, n)
        sigma2 = math.log1p((b / a) ** 2)      # lognormal with mean a and sd b
        return rng.lognormal(math.log(a) - sigma2 / 2, math.sqrt(sigma2), n)


def parse_distribution(key, text):
    """``KIND(ARGS)`` for a parameter.

    Parameters
    ----------
    key : str
        The TOML name.
    text : str
        ``uniform(lo,hi)``, ``normal(mean,sd)``, ``lognormal(mean,sd)`` or ``grid(lo,hi,n)``.

    Returns
    -------
    Distribution
    """
    kind, sep, rest = text.strip().partition("(")
    kind = kind.strip()
    try:
        args = tuple(float(v) for v in rest.rstrip(") ").split(",")) if sep else ()
    except ValueError:
        args = ()
    if kind not in _KINDS or len(args) != _KINDS[kind] or not rest.strip().endswith(")") \
            or not all(map(math.isfinite, args)):
        raise OptionError(f"vary {key}={text}: expected uniform(lo,hi), normal(mean,sd), "
                          f"lognormal(mean,sd) or grid(lo,hi,n)", arguments=("vary",))
    if kind in ("uniform", "grid") and not args[0] < args[1]:
        raise OptionError(f"vary {key}={text}: need lo < hi", arguments=("vary",))
    if kind in ("normal", "lognormal") and not args[1] > 0:
        raise OptionError(f"vary {key}={text}: the sd must be > 0", arguments=("vary",))
    if kind == "lognormal" and not args[0] > 0:
        raise OptionError(f"vary {key}={text}: a lognormal's mean must be > 0",
                          arguments=("vary",))
    if kind == "grid" and not (args[2] >= 2 and args[2] == int(args[2]) and args[2] <= 10_000):
        raise OptionError(f"vary {key}={text}: a grid's n must be a whole number from 2 to "
                          f"10000", arguments=("vary",))
    return Distribution(key, kind, args)


@dataclass(frozen=True)
class SweepPlan(Result):
    """What a sweep evaluates: the samples (drawn once from the seed) and the quantities.

    Attributes
    ----------
    keys : tuple of str
        The varied parameters (TOML names).
    distributions : tuple of str
        How each is drawn (``normal(...)``, or ``fit`` for the fit's multivariate normal).
    table : ndarray, shape (n, len(keys))
        The samples [TOML units].
    seed : int
        Of the draws.
    compute : tuple of str
        Of ``SWEEP_QUANTITIES``.
    k_i : float
        The gain the margins are computed at [the actuator's gain unit].
    grid_keys : tuple of str
        The varied parameters on a design grid (a full factorial, crossed with the random
        draws).
    sampling : dict or None
        The sampled controller the loop runs on (``loop_settings``: sample time, delay, valve
        lag, integrator); None: the continuous loop.
    """

    keys: tuple
    distributions: tuple
    table: np.ndarray = field(repr=False)
    seed: int
    compute: tuple
    k_i: float
    grid_keys: tuple = ()
    sampling: dict | None = None

    @property
    def n(self):
        """Samples."""
        return int(self.table.shape[0])

    def manifest(self, params):
        """What identifies the sweep (the resume check): the actuator, the definition and a
        digest of the table.

        Parameters
        ----------
        params : ActuatorParams
            The nominal actuator.

        Returns
        -------
        dict
        """
        return jsonable({"actuator": params.to_dict(), "keys": list(self.keys),
                         "distributions": list(self.distributions), "seed": self.seed,
                         "samples": self.n, "compute": list(self.compute), "k_i": self.k_i,
                         "sampling": self.sampling,
                         "batch_size": BATCH_SIZE,
                         "table_digest": _digest(self.table)})


def _digest(table):
    import hashlib
    return hashlib.sha256(np.ascontiguousarray(table, dtype=float).tobytes()).hexdigest()[:16]


def _vary_row(params, key):
    row = parameter(key, option="vary")
    if not row.vary:
        raise OptionError(f"vary {key}: not a number of the model kitune can vary per sample",
                          arguments=("vary",))
    law_of = row.section if row.used_by in ("linear", "mckibben") else None
    if law_of and getattr(params, law_of).law != row.used_by:
        raise OptionError(f"vary {key}: not used by {law_of}.law = "
                          f"\"{getattr(params, law_of).law}\"", arguments=("vary",))
    if row.used_by == "co-contraction" and not params.pressure.cocontraction:
        raise OptionError(f"vary {key}: used by pressure.mode = \"co-contraction\" only",
                          arguments=("vary",))
    return row


def _outside(row, values):
    """A mask of the values outside the row's range."""
    bad = ~np.isfinite(values)
    if row.lo is not None:
        bad |= values <= row.lo if row.lo_open else values < row.lo
    if row.hi is not None:
        bad |= values >= row.hi if row.hi_open else values > row.hi
    return bad


def _columns(params, keys, table):
    """Every parameter the rules across sections read, per sample [TOML units]."""
    cols = {}
    for key in ("geometry.a", "geometry.b", "geometry.h_a", "geometry.h_b", "biceps.l0"):
        row = PARAMETERS[key]
        cols[key] = np.full(table.shape[0], float(getattr(getattr(params, row.section),
                                                          row.name)))
    for j, key in enumerate(keys):
        cols[key] = table[:, j]
    return cols


def _rejections(params, keys, table):
    """(count, reason) of the samples that are not valid actuators, by the first rule each
    breaks: a parameter outside its range, or a rule across sections."""
    reasons = []
    for j, key in enumerate(keys):
        row = PARAMETERS[key]
        bad = _outside(row, table[:, j])
        if bad.any():
            lo = "-inf" if row.lo is None else format_value(row.lo)
            hi = "inf" if row.hi is None else format_value(row.hi)
            reasons.append((int(bad.sum()), f"{key} outside [{lo}, {hi}] {row.unit}"))
    c = _columns(params, keys, table)
    rules = [(np.abs(c["geometry.h_a"]) >= c["geometry.a"], "|geometry.h_a| >= geometry.a"),
             (np.abs(c["geometry.h_b"]) >= c["geometry.b"], "|geometry.h_b| >= geometry.b"),
             (c["geometry.a"] * c["geometry.h_b"] + c["geometry.b"] * c["geometry.h_a"] < 0,
              "the biceps line behind the joint (a h_b + b h_a < 0)"),
             (c["biceps.l0"] > c["geometry.a"] + c["geometry.b"],
              "biceps.l0 > geometry.a + geometry.b")]
    for bad, reason in rules:
        if bad.any():
            reasons.append((int(bad.sum()), reason))
    return reasons


def plan_sweep(params, vary, *, samples, seed=0, from_fit=None, k_i, compute=("reach",
               "gain", "margins"), controller=None):
    """The samples of a sweep, drawn once, checked against every parameter's range.

    Parameters
    ----------
    params : ActuatorParams
        The nominal actuator.
    vary : dict of str to str
        Key -> distribution text (``parse_distribution``).
    samples : int
        Random draws (each crossed with every point of the grid keys' factorial).
    seed : int
        Of the draws.
    from_fit : dict, optional
        ``kitune fit --json``'s output: its estimates and correlation as a multivariate
        normal of its keys.
    k_i : float
        The gain of the margins [the actuator's gain unit].
    compute : sequence of str
        Of ``SWEEP_QUANTITIES``.
    controller : Controller, optional
        The controller the loop runs on (default ``params.controller``): a sampled one makes
        the margins and the gain the sampled loop's.

    Returns
    -------
    SweepPlan

    Raises
    ------
    OptionError
        A key that cannot be varied, a bad distribution, or draws outside a parameter's range
        (how many, and which rule; never clipped).
    """
    for name in compute:
        if name not in SWEEP_QUANTITIES:
            raise OptionError(f"compute {name!r}: one of {', '.join(SWEEP_QUANTITIES)}",
                              arguments=("compute",))
    if not 1 <= samples <= 10**7:
        raise OptionError(f"samples {samples}: allowed 1 to 10000000", arguments=("samples",))
    dists = [parse_distribution(k, t) for k, t in vary.items()]
    for d in dists:
        _vary_row(params, d.key)
    rng = np.random.default_rng(seed)
    keys, texts, columns = [], [], []
    if from_fit is not None:
        fit_keys, mean, cov = _fit_normal(from_fit)
        for key in fit_keys:
            _vary_row(params, key)
            if key in vary:
                raise OptionError(f"vary {key}: also in the fit (--from-fit); give it once",
                                  arguments=("vary",))
        draws = rng.multivariate_normal(mean, cov, samples, method="cholesky")
        keys += fit_keys
        texts += ["fit"] * len(fit_keys)
        columns += list(draws.T)
    randoms = [d for d in dists if d.kind != "grid"]
    for d in randoms:
        keys.append(d.key)
        texts.append(d.text)
        columns.append(d.sample(rng, samples))
    if not keys and not any(d.kind == "grid" for d in dists):
        raise OptionError("vary: give at least one parameter to vary, e.g. vary "
                          "geometry.b=normal(0.07,0.002)", arguments=("vary",))
    table = np.column_stack(columns) if columns else np.zeros((samples, 0))
    grids = [d for d in dists if d.kind == "grid"]
    if grids:   # each random draw at every point of the grids' factorial
        axes = [np.linspace(d.args[0], d.args[1], int(d.args[2])) for d in grids]
        mesh = np.stack([m.ravel() for m in np.meshgrid(*axes, indexing="ij")], axis=1)
        if mesh.shape[0] * samples > 10**7:
            raise OptionError(f"vary: the grids give {mesh.shape[0]} points × {samples} samples"
                              f", more than 10^7", arguments=("vary",))
        table = np.column_stack([np.repeat(table, mesh.shape[0], axis=0),
                                 np.tile(mesh, (samples, 1))])
        keys += [d.key for d in grids]
        texts += [d.text for d in grids]
    rejected = _rejections(params, keys, table)
    if rejected:
        total = table.shape[0]
        raise OptionError(
            "vary: " + "; ".join(f"{n} of {total} samples have {why}" for n, why in rejected)
            + ": they are not valid joints (kitune never clips a draw); narrow the "
            "distribution, or use uniform(lo,hi) inside the range", arguments=("vary",))
    controller = params.controller if controller is None else controller
    if controller.sampled and "certified" in compute:
        raise OptionError("compute certified proves the continuous loop; with a sampled "
                          "controller leave it out", arguments=("compute",))
    from ..sampled import loop_settings
    return SweepPlan(tuple(keys), tuple(texts), table, int(seed), tuple(compute), float(k_i),
                     tuple(d.key for d in grids),
                     loop_settings(controller) if controller.sampled else None)


def _fit_normal(fit):
    try:
        keys = list(fit["keys"])
        est = fit["estimates"]
        mean = np.array([float(est[k]["value"]) for k in keys])
        sd = np.array([float(est[k]["stderr"]) for k in keys])
        corr = np.asarray(fit["correlation"], dtype=float).reshape(len(keys), len(keys))
    except (KeyError, TypeError, ValueError):
        raise OptionError("from-fit: not the output of kitune fit --json (it needs keys, "
                          "estimates with value and stderr, and correlation)",
                          arguments=("from_fit",)) from None
    if not (np.all(np.isfinite(sd)) and np.all(sd >= 0) and np.all(np.isfinite(corr))):
        raise OptionError("from-fit: the fit's standard errors or correlations are not finite "
                          "(a fit that did not determine its parameters)",
                          arguments=("from_fit",))
    return keys, mean, corr * np.outer(sd, sd)


def evaluate_batch(params, plan, domain, requirements, start, stop, offset=0):
    """The quantities of samples start..stop, by the vectorised closed-form path.

    Parameters
    ----------
    params : ActuatorParams
        The nominal actuator.
    plan : SweepPlan
        The sweep.
    domain : TuningDomain
        The required range and load.
    requirements : Requirements
        GM, PM, damping and decay.
    start, stop : int
        The batch's rows of ``plan.table``.
    offset : int
        The sample number of the table's first row (a plan holding one batch's rows).

    Returns
    -------
    dict of ndarray
        ``sample`` and one column per varied parameter and quantity.
    """
    from ...symbolic import build_actuator_model
    model = build_actuator_model()
    table = plan.table[start:stop]
    n = table.shape[0]
    out = {"sample": np.arange(start, stop) + offset}
    vary = {key: table[:, j] for j, key in enumerate(plan.keys)}
    out.update({key: table[:, j].copy() for j, key in enumerate(plan.keys)})
    reach = np.asarray(model.evaluate("reach", np.zeros(n), params, vary=vary)).ravel()
    if "reach" in plan.compute:
        out["reach_deg"] = np.degrees(reach)
    reachable = reach >= domain.theta_hi * (1 - 1e-12)
    if plan.sampling is not None and ("gain" in plan.compute or "margins" in plan.compute):
        out.update(_sampled(model, params, plan, domain, requirements, vary, reachable))
    elif "gain" in plan.compute or "margins" in plan.compute:
        th, y, m = _points(domain, n)
        points = {k: np.repeat(v, m) for k, v in vary.items()}
        points[domain.vary_name] = y
        names = (["k_max", "k_min"] if "gain" in plan.compute else []) + (
            ["gain_margin", "phase_margin_deg", "damping_min", "decay_rate"]
            if "margins" in plan.compute else [])
        v = model.evaluate(names, th, params, k_i=plan.k_i, vary=points,
                           requirements=requirements.vector(), check=False)
        per = {name: np.asarray(v[name], dtype=float).reshape(n, m) for name in names}
        if "gain" in plan.compute:
            k_hi, k_lo = per["k_max"].min(axis=1), per["k_min"].max(axis=1)
            out["gain"] = np.where(reachable & (k_hi > 0) & (k_hi >= k_lo), k_hi, 0.0)
        if "margins" in plan.compute:
            gm = per["gain_margin"].min(axis=1)
            pm = per["phase_margin_deg"].min(axis=1)
            damping = per["damping_min"].min(axis=1)
            decay = per["decay_rate"].min(axis=1)
            out["gain_margin_min"], out["phase_margin_deg_min"] = gm, pm
            out["damping_min"], out["decay_rate_min"] = damping, decay
            out["meets"] = (reachable & (gm >= requirements.gain_margin)
                            & (pm >= requirements.phase_margin_deg)
                            & (damping >= requirements.damping_min)
                            & (decay >= requirements.decay_rate_min))
    if "certified" in plan.compute:
        out["certified"] = _certified(model, params, plan, domain, requirements, table,
                                      reachable)
    return out


def _points(domain, n):
    """Each sample's grid, for n samples: (θ, load) of every point, sample after sample, and
    the points per sample (N_THETA angles × the load's ends)."""
    theta = np.linspace(domain.theta_lo, domain.theta_hi, N_THETA)
    loads = np.array([domain.y_lo, domain.y_hi] if domain.y_hi > domain.y_lo
                     else [domain.y_lo])
    return (np.tile(np.tile(theta, loads.size), n), np.tile(np.repeat(loads, theta.size), n),
            theta.size * loads.size)


#: Samples per pass of the sampled loop's margins and gain bounds (41 × 2 points each, and 4000
#: frequencies for the bounds: about 60 MB per array of complex responses).
_SAMPLED_CHUNK = 12


def _sampled(model, params, plan, domain, requirements, vary, reachable):
    """The sampled loop's quantities on the same grid: the smallest GM, PM and delay margin,
    the largest spectral radius, ``meets`` (stable, GM and PM; damping and decay are not
    applied to the sampled loop, as ``sampled_gain`` does), and the gain bound of
    ``sampled_gain`` (k GM/G and the crossovers' closed form) at every point."""
    from ..sampled import dense_sampled_margins, grid_crossover_bounds, grid_polynomials
    n = reachable.size
    m = _points(domain, 1)[2]
    names = ("gain_margin", "phase_margin_deg", "delay_margin_s", "spectral_radius", "gain")
    per = {name: np.empty((n, m)) for name in names}
    G, P = requirements.gain_margin, requirements.phase_margin_deg
    for a in range(0, n, _SAMPLED_CHUNK):
        b = min(a + _SAMPLED_CHUNK, n)
        cols = {k: np.repeat(v[a:b], m) for k, v in vary.items()}
        th, y, _ = _points(domain, b - a)
        polys, omega_min, _ = grid_polynomials(model, params, th, plan.k_i, plan.sampling,
                                               **{domain.vary_name: y}, vary=cols)
        mg = dense_sampled_margins(polys, plan.sampling["sample_time"], omega_min)
        for name in names[:4]:
            per[name][a:b] = np.asarray(mg[name]).reshape(b - a, m)
        k_req = grid_crossover_bounds(polys, plan.k_i, plan.sampling["sample_time"], omega_min,
                                      P)
        k_gm = plan.k_i * np.asarray(mg["gain_margin"]) / G
        per["gain"][a:b] = np.minimum(k_gm, k_req * (1 - 1e-9)).reshape(b - a, m)
    gm, pm = per["gain_margin"].min(axis=1), per["phase_margin_deg"].min(axis=1)
    rho = per["spectral_radius"].max(axis=1)
    out = {}
    if "gain" in plan.compute:
        out["gain"] = np.where(reachable, np.maximum(per["gain"].min(axis=1), 0.0), 0.0)
    if "margins" in plan.compute:
        out["gain_margin_min"], out["phase_margin_deg_min"] = gm, pm
        out["delay_margin_s_min"] = per["delay_margin_s"].min(axis=1)
        out["spectral_radius_max"] = rho
        out["meets"] = reachable & (rho < 1) & (gm >= G) & (pm >= P)
    return out


def _certified(model, params, plan, domain, requirements, table, reachable):
    """Whether each sample's requirements are proven over the domain at k_i (``certify``,
    a small box budget each; undecided counts as not proven)."""
    from ...symbolic import apply_overrides
    from ..certify import certify, requirement_levels
    levels = requirement_levels(requirements)
    out = np.zeros(table.shape[0], dtype=bool)
    for i, row in enumerate(table):
        if not reachable[i]:
            continue
        try:
            p = apply_overrides(params, dict(zip(plan.keys, map(float, row))))
            out[i] = bool(certify(model, p, plan.k_i, domain, levels, max_boxes=400,
                                  time_limit=math.inf).certified)
        except ActuatorError:
            out[i] = False
    return out


def _batches(n):
    return [(s, min(s + BATCH_SIZE, n)) for s in range(0, n, BATCH_SIZE)]


def _suffix(out):
    return ".parquet" if out.suffix.lower() == ".parquet" else ".csv"


def _write_batch(out, index, columns):
    """One batch file, atomically (a temporary file renamed into place)."""
    path = out / f"batch-{index:05d}{_suffix(out)}"
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", dir=out)
    os.close(fd)
    try:
        if path.suffix == ".parquet":
            pa = _need("pyarrow", "Parquet output")
            import pyarrow.parquet as pq
            pq.write_table(pa.table({k: np.asarray(v) for k, v in columns.items()}), tmp)
        else:
            names = list(columns)
            data = np.column_stack([np.asarray(columns[k], dtype=float) for k in names])
            np.savetxt(tmp, data, delimiter=",", header=",".join(names), comments="",
                       fmt="%.17g")
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def _read_batch(path):
    if path.suffix == ".parquet":
        _need("pyarrow", "Parquet output")
        import pyarrow.parquet as pq
        t = pq.read_table(path)
        return {name: t.column(name).to_numpy() for name in t.column_names}
    with open(path, encoding="utf-8") as fh:
        names = fh.readline().strip().split(",")
    data = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
    return {name: data[:, j] for j, name in enumerate(names)}


@dataclass(frozen=True)
class SweepResult(Result):
    """A sweep's per-sample results and their summary.

    Attributes
    ----------
    plan : SweepPlan
        What was evaluated.
    columns : dict of ndarray
        ``sample``, the varied parameters [TOML units] and the quantities, in sample order.
    backend : str
        ``this process``, ``N local processes`` or ``dask (ADDRESS, N workers)``.
    computed, resumed : int
        Batches computed in this run, and found complete in the output folder.
    out : str or None
        The output folder.
    summary : dict
        ``yield`` (with ``yield_ci95``, Wilson's interval), per quantity its ``quantiles``
        (5, 50, 95 %) and ``mean``, and per quantity and varied parameter the Spearman rank
        correlation and the first-order Sobol index (``sensitivity``).
    """

    plan: SweepPlan
    columns: dict = field(repr=False)
    backend: str
    computed: int
    resumed: int
    out: str | None
    summary: dict

    def to_dict(self):
        """The summary, the plan's definition and where the results are.

        Returns
        -------
        dict
        """
        return jsonable({"samples": self.plan.n, "keys": list(self.plan.keys),
                         "distributions": list(self.plan.distributions),
                         "seed": self.plan.seed, "k_i": self.plan.k_i,
                         "compute": list(self.plan.compute), "backend": self.backend,
                         "batches_computed": self.computed, "batches_resumed": self.resumed,
                         "out": self.out, **self.summary})


#: How long ``--dask ADDRESS`` waits for a scheduler to answer before it says none does [s].
SCHEDULER_TIMEOUT_S = 5.0


def _dask_client(dask):
    """(client, cluster or None, description) for ``local[:N]`` or a scheduler address."""
    _need("dask", "--dask")
    distributed = _need("distributed", "--dask")
    if dask == "local" or dask.startswith("local:"):
        n = 2 if dask == "local" else dask.split(":", 1)[1]
        try:
            n = int(n)
        except ValueError:
            n = 0
        if not 1 <= n <= 64:
            raise OptionError(f"dask {dask}: local:N with N workers from 1 to 64",
                              arguments=("dask",))
        cluster = distributed.LocalCluster(n_workers=n, threads_per_worker=1, processes=True,
                                           host="127.0.0.1", dashboard_address=":0")
        return distributed.Client(cluster), cluster, f"dask (a LocalCluster of {n} workers)"
    try:
        client = distributed.Client(dask, timeout=SCHEDULER_TIMEOUT_S)
    except (OSError, TimeoutError, ValueError) as err:
        raise OptionError(f"dask {dask}: no scheduler answers there ({err})",
                          arguments=("dask",)) from None
    n = len(client.scheduler_info().get("workers", {}))
    return client, None, f"dask ({dask}, {n} workers)"


def run_sweep(params, plan, domain, requirements, *, workers=1, dask=None, out=None,
              resume=False, progress=None):
    """Evaluate a sweep's batches (serially, on local processes or on Dask), writing each as
    it completes, and summarise.

    Parameters
    ----------
    params : ActuatorParams
        The nominal actuator.
    plan : SweepPlan
        From ``plan_sweep``.
    domain : TuningDomain
        The required range and load.
    requirements : Requirements
        What ``meets`` checks.
    workers : int
        Local processes (1: serial).
    dask : str or distributed.Client, optional
        ``local[:N]`` (a LocalCluster on 127.0.0.1, started and stopped here), the address
        of a running scheduler, or a connected client (left open).
    out : str or os.PathLike, optional
        The output folder (``.parquet``: one Parquet file per batch; ``.csv``: CSV files).
    resume : bool
        Complete the sweep in ``out``: its manifest must be this sweep's; batches already
        there are read, not recomputed.
    progress : callable, optional
        Called with a line of text per batch.

    Returns
    -------
    SweepResult
    """
    batches = _batches(plan.n)
    client = cluster = backend = None
    own = isinstance(dask, str)
    if own:   # the scheduler answers before anything is written
        client, cluster, backend = _dask_client(dask)
    elif dask is not None:
        client = dask
        backend = f"dask (a client of {len(client.scheduler_info()['workers'])} workers)"
    try:
        return _run(params, plan, domain, requirements, batches, workers, client, out, resume,
                    progress, backend)
    finally:
        if own:
            client.close()
            if cluster is not None:
                cluster.close()


def _run(params, plan, domain, requirements, batches, workers, client, out, resume, progress,
         backend):
    done = {}
    folder = None if out is None else pathlib.Path(out)
    if folder is not None:
        done = _prepare(folder, plan.manifest(params), resume, len(batches))
    todo = [i for i in range(len(batches)) if i not in done]
    results = dict(done)

    def store(i, cols):
        results[i] = cols
        if folder is not None:
            _write_batch(folder, i, cols)
        if progress:
            progress(f"batch {i + 1} of {len(batches)} done (samples {batches[i][0]} to "
                     f"{batches[i][1] - 1})")
    def task(i):   # a batch's own rows only, not the whole table, go to its worker
        a, b = batches[i]
        return (params, dataclasses.replace(plan, table=plan.table[a:b]), domain,
                requirements, 0, b - a, a)
    if client is not None:
        from distributed import as_completed
        futures = {client.submit(evaluate_batch, *task(i), pure=False): i for i in todo}
        for fut in as_completed(futures):
            store(futures[fut], fut.result())
    elif workers > 1:
        from concurrent.futures import ProcessPoolExecutor, as_completed as done_first
        backend = f"{workers} local processes"
        with ProcessPoolExecutor(max_workers=workers) as pool:
            futures = {pool.submit(evaluate_batch, *task(i)): i for i in todo}
            for fut in done_first(futures):
                store(futures[fut], fut.result())
    else:
        backend = "this process"
        for i in todo:
            store(i, evaluate_batch(*task(i)))
    columns = {k: np.concatenate([results[i][k] for i in range(len(batches))])
               for k in results[0]} if results else {}
    return SweepResult(plan, columns, backend, len(todo), len(done),
                       None if folder is None else str(folder),
                       summarise(plan, columns))


def _prepare(folder, manifest, resume, n_batches):
    """The batches already in the folder (when resuming), after checking it holds this sweep;
    else a new folder with the manifest."""
    path = folder / "sweep.json"
    if resume:
        if not path.is_file():
            raise OptionError(f"out {folder}: no sweep to resume there (no sweep.json); leave "
                              f"out --resume to start one", arguments=("out",))
        if json.loads(path.read_text(encoding="utf-8")) != json.loads(json.dumps(manifest)):
            raise OptionError(f"out {folder}: holds another sweep (its actuator, samples, "
                              f"seed or quantities differ); resume with the same command, or "
                              f"give a new folder", arguments=("out",))
        done = {}
        for i in range(n_batches):
            f = folder / f"batch-{i:05d}{_suffix(folder)}"
            if f.is_file():
                done[i] = _read_batch(f)
        return done
    if folder.exists():
        raise OptionError(f"out {folder}: exists; give --resume to complete the sweep in it, or "
                          f"a new name", arguments=("out",))
    if folder.suffix.lower() not in (".parquet", ".csv"):
        raise OptionError(f"out {folder}: name the results folder NAME.parquet or NAME.csv",
                          arguments=("out",))
    if folder.suffix.lower() == ".parquet":
        _need("pyarrow", "Parquet output")
    parent = folder.parent if str(folder.parent) else pathlib.Path(".")
    if not parent.is_dir():
        raise OptionError(f"out {folder}: folder {parent} does not exist", arguments=("out",))
    folder.mkdir()
    path.write_text(json.dumps(manifest, indent=1), encoding="utf-8")
    return {}


def summarise(plan, columns):
    """The yield, quantiles and sensitivities of a sweep's columns.

    Parameters
    ----------
    plan : SweepPlan
        The sweep.
    columns : dict of ndarray
        Its per-sample results.

    Returns
    -------
    dict
    """
    from scipy.stats import norm, spearmanr
    out = {}
    n = plan.n
    if "meets" in columns:
        k = float(np.sum(columns["meets"]))
        z = float(norm.ppf(0.975))
        p = k / n
        centre = (p + z * z / (2 * n)) / (1 + z * z / n)
        half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
        out["yield"] = p
        out["yield_ci95"] = [max(0.0, centre - half), min(1.0, centre + half)]
    names = [c for c in columns if c not in ("sample", "meets", "certified", *plan.keys)]
    if "certified" in columns:
        out["certified_fraction"] = float(np.mean(columns["certified"]))
    quantities, sensitivity = {}, []
    for name in names:
        y = np.asarray(columns[name], dtype=float)
        finite = np.isfinite(y)
        quantities[name] = {"quantiles": {q: float(np.quantile(y[finite], q / 100))
                                          if finite.any() else None for q in (5, 50, 95)},
                            "mean": float(np.mean(y[finite])) if finite.any() else None}
        for key in plan.keys:
            x = np.asarray(columns[key], dtype=float)
            ok = finite & np.isfinite(x)
            rho = (float(spearmanr(x[ok], y[ok]).statistic)
                   if ok.sum() > 2 and np.ptp(x[ok]) > 0 and np.ptp(y[ok]) > 0 else 0.0)
            sensitivity.append({"quantity": name, "parameter": key, "rank_correlation": rho,
                                "sobol_first": _sobol_first(x[ok], y[ok],
                                                            key in plan.grid_keys)})
    out["quantities"] = quantities
    out["sensitivity"] = sensitivity
    return out


def _sobol_first(x, y, on_grid):
    """Var(E[y | x]) / Var(y): exact over the levels of a grid parameter (a factorial
    design), else the given-data estimate over equal-count bins of x."""
    var = float(np.var(y))
    if var == 0 or y.size < 2 * _SOBOL_BINS:
        return 0.0
    if on_grid:
        levels, idx = np.unique(x, return_inverse=True)
    else:
        edges = np.quantile(x, np.linspace(0, 1, _SOBOL_BINS + 1))
        idx = np.clip(np.searchsorted(edges, x, side="right") - 1, 0, _SOBOL_BINS - 1)
    counts = np.bincount(idx)
    means = np.bincount(idx, weights=y) / np.maximum(counts, 1)
    keep = counts > 0
    return float(np.sum(counts[keep] * (means[keep] - y.mean()) ** 2) / y.size / var)
