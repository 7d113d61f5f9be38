"""Displacement-discontinuity elasticity of planar fractures: kernels, operators and solvers."""

from .operators import (
    DenseOperator,
    ElasticityOperator,
    GridOperator,
    make_operator,
    operator_kinds,
    register_operator,
)
from .precorrected import PrecorrectedFFTOperator

__all__ = [
    "ElasticityOperator",
    "DenseOperator",
    "GridOperator",
    "PrecorrectedFFTOperator",
    "make_operator",
    "operator_kinds",
    "register_operator",
]
