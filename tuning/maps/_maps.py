"""Stability maps over joint angle × gain, × inertia or × tip payload, as data objects."""

import math
from dataclasses import dataclass, field

import numpy as np

from ...symbolic.model import check_points
from ...symbolic.params import check_gain, check_requirements
from ...symbolic.results import Result, jsonable, with_gain_unit

from ..analysis import point_columns

__all__ = ["MapAxis", "StabilityMap", "theta_k_map", "theta_inertia_map", "theta_payload_map",
           "sampled_k_cross", "SAMPLED_LOADS",
           "MAP_KINDS"]

MAP_KINDS = ("theta-k", "theta-inertia", "theta-payload")


@dataclass(frozen=True)
class MapAxis(Result):
    """One axis of a map.

    Attributes
    ----------
    name : str
        Column name, e.g. ``"theta_deg"``.
    values : ndarray, shape (n,)
        Grid values, in ``unit``.
    unit : str
        Unit of the values.
    label : str
        Axis label for figures.
    log : bool
        Whether the grid is logarithmic.
    """

    name: str
    values: np.ndarray
    unit: str
    label: str
    log: bool = False


@dataclass(frozen=True)
class StabilityMap(Result):
    """Fields on a θ × y grid.

    Attributes
    ----------
    kind : str
        One of ``MAP_KINDS``.
    x : MapAxis
        Joint angle axis (degrees).
    y : MapAxis
        Gain, inertia or payload axis.
    fields : dict of str to ndarray, shape (n_x, n_y)
        Values at every grid point.
    field_units : dict of str to str
        Unit of each field and line, in the actuator's gain unit (``units`` too).
    lines : dict of str to ndarray, shape (n_x,)
        Curves over θ drawn on the map (k_lim with and without gravity).
    settings : dict
        Inputs that produced the map (gain, requirements, gravity, preset name).
    """

    kind: str
    x: MapAxis
    y: MapAxis
    fields: dict
    field_units: dict
    lines: dict = field(default_factory=dict)
    settings: dict = field(default_factory=dict)

    @property
    def units(self) -> dict:
        """Unit of each field and line (``field_units``)."""
        return self.field_units

    @property
    def shape(self):
        """Grid shape (n_x, n_y)."""
        return (self.x.values.size, self.y.values.size)

    def to_rows(self):
        """Long format: one dict per grid point with both axis values and every field.

        Returns
        -------
        header : list of str
        rows : ndarray, shape (n_x * n_y, 2 + n_fields)
        """
        X, Y = np.meshgrid(self.x.values, self.y.values, indexing="ij")
        header = [f"{self.x.name}", f"{self.y.name}"] + list(self.fields)
        cols = [X.ravel(), Y.ravel()] + [np.asarray(f, dtype=float).ravel()
                                         for f in self.fields.values()]
        return header, np.column_stack(cols)

    def to_dict(self, *, values=True):
        """The map as plain data: axes, fields and lines with their units and the settings
        that produced it (actuator, gain, requirements).

        Parameters
        ----------
        values : bool
            Every grid value (the ``--out .json`` file); False: the grid sizes and each
            field's range only (``kitune map --json``).

        Returns
        -------
        dict
        """
        def data(a):
            a = np.asarray(a, dtype=float)
            if values:
                return {"values": jsonable(a)}
            return {"min": jsonable(float(np.min(a))), "max": jsonable(float(np.max(a)))}
        return {
            "kind": self.kind,
            "grid": {self.x.name: int(self.x.values.size), self.y.name: int(self.y.values.size)},
            "axes": {a.name: {**data(a.values), "unit": a.unit, "log": a.log}
                     for a in (self.x, self.y)},
            "fields": {k: {**data(v), "unit": self.units[k]} for k, v in self.fields.items()},
            "lines": {k: {**data(v), "unit": self.units[k]} for k, v in self.lines.items()},
            "settings": jsonable(self.settings),
        }


