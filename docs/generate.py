"""Write the command pages (docs/commands/NAME.md) and the parameter table (docs/parameters.md).

Each command page has what the command is for, an example, what its output means, its options
as ``kitune NAME --help`` prints them, and the fields of its JSON output with their units, read
off a run of the example. ``tests/test_docs.py`` regenerates the pages and requires them to be
what is committed, so a page can never disagree with the command's ``--help``.

Run from the repository root after changing a command: ``python docs/generate.py``.
"""

import contextlib
import io
import json
import pathlib
import sys

DOCS = pathlib.Path(__file__).resolve().parent

#: name -> (what it is for, the example's arguments, what the output means). The examples run
#: on the presets, so every page's JSON fields come from a real run.
COMMANDS = {
    "presets": (
        "Lists the named parameter presets and what each assumes.",
        [],
        "One line per preset: its name and the assumptions behind its numbers."),
    "show": (
        "Prints the resolved parameter set (preset or config, with every `--set`) as TOML, each "
        "value commented with its unit and description from the parameter schema. Save it, edit "
        "it and read it back with `--config`.",
        ["--preset", "bonnaud2015-rig"],
        "A TOML document that `--config` reads back to the same parameters. The JSON form is the "
        "same nested sections."),
    "model": (
        "The static model at given angles: geometry, muscle forces, the torque's affine split "
        "T = f u + g and its AD derivatives, stiffness, the equilibrium control with and without "
        "gravity, and the Routh bound k_lim.",
        ["--theta-deg", "20,60,100"],
        "One column per angle. `k_lim` is the Routh bound without gravity, `k_lim_gravity` with "
        "it; a value <= 0 means no positive k_I stabilises the loop there."),
    "range": (
        "The reachable joint range, which muscle limits it, and the open-loop equilibria "
        "theta_eq(u) with and without gravity (the paper's Fig. 4).",
        ["--u", "0.2,0.4"],
        "`theta_max_deg` and `limited_by` give the reach; each equilibrium says where it lies "
        "(interior, or at a limit of the range)."),
    "dimension": (
        "The biceps insertion ratio b/a that puts the muscle's full contraction at a wanted "
        "angle, and the peak torque's size and angle (the paper's Fig. 5).",
        ["--l0a", "0.8,1.0"],
        "One row per l0/a: the insertion b/a, the angle of the peak torque and its normalised "
        "size."),
    "design": (
        "Designs the joint: the free geometry, muscle or pressure parameters (TOML names) that "
        "maximise the reach, the peak torque (or the torque at an angle), the robust safe gain "
        "over the required range and load, or the worst-case decay rate, subject to a minimum "
        "reach, a torque at an angle, a payload held over the range and every rule of the "
        "parameters. IPOPT on the model's CasADi graph with exact AD derivatives, from the "
        "current design and a Latin hypercube of starts; the result verified by the independent "
        "routes (the reach in closed form, a torque scan, `tune` on the design's dense grid). "
        "`--save` writes the design as a config that reads back.",
        ["--preset", "bonnaud2015-rig", "--free", "geometry.r", "--bound",
         "geometry.r=0.01:0.04", "--objective", "gain", "--min-reach-deg", "118"],
        "The free parameters before and after with their bounds; the objective and every "
        "constraint before and after, by the independent routes (for the gain objectives the "
        "optimiser's grid value beside the gain `tune` finds for the design); and what limits "
        "the design: the bounds and constraints active at the optimum (for the Fig. 5 rule, "
        "`--min-reach-deg 145`)."),
    "margins": (
        "Gain, phase and delay margins, crossover, poles, damping and decay rate of the loop "
        "across angles, and every gain and phase crossover with the stability margin sm and Ms "
        "(allmargin). With a sampled controller, the sampled loop's exact margins too.",
        ["--preset", "bonnaud2015-rig", "--k-i", "0.1", "--theta-deg", "40,80"],
        "The first line names the loop analysed. The margins follow one convention (docs/model.md, "
        "\"Margin conventions\"): GM as a ratio (infinite, JSON null, without a phase "
        "crossover), the PM of smallest magnitude, the delay margin 0 for an unstable loop. "
        "`kitune loop` prints the same numbers."),
    "map": (
        "Stability maps: the stable region, margins and damping over theta x k_I; the largest "
        "k_I meeting the margin requirements over theta x inertia or theta x tip payload; with "
        "a sampled controller, the sampled loop's stability limit.",
        ["--kind", "theta-k", "--n-theta", "8", "--n-y", "6"],
        "A summary of the map on stdout; the map itself with `--out` (a figure, or the grid as "
        "CSV or JSON)."),
    "rootlocus": (
        "Root loci in k_I across angles, where each crosses the imaginary axis, and the "
        "break-away points; with a sampled controller the loci in z and their unit-circle "
        "crossings.",
        ["--preset", "bonnaud2015-rig", "--theta-deg", "40,80"],
        "Per angle the gain where the locus crosses into the right half plane (k_lim) and the "
        "break-away gains; the figure with `--out`."),
    "loop": (
        "The loop L(s) at given angles as a control engineer reads it: every crossover, GM, PM, "
        "delay margin, sm and Ms; python-control's Bode, Nyquist and Nichols plots and the "
        "linearised step responses (`--plot`); the loop exported as a transfer function and "
        "state-space model (`--export`).",
        ["--preset", "bonnaud2015-rig", "--k-i", "0.1", "--theta-deg", "40,80"],
        "The same margins as `kitune margins` (one result, `tuning.loop.loop_analysis`), with the "
        "loop's coefficients and every crossover."),
    "tune": (
        "The robust integral gain, proven: the largest k_I meeting every requirement (GM, PM, "
        "damping, decay) over the joint range and the load range on 10^4 points in closed "
        "form (the tightest also with python-control), then a fixed step of 0.1 % below it "
        "where one certificate proves every requirement over the continuous domain (a second "
        "at the gain the first one's counterexample allows, when it fails). Without "
        "python-flint, or with `--no-certify`, the gain is the sampled optimum, labelled "
        "verified on samples, not proven. With a sampled controller the answer is the sampled "
        "loop's gain, with the continuous loop's requirements certified at it.",
        ["--preset", "bonnaud2015-rig"],
        "The first line names the loop; the top-level `k_i` is the gain of the loop as "
        "configured (the proven one, its sampled optimum beside it as `k_i_sampled_optimum`; "
        "with a sampled controller the continuous one is beside it as `k_i_continuous`), "
        "`proven` says whether its requirements are proven and `proof` holds the certificate "
        "(its levels, proven bounds, boxes) and what it covers; then where the optimum binds "
        "and its verification."),
    "certify": (
        "Proves the requirements over the continuous box theta x load x uncertain parameters "
        "(branch and bound in ball arithmetic on the CasADi graph), or finds a point where one "
        "fails; with `--region`, a Lyapunov region of attraction. Needs `kitune[certify]`.",
        ["--preset", "bonnaud2015-rig", "--k-i", "0.1", "--max-boxes", "400"],
        "Per requirement: certified; violated (a counterexample, checked by python-control, below "
        "the level by more than its evaluation's error bound); on the edge (the smallest "
        "sampled margin within 1e-9 of the level, or below it within rounding, with the bound "
        "within the tolerance: a gain tuned onto its requirement, where no proof can close); or "
        "undecided (the budget ran out); the proven lower bound and the sampled minimum. Each "
        "requirement stops once proven or disproven; `--tolerance T` refines every proven "
        "bound to within T of the sampled minimum (`refined`). Without `--k-i` the gain is "
        "the one `kitune tune` recommends, and the answer is its proof."),
    "simulate": (
        "Nonlinear closed-loop runs of the paper's experiments (step, steps, payload, sine, "
        "hold), continuous or with the sampled controller, its delay and valve lag, with rise "
        "and settling time, overshoot and tracking errors.",
        ["--preset", "bonnaud2015-rig", "--k-i", "0.1", "--duration", "2"],
        "Per run the metrics; the time series with `--out` (CSV or a figure). With dry "
        "friction in the parameters (`[dynamics] coulomb`, `stiction`, `stribeck_speed`, a "
        "muscle's `dry_friction`) the joint sticks and slips exactly, and each run adds "
        "`error_band_deg`, `stick_time_s` and `stick_slip_cycles`; `--json` gives its stuck "
        "intervals and break-aways."),
    "hunt": (
        "Whether integral action and the joint's stiction make it hunt, per target angle and "
        "gain: the limit cycles of the exact stick-to-stick return map (fixed points of P², "
        "attracting where |dP²/dθ| < 1), with the cycle's amplitude and period, the error "
        "band of a step where it does not hunt, and the describing-function estimate beside "
        "it. `--k-i-range` maps it over gains; `--out` draws the map (amplitude over "
        "θ_d × k_I, the tuned gain and k_lim drawn).",
        ["--preset", "bonnaud2015-fig6", "--set", "dynamics.viscous=0.5", "--set",
         "dynamics.coulomb=0.05", "--set", "dynamics.stiction=0.12", "--set",
         "dynamics.stribeck_speed=0.02", "--k-i", "0.6", "--theta-d-deg", "45,60"],
        "A row per gain and angle: `hunts` (yes, no, or unstable above the Routh bound), the "
        "attracting cycle's amplitude (half its peak-to-peak, deg) and period, the error "
        "band without hunting, how many unstable cycles the map has (they bound the basin "
        "that creeps onto θ_d), and the describing function's estimate. The describing "
        "function of a velocity-dependent friction is real and positive, so below k_lim it "
        "never balances the stable linear loop: it predicts no hunting, and the note says "
        "where the exact map disagrees."),
    "explore": (
        "The interactive tuner: a local web page (Panel on Bokeh; `pip install "
        "'kitune[explore]'`) where k_I (a log slider and a number box, in both units where the "
        "actuator has a pressure scale), the target θ_d, the tip payload, the digital "
        "controller (sample time, delay, valve lag, integrator) and any parameter of the schema "
        "(type to search, then a slider within its valid range) drive views that update "
        "together: the θ × k_I stability map with the gain and the tuned gain drawn (click it "
        "to set θ_d and k_I), GM, PM and damping across θ with the requirements, the numbers at "
        "θ_d, the Bode, Nyquist and root-locus views there (the sampled loop's too), and the "
        "simulated step with its rise, settling and overshoot. Every control is a `kitune` "
        "option: a bad value shows the message the command line gives, beside the control, "
        "and the last good state stays; \"tune\" runs `kitune tune`, \"save config\" writes "
        "a TOML that `--config` reads (never over a file), \"export report\" runs "
        "`kitune report`, \"copy command\" copies the `kitune margins` and `kitune "
        "simulate` lines of the view. In a notebook, `kitune.explore(params)` returns the "
        "same page as a Panel layout.",
        None,
        "The address it serves on (127.0.0.1 and a free port unless `--host`/`--port` say "
        "otherwise), then the page in the browser until Ctrl-C. On a 2-core machine every "
        "linear view (the figures repainted and the numbers at θ_d replaced) follows a typed "
        "value or a slider step in about 120 ms, the step response in about 165 ms "
        "(`benchmarks/bench_explore.py` times it in headless Chromium, from the key press "
        "to the frame that shows it)."),
    "sweep": (
        "Many joints drawn from distributions (uniform, normal, lognormal of the value, a "
        "design grid, or a fit's estimates and covariance): per sample the reach, the robust "
        "safe gain on a grid of the range and load (an upper bound of what `tune` refines), "
        "the smallest GM, PM, damping and decay over the range at one gain and whether the "
        "requirements are met (optionally proven by `certify`), for the loop as configured "
        "(with a sampled controller, the sampled loop's margins and gain); the yield with "
        "Wilson's 95 % "
        "interval, quantiles, rank correlations and first-order Sobol indices. Batches run "
        "serially, on local processes (`--workers`) or on Dask (`--dask local:N` or a "
        "scheduler's address; `kitune[scale]`), and are written one file per batch, so "
        "`--resume` completes an interrupted run.",
        ["--preset", "bonnaud2015-rig", "--vary", "geometry.b=normal(0.07,0.002)", "--vary",
         "dynamics.viscous=uniform(0.3,0.8)", "--samples", "500", "--k-i", "0.12"],
        "The first line says the loop, the gain and where it ran; then the yield, a row of "
        "quantiles per quantity, and a row per quantity and varied parameter: the Spearman "
        "rank correlation and the first-order Sobol index (exact over a grid's levels, else "
        "the given-data estimate over 20 equal-count bins). The samples themselves are in "
        "`--out` (`sample`, the varied parameters in their TOML units, `reach_deg`, `gain`, "
        "`gain_margin_min`, `phase_margin_deg_min`, `damping_min`, `decay_rate_min`, `meets`)."),
    "fit": (
        "Fits named parameters of the model to logged responses (CSV with `t`, `theta_deg` and "
        "`u` or `theta_ref_deg`): estimates, standard errors, 95 % intervals, correlations and "
        "residuals; `--save` writes a config with the fitted values.",
        None,
        "One row per parameter and one per log; a parameter the logs do not determine is "
        "refused by name."),
    "paper": (
        "The paper's claims (Fig. 4-6, the reach, the rig's steps, loads, sine tracking, the "
        "manual stop at the paper's gains in bar/(rad s)) against this actuator's model; needs "
        "`pressure.p_max_bar`.",
        ["--preset", "bonnaud2015-rig"],
        "One row per claim: what kitune finds, whether it agrees, and for each disagreement the "
        "factor on one parameter that would make it agree."),
    "report": (
        "The whole study as an A4 PDF: summary and parameters, torque family, dimensioning, "
        "stiffness and k_lim, stability maps, root loci, margins, simulated responses, the "
        "certificate page, the loop on a digital controller and, with dry friction in the "
        "parameters, stick-slip and hunting (the simulated pages then stick and slip). On "
        "Linux with two cores or more, the parts that follow the tuned gain (maps, "
        "simulations, regions of attraction, the sampled loop) and the paper's claims are "
        "shared with a second process forked for them, and the pages are drawn half by each "
        "(two PDF files, joined); the PDF is the same byte for byte on one process or two.",
        None,
        "The path of the PDF written (never over a file it did not write)."),
}


