"""The only adaptor to python-control: loops, margins, poles and root loci of the cubic."""

import control as ct
import numpy as np

__all__ = ["loop_from_coefficients", "closed_loop", "loop_margins", "closed_loop_poles",
           "disk_margin", "root_locus_loci", "loop_models", "plot_loops", "step_with_info",
           "sampled_loop"]


def loop_from_coefficients(a2, a1, b0, k_i=1.0):
    """The loop L(s) = k_i b0 / (s³ + a2 s² + a1 s) as a python-control transfer function.

    Parameters
    ----------
    a2 : float
        f_v / I [1/s].
    a1 : float
        S_eff / I [1/s²].
    b0 : float
        f / I, the loop numerator per unit gain [N m/(kg m²)].
    k_i : float
        Integral gain [1/(rad s)].

    Returns
    -------
    control.TransferFunction
    """
    return ct.tf([k_i * b0], [1.0, a2, a1, 0.0])


def closed_loop(loop):
    """Unity feedback around ``loop``: θ/θ_d = L / (1 + L).

    Parameters
    ----------
    loop : control.TransferFunction
        The open loop.

    Returns
    -------
    control.TransferFunction
    """
    return ct.feedback(loop, 1)


def loop_margins(loop):
    """Gain margin (ratio), phase margin [deg], phase- and gain-crossover frequencies.

    Parameters
    ----------
    loop : control.TransferFunction
        The open loop.

    Returns
    -------
    gm, pm_deg, w_pc, w_gc : float
        As ``control.stability_margins`` gives them (inf / nan where undefined).
    """
    gm, pm, _sm, wpc, wgc, _wms = ct.stability_margins(loop)
    return float(gm), float(pm), float(wpc), float(wgc)


def closed_loop_poles(loop):
    """Poles of the unity-feedback closed loop.

    Parameters
    ----------
    loop : control.TransferFunction
        The open loop.

    Returns
    -------
    ndarray, complex, shape (3,)
    """
    return np.asarray(ct.poles(closed_loop(loop)), dtype=complex)


def disk_margin(loop, omega):
    """Symmetric disk margin (skew 0) and the disk-based gain [dB] and phase [deg] margins.

    Parameters
    ----------
    loop : control.TransferFunction
        The open loop.
    omega : ndarray
        Frequency grid [rad/s].

    Returns
    -------
    dm, dgm_db, dpm_deg : float
    """
    dm, dgm, dpm = ct.disk_margins(loop, np.asarray(omega, dtype=float), skew=0.0)
    return float(dm), float(dgm), float(dpm)


def root_locus_loci(loop_per_unit_gain, gains):
    """Closed-loop poles along k: python-control's root-locus map.

    Parameters
    ----------
    loop_per_unit_gain : control.TransferFunction
        The loop at k_i = 1.
    gains : ndarray, shape (m,)
        Gains [1/(rad s)].

    Returns
    -------
    ndarray, complex, shape (m, 3)
    """
    data = ct.root_locus_map(loop_per_unit_gain, np.asarray(gains, dtype=float))
    return np.asarray(data.loci, dtype=complex)


def sampled_loop(Phi, G0, G1, C, d, sample_time, k_i, integrator):
    """The sampled loop controller × plant as a python-control discrete system (dt = Ts).

    The plant x[k+1] = Φ x[k] + Γ0 u[k-d] + Γ1 u[k-d-1], θ = C x, with its delay line as
    states; the controller Ts k_I/(z - 1) (``"euler"``) or Ts k_I (z + 1)/(2 (z - 1))
    (``"tustin"``).

    Parameters
    ----------
    Phi, G0, G1, C : ndarray
        The sampled plant (``SampledLoop.discrete``).
    d : int
        Whole samples of delay.
    sample_time : float
        Ts [s].
    k_i : float
        Integral gain [1/(rad s)].
    integrator : str
        ``"euler"`` or ``"tustin"``.

    Returns
    -------
    control.StateSpace
        The open loop L(z), input the error, output θ.
    """
    n = Phi.shape[0]
    lags = d + (1 if np.any(G1) else 0)      # u[k-1] .. u[k-lags]
    m = n + lags
    A, B = np.zeros((m, m)), np.zeros((m, 1))
    A[:n, :n] = Phi
    taps = [(d, G0)] + ([(d + 1, G1)] if lags > d else [])
    for j, G in taps:                        # u[k-j]: the input itself, or lag state j
        if j == 0:
            B[:n, 0] += G
        else:
            A[:n, n + j - 1] += G
    if lags:
        B[n, 0] = 1.0
        for j in range(1, lags):
            A[n + j, n + j - 1] = 1.0
    plant = ct.ss(A, B, np.r_[C, np.zeros(lags)][None, :], [[0.0]], sample_time)
    num = [sample_time * k_i] if integrator == "euler" else [sample_time * k_i / 2] * 2
    return ct.series(ct.tf(num, [1.0, -1.0], sample_time), plant)


