"""Shared state of the property tests: the example multiplier and the count of generated inputs."""

from __future__ import annotations

import os

#: Multiplier of every property's example count: 1 in the "ci" hypothesis profile, 10 in "slow"
#: (TOUGHCAL_HYPOTHESIS_PROFILE=slow; the profiles are registered in conftest.py).
EXAMPLE_FACTOR = {"ci": 1, "slow": 10}.get(os.environ.get("TOUGHCAL_HYPOTHESIS_PROFILE", "ci"), 1)

#: Generated inputs tried by the fuzz tests of this session, by kind; conftest.py prints them.
GENERATED_INPUTS: dict[str, int] = {}


def examples(count: int) -> int:
    """The example count of a property in the active profile."""
    return count * EXAMPLE_FACTOR


def record(kind: str, count: int) -> None:
    GENERATED_INPUTS[kind] = GENERATED_INPUTS.get(kind, 0) + count
