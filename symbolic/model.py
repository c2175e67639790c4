"""The actuator model as one frozen CasADi graph, with vectorised numpy evaluation."""

import functools
import math
import time
from collections.abc import Mapping, Sequence
from types import MappingProxyType
from typing import Any

import casadi as ca
import numpy as np
from numpy.typing import ArrayLike

from .closed_loop import characteristic_coefficients, closed_loop_rhs, gain_bounds, \
    loop_margins
from .errors import ModelFrozenError, PhysicalRangeError, UnknownQuantityError, check_range
from .geometry import length_ab, moment_arm, reach_expressions, reach_limits, shortening
from .joint import affine_split, control_bounds, gravity_torque, joint_torque, muscle_forces, \
    stiffness, total_inertia, viscous_total, friction_levels
from .kernels import compiled
from .muscle import eps_biceps, eps_triceps
from .params import MUSCLE_LAWS, PARAM_NAMES, PARAMETERS, SCHEMA, TOML_PARAMS, ActuatorParams, \
    mckibben_limits

__all__ = ["ActuatorModel", "build_actuator_model", "POINT_QUANTITIES", "MATRIX_QUANTITIES",
           "FLAG_QUANTITIES", "CODED_QUANTITIES", "MAX_POINTS", "check_points", "param_matrix",
           "control_range"]

#: Scalar quantities available from ``ActuatorModel.evaluate``, with their units.
POINT_QUANTITIES = {
    "length_ab": "m", "shortening": "m", "moment_arm": "m",
    "eps_biceps": "-", "eps_triceps": "-",
    "force_biceps": "N", "force_triceps": "N",
    "f": "N m", "g": "N m", "df": "N m/rad", "dg": "N m/rad",
    "torque": "N m", "torque_slope": "N m/rad", "stiffness": "N m/rad", "u_eq": "-",
    "tau_gravity": "N m", "dtau_gravity": "N m/rad", "stiffness_eff": "N m/rad",
    "u_eq_gravity": "-", "inertia_total": "kg m^2", "viscous_total": "N m s/rad",
    "u_min": "-", "u_max": "-", "held": "-",
    "reach_biceps": "rad", "reach_triceps": "rad", "reach": "rad", "biceps_shortest": "rad",
    "eps_max_biceps": "-",
    "a2": "1/s", "a1": "1/s^2", "a0": "1/s^3", "b0": "N m/(kg m^2)",
    "k_lim": "1/(rad s)", "k_lim_gravity": "1/(rad s)",
    "gain_margin": "-", "phase_margin_deg": "deg", "crossover": "rad/s", "delay_margin": "s",
    "damping_min": "-", "decay_rate": "1/s", "stable": "-", "unstable_for_all": "-",
    "k_max": "1/(rad s)", "k_min": "1/(rad s)", "k_gain": "1/(rad s)", "k_phase": "1/(rad s)",
    "k_damping": "1/(rad s)", "k_damping_lo": "1/(rad s)", "k_decay_hi": "1/(rad s)",
    "k_decay_lo": "1/(rad s)", "damping_possible": "-", "decay_possible": "-",
    "phase_binds": "-", "binding": "-", "lower_binding": "-",
}
#: Matrix quantities: name -> shape per point.
MATRIX_QUANTITIES = {"jacobian": (3, 3), "coeffs": (3, 1), "poles_re": (3, 1), "poles_im": (3, 1)}
#: Yes/no quantities: ``evaluate`` returns them as bool arrays.
FLAG_QUANTITIES = ("stable", "unstable_for_all", "damping_possible", "decay_possible",
                   "phase_binds", "held")
#: Quantities that name a requirement: the graph's code -> the name ``evaluate`` returns.
CODED_QUANTITIES = {
    "binding": {0: "gain_margin", 1: "phase_margin", 2: "damping", 3: "decay_rate"},
    "lower_binding": {2: "damping", 3: "decay_rate", -1: "none"},
}
#: Most operating points one call evaluates (about 1 GB of results).
MAX_POINTS = 10**7