def _run(argv):
    from kitune.reports.cli import main
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            code = main(argv)
        except SystemExit as exc:  # --help
            code = int(exc.code or 0)
    return code, out.getvalue()


def help_text(name):
    """``kitune NAME --help`` as the command prints it (80 columns)."""
    import os
    before = os.environ.get("COLUMNS")
    os.environ["COLUMNS"] = "80"
    try:
        return _run([name, "--help"])[1].rstrip()
    finally:
        if before is None:
            del os.environ["COLUMNS"]
        else:
            os.environ["COLUMNS"] = before


def json_fields(name, argv):
    """The JSON output's fields of the example, ``(path, kind, unit)``, points' fields as
    ``points[].x``; every number has a unit (``-`` for a ratio, ``count`` for a count)."""
    code, out = _run([name, *argv, "--json"])
    if code != 0:
        raise RuntimeError(f"kitune {name} {' '.join(argv)} --json exited {code}")
    data = json.loads(out)
    units = data.get("units", {}) if isinstance(data.get("units"), dict) else {}
    gain = data.get("k_i_unit") or "1/(rad s)"
    rows = []

    def walk(prefix, obj, depth):
        for key, value in obj.items():
            path = f"{prefix}{key}"
            kind = _kind(value)
            unit = ((units.get(key) or (obj.get("k_i_unit", "") if key == "k_i" else "")
                     or _unit_of(path, key, gain)) if "number" in kind else "")
            if kind.startswith("number") and not unit:
                raise RuntimeError(f"kitune {name} --json: the field {path} is a number "
                                   f"without a unit; add it to _UNITS in docs/generate.py")
            rows.append((path, kind, unit))
            if isinstance(value, dict) and depth < 1 and key not in ("units",):
                walk(f"{path}.", value, depth + 1)
            elif (isinstance(value, list) and value and isinstance(value[0], dict)
                  and depth < 1):
                walk(f"{path}[].", value[0], depth + 1)
    walk("", data, 0)
    return rows


