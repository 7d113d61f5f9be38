"""Two-level Toeplitz products by zero-padded FFT (scipy.fft), shared by the grid operators.

A table ``T[di + nx - 1, dj + ny - 1]`` of a translation-invariant kernel on an (nx, ny) lattice
defines y[i, j] = sum_{i', j'} T[i - i', j - j'] x[i', j']. The product embeds T in a circulant of
size next_fast_len(2 b - 1) per axis for the box (bx, by) that holds x, and costs two real FFTs of
that size; the kernel's transforms are cached per box shape.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np
import scipy.fft

__all__ = ["ToeplitzConvolver", "box_kernel_transform"]


def box_kernel_transform(table: np.ndarray, box: tuple[int, int], workers: int | None = None):
    """The real FFT of the kernel ``table`` (shape (2 nx - 1, 2 ny - 1)) embedded in the
    circulant for a box of (bx, by) cells, and the circulant's shape (mx, my)."""
    nx, ny = (table.shape[0] + 1) // 2, (table.shape[1] + 1) // 2
    bx, by = box
    mx = scipy.fft.next_fast_len(2 * bx - 1, real=True)
    my = scipy.fft.next_fast_len(2 * by - 1, real=True)
    local = table[nx - bx : nx + bx - 1, ny - by : ny + by - 1]
    circulant = np.zeros((mx, my))
    # Offsets 0..b-1 at the start, -(b-1)..-1 wrapped to the end.
    circulant[:bx, :by] = local[bx - 1 :, by - 1 :]
    circulant[:bx, my - by + 1 :] = local[bx - 1 :, : by - 1]
    circulant[mx - bx + 1 :, :by] = local[: bx - 1, by - 1 :]
    circulant[mx - bx + 1 :, my - by + 1 :] = local[: bx - 1, : by - 1]
    return scipy.fft.rfft2(circulant, workers=workers), (mx, my)


class ToeplitzConvolver:
    """y = T * x for boxes of up to the full (nx, ny) lattice; ``workers`` goes to scipy.fft."""

    def __init__(self, table: np.ndarray, workers: int | None = None):
        table = np.asarray(table, dtype=np.float64)
        if table.ndim != 2 or table.shape[0] % 2 == 0 or table.shape[1] % 2 == 0:
            raise ValueError("the table must have odd shape (2 nx - 1, 2 ny - 1)")
        self.table = table
        self.shape = ((table.shape[0] + 1) // 2, (table.shape[1] + 1) // 2)
        self.workers = workers
        self._transform = lru_cache(maxsize=8)(self._kernel_transform)

    def _kernel_transform(self, box: tuple[int, int]):
        return box_kernel_transform(self.table, box, self.workers)

    def __call__(self, values: np.ndarray) -> np.ndarray:
        """Product on a (bx, by) box of lattice values (bx <= nx, by <= ny) -> same shape."""
        bx, by = values.shape
        transform, shape = self._transform((bx, by))
        padded = scipy.fft.rfft2(values, s=shape, workers=self.workers)
        return scipy.fft.irfft2(padded * transform, s=shape, workers=self.workers)[:bx, :by]