def _grid(theta, y):
    theta = np.atleast_1d(np.asarray(theta, dtype=float))
    y = np.atleast_1d(np.asarray(y, dtype=float))
    check_points(theta.size * y.size, f"a {theta.size} × {y.size} grid")
    T, Y = np.meshgrid(theta, y, indexing="ij")
    return theta, y, T.ravel(), Y.ravel()


def _theta_axis(theta):
    return MapAxis("theta_deg", np.rad2deg(theta), "deg", "joint angle θ_d [deg]")


#: Loads (inertias or payloads, both ends included) at which the sampled lines of the
#: θ × load maps are evaluated.
SAMPLED_LOADS = 9


def sampled_k_cross(model, params, theta, controller, *, inertia=None, payload_mass=None):
    """Where the sampled loop leaves the unit circle, k_cross = 1/max|L| on the negative
    real axis (the sampled GM at k_I = 1), at each angle and load.

    Parameters
    ----------
    model : ActuatorModel
        The CasADi model.
    params : ActuatorParams
        The actuator.
    theta : array_like, shape (n,)
        Angles [rad].
    controller : Controller
        The sampled controller.
    inertia, payload_mass : array_like, shape (n,), optional
        The load at each point [kg m^2], [kg].

    Returns
    -------
    ndarray, shape (n,)
        [1/(rad s)]; 0 where no gain stabilises the continuous loop.
    """
    from ..sampled import grid_sampled_margins, loop_settings
    theta = np.atleast_1d(np.asarray(theta, dtype=float))
    loads = {k: np.broadcast_to(np.asarray(v, dtype=float), theta.shape)
             for k, v in (("inertia", inertia), ("payload_mass", payload_mass)) if v is not None}
    v = model.evaluate(["a2", "a1", "b0"], theta, params,
                       vary=point_columns(params, theta.size, **loads))
    ok = (v["a2"] > 0) & (v["a1"] > 0) & (v["b0"] > 0)
    out = np.zeros(theta.size)
    if ok.any():   # the sampled GM at k_I = 1 of every point at once
        m, _ = grid_sampled_margins(model, params, theta[ok], 1.0, loop_settings(controller),
                                    **{k: y[ok] for k, y in loads.items()})
        out[ok] = m["gain_margin"]
    return out


def _sampling_settings(controller):
    return {} if controller is None or not controller.sampled else \
        {"sampling": controller.summary()}


def theta_k_map(model, params, theta, k_i, *, inertia=None, payload_mass=None, k_mark=None,
                controller=None):
    """Stability, margins, damping and decay over θ × k_I.

    Parameters
    ----------
    model : ActuatorModel
        The CasADi model.
    params : ActuatorParams
        The actuator.
    theta : array_like, shape (n_x,)
        Reference angles [rad].
    k_i : array_like, shape (n_y,)
        Gains, > 0 (a log grid reads best) [1/(rad s)].
    inertia : float, optional
        Link inertia instead of ``dynamics.inertia`` [kg m^2].
    payload_mass : float, optional
        Tip payload [kg].
    k_mark : float, optional
        The current gain, stored for figures [1/(rad s)].
    controller : Controller, optional
        A sampled controller: adds the line ``k_cross_sampled`` (the sampled loop's
        stability limit) and the field ``stable_sampled``.

    Returns
    -------
    StabilityMap
        Fields ``stable`` (1/0), ``gain_margin``, ``phase_margin_deg``, ``damping_min``,
        ``decay_rate``; lines ``k_lim_gravity`` (as configured) and ``k_lim`` (no gravity).
    """
    check_gain("k_i", k_i)
    theta, k_i, T, K = _grid(theta, k_i)
    vary = point_columns(params, T.size, inertia=inertia, payload_mass=payload_mass)
    names = ["stable", "gain_margin", "phase_margin_deg", "damping_min", "decay_rate"]
    v = model.evaluate(names, T, params, k_i=K, vary=vary)
    shape = (theta.size, k_i.size)
    fields = {k: v[k].reshape(shape) for k in names}
    lv = point_columns(params, theta.size, inertia=inertia, payload_mass=payload_mass)
    lines = model.evaluate(["k_lim_gravity", "k_lim"], theta, params, vary=lv)
    scale = params.pressure.gain_scale
    units = with_gain_unit({"stable": "-", "gain_margin": "-", "phase_margin_deg": "deg",
                            "damping_min": "-", "decay_rate": "1/s", "k_lim_gravity": "1/(rad s)",
                            "k_lim": "1/(rad s)"}, scale)
    settings = {"actuator": params.identity(), "gravity": params.dynamics.gravity,
                "inertia": params.dynamics.inertia if inertia is None else float(inertia),
                "payload_mass": 0.0 if payload_mass is None else float(payload_mass),
                "k_i": None if k_mark is None else float(k_mark),
                "gain_scale": scale, **_sampling_settings(controller)}
    if "sampling" in settings:
        lines["k_cross_sampled"] = sampled_k_cross(model, params, theta, controller,
                                                   inertia=inertia, payload_mass=payload_mass)
        # the loop is linear in k_I: stable from 0 up to where a pole reaches the unit circle
        fields["stable_sampled"] = (k_i[None, :] < lines["k_cross_sampled"][:, None]) * 1.0
        units.update(with_gain_unit({"k_cross_sampled": "1/(rad s)", "stable_sampled": "-"},
                                    scale))
    y = MapAxis("k_i", k_i, scale.unit, f"integral gain k_I [{scale.unit}]", log=_is_log(k_i))
    return StabilityMap("theta-k", _theta_axis(theta), y, fields, units, lines, settings)


