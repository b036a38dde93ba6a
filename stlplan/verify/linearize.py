"""Tubes of nonlinear plants, linearised along a reference with the Lagrange remainder
bounded and added as disturbance (after Althoff, Stursberg, Buss 2008, "Reachability
analysis of nonlinear systems with uncertain parameters using conservative
linearization", CDC).

The unicycle x' = v cos(theta), y' = v sin(theta), theta' = omega, with (v, omega) held
over a step of h time units, has the exact step map F(x, u) (phi(s) = theta + omega h s):

    F_x = x + v h int_0^1 cos(phi(s)) ds,   F_y = y + v h int_0^1 sin(phi(s)) ds,
    F_theta = theta + omega h.

Along a nominal (x_n[k], u_n[k]) with x_n[k+1] = F(x_n[k], u_n[k]), the error
e = x - x_n under u = u_n + du obeys e[k+1] = A_k e[k] + B_k du[k] + L_k, A_k, B_k the
Jacobians of F and L_k the Lagrange remainder, |L_k,i| <= 1/2 z^T H_i z with z =
(|dtheta|, |domega|, |dv|) bounded over the current tube and H_i bounds of the second
derivatives of F_i over all headings: |d2/dtheta2| <= v_max h, |d2/dtheta domega| <=
v_max h^2 / 2, |d2/domega2| <= v_max h^3 / 3, |d2/dv dtheta| <= h, |d2/dv domega| <= h^2 / 2,
d2/dv2 = 0 (|cos|, |sin| <= 1 under the integrals), v_max the largest |v| in the input
range reached. The tube is causal: the remainder at step k needs only the set at step
k, so no fixed-point iteration is needed in discrete time.

The controller is du = -K_k (e + noise) + d with time-varying LQR gains (backward
Riccati recursion on the Jacobians along the plan, Q = I, R = I). The nominal is the
closed loop without disturbance tracking the plan from its first sample, so plan
samples that do not satisfy the exact unicycle (the MILP plans with headings
linearised) are tracked, not assumed.
"""

from __future__ import annotations

import numpy as np

from stlplan.verify.reach import DEFAULT_ORDER, Tube, Uncertainty
from stlplan.verify.zonotope import Zonotope, reduce_batch

_NODES, _WEIGHTS = np.polynomial.legendre.leggauss(20)
_S = 0.5 * (_NODES + 1.0)          # Gauss-Legendre on [0, 1]
_W = 0.5 * _WEIGHTS


def _integrals(theta: np.ndarray, a: np.ndarray) -> dict[str, np.ndarray]:
    """int_0^1 s^p cos / sin(theta + a s) ds for p = 0, 1 (vectorised; 20-node
    Gauss-Legendre, exact to rounding for |a| of a few radians)."""
    phi = theta[..., None] + a[..., None] * _S
    c, s = np.cos(phi), np.sin(phi)
    return {"c0": c @ _W, "s0": s @ _W, "c1": c @ (_W * _S), "s1": s @ (_W * _S)}


def unicycle_step(x: np.ndarray, u: np.ndarray, h: float) -> np.ndarray:
    """F(x, u) for states (..., 3) = (x, y, theta) and inputs (..., 2) = (v, omega)."""
    v, w = u[..., 0], u[..., 1]
    ig = _integrals(x[..., 2], w * h)
    return np.stack([x[..., 0] + v * h * ig["c0"], x[..., 1] + v * h * ig["s0"],
                     x[..., 2] + w * h], axis=-1)


def unicycle_jacobians(x: np.ndarray, u: np.ndarray, h: float) -> tuple[np.ndarray, np.ndarray]:
    """A = dF/dx (K, 3, 3), B = dF/du (K, 3, 2) at the rows of x (K, 3), u (K, 2)."""
    v, w = u[:, 0], u[:, 1]
    ig = _integrals(x[:, 2], w * h)
    K = x.shape[0]
    A = np.tile(np.eye(3), (K, 1, 1))
    A[:, 0, 2], A[:, 1, 2] = -v * h * ig["s0"], v * h * ig["c0"]
    B = np.zeros((K, 3, 2))
    B[:, 0, 0], B[:, 1, 0] = h * ig["c0"], h * ig["s0"]
    B[:, 0, 1], B[:, 1, 1] = -v * h * h * ig["s1"], v * h * h * ig["c1"]
    B[:, 2, 1] = h
    return A, B


def remainder_bound(v: float, dtheta: float, domega: float, dv: float, h: float) -> float:
    """Bound (metres) on |F_i(p + delta) - F_i(p) - J delta| for i = x, y, when
    |delta_theta| <= dtheta, |delta_omega| <= domega, |delta_v| <= dv about a point with
    speed v: 1/2 z^T H z with the second-derivative bounds H of the module docstring."""
    z = np.array([dtheta, domega, dv])
    vmax = abs(v) + dv
    H = np.array([[vmax * h, vmax * h ** 2 / 2, h],
                  [vmax * h ** 2 / 2, vmax * h ** 3 / 3, h ** 2 / 2],
                  [h, h ** 2 / 2, 0.0]])
    return float(0.5 * z @ H @ z)