def loop_models(loop):
    """The loop as numbers: transfer function (descending powers) and state space.

    Parameters
    ----------
    loop : control.TransferFunction or control.StateSpace
        The open loop, continuous or discrete.

    Returns
    -------
    dict
        ``num``, ``den`` (descending powers of s or z), ``dt`` (None: continuous), ``A``,
        ``B``, ``C``, ``D``.
    """
    ss, tf = ct.ss(loop), ct.tf(loop)
    return {"num": [float(v) for v in np.atleast_1d(np.squeeze(tf.num[0][0]))],
            "den": [float(v) for v in np.atleast_1d(np.squeeze(tf.den[0][0]))],
            "dt": float(loop.dt) if ct.isdtime(loop, strict=True) else None,
            "A": ss.A.tolist(), "B": ss.B.tolist(), "C": ss.C.tolist(), "D": ss.D.tolist()}


def plot_loops(view, loops, labels, omega=None):
    """python-control's Bode, Nyquist or Nichols plot of several loops, in matplotlib's
    current figure; on continuous loops the Bode plot marks python-control's margins.

    Parameters
    ----------
    view : str
        ``"bode"``, ``"nyquist"`` or ``"nichols"``.
    loops : sequence of control.LTI
        The loops, overlaid: continuous, or discrete (up to the Nyquist frequency; their
        margins are not marked, as python-control's discrete margins are unreliable here —
        ``kitune.tuning.sampled`` gives the exact ones).
    labels : sequence of str
        One per loop.
    omega : ndarray, optional
        Frequencies for Bode and Nichols [rad/s]; Nyquist uses its own, from 0 (around the
        integrator) to infinity (or the Nyquist frequency).

    Returns
    -------
    matplotlib.figure.Figure
    """
    named = [lp.copy(name=label) for lp, label in zip(loops, labels)]
    if view == "bode":
        return ct.bode_plot(named, omega, label=labels,
                            display_margins=not any(ct.isdtime(lp, strict=True)
                                                    for lp in loops)).figure
    if view == "nyquist":
        return _zoomed_nyquist(ct.nyquist_plot(named, label=labels, unit_circle=True,
                                               ms_circles=[2.0]).figure)
    fig = ct.nichols_plot(ct.frequency_response(named, omega), label=labels, grid=False).figure
    # one grid, of the closed-loop magnitudes a margin is read against (python-control's own
    # draws a dozen, whose labels overlap)
    ct.nichols_grid(cl_mags=np.array([-20.0, -6.0, 0.0, 3.0, 6.0]), ax=fig.axes[0],
                    label_cl_phases=False)
    return fig


#: The Nyquist plot's window around the critical point -1 (the whole plot in an inset).
_NYQUIST_WINDOW = ((-3.0, 1.5), (-2.25, 2.25))


def _zoomed_nyquist(fig):
    """python-control's Nyquist plot zoomed to the region of -1, where the margins are read
    (its own scale, set by the integrator's large arc, leaves that region a few pixels wide),
    with the whole plot as an inset."""
    ax = fig.axes[0]
    ax.set_position([0.07, 0.1, 0.62, 0.8])  # room on the right for the inset
    inset = ax.inset_axes([1.06, 0.0, 0.4, 0.4])
    for line in ax.get_lines():
        inset.plot(line.get_xdata(), line.get_ydata(), color=line.get_color(),
                   ls=line.get_linestyle(), lw=0.6)
    inset.plot([-1], [-0.0], "r+", ms=5)
    inset.set_xticks([])
    inset.set_yticks([])
    inset.set_title("whole plot", fontsize=6, pad=2)
    (x0, x1), (y0, y1) = _NYQUIST_WINDOW
    ax.set_xlim(x0, x1)
    ax.set_ylim(y0, y1)
    ax.set_aspect("equal", adjustable="box")
    return fig


def step_with_info(system, t):
    """The step response on ``t`` and python-control's ``step_info`` of it.

    Parameters
    ----------
    system : control.LTI
        A closed loop, continuous or discrete.
    t : ndarray
        Times [s] (multiples of dt for a discrete system).

    Returns
    -------
    y : ndarray
        The response [-].
    info : dict
        ``step_info``'s keys (rise and settling time, overshoot, peak, ...).
    """
    y = np.squeeze(ct.step_response(system, T=t).outputs)
    return y, ct.step_info(y, T=t, yfinal=float(np.squeeze(ct.dcgain(system))))