def _is_log(values):
    return values.size > 2 and values.min() > 0 and math.isclose(
        values[1] / values[0], values[-1] / values[-2], rel_tol=1e-6)


def _gain_fields(model, params, T, vary, requirements, shape):
    names = ["k_lim_gravity", "k_lim", "k_max", "phase_binds", "unstable_for_all"]
    v = model.evaluate(names, T, params, vary=vary, requirements=requirements)
    flat = {"gravity": 0.0, **vary}
    v0 = model.evaluate(["k_max"], T, params, vary=flat, requirements=requirements)
    return {
        "k_lim_gravity": v["k_lim_gravity"].reshape(shape),
        "k_lim": v["k_lim"].reshape(shape),
        "k_max": v["k_max"].reshape(shape),
        "k_max_no_gravity": v0["k_max"].reshape(shape),
        "phase_binds": v["phase_binds"].reshape(shape),
        "unstable_for_all": v["unstable_for_all"].reshape(shape),
    }


_GAIN_UNITS = {"k_lim_gravity": "1/(rad s)", "k_lim": "1/(rad s)", "k_max": "1/(rad s)",
               "k_max_no_gravity": "1/(rad s)", "phase_binds": "-", "unstable_for_all": "-",
               "k_max_over_theta": "1/(rad s)"}


def _requirements(gain_margin, phase_margin_deg):
    check_requirements(gain_margin, phase_margin_deg, 0.0, 0.0)
    return float(gain_margin), float(phase_margin_deg), 0.0, 0.0


def _sampled_load_lines(model, params, theta, loads, key, controller, gain_margin, scale):
    """The sampled lines of a θ × load map: the smallest k_cross over ``SAMPLED_LOADS``
    loads, and that over the required GM."""
    picks = loads[np.unique(np.linspace(0, loads.size - 1, SAMPLED_LOADS).round().astype(int))]
    T, Y = np.meshgrid(theta, picks, indexing="ij")
    k_cross = sampled_k_cross(model, params, T.ravel(), controller,
                              **{key: Y.ravel()}).reshape(T.shape).min(axis=1)
    lines = {"k_cross_sampled_over_theta": k_cross,
             "k_gm_sampled_over_theta": k_cross / gain_margin}
    return lines, with_gain_unit({k: "1/(rad s)" for k in lines}, scale)