def _kind(value):
    """What a JSON value is, in a word or two."""
    if isinstance(value, bool):
        return "yes/no"
    if isinstance(value, (int, float)):
        return "number"
    if isinstance(value, str):
        return "text"
    if isinstance(value, dict):
        return "object"
    if isinstance(value, list):
        inner = {_kind(v) for v in value}
        return f"list of {inner.pop()}s" if len(inner) == 1 else "list"
    return "number or null"


#: The unit of a JSON field that its name does not carry, by its name (STYLE: a non-SI value
#: names its unit in its name; these are SI or dimensionless).
_UNITS = {
    **dict.fromkeys(["a2"], "1/s"), "a1": "1/s^2", "a0": "1/s^3", "b0": "N m/(kg m^2)",
    **dict.fromkeys(["agreeing", "of", "boxes", "count", "grid_points", "n_evaluations",
                     "n_gains", "python_control_points", "n_samples", "steps", "certificates"],
                    "count"),
    **dict.fromkeys(["atol", "rtol", "gain_margin", "min_gain_margin", "damping_min",
                     "min_damping", "max_gain_margin_difference", "eps_max", "k_end",
                     "spectral_radius", "sm", "ms"], "-"),
    **dict.fromkeys(["decay_rate", "decay_rate_min", "min_decay_rate"], "1/s"),
    **dict.fromkeys(["delay", "sample_time", "valve_tau", "seconds"], "s"),
    **dict.fromkeys(["distance", "h_a", "h_b", "l0", "l_g", "r", "r0", "a", "b"], "m"),
    **dict.fromkeys(["inertia", "inertia_max", "inertia_min", "worst_inertia"], "kg m^2"),
    **dict.fromkeys(["mass", "mass_max", "payload_mass"], "kg"),
    "gravity": "m/s^2", "error_band_deg": "deg", "stick_time_s": "s", "stuck_intervals_s": "s",
    "viscous": "N m s/rad", "bar": "bar per unit of control",
    "u": "control: - (normalised), or bar in co-contraction",
    "hold": "s (start, duration of the manual stop)",
    **dict.fromkeys(["gap", "tolerance"], "- (relative)"),
    **dict.fromkeys(["before", "after", "bound_lo", "bound_hi"], "the row's `unit`"),
    **dict.fromkeys(["objective_before", "objective_after", "objective_nlp"],
                    "`objective_unit`"),
    **dict.fromkeys(["starts", "solved", "samples", "batches_computed", "batches_resumed",
                     "undecided"],
                    "count"),
    **dict.fromkeys(["yield", "certified_fraction"], "- (a fraction)"),
    "seed": "-", "out": "a folder (null: not written)",
    **dict.fromkeys(["rank_correlation", "sobol_first"], "-"),
    **dict.fromkeys(["level", "lower_bound", "sampled_min", "counterexample"],
                    "the requirement's (GM -, PM deg, damping -, decay 1/s)"),
}


