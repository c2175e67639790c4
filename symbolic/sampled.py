"""The sampled loop in closed form, as CasADi expressions: the joint's cubic loop discretised
with a zero-order hold, a transport delay and the valve lag, and the characteristic
polynomial of the loop closed by the digital integrator.

The continuous plant (θ from the control, linearised at θ_d) has the state matrix
A = [[0, 1], [-a1, -a2]] (with the valve: a third state w = b0 v, τ ẇ = b0 u - w). Its
zero-order-hold discretisation over h is read off one exponential,

    exp([[A, e], [0, 0]] h) = [[e^{Ah}, ∫_0^h e^{As} ds e], [0, 1]],

evaluated as a degree-12 Taylor polynomial of the matrix scaled by 2^-s, squared s times
(the number of squarings s is fixed when the function is built, from the largest ‖A‖Ts it is
for). With T_D = (d + f) Ts the sampled plant is x[k+1] = Φ x[k] + Γ0 u[k-d] + Γ1 u[k-d-1]
(``tuning.sampled``), so that

    P(z) = C adj(zI - Φ) (Γ0 z + Γ1) / (det(zI - Φ) z^{d+1}),

with the adjugate and the determinant by Faddeev–LeVerrier, written in δ = (z - 1)/Ts
(zI - Φ = Ts (δI - A_δ), A_δ = (Φ - I)/Ts without forming Φ - I), where the coefficients stay
well conditioned as Ts → 0 and tend to the continuous loop's. The integrator is
Ts k_I/(z - 1) = k_I/δ (forward Euler) or Ts k_I (z + 1)/(2 (z - 1)) (Tustin). Everything is one SX
graph from the angle and the parameters: derivatives come by automatic differentiation, and
``tuning.sampled`` checks the poles against the closed loop's state matrix built numerically.
"""

import hashlib
import math
import pathlib

import casadi as ca

from .kernels import stored

__all__ = ["TAYLOR_ORDER", "squarings_for", "sampled_polynomials", "sampled_kernel"]

#: What ``sampled_kernel`` returns, in this order: expanded, and not.
_OUTPUTS = ("num_delta", "den_delta", "char_delta", "num", "den", "den_loop_delta")
_LOOP_OUTPUTS = ("num_delta", "den_loop_delta")

#: Degree of the Taylor polynomial of the scaled exponential (its remainder is below 2e-14
#: for a scaled norm <= 1/2).
TAYLOR_ORDER = 12


def squarings_for(norm):
    """Squarings s that bring ``norm`` · 2^-s to 1/2 or below.

    Parameters
    ----------
    norm : float
        A bound on the 1-norm of the augmented matrix times the step [-].

    Returns
    -------
    int
    """
    return max(0, math.ceil(math.log2(max(norm, 1e-300) * 2.0)))


def _expm(M, squarings):
    """exp(M) for a small SX matrix: Taylor's polynomial of M 2^-s by Horner, squared s times."""
    n = M.shape[0]
    X = M / 2.0 ** squarings
    E = ca.SX.eye(n)
    for j in range(TAYLOR_ORDER, 0, -1):
        E = ca.SX.eye(n) + ca.mtimes(X, E) / j
    for _ in range(squarings):
        E = ca.mtimes(E, E)
    return E


def _augmented(A, E, h, squarings):
    """(e^{Ah}, ∫_0^h e^{As} ds E) from the exponential of [[A, E], [0, 0]] h."""
    n, m = A.shape[0], E.shape[1]
    M = ca.SX.zeros(n + m, n + m)
    M[:n, :n] = A * h
    M[:n, n:] = E * h
    X = _expm(M, squarings)
    return X[:n, :n], X[:n, n:]


def _polymul(p, q):
    """The product's coefficients as one sparse matrix product, Q p with Q[i + j, i] = q[j]:
    each coefficient sums p[i] q[j] in increasing i, as the double loop did, in one CasADi
    call instead of one per term (building a sampled kernel with a long delay spent most of
    its time in those calls)."""
    n, m = len(p), len(q)
    if n + m == 2:
        return [p[0] * q[0]]
    rows = [i + j for i in range(n) for j in range(m)]
    Q = ca.SX(ca.Sparsity(n + m - 1, n, list(range(0, n * m + 1, m)), rows),
              ca.repmat(ca.vertcat(*q), n, 1))
    return ca.vertsplit(ca.mtimes(Q, ca.vertcat(*p)), 1)


def _polyadd(p, q):
    width = max(len(p), len(q))
    p = [ca.SX(0)] * (width - len(p)) + list(p)
    q = [ca.SX(0)] * (width - len(q)) + list(q)
    return [a + b for a, b in zip(p, q)]


def _polypow(p, k):
    out = [ca.SX(1)]
    for _ in range(k):
        out = _polymul(out, p)
    return out