def theta_inertia_map(model, params, theta, inertia, *, gain_margin=2.0, phase_margin_deg=30.0,
                      controller=None):
    """k_lim and the largest k_I meeting the margin requirements over θ × inertia.

    Parameters
    ----------
    model : ActuatorModel
        The CasADi model.
    params : ActuatorParams
        The actuator; gravity at its nominal link mass.
    theta : array_like, shape (n_x,)
        Reference angles [rad].
    inertia : array_like, shape (n_y,)
        Inertias, from the link's own upwards [kg m^2].
    gain_margin : float
        Required gain margin, a ratio >= 1 [-].
    phase_margin_deg : float
        Required phase margin [deg].
    controller : Controller, optional
        A sampled controller: adds the lines ``k_cross_sampled_over_theta`` (the sampled
        loop's stability limit at every load) and ``k_gm_sampled_over_theta`` (that over the
        required GM; the PM is not applied), over ``SAMPLED_LOADS`` loads.

    Returns
    -------
    StabilityMap
        Fields ``k_lim_gravity``, ``k_lim`` (no gravity), ``k_max`` (with gravity),
        ``k_max_no_gravity``, ``phase_binds``, ``unstable_for_all``; line
        ``k_max_over_theta``: the largest gain safe at every inertia, per angle.
    """
    req = _requirements(gain_margin, phase_margin_deg)
    theta, inertia, T, Y = _grid(theta, inertia)
    vary = point_columns(params, T.size, inertia=Y)
    fields = _gain_fields(model, params, T, vary, req, (theta.size, inertia.size))
    y = MapAxis("inertia", inertia, "kg m^2", "inertia I [kg m²]", log=_is_log(inertia))
    settings = {"actuator": params.identity(), "gravity": params.dynamics.gravity,
                "gain_margin": req[0], "phase_margin_deg": req[1],
                "gain_scale": params.pressure.gain_scale, **_sampling_settings(controller)}
    return _load_map("theta-inertia", model, params, theta, y, fields, settings, controller,
                     "inertia")


def _load_map(kind, model, params, theta, y, fields, settings, controller, key):
    lines = {"k_max_over_theta": fields["k_max"].min(axis=1)}
    units = with_gain_unit(_GAIN_UNITS, settings["gain_scale"])
    if "sampling" in settings:
        more, more_units = _sampled_load_lines(model, params, theta, y.values, key, controller,
                                               settings["gain_margin"], settings["gain_scale"])
        lines.update(more)
        units = {**units, **more_units}
    return StabilityMap(kind, _theta_axis(theta), y, fields, units, lines, settings)


def theta_payload_map(model, params, theta, payload_mass, *, gain_margin=2.0,
                      phase_margin_deg=30.0, controller=None):
    """k_lim and the largest k_I meeting the requirements over θ × tip payload.

    The payload sits at ``payload.distance``: it adds m l_p² to the inertia and m l_p to
    the gravity moment.

    Parameters
    ----------
    model : ActuatorModel
        The CasADi model.
    params : ActuatorParams
        The actuator.
    theta : array_like, shape (n_x,)
        Reference angles [rad].
    payload_mass : array_like, shape (n_y,)
        Tip loads, >= 0 [kg].
    gain_margin : float
        Required gain margin, a ratio >= 1 [-].
    phase_margin_deg : float
        Required phase margin [deg].
    controller : Controller, optional
        A sampled controller, as for ``theta_inertia_map``.

    Returns
    -------
    StabilityMap
        As ``theta_inertia_map``, with the payload on the second axis.
    """
    req = _requirements(gain_margin, phase_margin_deg)
    theta, payload_mass, T, Y = _grid(theta, payload_mass)
    vary = point_columns(params, T.size, payload_mass=Y)
    fields = _gain_fields(model, params, T, vary, req, (theta.size, payload_mass.size))
    y = MapAxis("payload_mass", payload_mass, "kg", "tip payload m [kg]")
    settings = {"actuator": params.identity(), "gravity": params.dynamics.gravity,
                "payload_distance": params.payload.distance, "gain_margin": req[0],
                "phase_margin_deg": req[1], "gain_scale": params.pressure.gain_scale,
                **_sampling_settings(controller)}
    return _load_map("theta-payload", model, params, theta, y, fields, settings, controller,
                     "payload_mass")
