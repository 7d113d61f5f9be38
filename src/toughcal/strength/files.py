"""Strength files: per-element strengths as CSV (columns ``element_id,x,y,area,tensile_strength``;
element ids in mesh order, 0-based).
"""

from __future__ import annotations

import csv
import io
import math
from pathlib import Path

import numpy as np

from toughcal._io import atomic_write_bytes
from toughcal.validation import InputError

STRENGTH_COLUMNS = ("element_id", "x", "y", "area", "tensile_strength")


def strength_csv_text(mesh, strength: np.ndarray) -> str:
    """The CSV text of a per-element strength field (mesh order)."""
    strength = np.asarray(strength, dtype=float)
    if strength.shape != (mesh.n_cells,):
        raise InputError("tensile_strength", strength.shape, f"must have {mesh.n_cells} values")
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow(STRENGTH_COLUMNS)
    for index in range(mesh.n_cells):
        x, y = mesh.centroids[index]
        writer.writerow(
            [
                index,
                repr(float(x)),
                repr(float(y)),
                repr(float(mesh.areas[index])),
                repr(float(strength[index])),
            ]
        )
    return buffer.getvalue()


def write_strength_csv(path: str | Path, mesh, strength: np.ndarray) -> Path:
    """Write the per-element strengths atomically."""
    return atomic_write_bytes(path, strength_csv_text(mesh, strength).encode())


def read_strength_field(path: str | Path, mesh, *, position_tolerance: float = 1e-3) -> np.ndarray:
    """Per-element strengths from a CSV, matched by ``element_id`` in mesh order.

    Every element must appear exactly once; ``x``, ``y`` and ``area`` must match the mesh's
    centroid (within ``position_tolerance`` d) and area (1e-3 relative), so that a field written
    for another mesh is refused. Errors name the file, the line and the column.
    """
    path = Path(path)
    try:
        text = path.read_text()
    except (OSError, UnicodeDecodeError) as error:
        raise InputError(
            "strength_field", str(path), "must be a readable CSV file", str(error)
        ) from None
    try:
        rows = list(csv.reader(io.StringIO(text)))
    except csv.Error as error:  # e.g. an unclosed quote running past the field size limit
        raise InputError(
            "strength_field",
            str(path),
            "must be a CSV file (plain comma-separated numbers)",
            str(error),
        ) from None
    if not rows:
        raise InputError(
            "strength_field", str(path), "is empty: needs a header " + ",".join(STRENGTH_COLUMNS)
        )
    header = [name.strip() for name in rows[0]]
    missing = [name for name in STRENGTH_COLUMNS if name not in header]
    if missing:
        raise InputError(
            "strength_field",
            f"{path}: line 1",
            f"must have the columns {','.join(STRENGTH_COLUMNS)}",
            f"missing {','.join(missing)}",
        )
    column = {name: header.index(name) for name in STRENGTH_COLUMNS}
    n = mesh.n_cells
    strength = np.full(n, np.nan)
    seen = np.zeros(n, dtype=bool)
    d = mesh.element_size
    for line_number, row in enumerate(rows[1:], start=2):
        if not row or all(not cell.strip() for cell in row):
            continue
        if len(row) < len(header):
            raise InputError(
                "strength_field", f"{path}: line {line_number}", f"must have {len(header)} columns"
            )
        values = {}
        for name in STRENGTH_COLUMNS:
            raw = row[column[name]].strip()
            try:
                value = float(raw)
            except ValueError:
                raise InputError(
                    "strength_field",
                    f"{path}: line {line_number}, {name}",
                    "must be a number",
                    repr(raw),
                ) from None
            if not math.isfinite(value):
                raise InputError(
                    "strength_field", f"{path}: line {line_number}, {name}", "must be finite"
                )
            values[name] = value
        element = values["element_id"]
        if element != int(element) or not 0 <= element < n:
            raise InputError(
                "strength_field",
                f"{path}: line {line_number}, element_id",
                f"must be an integer in [0, {n - 1}] (mesh order)",
                repr(element),
            )
        element = int(element)
        if seen[element]:
            raise InputError(
                "strength_field", f"{path}: line {line_number}", f"repeats element {element}"
            )
        cx, cy = mesh.centroids[element]
        if math.hypot(values["x"] - cx, values["y"] - cy) > position_tolerance * d:
            raise InputError(
                "strength_field",
                f"{path}: line {line_number}",
                f"x,y must match element {element}'s centroid ({cx:.6g}, {cy:.6g}): "
                "the field was written for another mesh",
            )
        if abs(values["area"] - mesh.areas[element]) > 1e-3 * mesh.areas[element]:
            raise InputError(
                "strength_field",
                f"{path}: line {line_number}, area",
                f"must match element {element}'s area {mesh.areas[element]:.6g}",
            )
        seen[element] = True
        strength[element] = values["tensile_strength"]
    if not np.all(seen):
        first = int(np.flatnonzero(~seen)[0])
        raise InputError(
            "strength_field",
            str(path),
            f"must give every element of the mesh ({n})",
            f"{int(np.count_nonzero(~seen))} missing, first element {first}",
        )
    return strength
