"""A small deterministic point function for sweep tests, benchmarks and cluster smoke tests.

``run_sweep(ParameterGrid({"seed": range(8)}), "toughcal.calibration.demo:demo_point", store,
scheduler="tcp://HOST:PORT")`` checks that a cluster imports toughcal, runs points and returns
the same table as a local run, before a long calibration is sent to it.
"""

from __future__ import annotations

from collections.abc import Mapping
from numbers import Integral

import numpy as np

from toughcal.validation import InputError, check_positive

__all__ = ["demo_point"]

_KNOWN = ("size", "seed", "shift", "repeats", "label")


def _integer(parameters: Mapping, name: str, default: int, low: int, high: int) -> int:
    value = parameters.get(name, default)
    if isinstance(value, bool) or not isinstance(value, Integral) or not low <= value <= high:
        raise InputError(name, value, f"must be an integer in [{low}, {high}]")
    return int(value)


def demo_point(parameters: Mapping[str, object]) -> dict[str, object]:
    """Extreme eigenvalues of a seeded random symmetric positive-definite matrix.

    Builds ``A = B B^T / size + shift I`` with ``B`` of shape ``(size, size)`` drawn from
    ``numpy.random.default_rng(seed)`` (``repeats`` fresh draws; the last one is reported) and
    returns its smallest and largest eigenvalues, its trace and the norm of ``A^-1 1``. The work
    is LAPACK ``syevd`` and a matrix product, so its bits depend on the BLAS thread count: the
    sweep runner's thread pinning is what keeps them equal across 1 and N workers.

    Parameters (all optional): ``size`` (integer in [2, 4000], default 200), ``seed`` (integer
    >= 0, default 0), ``shift`` (> 0, default 1), ``repeats`` (integer in [1, 1000], default 1),
    ``label`` (a string echoed back). Unknown names raise ``InputError``. Costs about
    ``repeats * (size / 400)^3 * 0.015`` s on one idle core of the development machine.

    Closed forms a caller can check: every eigenvalue lies in ``[shift, shift + 4 (1 + eps)]``
    for large ``size`` (Marchenko-Pastur law at aspect ratio 1) and the trace has mean
    ``size * (1 + shift)``.
    """
    unknown = sorted(set(parameters) - set(_KNOWN))
    if unknown:
        raise InputError("parameters", unknown, f"demo_point accepts only {', '.join(_KNOWN)}")
    size = _integer(parameters, "size", 200, 2, 4000)
    seed = _integer(parameters, "seed", 0, 0, 2**63 - 1)
    repeats = _integer(parameters, "repeats", 1, 1, 1000)
    shift = check_positive("shift", parameters.get("shift", 1.0))
    generator = np.random.default_rng(seed)
    for _ in range(repeats):
        factor = generator.standard_normal((size, size))
        matrix = factor @ factor.T / size + shift * np.eye(size)
        eigenvalues = np.linalg.eigvalsh(matrix)
    solution = np.linalg.solve(matrix, np.ones(size))
    results: dict[str, object] = {
        "smallest_eigenvalue": float(eigenvalues[0]),
        "largest_eigenvalue": float(eigenvalues[-1]),
        "trace": float(np.trace(matrix)),
        "solution_norm": float(np.linalg.norm(solution)),
    }
    if "label" in parameters:
        results["label"] = str(parameters["label"])
    return results
