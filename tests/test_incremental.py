"""Incremental LU of a growing principal sub-matrix against a direct solve."""

import numpy as np
import pytest

from toughcal.elasticity.growing_lu import IncrementalLU
from toughcal.validation import SolverError


def _m_matrix(size: int, symmetric: bool, seed: int = 0) -> np.ndarray:
    """A dense non-singular M-matrix like a collocation influence matrix (positive row sums)."""
    rng = np.random.default_rng(seed)
    off = -rng.uniform(0.0, 1.0, (size, size)) / size
    if symmetric:
        off = 0.5 * (off + off.T)
    np.fill_diagonal(off, 0.0)
    return off + np.diag(-off.sum(axis=1) + rng.uniform(0.5, 1.5, size))


@pytest.mark.parametrize("symmetric", [True, False])
def test_growing_factor_solves_like_a_fresh_one(symmetric):
    matrix = _m_matrix(700, symmetric)
    order = np.random.default_rng(1).permutation(700)
    factor = IncrementalLU(symmetric=symmetric, capacity=16)  # forces several reallocations
    sizes = [29, 1, 8, 300, 4, 358]
    done = 0
    for size in sizes:
        old, new = order[:done], order[done : done + size]
        factor.extend(matrix[np.ix_(old, new)], matrix[np.ix_(new, old)], matrix[np.ix_(new, new)])
        done += size
        current = order[:done]
        rhs = np.cos(np.arange(done))
        expected = np.linalg.solve(matrix[np.ix_(current, current)], rhs)
        # Both are backward-stable O(n^2)-flop solves of a well-conditioned matrix (cond ~ 10):
        # agreement to 1e-12 relative leaves a margin of ~1e3 over double round-off.
        np.testing.assert_allclose(
            factor.solve(rhs), expected, rtol=0, atol=1e-12 * np.abs(expected).max()
        )
    assert factor.size == 700


def test_non_m_matrix_is_refused_with_its_pivot():
    matrix = np.array([[1.0, 2.0], [2.0, 1.0]])  # indefinite: second pivot is negative
    factor = IncrementalLU(symmetric=True)
    with pytest.raises(SolverError, match="pivot"):
        factor.extend(None, None, matrix)


@pytest.mark.parametrize("symmetric", [True, False])
def test_unit_solve_kept_forward_matches_full_solve(symmetric):
    matrix = _m_matrix(300, symmetric, seed=3)
    factor = IncrementalLU(symmetric=symmetric)
    done = 0
    for size in (20, 1, 3, 76, 200):
        old, new = np.arange(done), np.arange(done, done + size)
        factor.extend(matrix[np.ix_(old, new)], matrix[np.ix_(new, old)], matrix[np.ix_(new, new)])
        done += size
        expected = np.linalg.solve(matrix[:done, :done], np.ones(done))
        # Same reasoning as above: backward-stable solves of a cond ~ 10 matrix.
        np.testing.assert_allclose(
            factor.solve_ones(), expected, rtol=0, atol=1e-12 * expected.max()
        )