def _unit_of(path, key, gain):
    """The unit a field's path or name carries: a parameter's from the schema, a gain's the
    output's gain unit, else by name."""
    from kitune.symbolic.params import PARAMETERS
    if path in PARAMETERS:  # `show`: section.key
        return PARAMETERS[path].unit or "-"
    if key.startswith(("k_i", "k_lim", "k_range")):
        return "bar/(rad s)" if key.endswith("_bar") else gain
    for suffix, unit in (("_rad_s", "rad/s"), ("_deg", "deg"), ("_s", "s"), ("_bar", "bar"),
                         ("_db", "dB"), ("_s_slowest", "s"), ("_s_worst", "s"),
                         ("_percent", "%")):
        if key.endswith(suffix):
            return unit
    return _UNITS.get(key, "")


def page(name):
    """The Markdown page of one command."""
    what, example, meaning = COMMANDS[name]
    lines = [f"# kitune {name}", "", what, "", "## Example", ""]
    if example is None:
        example_text = {"fit": "kitune fit step.csv --preset bonnaud2015-rig --free "
                               "dynamics.viscous,biceps.viscous --save fitted.toml",
                        "report": "kitune report -o report.pdf",
                        "explore": "kitune explore --preset bonnaud2015-rig --sample-time "
                                   "0.01"}[name]
    else:
        example_text = " ".join(["kitune", name, *example])
    lines += ["```sh", example_text, "```", "", "## Output", "", meaning, ""]
    if example is not None:
        lines += ["Fields of `--json` (from the example above; `-` a ratio):", "",
                  "| field | kind | unit |", "|---|---|---|"]
        lines += [f"| `{path}` | {kind} | {unit} |"
                  for path, kind, unit in json_fields(name, example)]
        lines.append("")
    lines += ["## Options", "", "```text", help_text(name), "```", ""]
    return "\n".join(lines)


def parameters_page():
    """docs/parameters.md: the schema's table."""
    from kitune.symbolic.params import schema_table
    return ("# Parameters\n\nEvery parameter a config or `--set` can give, from the one schema "
            "(`kitune.symbolic.params.SCHEMA`): its TOML key, unit, the range kitune accepts, "
            "whether it can be varied per point (`vary=`), fitted (`fit --free`) or made "
            "uncertain (`--uncertain`), and which actuators use it.\n\n" + schema_table())


def main():
    """Write every page."""
    (DOCS / "commands").mkdir(exist_ok=True)
    for name in COMMANDS:
        (DOCS / "commands" / f"{name}.md").write_text(page(name))
    (DOCS / "parameters.md").write_text(parameters_page())


if __name__ == "__main__":
    sys.exit(main())