_CHUNK = 8192
#: With ``jit=None``, a call of this many points compiles its kernel at once (gcc: 0.2-0.8 s
#: once, then kept on disk); a smaller one runs interpreted until this process has spent
#: ``_LOOKUP_AFTER`` seconds interpreting that kernel, then takes it compiled from the disk
#: cache if an earlier call or command put it there (the lookup generates its C, ~10 ms),
#: and compiles it once the interpreted time reaches ``_COMPILE_AFTER``, about one compile
#: (a rent-or-buy rule: never more than twice the time of the best choice made in advance).
#: Compiled, a point costs a quarter to a fifth of its interpreted time, and the same bits.
_JIT_MIN_POINTS = 100_000
_LOOKUP_AFTER = 0.02
_COMPILE_AFTER = 0.5


_INPUTS = ("theta", "u", "k_i", "p", "req")


def check_points(n, what="operating points"):
    """Refuse more than ``MAX_POINTS`` points in one evaluation.

    Parameters
    ----------
    n : int
        Number of points.
    what : str
        What is counted, for the message (e.g. ``"--n-theta × --n-y grid points"``).

    Returns
    -------
    int
    """
    if n > MAX_POINTS:
        limit = f"{MAX_POINTS:.0e}".replace("e+0", "e")
        raise PhysicalRangeError(f"{what}: {n:.3g} points, more than the limit of {limit} "
                                 f"per evaluation")
    return int(n)


def param_matrix(params, n, **columns):
    """A parameter matrix of ``n`` rows: ``params`` in every row, some columns replaced.

    Parameters
    ----------
    params : ActuatorParams
        The base parameter set.
    n : int
        Number of rows (points).
    **columns : array_like
        Per-point values of entries named in ``PARAM_NAMES``, e.g. ``inertia=I_grid`` [SI].

    Returns
    -------
    P : ndarray, shape (n, len(PARAM_NAMES))
        C-contiguous, ready for ``ActuatorModel.evaluate``.
    """
    P = np.tile(params.vector(), (n, 1))
    for key, values in columns.items():
        if key not in PARAM_NAMES:
            raise UnknownQuantityError(f"unknown parameter column {key!r}; known: "
                                       f"{', '.join(PARAM_NAMES)}")
        P[:, PARAM_NAMES.index(key)] = values
    return P


