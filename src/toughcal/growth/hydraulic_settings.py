"""Settings and initial state of a fluid-driven growth run (read by both the driver
:mod:`.hydraulic` and the Newton solver :mod:`.hydraulic_solver`, which do not import each
other).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from toughcal.growth.toughness import check_loading_and_stop
from toughcal.materials import InjectionSchedule
from toughcal.validation import InputError, check_nonnegative, check_positive

#: Relative mass-balance tolerance checked after every step (injected = stored + leaked).
MASS_BALANCE_TOLERANCE = 1e-6


@dataclass(frozen=True)
class HydraulicGrowthSettings:
    """Settings of a fluid-driven growth run (SI units).

    injection_rate Q0 (m^3/s); scaled_viscosity mu' = 12 mu (Pa s); scaled_leak_off C' = 2 C_L
    (m/s^1/2, 0: none); final_time and/or final_radius (the first reached ends the run);
    ahead_pressure ``fracture`` | ``pore``; confining_stress sigma0 and pore_pressure (Pa,
    positive magnitudes); injection_point; snapshot_times at which openings and pressures are
    kept.

    Numerics: break_tolerance (relative, on the effective stress against the strength) within
    which a break is located; time_tolerance (relative to the time): a step this short is
    accepted even above strength (fast transients); tie_tolerance for symmetric ties;
    newton_tolerance (estimated remaining error of the openings, relative to the largest);
    max_newton_iterations; initial_time_step (default 1e-4 of the initial time);
    max_step_growth (factor per step); max_opening_change (relative change of the openings per
    step); max_steps as a guard. injection_schedule (optional): a varying rate q(t) (the source
    gets V(t + dt) - V(t) over a step; ``injection_rate`` is its first positive rate).
    """

    injection_rate: float
    scaled_viscosity: float
    final_time: float | None = None
    final_radius: float | None = None
    scaled_leak_off: float = 0.0
    ahead_pressure: str = "fracture"
    confining_stress: float = 0.0
    pore_pressure: float = 0.0
    injection_point: tuple[float, float] = (0.0, 0.0)
    snapshot_times: tuple[float, ...] = field(default_factory=tuple)
    break_tolerance: float = 1e-3
    time_tolerance: float = 1e-7
    tie_tolerance: float = 1e-6
    newton_tolerance: float = 1e-7
    max_newton_iterations: int = 30
    initial_time_step: float | None = None
    max_step_growth: float = 2.0
    max_opening_change: float = 0.2
    max_steps: int = 2_000_000
    injection_schedule: InjectionSchedule | None = None

    def __post_init__(self) -> None:
        check_loading_and_stop(self)
        object.__setattr__(
            self,
            "scaled_viscosity",
            check_positive("scaled_viscosity", self.scaled_viscosity, "Pa s"),
        )
        check_nonnegative("scaled_leak_off", self.scaled_leak_off, "m/s^1/2")
        if not 0.0 < self.break_tolerance <= 0.05:
            raise InputError("break_tolerance", self.break_tolerance, "must be in (0, 0.05]")
        if not 0.0 < self.time_tolerance <= 1e-2:
            raise InputError("time_tolerance", self.time_tolerance, "must be in (0, 1e-2]")
        if not 0.0 <= self.tie_tolerance < 1e-3:
            raise InputError("tie_tolerance", self.tie_tolerance, "must be in [0, 1e-3)")
        if not 0.0 < self.newton_tolerance <= 1e-4:
            raise InputError("newton_tolerance", self.newton_tolerance, "must be in (0, 1e-4]")
        if self.max_newton_iterations < 2:
            raise InputError("max_newton_iterations", self.max_newton_iterations, "must be >= 2")
        if self.initial_time_step is not None:
            check_positive("initial_time_step", self.initial_time_step, "s")
        if not 1.0 < self.max_step_growth <= 10.0:
            raise InputError("max_step_growth", self.max_step_growth, "must be in (1, 10]")
        if not 0.0 < self.max_opening_change <= 10.0:
            raise InputError("max_opening_change", self.max_opening_change, "must be in (0, 10]")


@dataclass(frozen=True, eq=False)
class HydraulicInitialState:
    """The broken set and its fluid at the start of a run.

    cells (k,) broken cell indices; openings (k,) their openings (m, >= 0); time (s, > 0);
    exposure_times (k,) the times the cells were first wetted (s, <= time; leak-off only);
    leaked_volume (m^3) lost before ``time``. The injected volume at ``time`` is Q0 time (V(time)
    for a schedule), so the state must store ``Q0 time - leaked_volume``; ``opening_scale``
    records how much the builder had to rescale the openings for that (1: none).
    """

    cells: np.ndarray
    openings: np.ndarray
    time: float
    exposure_times: np.ndarray
    leaked_volume: float = 0.0
    opening_scale: float = 1.0

    def __post_init__(self) -> None:
        cells = np.asarray(self.cells, dtype=np.int64).reshape(-1)
        openings = np.asarray(self.openings, dtype=float).reshape(-1)
        exposure = np.asarray(self.exposure_times, dtype=float).reshape(-1)
        if cells.size == 0:
            raise InputError("initial.cells", 0, "needs at least one broken cell")
        if np.unique(cells).size != cells.size:
            raise InputError("initial.cells", "repeated cells", "each cell may appear once")
        if openings.shape != cells.shape or exposure.shape != cells.shape:
            raise InputError(
                "initial.openings", openings.shape, f"must have one value per cell {cells.shape}"
            )
        if not np.all(np.isfinite(openings)) or np.any(openings < 0.0):
            raise InputError("initial.openings", "values", "must be finite and >= 0 (m)")
        check_positive("initial.time", self.time, "s")
        if not np.all(np.isfinite(exposure)) or np.any(exposure > self.time):
            raise InputError(
                "initial.exposure_times", "values", "must be finite and <= the initial time (s)"
            )
        check_nonnegative("initial.leaked_volume", self.leaked_volume, "m^3")
        object.__setattr__(self, "cells", cells)
        object.__setattr__(self, "openings", openings)
        object.__setattr__(self, "exposure_times", exposure)
        object.__setattr__(self, "time", float(self.time))
