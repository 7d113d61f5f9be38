"""Right-preconditioned GMRES (Saad and Schultz 1986) without restarts.

Why not :func:`scipy.sparse.linalg.gmres`: it preconditions from the left and tests convergence
on an internally rescaled preconditioned residual, so after one cycle it may report failure with
a residual below the requested tolerance (and succeed with the next cycle). Inside an inexact
Newton method with a stale preconditioner the caller needs the opposite contract: the *true*
residual ``||b - A x|| <= rtol ||b||`` (right preconditioning minimises exactly that norm) and the
iteration count, so that it can decide to rebuild the preconditioner. This is that, in a few
dozen lines: Arnoldi with modified Gram-Schmidt (one reorthogonalisation pass), Givens rotations
for the small least-squares problem.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

__all__ = ["right_preconditioned_gmres"]


def right_preconditioned_gmres(
    apply: Callable[[np.ndarray], np.ndarray],
    precondition: Callable[[np.ndarray], np.ndarray],
    rhs: np.ndarray,
    *,
    rtol: float,
    max_iterations: int,
) -> tuple[np.ndarray, int, bool]:
    """Solve ``A x = rhs`` from x0 = 0 with GMRES on ``A P^{-1}``.

    ``apply(v) = A v``, ``precondition(v) ~ A^{-1} v``. Returns ``(x, iterations, converged)``
    where converged means ``||rhs - A x|| <= rtol ||rhs||`` (the Arnoldi estimate, which equals
    the true residual in exact arithmetic). At most ``max_iterations`` products with A.
    """
    rhs = np.asarray(rhs, dtype=float)
    n = rhs.size
    norm = float(np.linalg.norm(rhs))
    if norm == 0.0:
        return np.zeros(n), 0, True
    m = int(max_iterations)
    basis = np.zeros((m + 1, n))
    hessenberg = np.zeros((m + 1, m))
    cosines = np.zeros(m)
    sines = np.zeros(m)
    residual = np.zeros(m + 1)
    residual[0] = norm
    basis[0] = rhs / norm
    preconditioned = []
    target = rtol * norm
    iterations = 0
    converged = False
    for j in range(m):
        z = precondition(basis[j])
        preconditioned.append(z)
        w = apply(z)
        for _ in range(2):  # modified Gram-Schmidt, twice for orthogonality
            coefficients = basis[: j + 1] @ w
            w = w - coefficients @ basis[: j + 1]
            hessenberg[: j + 1, j] += coefficients
        height = float(np.linalg.norm(w))
        hessenberg[j + 1, j] = height
        for i in range(j):  # apply the previous rotations to the new column
            upper = cosines[i] * hessenberg[i, j] + sines[i] * hessenberg[i + 1, j]
            hessenberg[i + 1, j] = -sines[i] * hessenberg[i, j] + cosines[i] * hessenberg[i + 1, j]
            hessenberg[i, j] = upper
        radius = float(np.hypot(hessenberg[j, j], hessenberg[j + 1, j]))
        if radius == 0.0:
            iterations = j
            break
        cosines[j] = hessenberg[j, j] / radius
        sines[j] = hessenberg[j + 1, j] / radius
        hessenberg[j, j] = radius
        hessenberg[j + 1, j] = 0.0
        residual[j + 1] = -sines[j] * residual[j]
        residual[j] = cosines[j] * residual[j]
        iterations = j + 1
        if abs(residual[j + 1]) <= target:
            converged = True
            break
        if height == 0.0:  # invariant subspace: the solution is exact
            converged = True
            break
        basis[j + 1] = w / height
    k = iterations
    if k == 0:
        return np.zeros(n), 0, converged
    coefficients = np.zeros(k)
    for i in range(k - 1, -1, -1):
        coefficients[i] = (
            residual[i] - hessenberg[i, i + 1 : k] @ coefficients[i + 1 : k]
        ) / hessenberg[i, i]
    solution = coefficients @ np.asarray(preconditioned[:k])
    return solution, k, converged