class ActuatorModel:
    """The frozen CasADi graph of the actuator and its Functions.

    Every quantity is an SX expression of the joint angle ``theta`` [rad], the biceps
    activation ``u`` [-], the integral gain ``k_i`` [1/(rad s)], the parameter vector
    ``p`` (ordered as ``PARAM_NAMES``) and the requirements ``req`` (gain margin, phase
    margin in deg, damping ratio, decay rate), so one graph serves every parameter set.
    Build it with ``build_actuator_model()``; it cannot be changed afterwards.

    Attributes
    ----------
    symbols : mapping of casadi.SX
        ``theta``, ``u``, ``k_i``, ``p`` (17×1), ``x`` (state θ, ω, u), ``theta_ref``,
        ``tau_ext``, and every parameter entry by name.
    expressions : mapping of casadi.SX
        Point quantities (``POINT_QUANTITIES``) and the matrix quantities, all functions
        of (theta, u, k_i, p, req); the Jacobian and coefficients are taken at the equilibrium
        (θ_d = theta, ω = 0, u = u_eq_gravity).
    functions : mapping of casadi.Function
        One Function per quantity with inputs (theta, u, k_i, p, req), plus ``rhs`` with inputs
        (x, theta_ref, k_i, p, tau_ext), ``jacobian`` and ``char_poly`` with inputs
        (theta, k_i, p).
    """

    __slots__ = ("symbols", "expressions", "functions", "_cache", "_interpreted")

    def __init__(self, symbols, expressions, functions):
        object.__setattr__(self, "symbols", MappingProxyType(dict(symbols)))
        object.__setattr__(self, "expressions", MappingProxyType(dict(expressions)))
        object.__setattr__(self, "functions", MappingProxyType(dict(functions)))
        object.__setattr__(self, "_cache", {})
        # seconds spent interpreting each mapped kernel with jit=None; None once compiled
        object.__setattr__(self, "_interpreted", {})

    def __setattr__(self, name, value):
        raise ModelFrozenError(f"ActuatorModel is frozen; cannot set {name!r}")

    def memo(self, key, build):
        """A derived object (Function, integrator pieces) built once per model and key.

        Parameters
        ----------
        key : hashable
            Identifies the object.
        build : callable
            Makes it on first use.

        Returns
        -------
        object
        """
        if key not in self._cache:
            self._cache[key] = build()
        return self._cache[key]

    def function(self, names, vary=()):
        """A Function of (theta, u, k_i, p, req[, v]) with the named quantities as outputs.

        Parameters
        ----------
        names : sequence of str
            Keys of ``expressions``.
        vary : sequence of str
            Entries of ``PARAM_NAMES`` taken from an extra input ``v`` (len(vary)×1)
            instead of ``p``.

        Returns
        -------
        casadi.Function
        """
        names, vary = tuple(names), tuple(vary)
        key = ("fn", names, vary)
        if key not in self._cache:
            self._cache[key] = self._make_function(names, vary)
        return self._cache[key]

    def _make_function(self, names, vary):
        unknown = [n for n in names if n not in self.expressions]
        if unknown:
            raise UnknownQuantityError(f"unknown quantity {unknown[0]!r}; known: "
                                       f"{', '.join(self.expressions)}")
        bad = [v for v in vary if v not in PARAM_NAMES]
        if bad:
            raise UnknownQuantityError(f"unknown parameter {bad[0]!r}; known: "
                                       f"{', '.join(PARAM_NAMES)}")
        s = self.symbols
        outputs = [self.expressions[n] for n in names]
        inputs = [s[k] for k in _INPUTS]
        labels = list(_INPUTS)
        if vary:
            v = ca.SX.sym("v", len(vary))
            outputs = ca.substitute(outputs, [s[k] for k in vary], ca.vertsplit(v))
            inputs.append(v)
            labels.append("v")
        return ca.Function("q_" + "_".join(names), inputs, ca.cse(outputs), labels, list(names))

    def _mapped(self, kernel, jit):
        """The mapped Function of ``kernel`` (names, vary, shared_p, size): compiled (``jit``
        True; interpreted without gcc), interpreted (False), or as ``_LOOKUP_AFTER`` and
        ``_COMPILE_AFTER`` say (None); and whether its time is to be counted as interpreted."""
        key = ("map", *kernel, True)
        if jit is None:
            spent = self._interpreted.get(kernel, 0.0)
            if spent is not None and spent < _COMPILE_AFTER and key not in self._cache:
                if spent < _LOOKUP_AFTER or ("looked", kernel) in self._cache:
                    return self._interpreted_map(kernel), True
                self._cache["looked", kernel] = True
                found = self._compiled(kernel, build=False)
                if found is None:
                    return self._interpreted_map(kernel), True
                self._cache[key] = found
            self._interpreted[kernel] = None  # compiled from now on
            jit = True
        if not jit:
            return self._interpreted_map(kernel), False
        if key not in self._cache:  # without gcc, interpreted
            self._cache[key] = self._compiled(kernel, build=True) or self._interpreted_map(kernel)
        return self._cache[key], False

    def _interpreted_map(self, kernel):
        key = ("map", *kernel, False)
        if key not in self._cache:
            names, vary, shared_p, size = kernel
            reduce_in = [False, False, False, shared_p, True] + ([False] if vary else [])
            self._cache[key] = self.function(names, vary).map(size, reduce_in,
                                                              [False] * len(names), {})
        return self._cache[key]

    def _compiled(self, kernel, *, build):
        """The whole mapped loop compiled to C (not only the point function), from the disk
        cache or (``build``) by gcc into it; None when it is not there and not built."""
        fm = self._interpreted_map(kernel)
        ins = [ca.MX.sym(fm.name_in(i), fm.sparsity_in(i)) for i in range(fm.n_in())]
        outs = fm(*ins)
        outs = list(outs) if isinstance(outs, (list, tuple)) else [outs]
        wrapped = ca.Function(f"kitune_{len(kernel[0])}q_{kernel[3]}", ins, outs, fm.name_in(),
                              fm.name_out())
        return compiled(wrapped, build=build)

    def evaluate(self, names: str | Sequence[str], theta: ArrayLike,
                 params: ActuatorParams | ArrayLike, *, u: ArrayLike | None = None,
                 k_i: ArrayLike = 1.0, vary: Mapping[str, ArrayLike] | None = None,
                 requirements: Sequence[float] = (1.0, 0.0, 0.0, 0.0), jit: bool | None = None,
                 check: bool = True) -> Any:
        """Evaluate quantities at many points, numpy in and numpy out.

        Parameters
        ----------
        names : str or sequence of str
            Keys of ``expressions`` (see ``POINT_QUANTITIES``).
        theta : array_like, shape (n,) or scalar
            Joint angles [rad].
        params : ActuatorParams or array_like, shape (n_p,) or (n, n_p)
            One parameter set for all points, or one row per point (``param_matrix``),
            in the units of ``PARAM_NAMES`` [SI].
        u : float or array_like, shape (n,), optional
            The control, for ``torque`` and the muscle forces: the biceps activation [-],
            or ΔP in co-contraction [bar]; default the top of its range (1 antagonistic).
        k_i : float or array_like, shape (n,)
            Integral gain, for ``a0``, ``jacobian``, ``coeffs`` and the margins [1/(rad s)].
        vary : dict of str to array_like, optional
            Per-point values of a few parameters on top of a single parameter set, cheaper
            than a full parameter matrix: entries of ``PARAM_NAMES`` in SI units
            (``{"inertia": I_grid}``), or the TOML names in their units
            (``{"biceps.l0": l0_grid, "dynamics.mount_deg": phi_deg}``) [SI or TOML units].
        requirements : tuple of float
            Required gain margin (ratio) [-], phase margin [deg], damping ratio [-] and
            decay rate [1/s], for the gain bounds (``k_max``, ``k_min``, ``k_gain``, ...);
            the defaults (1, 0, 0, 0) ask for stability only.
        jit : bool or None
            Run the quantities compiled to C: by the system's ``gcc`` the first time (0.2 to
            0.8 s), from the disk cache (``kitune.symbolic.kernels``) after that, in this
            process or any later one. ``None``: compiled for ``n >= 100000`` points; below
            that, interpreted until this process has spent 0.02 s interpreting the same
            quantities at this chunk size (then compiled if the disk cache has them) or 0.5
            s (then compiled). Without gcc and without a cached kernel the interpreted path
            runs. Both give the same numbers, bit for bit.
        check : bool
            Check the inputs first: finite angles inside the reachable range [0, θ_max]
            (when ``params`` is an ``ActuatorParams`` and ``vary`` leaves the geometry
            alone), u in the control range ([0, 1] antagonistic), finite gains >= 0.
            ``False`` skips it, for speed.

        Returns
        -------
        dict of ndarray, or ndarray when ``names`` is a str
            Shape (n,) per scalar quantity, (n, r, c) for the matrix quantities
            (``jacobian`` (3, 3), ``coeffs``, ``poles_re``, ``poles_im`` (3, 1)); bool for
            ``FLAG_QUANTITIES``, str (a requirement's name) for ``CODED_QUANTITIES``. When
            ``theta`` and every other per-point input are scalars, the leading axis is
            dropped: a float per scalar quantity, (r, c) per matrix.

        Raises
        ------
        UnknownQuantityError
            A name that is neither a quantity nor (in ``vary``) a parameter.
        PhysicalRangeError
            With ``check``: an angle, activation or gain out of its range.

        Notes
        -----
        The mapped Function is fed through CasADi's zero-copy function buffer in chunks of
        8192 points, so numpy arrays are neither converted to DM nor copied; a single
        parameter set is passed once per chunk, not per point.
        """
        single = isinstance(names, str)
        keys: tuple[str, ...] = (names,) if isinstance(names, str) else tuple(names)
        vary = _vary_columns(vary or {}, params, check)
        if u is None:
            u = (params.pressure.control_range if isinstance(params, ActuatorParams)
                 else control_range(params))[1]
        if check:
            _check_inputs(theta, u, k_i, params, vary)
        if isinstance(params, ActuatorParams):
            params = params.vector()
        P = np.asarray(params, dtype=float)
        arrays = {"theta": theta, "u": u, "k_i": k_i, **vary}
        arrays = {k: np.asarray(v, dtype=float) for k, v in arrays.items()}
        scalar = all(a.ndim == 0 for a in arrays.values()) and P.ndim == 1
        n = check_points(max([a.size for a in arrays.values()]
                             + [P.shape[0] if P.ndim == 2 else 1]))
        cols = {k: self._column(k, a, n) for k, a in arrays.items()}
        P = self._param_rows(P, n)
        if jit is None and n >= _JIT_MIN_POINTS:
            jit = True
        req = np.ascontiguousarray(np.asarray(requirements, dtype=float).reshape(4))
        args = [cols["theta"], cols["u"], cols["k_i"], P, req]
        if vary:
            args.append(np.ascontiguousarray(np.stack([cols[k] for k in vary], axis=1)))
        shapes = [MATRIX_QUANTITIES.get(name, (1, 1)) for name in keys]
        outs = [np.empty((n, c, r)) for r, c in shapes]
        self._run(keys, tuple(vary), args, outs, n, jit)
        result = {}
        for name, (r, c), out in zip(keys, shapes, outs):
            value = _typed(name, out.reshape(n) if (r, c) == (1, 1) else out.transpose(0, 2, 1))
            result[name] = value[0] if scalar else value
        return result[keys[0]] if single else result

    @staticmethod
    def _column(name, v, n):
        if v.size == 1:
            return np.full(n, float(v.reshape(())))
        if v.ndim != 1 or v.size != n:
            raise PhysicalRangeError(f"{name} has shape {v.shape}; expected a scalar or ({n},)")
        return np.ascontiguousarray(v)

    @staticmethod
    def _param_rows(P, n):
        width = len(PARAM_NAMES)
        if P.ndim == 1 and P.size == width:
            return np.ascontiguousarray(P)
        if P.ndim == 2 and P.shape == (n, width):
            return np.ascontiguousarray(P)
        raise PhysicalRangeError(f"params has shape {P.shape}; expected ({width},) or "
                                 f"({n}, {width})")

    def _run(self, names, vary, args, outs, n, jit):
        size = min(_CHUNK, 1 << max(0, (n - 1).bit_length()))
        shared_p = args[3].ndim == 1
        kernel = (names, vary, shared_p, size)
        shared = [3, 4] if shared_p else [4]
        mapped = [i for i in range(len(args)) if i not in shared]
        fm = buf = run = None
        for start in range(0, n, size):
            # chunk by chunk: a long call changes to the compiled kernel as soon as it may
            new, counted = self._mapped(kernel, jit)
            if new is not fm:
                fm = new
                buf, run = fm.buffer()
                for i in shared:
                    buf.set_arg(i, memoryview(args[i]))
            started = time.perf_counter()
            stop = min(start + size, n)
            m = stop - start
            chunk = {i: args[i][start:stop] for i in mapped}
            res = [o[start:stop] for o in outs]
            if m < size:  # pad the tail chunk by repeating its last point
                chunk = {i: np.concatenate([a, np.repeat(a[-1:], size - m, axis=0)])
                         for i, a in chunk.items()}
                res = [np.empty((size,) + o.shape[1:]) for o in outs]
            for i, a in chunk.items():
                buf.set_arg(i, memoryview(a))
            for i, o in enumerate(res):
                buf.set_res(i, memoryview(o))
            run()
            if m < size:
                for o, r in zip(outs, res):
                    o[start:stop] = r[:m]
            spent = self._interpreted.get(kernel, 0.0)
            if counted and spent is not None:  # (None: another thread compiled it meanwhile)
                self._interpreted[kernel] = spent + time.perf_counter() - started


