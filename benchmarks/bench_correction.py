"""Measurements of the per-element geometric correction (issue 6, part 2; docs/correction.md).

For every mesh family (square grids rotated by 0, 15, 30, 45 degrees; a perturbed grid with
vertex jitter 0.25 d; unstructured triangles at two sizes; Voronoi polygons), the toughness case
(E' = 5e9 Pa, K' = 3e6 Pa m^1/2, Q0 = 0.01 m^3/s) is grown to R = 40 d with

- ``uniform a=1``: sigma_t = K_Ic/sqrt(d), the distinct element codes' default;
- ``calibrated``: the packaged relation a(d/r) K_Ic/sqrt(d) of the family (``--strength
  calibrated``), a uniform-strength rule with the radial calibration;
- ``corrected``: A(d/r) g_j K_Ic/sqrt(d) with the geometric factor g_j and its centring term
  (``--strength corrected``, :func:`toughcal.strength.correction.corrected_strength`).

and the table gives the radius error against the K vertex by window of R/d (mean of the break
levels), the circularity about the injection point (min/max sector radius, 16 sectors) at
R = 20, 30, 40 d and its minimum over R >= 20 d, the drift of the fracture's area centroid from
the injection point, and the spread (max - min)/mean of the apparent toughness between the 16
sectors for breaks at R >= 20 d. It also re-fits the corrected model's A(d/r) on the square grid
(centring off) and times the geometric factor on a mesh of 100 000 triangles.

Run: ``.venv/bin/python benchmarks/bench_correction.py`` (about 20 minutes on 2 cores);
``--quick`` runs a reduced set to R = 20 d. Writes ``benchmarks/results/correction.md``.
"""

from __future__ import annotations

import argparse
import math
import os
import platform
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
sys.path.insert(0, str(ROOT / "src"))

from toughcal.elasticity import make_operator
from toughcal.growth.history import circularity, sector_radii
from toughcal.growth.response import DirectResponse
from toughcal.growth.toughness import (
    ToughnessGrowthSettings,
    grow_toughness_dominated,
)
from toughcal.materials import Case, Fluid, Injection, Rock
from toughcal.mesh.factory import MeshSpec, build_mesh
from toughcal.reference.radial import KVertex
from toughcal.strength.correction import CORRECTED_FAMILY, corrected_strength, geometric_factor
from toughcal.strength.relation import load_relation, mesh_family

PLANE_STRAIN_MODULUS = 5e9
SCALED_TOUGHNESS = 3e6
INJECTION_RATE = 0.01
TOUGHNESS = SCALED_TOUGHNESS / math.sqrt(32.0 / math.pi)

#: (label, MeshSpec keyword arguments, final radius in d)
FAMILIES = (
    ("square 0 deg", dict(kind="square"), 40.0),
    ("square 15 deg", dict(kind="rotated", rotation=15.0), 40.0),
    ("square 30 deg", dict(kind="rotated", rotation=30.0), 40.0),
    ("square 45 deg", dict(kind="rotated", rotation=45.0), 40.0),
    ("perturbed 0.25 d", dict(kind="perturbed", perturbation=0.25), 40.0),
    ("triangles d = 1 m", dict(kind="triangles"), 40.0),
    ("triangles d = 2 m", dict(kind="triangles", element_size=2.0), 20.0),
    ("Voronoi polygons", dict(kind="polygons"), 40.0),
)
QUICK = (FAMILIES[0], FAMILIES[1], FAMILIES[5])
RULES = ("uniform a=1", "calibrated", "corrected")


def toughness_case() -> Case:
    poisson = 0.3
    rock = Rock(
        youngs_modulus=PLANE_STRAIN_MODULUS * (1 - poisson**2),
        toughness=TOUGHNESS,
        poisson_ratio=poisson,
    )
    return Case(
        rock=rock,
        fluid=Fluid(viscosity=0.01 / 12.0),
        injection=Injection(injection_rate=INJECTION_RATE),
        time=1e9,
        name="toughness",
    )


