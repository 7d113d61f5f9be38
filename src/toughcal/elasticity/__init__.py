"""Displacement-discontinuity elasticity of planar fractures: kernels, operators and solvers."""

from .operators import (
    DenseOperator,
    ElasticityOperator,
    GridOperator,
    make_operator,
    operator_kinds,
    register_operator,
)

__all__ = [
    "ElasticityOperator",
    "DenseOperator",
    "GridOperator",
    "make_operator",
    "operator_kinds",
    "register_operator",
]
