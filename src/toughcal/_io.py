"""Private I/O: atomic writes of bytes, npz archives and figures; JSON conversion."""

from __future__ import annotations

import contextlib
import io
import math
import os
import secrets
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np

from toughcal.validation import SolverError


def new_temporary(target: str | Path) -> Path:
    """Create an empty, new file beside ``target`` (``.NAME.RANDOM.tmp``) and return its path.

    It is created by ``os.open`` with mode 0666, which the kernel reduces by the process umask:
    the file gets the mode ``open`` would give the target (``mkstemp`` makes 0600), without
    changing the umask (which is process-wide and so not thread-safe).
    """
    target = Path(target)
    target.parent.mkdir(parents=True, exist_ok=True)
    for _ in range(100):
        candidate = target.with_name(f".{target.name}.{secrets.token_hex(6)}.tmp")
        try:
            handle = os.open(candidate, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666)
        except FileExistsError:
            continue
        os.close(handle)
        return candidate
    raise FileExistsError(f"no free temporary name beside {target}")  # pragma: no cover


@contextlib.contextmanager
def atomic_file(target: str | Path) -> Iterator[Path]:
    """Yield a new temporary path beside ``target``; when the block succeeds, fsync the file and
    rename it over ``target`` (readers see the old file or the new one, never half of one); when
    it fails, remove the temporary file."""
    target = Path(target)
    temporary = new_temporary(target)
    try:
        yield temporary
        with open(temporary, "rb+") as written:
            os.fsync(written.fileno())
        os.replace(temporary, target)
    finally:
        with contextlib.suppress(FileNotFoundError):
            temporary.unlink()


def atomic_write_bytes(path: str | Path, data: bytes) -> Path:
    """Write ``data`` to ``path`` through a temporary file in the same directory and a rename."""
    path = Path(path)
    with atomic_file(path) as temporary:
        temporary.write_bytes(data)
    return path


def atomic_savez(path: str | Path, **arrays: np.ndarray) -> Path:
    """``numpy.savez_compressed`` made atomic: readers never see a half-written archive."""

    buffer = io.BytesIO()
    np.savez_compressed(buffer, **arrays)
    return atomic_write_bytes(path, buffer.getvalue())


def atomic_savefig(figure, path: str | Path, **options) -> Path:
    """``figure.savefig`` made atomic (rendered in memory, then written by a rename): a run
    killed while drawing leaves the previous figure or none, never half a PNG."""

    path = Path(path)
    buffer = io.BytesIO()
    figure.savefig(buffer, format=path.suffix.lstrip(".").lower() or "png", **options)
    return atomic_write_bytes(path, buffer.getvalue())


def to_jsonable(value: Any, *, strict: bool = False, where: str = "output") -> Any:
    """Convert numpy scalars/arrays and nested containers into JSON-ready Python objects.

    Non-finite floats become ``None`` so that the output is strict JSON; with ``strict`` they
    raise :class:`~toughcal.validation.SolverError` naming the field instead (what the CLI's
    JSON and summary files use: a quantity that has no value must say so with an explicit
    ``None``, never by a NaN turned silently into null).
    """
    if isinstance(value, dict):
        return {
            str(key): to_jsonable(item, strict=strict, where=f"{where}.{key}")
            for key, item in value.items()
        }
    if isinstance(value, (list, tuple)):
        return [
            to_jsonable(item, strict=strict, where=f"{where}[{index}]")
            for index, item in enumerate(value)
        ]
    if isinstance(value, np.ndarray):
        return to_jsonable(value.tolist(), strict=strict, where=where)
    if isinstance(value, (np.floating, float)):
        number = float(value)
        if math.isfinite(number):
            return number
        if strict:
            raise SolverError(f"{where} = {number!r}: a non-finite result is never printed")
        return None
    if isinstance(value, (np.integer,)):
        return int(value)
    if isinstance(value, np.bool_):
        return bool(value)
    return value