#: The geometry and muscle entries that set the reachable range (a McKibben muscle's ε_max
#: follows its braid and end effect; the hooks' offsets move the biceps line).
_REACH = ("a", "b", "l0_b", "eps_max_b", "r", "l0_t", "eps_max_t", "h_a", "h_b", "alpha0_b",
          "k_end_b", "alpha0_t", "k_end_t")


def _vary_columns(vary, params, check):
    """``vary`` with TOML names (``"biceps.l0"``, ``"dynamics.mount_deg"`` in degrees) turned
    into entries of ``PARAM_NAMES`` in SI units; with ``check``, each column checked against
    its schema row's range (and, for a parameter set, against the parameters it uses)."""
    out = {}
    for key, values in vary.items():
        row = PARAMETERS.get(key) if key in TOML_PARAMS else _BY_SLOT.get(key)
        if row is None or not row.vary:
            raise UnknownQuantityError(
                f"unknown parameter {key!r} in vary (or one kitune cannot vary per point); "
                f"known: the "
                f"entries {', '.join(r.slot for r in _BY_SLOT.values() if r.vary)}, or the "
                f"TOML names {', '.join(TOML_PARAMS)}")
        si = key == row.slot
        values = np.asarray(values, dtype=float)
        if check:
            row.check(values if not si else values / row.factor,
                      f"vary {key}" + (f" [{row.key} in {row.unit}]" if si and row.factor != 1
                                       else ""))
            if isinstance(params, ActuatorParams):
                _check_used(params, row)
        out[row.slot] = values if si else values * row.factor
    return out


