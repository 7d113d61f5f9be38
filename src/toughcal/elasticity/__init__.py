"""Displacement-discontinuity elasticity of planar fractures: kernels, operators and solvers."""

from toughcal.elasticity.operators import (
    DenseOperator,
    ElasticityOperator,
    GridOperator,
    make_operator,
    operator_kinds,
    register_operator,
)
from toughcal.elasticity.precorrected import PrecorrectedFFTOperator

__all__ = [
    "ElasticityOperator",
    "DenseOperator",
    "GridOperator",
    "PrecorrectedFFTOperator",
    "make_operator",
    "operator_kinds",
    "register_operator",
]