def ltv_lqr(A: np.ndarray, B: np.ndarray, Q: np.ndarray | None = None,
            R: np.ndarray | None = None) -> np.ndarray:
    """Gains K_k (N, m, n) of the finite-horizon LQR on x[k+1] = A_k x + B_k u (backward
    Riccati recursion, terminal weight Q)."""
    N, n, m = B.shape
    Q = np.eye(n) if Q is None else Q
    R = np.eye(m) if R is None else R
    P = Q.copy()
    Ks = np.empty((N, m, n))
    for k in range(N - 1, -1, -1):
        Ak, Bk = A[k], B[k]
        Kk = np.linalg.solve(R + Bk.T @ P @ Bk, Bk.T @ P @ Ak)
        P = Q + Ak.T @ P @ (Ak - Bk @ Kk)
        P = 0.5 * (P + P.T)
        Ks[k] = Kk
    return Ks


def unicycle_tube(x_plan: np.ndarray, u_plan: np.ndarray, dt: float, unc: Uncertainty,
                  gains: np.ndarray | None = None, order: float = DEFAULT_ORDER,
                  state_names: tuple[str, ...] = ("x", "y", "theta"),
                  ) -> tuple[Tube, np.ndarray, np.ndarray, np.ndarray]:
    """The sampled tube of the unicycle tracking ``x_plan`` (N+1, 3) with feed-forward
    ``u_plan`` (N, 2). Returns (tube around the nominal, nominal states (N+1, 3),
    nominal inputs (N, 2), gains (N, 2, 3)); the tube's sets are nominal (+) E_k."""
    x_plan = np.asarray(x_plan, float)
    u_plan = np.asarray(u_plan, float)
    N = u_plan.shape[0]
    if gains is None:
        Ap, Bp = unicycle_jacobians(x_plan[:N], u_plan, dt)
        gains = ltv_lqr(Ap, Bp)
    xn = np.empty((N + 1, 3))
    un = np.empty((N, 2))
    xn[0] = x_plan[0]
    for k in range(N):
        un[k] = u_plan[k] - gains[k] @ (xn[k] - x_plan[k])
        xn[k + 1] = unicycle_step(xn[k], un[k], dt)
    A, B = unicycle_jacobians(xn[:N], un, dt)
    E = Zonotope.box(np.zeros(3), unc.x0)
    cs, gs = [E.center], [E.generators]
    for k in range(N):
        Kk = gains[k]
        Phi = A[k] - B[k] @ Kk
        lo, hi = E.interval_hull()
        emax = np.maximum(np.abs(lo), np.abs(hi))
        # du = -K (e + noise) + d: its interval bound
        du_max = np.abs(Kk) @ (emax + unc.noise) + unc.disturbance
        rem = remainder_bound(un[k, 0], emax[2], du_max[1], du_max[0], dt)
        G = np.hstack([Phi @ E.generators, B[k] @ np.diag(unc.disturbance),
                       -B[k] @ Kk @ np.diag(unc.noise), np.diag([rem, rem, 0.0])])
        c = Phi @ E.center
        c1, g1 = reduce_batch(c[None], G[:, np.any(G != 0, axis=0)][None], order)
        E = Zonotope(c1[0], g1[0])
        cs.append(E.center)
        gs.append(E.generators)
    p = max(g.shape[1] for g in gs)
    G = np.zeros((N + 1, 3, p))
    for k, g in enumerate(gs):
        G[k, :, : g.shape[1]] = g
    tube = Tube(np.arange(N + 1) * dt, np.array(cs) + xn, G, state_names, False, dt)
    return tube, xn, un, gains


def simulate_unicycle(xn: np.ndarray, un: np.ndarray, gains: np.ndarray, dt: float,
                      unc: Uncertainty, runs: int, rng: np.random.Generator) -> np.ndarray:
    """States (N+1, runs, 3) of the disturbed nonlinear closed loop (exact step map),
    disturbances and noise at the vertices of their boxes, vectorised over runs."""
    N = un.shape[0]
    x = xn[0] + rng.uniform(-1, 1, (runs, 3)) * unc.x0
    out = np.empty((N + 1, runs, 3))
    out[0] = x
    for k in range(N):
        v = rng.choice([-1.0, 1.0], (runs, 3)) * unc.noise
        d = rng.choice([-1.0, 1.0], (runs, 2)) * unc.disturbance
        u = un[k] - (x + v - xn[k]) @ gains[k].T + d
        x = unicycle_step(x, u, dt)
        out[k + 1] = x
    return out