def _check_used(params, row):
    """Refuse a varied parameter this actuator does not use (its values would change nothing)."""
    if row.used_by in MUSCLE_LAWS:
        law = getattr(params, row.section).law
        if law != row.used_by:
            raise UnknownQuantityError(f"vary: {row.key} is not used by {row.section}.law = "
                                       f"\"{law}\"")
    elif row.used_by == "co-contraction" and not params.pressure.cocontraction:
        raise UnknownQuantityError(f"vary: {row.key} is used by pressure.mode = "
                                   f"\"co-contraction\" only")


#: The schema rows by their vector entry.
_BY_SLOT = {row.slot: row for row in SCHEMA if row.slot}


def _check_inputs(theta, u, k_i, params, vary):
    hi = None
    if isinstance(params, ActuatorParams) and not set(vary) & set(_REACH):
        hi = _reach(params) * (1 + 1e-12) + 1e-12
    check_range("theta", theta, 0.0, hi, "rad", what="the reachable range")
    if isinstance(params, ActuatorParams):
        params.pressure.check_control("u", u)
    else:
        lo, hi = control_range(params)
        check_range("u", u, lo, hi, "", what="the control range of the parameter vector")
    check_range("k_i", k_i, 0.0, None, "1/(rad s)")


def control_range(p):
    """(lowest, highest) control of a parameter vector, as ``Pressure.control_range`` gives it.

    Parameters
    ----------
    p : array_like, shape (n_p,) or (n, n_p)
        ``ActuatorParams.vector()``, or rows of it (the first row is read) [SI].

    Returns
    -------
    tuple of float
        [-, or bar in co-contraction].
    """
    p = np.asarray(p, dtype=float)
    if p.shape[-1:] != (len(PARAM_NAMES),):
        raise PhysicalRangeError(f"params has shape {p.shape}; expected ({len(PARAM_NAMES)},) "
                                 f"or (n, {len(PARAM_NAMES)})")
    p = p if p.ndim == 1 else p[0]
    index = {n: i for i, n in enumerate(PARAM_NAMES)}
    if p[index["cocontraction"]] < 0.5:
        return 0.0, 1.0
    half = min(p[index["p0"]], p[index["p_max"]] - p[index["p0"]]) / 1e5
    return -half, half


