"""The uniform factor A that centres the radius on the K vertex, window by window of R/d, and its
limit as d/R -> 0 (issue 4): one a = 1 run on a square grid and the strength scaling law.

    .venv/bin/python examples/strength_factor_limit.py --final-radius-cells 80   # ~10 min
    .venv/bin/python examples/strength_factor_limit.py                           # R = 30 d, ~10 s
"""

from __future__ import annotations

import argparse

import numpy as np

from toughcal.calibration.fit import fit_relation, level_centring_factors, window_centring_factors
from toughcal.calibration.points import growth_point


def main(argv=None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--final-radius-cells", type=float, default=30.0)
    args = parser.parse_args(argv)
    final = args.final_radius_cells
    run = growth_point({"final_radius_cells": final, "domain_cells": 2.3})
    levels = {key: np.asarray(value) for key, value in run["levels"].items()}
    edges = [10, 15, 20, 30, 40, 50, 60, 70, 80, 100, 120]
    windows = [
        (low, high) for low, high in zip(edges[:-1], edges[1:], strict=True) if high <= final
    ]
    factors = window_centring_factors(levels["scaled_radius"], levels["ratio"], 1.0, windows)
    fit = fit_relation(
        levels["scaled_distance"],
        level_centring_factors(levels["ratio"], levels["factor_used"]),
        8.0,
    )
    print("window R/d   A that centres the window")
    for (low, high), factor in zip(windows, factors, strict=True):
        print(f"{low:5g}-{high:<5g}  {factor:.4f}")
    print(
        f"fit over the levels (R/d >= 8): A = {fit.limit:.4f} (1 + {fit.slope:.3f} d/r), "
        f"residual rms {100 * fit.rms:.2f} % over {fit.count} levels; limit d/R -> 0: "
        f"{fit.limit:.4f}"
    )
    return {"windows": windows, "factors": factors, "limit": fit.limit, "slope": fit.slope}


if __name__ == "__main__":
    main()