def _faddeev(M):
    """det(δI - M) (descending coefficients) and adj(δI - M) = Σ B_k δ^{n-1-k}."""
    n = M.shape[0]
    B, coeffs, adj = ca.SX.eye(n), [ca.SX(1)], []
    for k in range(1, n + 1):
        adj.append(B)
        MB = ca.mtimes(M, B)
        c = -ca.trace(MB) / k
        coeffs.append(c)
        B = MB + c * ca.SX.eye(n)
    return coeffs, adj


def _to_z(p, ts):
    """A polynomial in δ = (z - 1)/Ts as one in z, times Ts^deg (descending)."""
    deg = len(p) - 1
    powers = [[ca.SX(1)]]              # (z - 1)^j, each from the last (as _polypow builds it)
    for _ in range(deg):
        powers.append(_polymul(powers[-1], [ca.SX(1), ca.SX(-1)]))
    out = [ca.SX(0)]
    for k, c in enumerate(p):          # c multiplies δ^(deg - k) = (z - 1)^(deg - k)/Ts^..
        out = _polyadd(out, [c * ts ** k * t for t in powers[deg - k]])
    return out


def sampled_polynomials(a2, a1, b0, k_i, ts, frac, tau, *, delay_steps, fractional, valve,
                        integrator, squarings, expanded=True):
    """The sampled loop's L = num/den and its closed loop's characteristic polynomial, in
    δ = (z - 1)/Ts and in z.

    In δ the coefficients stay well conditioned as Ts → 0, where they tend to the continuous
    loop's (L → k_I b0/(s (s² + a2 s + a1)) with δ → s): (zI - Φ) = Ts (δI - A_δ) with
    A_δ = (Φ - I)/Ts = A ∫_0^Ts e^{As} ds / Ts, computed without forming Φ - I.

    Parameters
    ----------
    a2, a1, b0, k_i : casadi.SX
        The cubic's f_v/I [1/s], S_eff/I [1/s²], f/I [N m/(kg m²)] and the gain
        [1/(rad s)].
    ts : casadi.SX
        The sample time Ts [s].
    frac : casadi.SX
        The fraction f of Ts in the delay T_D = (d + f) Ts; used when ``fractional`` [-].
    tau : casadi.SX
        The valve's time constant; used when ``valve`` [s].
    delay_steps : int
        d, the whole samples of delay.
    fractional : bool
        Whether the delay has a fraction of a sample (Γ1 ≠ 0).
    valve : bool
        Whether the valve lag is a state.
    integrator : str
        ``"euler"`` or ``"tustin"``.
    squarings : int
        Of the scaled exponential (``squarings_for`` of ‖A‖ Ts).
    expanded : bool
        Also the polynomials with the delay line expanded (O(d²) operations for a delay of d
        samples), and L in z; without, L's numerator and its denominator without the delay
        line only, whose z^-D is a factor of its own where L is evaluated.

    Returns
    -------
    dict of list of casadi.SX
        Descending powers of δ: ``den_loop_delta``, L's denominator without the delay line's
        (1 + Ts δ)^D (D = d, + 1 when ``fractional``), of degree n + 1 (n = 2, or 3 with the
        valve), and ``num_delta``, L's numerator, padded with leading zeros to the width of
        the denominator, so that L = num_delta/(den_loop_delta z^D). Expanded, the numerator
        is padded to ``den_delta``'s width, ``den_delta`` = ``den_loop_delta`` (1 + Ts δ)^D
        and ``char_delta`` is the denominator plus the numerator, not normalised, of degree
        n + 1 + D; and L's ``num``, ``den`` in z (``den`` monic, its last D coefficients 0:
        z^D), from the loop's polynomials.
    """
    if valve:
        A = ca.SX.zeros(3, 3)
        A[0, 1], A[1, 0], A[1, 1], A[1, 2], A[2, 2] = 1, -a1, -a2, 1, -1 / tau
        e = ca.vertcat(0, 0, b0 / tau)
    else:
        A = ca.vertcat(ca.horzcat(0, 1), ca.horzcat(-a1, -a2))
        e = ca.vertcat(0, b0)
    n = A.shape[0]
    C = ca.SX.zeros(1, n)
    C[0, 0] = 1
    E0, S = _augmented(A, ca.SX.eye(n), ts, squarings)     # e^{A Ts}, ∫_0^Ts e^{As} ds
    A_delta = ca.mtimes(A, S) / ts
    if fractional:
        E0, G0 = _augmented(A, e, (1 - frac) * ts, squarings)
        _, Gf = _augmented(A, e, frac * ts, squarings)
        g0, g1 = G0 / ts, ca.mtimes(E0, Gf) / ts
    else:
        g0, g1 = ca.mtimes(S, e) / ts, None
    det, adj = _faddeev(A_delta)
    if fractional:
        # C adj(δ) ((g0 + g1) + Ts g0 δ) / (det(δ) z^(d+1))
        hi = [ca.mtimes(ca.mtimes(C, Bk), g0) for Bk in adj]
        lo = [ca.mtimes(ca.mtimes(C, Bk), g0 + g1) for Bk in adj]
        num_p = _polyadd([ts * c for c in hi] + [ca.SX(0)], lo)
    else:
        num_p = [ca.mtimes(ca.mtimes(C, Bk), g0) for Bk in adj]
    if integrator == "euler":                               # Ts k/(z - 1) = k/δ
        num_c, den_c = [k_i], [ca.SX(1), ca.SX(0)]
    else:                                                   # k (2 + Ts δ)/(2 δ)
        num_c, den_c = [k_i * ts / 2, k_i], [ca.SX(1), ca.SX(0)]
    num, den_loop = _polymul(num_c, num_p), _polymul(den_c, det)
    num_loop = [ca.SX(0)] * (len(den_loop) - len(num)) + num
    if not expanded:
        return {"num_delta": num_loop, "den_loop_delta": den_loop}
    stages = delay_steps + int(fractional)
    shift = [ca.SX(ts), ca.SX(1)]                           # z = 1 + Ts δ
    den = _polymul(den_c, _polymul(det, _polypow(shift, stages)))
    char = _polyadd(den, num)
    # L in z from the loop's polynomials, z^D a shift of den's coefficients: the expanded
    # (1 + Ts δ)^D would come back to z with binomial cancellations (60 samples: the
    # coefficients that are 0 came out as large as 5e6)
    num_z, den_z = _to_z(num_loop, ts), _to_z(den_loop, ts)
    num = [ca.SX(0)] * (len(den) - len(num)) + num
    return {"num_delta": num, "den_delta": den, "char_delta": char,
            "num": [ca.SX(0)] * stages + [c / den_z[0] for c in num_z],
            "den": [c / den_z[0] for c in den_z] + [ca.SX(0)] * stages,
            "den_loop_delta": den_loop}


