"""The only adaptor to python-control: loops, margins, poles and root loci of the cubic."""

import control as ct
import numpy as np

__all__ = ["loop_from_coefficients", "closed_loop", "loop_margins", "closed_loop_poles",
           "disk_margin", "root_locus_loci"]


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
