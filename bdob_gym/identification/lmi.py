"""Convex least squares under the pseudo-inertia LMI: the solver of `bdob_gym.identification.regressor`.

    min_x  f(x) = x^T G x - 2 h^T x + lambda ||(x - x0) / s||^2
    subject to  J_i(pi_i) > 0 for every link i,  x_k > 0 for the bounded entries (armature, friction)

with x laid out as `bdob_gym.identification.regressor.parameter_names` (10 per link, then 4 per joint), G
and h the normal equations of the weighted data term (`NormalEquations`), J_i the pseudo-inertia
(`bdob_gym.identification.inertia`). The objective is a convex quadratic and the constraints are LMIs and
bounds, so the problem is convex; `lmi_least_squares` solves it with a primal log-barrier interior-point
method (Boyd & Vandenberghe 2004, "Convex Optimization", section 11.3), so every iterate and the answer are
strictly consistent.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from bdob_gym.identification import inertia as inertia_mod

BARRIER_GAP = 1e-7
"""Duality gap at which the interior-point solver stops, in units of the noise-normalised cost (where one
unit is the mean square of the residual at the noise level): far below what a parameter change can show."""
BARRIER_NEWTON_STEPS = 50
"""Newton steps per centring at most."""


@dataclass(frozen=True)
class NormalEquations:
    """The data term per joint j in normal-equation form: (1/N) ||A_j x - b_j||^2 = x^T G_j x - 2 h_j^T x
    + const, with G_j = A_j^T A_j / N and h_j = A_j^T b_j / N (A_j: joint j's rows over the N samples). Any
    per-joint weighting then costs (14 n)^2, not N (14 n); and it needs no factorisation of the tall A
    (LAPACK's QR of a tall matrix is 100 times slower than its product when BLAS threads are
    oversubscribed, as on a shared 2-core machine)."""

    G: np.ndarray  # (n, P, P)
    h: np.ndarray  # (n, P)

    @classmethod
    def of(cls, A: np.ndarray, b: np.ndarray, n: int) -> NormalEquations:
        N = len(b) // n
        A3 = A.reshape(N, n, -1).transpose(1, 0, 2)  # (n, N, P)
        b2 = b.reshape(N, n).T  # (n, N)
        return cls(G=np.matmul(A3.transpose(0, 2, 1), A3) / N, h=np.einsum("jka,jk->ja", A3, b2) / N)

    def weighted(self, sigma: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(G, h) of sum_j (1/N) ||A_j x - b_j||^2 / sigma_j^2."""
        w = 1.0 / sigma**2
        return np.einsum("j,jab->ab", w, self.G), w @ self.h


def ridge(
    G: np.ndarray, h: np.ndarray, x0: np.ndarray, scales: np.ndarray, free: np.ndarray, prior_weight: float
) -> np.ndarray:
    """The unconstrained minimiser of x^T G x - 2 h^T x + lambda ||(x - x0) / s||^2 (closed form, lambda > 0);
    entries not ``free`` stay at ``x0``."""
    prior = prior_weight / scales[free] ** 2
    lhs = G[np.ix_(free, free)] + np.diag(prior)
    rhs = h[free] - G[np.ix_(free, ~free)] @ x0[~free] + prior * x0[free]
    x = x0.copy()
    x[free] = np.linalg.solve(lhs, rhs)  # lambda > 0: positive definite
    return x


@dataclass(frozen=True)
class LmiFit:
    """The result of `lmi_least_squares`: ``x``, the Newton steps taken and the final duality gap."""

    x: np.ndarray
    newton_steps: int
    gap: float


def lmi_least_squares(
    G: np.ndarray,
    h: np.ndarray,
    x0: np.ndarray,
    scales: np.ndarray,
    free: np.ndarray,
    prior_weight: float,
    x_free: np.ndarray,
) -> LmiFit:
    """The minimiser of f(x) = x^T G x - 2 h^T x + lambda ||(x - x0) / s||^2 subject to J_i(x) > 0 for every
    link (the pseudo-inertia LMI) and armature, damping, Coulomb friction > 0; entries not ``free`` stay at
    x0.

    A primal log-barrier interior-point method (Boyd & Vandenberghe 2004, section 11.3): Newton steps on
    t f(x) - sum_i log det J_i(x) - sum_k log x_k with a feasibility-keeping backtracking line search, t
    raised 20-fold per round until the duality gap m / t (m = 4 links + bounded entries) is below
    `BARRIER_GAP`. The barrier's gradient and Hessian are exact: d(-log det J)/d pi_a = -tr(J^-1 A_a) and
    d^2/d pi_a d pi_b = tr(J^-1 A_a J^-1 A_b), A_a = dJ/d pi_a. The variables are u = (x - x0) / s; f's
    change along a step is computed from its gradient and curvature (no difference of large numbers).
    Started from the lower-cost of the nominal x0 and the unconstrained minimiser ``x_free``, each moved
    strictly inside the constraints (`nearest_consistent`, bounded entries raised to 1e-4 s)."""
    n = len(x0) // 14
    idx = np.flatnonzero(free)
    S = scales[idx]
    Q = S[:, None] * G[np.ix_(idx, idx)] * S[None, :] + prior_weight * np.eye(len(idx))
    q = S * (G @ x0 - h)[idx]  # f(u) = u^T Q u + 2 q^T u + f(x0)
    bounded = np.flatnonzero((idx >= 10 * n) & (idx < 13 * n))  # armature, damping, Coulomb (positions in u)
    basis = np.array([inertia_mod.pseudo_inertia(e) for e in np.eye(10)])  # A_a, (10, 4, 4)

    def to_x(u: np.ndarray) -> np.ndarray:
        x = x0.copy()
        x[idx] = x0[idx] + S * u
        return x

    def pseudo_inertias(x: np.ndarray) -> np.ndarray:
        return np.einsum("ka,aij->kij", x[: 10 * n].reshape(n, 10), basis)  # J is linear in pi: (n, 4, 4)

    def barrier(u: np.ndarray) -> float:
        """-sum log det J_i - sum log x_k, or inf outside the constraints."""
        x = to_x(u)
        v = x[idx[bounded]]
        if np.any(v <= 0):
            return math.inf
        try:
            L = np.linalg.cholesky(pseudo_inertias(x))
        except np.linalg.LinAlgError:
            return math.inf
        return -2.0 * float(np.sum(np.log(np.diagonal(L, axis1=1, axis2=2)))) - float(np.sum(np.log(v)))

    def barrier_derivatives(u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        x = to_x(u)
        g, H = np.zeros(len(idx)), np.zeros((len(idx), len(idx)))
        B = np.linalg.solve(pseudo_inertias(x)[:, None], basis[None])  # J_i^-1 A_a: (n, 10, 4, 4)
        g_links = -np.einsum("kaii->ka", B)
        H_links = np.einsum("kaij,kbji->kab", B, B)
        for i in range(n):  # inertial entries are always free: u[10 i : 10 i + 10]
            block = slice(10 * i, 10 * i + 10)
            g[block] = g_links[i] * S[block]
            H[block, block] = H_links[i] * np.outer(S[block], S[block])
        v = x[idx[bounded]]
        g[bounded] -= S[bounded] / v
        H[bounded, bounded] += (S[bounded] / v) ** 2
        return g, H

    def start(x: np.ndarray) -> np.ndarray:
        x = x.copy()
        for i in range(n):
            x[10 * i : 10 * i + 10] = inertia_mod.nearest_consistent(x[10 * i : 10 * i + 10])
        k = idx[bounded]
        x[k] = np.maximum(x[k], 1e-4 * scales[k])
        return (x[idx] - x0[idx]) / S

    u_free = (x_free[idx] - x0[idx]) / S

    def suboptimality(u: np.ndarray) -> float:
        """f(u) - f(u_free) = (u - u_free)^T Q (u - u_free): how far above the unconstrained minimum."""
        return float((u - u_free) @ Q @ (u - u_free))

    u = min((start(x0), start(x_free)), key=suboptimality)
    m = 4 * n + len(bounded)
    t = m / max(suboptimality(u), 1e-9)  # first duality gap ~ the start's distance from the optimum
    steps = 0
    while True:
        for _ in range(BARRIER_NEWTON_STEPS):
            g_b, H_b = barrier_derivatives(u)
            g_f = 2.0 * (Q @ u + q)
            grad = t * g_f + g_b
            step = -np.linalg.solve(2.0 * t * Q + H_b, grad)
            decrement = -float(grad @ step)
            if decrement < 1e-10:
                break
            slope, curvature = float(g_f @ step), float(step @ Q @ step)
            phi = barrier(u)
            alpha = 1.0
            while alpha > 1e-12:
                trial = u + alpha * step
                change = t * (alpha * slope + alpha**2 * curvature) + barrier(trial) - phi  # inf outside
                if change <= -0.25 * alpha * decrement:
                    break
                alpha *= 0.5
            else:
                break  # no descent along the Newton direction: centred to rounding
            u = trial
            steps += 1
        if m / t < BARRIER_GAP:
            break
        t *= 20.0
    return LmiFit(x=to_x(u), newton_steps=steps, gap=m / t)