def build(spec_arguments: dict, radius_cells: float):
    arguments = dict(spec_arguments)
    d = arguments.pop("element_size", 1.0)
    spec = MeshSpec(element_size=d, domain_size=2.3 * radius_cells * d, **arguments)
    return build_mesh(spec)


def strengths(mesh, rule: str, case: Case) -> np.ndarray:
    d = mesh.element_size
    if rule == "uniform a=1":
        return np.full(mesh.n_cells, TOUGHNESS / math.sqrt(d))
    relation = load_relation()
    if rule == "calibrated":
        distance = np.hypot(*mesh.centroids.T)
        return relation.tensile_strength(mesh_family(mesh), TOUGHNESS, d, distance)
    return corrected_strength(mesh, case.rock, (0.0, 0.0), "fracture", relation)


def grow(mesh, strength, radius_cells: float):
    d = mesh.element_size
    operator = make_operator(mesh, PLANE_STRAIN_MODULUS)
    capacity = int(1.3 * math.pi * radius_cells**2) + 64
    settings = ToughnessGrowthSettings(injection_rate=INJECTION_RATE, final_radius=radius_cells * d)
    return grow_toughness_dominated(mesh, DirectResponse(operator, capacity), strength, settings)


def measures(history, case: Case) -> dict:
    vertex = KVertex(case)
    d = history.element_size
    windows = history.radius_errors(vertex.radius)
    radius = history.event_equivalent_radius()
    events = np.flatnonzero(radius >= 20.0 * d)
    sampled = events[:: max(1, events.size // 40)]
    circularities = [history.circularity(int(event)) for event in sampled]
    at = {}
    for target in (20.0, 30.0, 40.0):
        event = int(np.searchsorted(radius, target * d))
        at[target] = history.circularity(event) if event <= history.n_events else None
    broken = history.broken_mask()
    centre = (history.centroids[broken] * history.areas[broken, None]).sum(0) / history.areas[
        broken
    ].sum()
    sectors = history.apparent_toughness_by_sector(20.0 * d)
    reached = sectors[sectors > 0]
    own = circularity(sector_radii(history.centroids, centre, broken))
    return {
        "windows": windows,
        "circularity_min": min(circularities) if circularities else None,
        "circularity_at": at,
        "circularity_own_centre": own,
        "drift": float(np.hypot(*(centre - history.injection_point))) / d,
        "spread": float((reached.max() - reached.min()) / reached.mean()) if reached.size else None,
        "sectors": int(reached.size),
        "apparent_toughness": float(reached.mean() / TOUGHNESS) if reached.size else None,
        "final_radius": history.final_equivalent_radius / d,
        "status": history.status,
    }


def fit_corrected_factor(case: Case, radius_cells: float):
    """A(d/r) = a_inf (1 + b d/r) of the corrected model from one square-grid run (no centring):
    per break level, a_k = A0 (R_k/R_K(t_k))^(5/2) (the exact strength scaling law)."""
    mesh = build(dict(kind="square"), radius_cells)
    base = 0.9
    strength = base * geometric_factor(mesh, centring=False) * TOUGHNESS / math.sqrt(1.0)
    history = grow(mesh, strength, radius_cells)
    levels = history.volume_levels()
    ratio = levels["radius"] / KVertex(case).radius(levels["time"])
    factor = base * ratio**2.5
    x = 1.0 / levels["radius"]
    keep = levels["radius"] >= 8.0
    design = np.stack([np.ones(keep.sum()), x[keep]], axis=1)
    (limit, product), *_ = np.linalg.lstsq(design, factor[keep], rcond=None)
    residual = factor[keep] - design @ np.array([limit, product])
    return float(limit), float(product / limit), float(np.abs(residual).max())


def time_factor(cells: int) -> tuple[int, float]:
    from toughcal.mesh import triangle_mesh

    mesh = triangle_mesh(1.0, math.sqrt(cells))
    started = time.perf_counter()
    geometric_factor(mesh)
    return mesh.n_cells, time.perf_counter() - started


def _percent(value) -> str:
    return "" if value is None or not math.isfinite(value) else f"{100 * value:+.2f}"


def _number(value, digits: int = 3) -> str:
    return "" if value is None else f"{value:.{digits}f}"


def table(rows) -> list[str]:
    lines = [
        "| mesh | rule | err 10-15 % | err 15-20 % | err 20-30 % | err 30-40 % | circ R=20 | "
        "circ R=30 | circ R=40 | min circ R>=20 | circ about own centre | drift (d) | "
        "K_app spread % (sectors) | K_app/K_Ic | status |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for label, rule, result in rows:
        errors = [row.get("mean") for row in result["windows"]]
        at = result["circularity_at"]
        spread = result["spread"]
        lines.append(
            f"| {label} | {rule} | "
            + " | ".join(_percent(value) for value in errors)
            + f" | {_number(at[20.0])} | {_number(at[30.0])} | {_number(at[40.0])} | "
            f"{_number(result['circularity_min'])} | {_number(result['circularity_own_centre'])} "
            f"| {result['drift']:.2f} | "
            + (f"{100 * spread:.1f} ({result['sectors']})" if spread is not None else "")
            + f" | {_number(result['apparent_toughness'])} | {result['status']} "
            f"(R = {result['final_radius']:.1f} d) |"
        )
    return lines


def _packaged_corrected() -> str:
    from toughcal.strength.relation import load_relation

    factor = load_relation().family(CORRECTED_FAMILY).strength
    return f"a_inf = {factor.limit:.4f}, b = {factor.slope:.4f}"


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="reduced set to R = 20 d")
    parser.add_argument("--output", default=str(HERE / "results" / "correction.md"))
    args = parser.parse_args(argv)
    case = toughness_case()
    families = QUICK if args.quick else FAMILIES
    scale = 0.5 if args.quick else 1.0
    started = time.perf_counter()
    limit, slope, worst = fit_corrected_factor(case, 40.0 * scale)
    print(f"corrected A: a_inf = {limit:.4f}, b = {slope:.4f} (max residual {worst:.4f})")
    rows = []
    for label, arguments, radius_cells in families:
        mesh = build(arguments, radius_cells * scale)
        for rule in RULES:
            clock = time.perf_counter()
            history = grow(mesh, strengths(mesh, rule, case), radius_cells * scale)
            result = measures(history, case)
            rows.append((label, rule, result))
            print(label, rule, f"{time.perf_counter() - clock:.1f} s", result, flush=True)
    cells, seconds = time_factor(20_000 if args.quick else 100_000)
    import numpy

    command = "`.venv/bin/python benchmarks/bench_correction.py" + (
        " --quick`" if args.quick else "`"
    )
    lines = [
        "## Geometric correction of the tensile strength (issue 6)",
        "",
        f"Command: {command}",
        f"Machine: {os.cpu_count()} cores, {platform.processor() or platform.machine()}, "
        f"Python {platform.python_version()}, numpy {numpy.__version__}; one BLAS thread in "
        f"growth; total wall time {time.perf_counter() - started:.0f} s.",
        "",
        "Toughness case (E' = 5e9 Pa, K' = 3e6 Pa m^1/2, Q0 = 0.01 m^3/s, fracture convention), "
        "injection at a cell centroid, domain 2.3 R. Radius error: mean of R_eq/R_K - 1 over the "
        "break levels in each window of R/d. Circularity: min/max of the farthest broken centroid "
        'in 16 sectors about the injection point ("own centre": about the fracture\'s area '
        "centroid, final state). Drift: distance of that centroid from the injection point. "
        "K_app spread: (max - min)/mean of the sector means of 2 p_net,c (R_eq/pi)^(1/2) for "
        "breaks at R_eq >= 20 d (number of sectors reached).",
        "",
        f"Corrected-model factor re-fitted on the square grid (centring off): a_inf = {limit:.4f},"
        f" b = {slope:.4f} (max level residual {worst:.4f}); packaged relation family "
        f"'{CORRECTED_FAMILY}': {_packaged_corrected()}.",
        f"Geometric factor of {cells} triangles: {seconds:.1f} s.",
        "",
        *table(rows),
        "",
    ]
    output = Path(args.output)
    output.parent.mkdir(parents=True, exist_ok=True)
    output.write_text("\n".join(lines))
    print(f"wrote {output}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