def _reach(params):
    """θ_max, as ``statics.reachable_range`` gives it [rad]."""
    return min(*reach_limits(params), math.pi)


def _typed(name, values):
    """Flags as bool, requirement codes as their names, everything else as floats."""
    if name in FLAG_QUANTITIES:
        return values > 0.5
    if name in CODED_QUANTITIES:
        codes = CODED_QUANTITIES[name]
        out = np.empty(values.shape, dtype=object)
        for code, label in codes.items():
            out[values == code] = label
        return out.astype(str)
    return values


def _static_expressions(theta, u, named):
    """Geometry, muscles, torque, its affine split, stiffness and gravity, by name."""
    e = {}
    offsets = (named["h_a"], named["h_b"])
    e["length_ab"] = length_ab(theta, named["a"], named["b"], *offsets)
    e["shortening"] = shortening(theta, named["a"], named["b"], *offsets)
    e["moment_arm"] = moment_arm(theta, named["a"], named["b"], *offsets)
    e["eps_biceps"] = eps_biceps(e["shortening"], named["l0_b"])
    e["eps_triceps"] = eps_triceps(theta, named["r"], named["l0_t"], named["eps_max_t"])
    e["force_biceps"], e["force_triceps"] = muscle_forces(theta, u, named)
    e["torque"] = joint_torque(theta, u, named)
    e["torque_slope"] = ca.jacobian(e["torque"], theta)
    f, g = affine_split(e["torque"], u)
    e["f"], e["g"] = f, g
    e["df"] = ca.jacobian(f, theta)
    e["dg"] = ca.jacobian(g, theta)
    e["stiffness"] = stiffness(f, e["df"], g, e["dg"])
    e["u_eq"] = -g / f
    tau_g = gravity_torque(theta, named)
    e["tau_gravity"] = tau_g
    e["dtau_gravity"] = ca.jacobian(tau_g, theta)
    e["stiffness_eff"] = e["stiffness"] + e["df"] * tau_g / f - e["dtau_gravity"]
    e["u_eq_gravity"] = -(g + tau_g) / f
    e["inertia_total"] = total_inertia(named)
    e["viscous_total"] = viscous_total(theta, named)
    e["u_min"], e["u_max"] = control_bounds(named)
    e["coulomb_torque"], e["stiction_torque"] = friction_levels(theta, u, named)
    e["eps_max_biceps"] = named["eps_max_b"]
    e["reach_biceps"], e["reach_triceps"], e["reach"], e["biceps_shortest"] = reach_expressions(
        *(named[n] for n in ("a", "b", "h_a", "h_b", "l0_b", "eps_max_b", "r", "l0_t",
                             "eps_max_t")))
    e["held"] = ca.logic_and(e["u_eq_gravity"] >= e["u_min"], e["u_eq_gravity"] <= e["u_max"])
    return e


