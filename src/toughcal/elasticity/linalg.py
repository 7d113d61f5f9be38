"""Linear solvers built on SciPy's Krylov methods (and its dense factorisations).

The restricted elasticity systems C[S][:, S] w_S = t_S and the fluid model's Newton steps.

Iterative solves take a function applying the matrix, a right-hand side, an optional warm start
and a diagonal (Jacobi) preconditioner. Convergence is judged on the *true* relative residual
||C w - t|| / ||t|| (recomputed when the recurrence claims convergence), and a solve that does not
reach the tolerance raises :class:`~toughcal.validation.SolverError` with that residual: a wrong
answer is never returned.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
import scipy.linalg
import scipy.sparse.linalg

from toughcal.validation import SolverError

__all__ = ["conjugate_gradient", "gmres", "direct_solve", "right_preconditioned_gmres"]

Apply = Callable[[np.ndarray], np.ndarray]


def _operator(apply: Apply, size: int) -> scipy.sparse.linalg.LinearOperator:
    return scipy.sparse.linalg.LinearOperator(
        (size, size), matvec=lambda vector: apply(np.ravel(vector)), dtype=np.float64
    )


def conjugate_gradient(
    apply: Apply,
    rhs: np.ndarray,
    *,
    initial: np.ndarray | None = None,
    inverse_diagonal: np.ndarray | None = None,
    tolerance: float = 1e-12,
    max_iterations: int | None = None,
    preconditioner: Apply | None = None,
) -> tuple[np.ndarray, int]:
    """Preconditioned conjugate gradients (:func:`scipy.sparse.linalg.cg`) for a symmetric
    positive definite operator, judged on the true residual.

    ``preconditioner(r)`` applies a symmetric positive definite approximate inverse (for example
    the single layer of :mod:`toughcal.elasticity.calderon`); without it, ``inverse_diagonal``
    (Jacobi; identity if None). SciPy's recurrence residual drifts from the true one, so the
    true relative residual is recomputed after each run and CG restarted from its result (at
    most five times) while it is above ``tolerance``. Returns (solution, iterations). Raises
    SolverError (with the true relative residual) if the tolerance is not reached in
    ``max_iterations`` (default 10 n + 100), or if the operator shows a direction of
    non-positive curvature (x.Cx <= 0 at the returned x: not positive definite).
    """
    rhs = np.asarray(rhs, dtype=np.float64)
    size = rhs.size
    max_iterations = 10 * size + 100 if max_iterations is None else max_iterations
    norm_rhs = float(np.linalg.norm(rhs))
    if norm_rhs == 0.0:
        return np.zeros_like(rhs), 0
    if preconditioner is None and inverse_diagonal is not None:

        def preconditioner(vector):
            return inverse_diagonal * vector

    inverse = None if preconditioner is None else _operator(preconditioner, size)
    solution = np.zeros(size) if initial is None else np.array(initial, dtype=np.float64)
    iterations = [0]

    def count(_solution) -> None:
        iterations[0] += 1

    for _restart in range(6):
        remaining = max_iterations - iterations[0]
        if remaining > 0:
            with np.errstate(invalid="ignore", divide="ignore"):
                solution, _ = scipy.sparse.linalg.cg(
                    _operator(apply, size),
                    rhs,
                    x0=solution,
                    rtol=tolerance,
                    atol=0.0,
                    maxiter=remaining,
                    M=inverse,
                    callback=count,
                )
        product = apply(solution)
        true_norm = float(np.linalg.norm(rhs - product))
        curvature = float(solution @ product)
        if np.any(solution) and not curvature > 0.0 and np.isfinite(curvature):
            # A positive definite C has x.Cx > 0 for every x != 0 (CG also "converges" on a
            # negative definite operator, so this is checked on success too).
            raise SolverError(
                "conjugate gradients: the operator is not positive definite "
                f"(x.Cx = {curvature:.3e}); relative residual {true_norm / norm_rhs:.3e}"
            )
        if true_norm <= tolerance * norm_rhs:
            return solution, iterations[0]
        if iterations[0] >= max_iterations or not np.isfinite(true_norm):
            break
    raise SolverError(
        f"conjugate gradients did not converge in {iterations[0]} iterations: relative "
        f"residual {true_norm / norm_rhs:.3e} > tolerance {tolerance:.1e}"
    )


def gmres(
    apply: Apply,
    rhs: np.ndarray,
    *,
    initial: np.ndarray | None = None,
    inverse_diagonal: np.ndarray | None = None,
    preconditioner: Apply | None = None,
    tolerance: float = 1e-12,
    restart: int = 60,
    max_iterations: int | None = None,
) -> tuple[np.ndarray, int]:
    """Restarted GMRES (scipy) for non-symmetric systems, preconditioned.

    ``preconditioner(v)`` applies an approximate inverse (e.g. a sparse near-field ILU);
    otherwise ``inverse_diagonal`` (Jacobi). Scipy judges convergence on its own residual, so
    the true relative residual is checked afterwards and GMRES is restarted from its result (up to
    three times) when that is still above ``tolerance``. Returns (solution, matrix applications);
    raises SolverError with the true relative residual on failure.
    """
    rhs = np.asarray(rhs, dtype=np.float64)
    size = rhs.size
    norm_rhs = float(np.linalg.norm(rhs))
    if norm_rhs == 0.0:
        return np.zeros_like(rhs), 0
    count = [0]

    def counted(vector):
        count[0] += 1
        return apply(vector)

    operator = scipy.sparse.linalg.LinearOperator((size, size), matvec=counted)
    if preconditioner is not None:
        inverse = scipy.sparse.linalg.LinearOperator((size, size), matvec=preconditioner)
    elif inverse_diagonal is not None:
        inverse = scipy.sparse.linalg.LinearOperator(
            (size, size), matvec=lambda vector: inverse_diagonal * vector.ravel()
        )
    else:
        inverse = None
    max_restarts = max(1, (max_iterations or 20 * restart) // restart)
    solution = None if initial is None else np.asarray(initial, dtype=np.float64)
    residual = math.inf
    for _attempt in range(4):
        solution, _ = scipy.sparse.linalg.gmres(
            operator,
            rhs,
            x0=solution,
            M=inverse,
            rtol=0.5 * tolerance,
            atol=0.0,
            restart=restart,
            maxiter=max_restarts,
        )
        residual = float(np.linalg.norm(apply(solution) - rhs)) / norm_rhs
        if residual <= tolerance:
            return solution, count[0]
    raise SolverError(
        f"GMRES did not converge in {count[0]} iterations: relative residual "
        f"{residual:.3e} > tolerance {tolerance:.1e}"
    )


def direct_solve(matrix: np.ndarray, rhs: np.ndarray, *, symmetric: bool) -> np.ndarray:
    """Dense direct solve: Cholesky when symmetric (LU if that fails), LU otherwise."""
    if symmetric:
        try:
            factor = scipy.linalg.cho_factor(matrix, lower=True, check_finite=False)
            return scipy.linalg.cho_solve(factor, rhs, check_finite=False)
        except np.linalg.LinAlgError:
            pass
    try:
        factor = scipy.linalg.lu_factor(matrix, check_finite=False)
    except (np.linalg.LinAlgError, ValueError) as error:
        raise SolverError(f"direct solve failed: {error}") from None
    solution = scipy.linalg.lu_solve(factor, rhs, check_finite=False)
    if not np.all(np.isfinite(solution)):
        raise SolverError("direct solve failed: singular matrix (non-finite solution)")
    return solution


def right_preconditioned_gmres(
    apply: Callable[[np.ndarray], np.ndarray],
    precondition: Callable[[np.ndarray], np.ndarray],
    rhs: np.ndarray,
    *,
    rtol: float,
    max_iterations: int,
) -> tuple[np.ndarray, int, bool]:
    """Solve ``A x = rhs`` from x0 = 0 with GMRES on ``A P^{-1}``, in flexible form.

    Written here rather than wrapping :func:`scipy.sparse.linalg.gmres` on ``A P^{-1}`` and
    forming x = P^{-1} y afterwards: the fluid model's preconditioner is a two-stage one whose
    second stage depends on the vector it is given (a local block on the residual), and it
    was a float32 LU, for which P^{-1} applied once more to y differs from the vectors the
    Krylov space was built from by float32 rounding, and the true residual stalled near 1e-7
    while Newton asks for 1e-8 (measured on the viscosity case at d = 5 m: 124 of 511 solves
    missed their tolerance that way, the linear iterations rose from 914 to 2203 and the run's
    summary moved by 1e-5). Here x is the combination of the
    preconditioned vectors actually used (z_j = P^{-1} v_j, kept), so A x is what Arnoldi
    built and the residual estimate is the true residual (flexible GMRES, Saad 1993).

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