def sampled_kernel(model, *, delay_steps, fractional, valve, integrator, squarings,
                   expanded=True):
    """The model's sampled loop as one Function of the angle and the parameters.

    Parameters
    ----------
    model : ActuatorModel
        The CasADi model (its a2, a1 and b0 expressions).
    delay_steps : int
        d, the whole samples of delay.
    fractional, valve : bool
        A fractional delay; a valve lag.
    integrator : str
        ``"euler"`` or ``"tustin"``.
    squarings : int
        Of the scaled exponential.
    expanded : bool
        The delay line expanded into the polynomials, and L in z; without, L's numerator and
        its denominator without the delay line only, built in O(1) operations in d.

    Returns
    -------
    casadi.Function
        (theta, k_i, p, v, ts, frac, tau) -> the polynomials of ``sampled_polynomials``
        (``_OUTPUTS``, or ``_LOOP_OUTPUTS`` when not ``expanded``), column vectors of
        descending coefficients; ``v`` the inertia and the payload mass (PARAM_NAMES
        ``inertia``, ``payload_mass``).
    """
    key = ("sampled", delay_steps, fractional, valve, integrator, squarings, expanded)
    outputs = _OUTPUTS if expanded else _LOOP_OUTPUTS

    def build():
        s = model.symbols
        v, ts, frac, tau = ca.SX.sym("v", 2), ca.SX.sym("ts"), ca.SX.sym("frac"), \
            ca.SX.sym("tau")
        a2, a1, b0 = ca.substitute([model.expressions[q] for q in ("a2", "a1", "b0")],
                                   [s["inertia"], s["payload_mass"]], ca.vertsplit(v))
        polys = sampled_polynomials(
            a2, a1, b0, s["k_i"], ts, frac, tau, delay_steps=delay_steps,
            fractional=fractional, valve=valve, integrator=integrator, squarings=squarings,
            expanded=expanded)
        return ca.Function("sampled_loop", [s["theta"], s["k_i"], s["p"], v, ts, frac, tau],
                           ca.cse([ca.vertcat(*polys[k]) for k in outputs]),
                           ["theta", "k_i", "p", "v", "ts", "frac", "tau"], list(outputs))
    return model.memo(key, lambda: stored("sampled_loop", f"{_identity(model)}\n{key!r}", build))


def _identity(model):
    """What every sampled kernel of ``model`` is built from: its a2, a1 and b0 (their graph,
    serialised) and this module's code, as a digest."""
    def digest():
        s = model.symbols
        abc = ca.Function("abc", [s["theta"], s["k_i"], s["p"]],
                          [model.expressions[q] for q in ("a2", "a1", "b0")])
        code = pathlib.Path(__file__).read_bytes()
        return hashlib.sha256(abc.serialize().encode() + code).hexdigest()
    return model.memo("sampled identity", digest)