def _with_derived(entries):
    """The parameter symbols the expressions use: a McKibben muscle's ε_max and F_max derived
    from its braid, end effect, radius and pressure (``mckibben_limits``) inside the graph, so
    that varying α0, k, r0 or the pressure moves them; a linear muscle's as they are."""
    named = dict(entries)
    for side in "bt":
        eps_max, f_max = mckibben_limits(entries[f"alpha0_{side}"], entries[f"k_end_{side}"],
                                         entries[f"r0_{side}"], entries["p_max"])
        mckibben = entries[f"law_{side}"] > 0.5
        named[f"eps_max_{side}"] = ca.if_else(mckibben, eps_max, entries[f"eps_max_{side}"])
        named[f"f_max_{side}"] = ca.if_else(mckibben, f_max, entries[f"f_max_{side}"])
    return named


def _build():
    theta = ca.SX.sym("theta")
    u = ca.SX.sym("u")
    k_i = ca.SX.sym("k_i")
    p = ca.SX.sym("p", len(PARAM_NAMES))
    entries = dict(zip(PARAM_NAMES, ca.vertsplit(p)))
    named = _with_derived(entries)
    x = ca.SX.sym("x", 3)
    theta_ref = ca.SX.sym("theta_ref")
    tau_ext = ca.SX.sym("tau_ext")
    req = ca.SX.sym("req", 4)

    e = _static_expressions(theta, u, named)
    f, g, tau_g, inertia = e["f"], e["g"], e["tau_gravity"], e["inertia_total"]
    f_v = e["viscous_total"]

    # Closed loop: f, g, τ_g and the damping as functions of the state's angle x[0].
    f_x, g_x, tau_x, f_v_x = [ca.substitute(v, theta, x[0]) for v in (f, g, tau_g, f_v)]
    rhs = closed_loop_rhs(x, theta_ref, k_i, f_x, g_x, tau_x, inertia, f_v_x, tau_ext)
    x_eq = ca.vertcat(theta, 0, e["u_eq_gravity"])
    jac = ca.jacobian(rhs, x)
    jac_eq = ca.densify(ca.substitute(ca.substitute(jac, theta_ref, theta), x, x_eq))
    a2, a1, a0 = characteristic_coefficients(jac_eq)
    e["a2"], e["a1"], e["a0"] = a2, a1, a0
    e["b0"] = ca.jacobian(a0, k_i)            # a0 = k_i·b0: the loop's numerator f/I
    e["k_lim_gravity"] = a2 * a1 / e["b0"]    # Routh–Hurwitz: a2·a1 > a0
    e["k_lim"] = ca.substitute(e["k_lim_gravity"], named["gravity"], ca.SX(0))
    e["jacobian"] = jac_eq
    e["coeffs"] = ca.vertcat(a2, a1, a0)
    e.update(loop_margins(a2, a1, e["b0"], k_i))
    e.update(gain_bounds(a2, a1, e["b0"], *ca.vertsplit(req)))

    symbols = {"theta": theta, "u": u, "k_i": k_i, "p": p, "req": req, "x": x,
               "theta_ref": theta_ref, "tau_ext": tau_ext, **entries}
    point = [theta, u, k_i, p, req]
    functions = {name: ca.Function(name, point, [e[name]], list(_INPUTS), [name])
                 for name in e}
    functions["rhs"] = ca.Function("rhs", [x, theta_ref, k_i, p, tau_ext], [rhs],
                                   ["x", "theta_ref", "k_i", "p", "tau_ext"], ["xdot"])
    functions["jacobian"] = ca.Function("jacobian", [theta, k_i, p], [jac_eq],
                                        ["theta", "k_i", "p"], ["jac"])
    functions["char_poly"] = ca.Function("char_poly", [theta, k_i, p], [e["coeffs"]],
                                         ["theta", "k_i", "p"], ["coeffs"])
    return ActuatorModel(symbols, e, functions)


@functools.cache
def build_actuator_model() -> ActuatorModel:
    """The process-wide actuator model, built on first use (about 20 ms).

    Returns
    -------
    ActuatorModel

    Examples
    --------
    >>> import numpy as np
    >>> from kitune.symbolic import build_actuator_model, preset
    >>> model = build_actuator_model()
    >>> k = model.evaluate("k_lim", np.deg2rad([20.0, 90.0]), preset("bonnaud2015-fig6"))
    >>> k.shape
    (2,)
    """
    return _build()
