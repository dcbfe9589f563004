"""Development check: re-derive the corner's equations of motion symbolically (sympy) from T, V, D.

Not used at run time (the numeric model is in :mod:`rig_sim.model.corner`); the tests compare both at random
points. Run ``python -m rig_sim.model.derive`` to print the linearised A and B at the Table 1 parameters.

Energies (Appendix of Shojaeefard et al. 2017, signs re-derived, see docs/model.md):
    T = 1/2 ms zs_dot^2 + 1/2 mu (yq_dot^2 + zq_dot^2),  yq = C cos(theta - theta0), zq = zs + C sin(theta - theta0)
    V = 1/2 ks (l - l0)^2 + 1/2 kt (zq - zq(0) - zr)^2,  l = sqrt(A^2 + B^2 - 2 A B cos(alpha + theta0 - theta))
    D = 1/2 cs (dl/dt)^2
Lagrange: d/dt dT/dqdot - dT/dq + dV/dq + dD/dqdot = 0, q = [zs, theta].
"""

from __future__ import annotations

from functools import lru_cache

import sympy as sp

SYMBOLS = ("ms", "mu", "ks", "cs", "kt", "A", "B", "C", "alpha", "theta0")


@lru_cache(maxsize=1)
def derive() -> dict:
    """Symbolic derivation; returns lambdified ``acc(zs, zsd, th, thd, zr, *params) -> (zs_ddot, theta_ddot)``,
    ``jac(*params) -> (A, B)`` (linearisation at x = 0, zr = 0) and ``energy``, plus the sympy expressions."""
    t = sp.symbols("t")
    ms, mu, ks, cs, kt, A, B, C, alpha, theta0 = sp.symbols(" ".join(SYMBOLS), positive=True)
    zr = sp.symbols("zr")
    zs = sp.Function("zs")(t)
    th = sp.Function("theta")(t)
    yq = C * sp.cos(th - theta0)
    zq = zs + C * sp.sin(th - theta0)
    zq0 = C * sp.sin(-theta0)
    length = sp.sqrt(A**2 + B**2 - 2 * A * B * sp.cos(alpha + theta0 - th))
    l0 = length.subs(th, 0)
    T = sp.Rational(1, 2) * ms * zs.diff(t) ** 2 + sp.Rational(1, 2) * mu * (yq.diff(t) ** 2 + zq.diff(t) ** 2)
    V = sp.Rational(1, 2) * ks * (length - l0) ** 2 + sp.Rational(1, 2) * kt * (zq - zq0 - zr) ** 2
    D = sp.Rational(1, 2) * cs * length.diff(t) ** 2
    q = [zs, th]
    eqs = [sp.diff(T.diff(qi.diff(t)), t) - T.diff(qi) + V.diff(qi) + D.diff(qi.diff(t)) for qi in q]
    x1, x2, x3, x4, a1, a2 = sp.symbols("x1 x2 x3 x4 a1 a2")
    subs = {zs.diff(t, 2): a1, th.diff(t, 2): a2}
    subs2 = {zs.diff(t): x2, th.diff(t): x4}
    subs3 = {zs: x1, th: x3}
    eqs_s = [e.subs(subs).subs(subs2).subs(subs3) for e in eqs]
    Mm, rhs = sp.linear_eq_to_matrix(eqs_s, [a1, a2])  # M(q) [a1, a2] = rhs
    det = Mm[0, 0] * Mm[1, 1] - Mm[0, 1] * Mm[1, 0]
    f1 = (rhs[0] * Mm[1, 1] - Mm[0, 1] * rhs[1]) / det
    f2 = (Mm[0, 0] * rhs[1] - Mm[1, 0] * rhs[0]) / det
    params = (ms, mu, ks, cs, kt, A, B, C, alpha, theta0)
    acc = sp.lambdify((x1, x2, x3, x4, zr, *params), (f1, f2), "math")
    f = sp.Matrix([x2, f1, x4, f2])
    xs = sp.Matrix([x1, x2, x3, x4])
    at0 = {x1: 0, x2: 0, x3: 0, x4: 0, zr: 0}
    Ajac = f.jacobian(xs).subs(at0)
    Bjac = f.diff(zr).subs(at0)
    jac = sp.lambdify(params, (Ajac, Bjac), "numpy")
    energy_expr = (T + V).subs(subs2).subs(subs3)
    energy = sp.lambdify((x1, x2, x3, x4, zr, *params), energy_expr, "math")
    return {"acc": acc, "jac": jac, "energy": energy, "f1": f1, "f2": f2, "A": Ajac, "B": Bjac}


if __name__ == "__main__":  # pragma: no cover - development aid
    import numpy as np

    from rig_sim.model.params import load_vehicle

    p = load_vehicle().front
    d = derive()
    A, B = d["jac"](*(float(getattr(p, s)) for s in SYMBOLS))
    np.set_printoptions(precision=6, suppress=False)
    print("A =\n", np.array(A, dtype=float))
    print("B =", np.array(B, dtype=float).ravel())
