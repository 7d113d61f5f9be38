"""Two-level Toeplitz products by zero-padded FFT (scipy.fft), shared by the grid operators.

A table ``T[di + nx - 1, dj + ny - 1]`` of a translation-invariant kernel on an (nx, ny) lattice
defines y[i, j] = sum_{i', j'} T[i - i', j - j'] x[i', j']. The product embeds T in a circulant of
size next_fast_len(2 b - 1) per axis for the box (bx, by) that holds x, and costs two real FFTs of
that size; the kernel's transforms are cached per box shape.

The transforms are scipy.fft's (pocketfft). On one thread the hot products call its compiled
layer, ``scipy.fft._pocketfft.pypocketfft``, directly: the same transforms bit for bit, without
the 20-60 us of argument handling and backend dispatch that ``scipy.fft.rfft2`` adds to every
call (a third of the transform time at the 60 x 60 to 150 x 150 boxes of growth runs). The
direct layer is private to SciPy, so it is used only if it imports and reproduces
``scipy.fft.rfft2``/``irfft2`` on a small array at import; otherwise, and with ``workers`` other
than one, the public functions are used.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np
import scipy.fft

__all__ = ["ToeplitzConvolver", "box_kernel_transform"]

try:  # scipy.fft's own compiled pocketfft (private: checked below before it is used)
    from scipy.fft._pocketfft import pypocketfft as _pocketfft
except ImportError:  # pragma: no cover - depends on the SciPy build
    _pocketfft = None


def _direct_layer_agrees() -> bool:
    """True if the compiled layer gives scipy.fft's transforms bit for bit (a 3 x 4 check)."""
    if _pocketfft is None:
        return False
    values = np.arange(12.0).reshape(3, 4) ** 1.5
    try:
        spectrum = _pocketfft.r2c(values, (0, 1), True, 0, None, 1)
        back = _pocketfft.c2r(spectrum, (0, 1), 4, False, 2, None, 1)
    except Exception:  # noqa: BLE001 - any change of the private signature: use the public one
        return False
    return bool(
        np.array_equal(spectrum, scipy.fft.rfft2(values))
        and np.array_equal(back, scipy.fft.irfft2(spectrum, s=(3, 4)))
    )


#: The hot products call pocketfft's compiled layer directly (module docstring).
DIRECT_TRANSFORMS = _direct_layer_agrees()


def _one_thread(workers) -> bool:
    return DIRECT_TRANSFORMS and (workers is None or workers == 1)


def real_transform(values: np.ndarray, workers: int | None = None) -> np.ndarray:
    """``scipy.fft.rfft2(values, workers=workers)`` of a float32 or float64 2-D array."""
    if _one_thread(workers):
        return _pocketfft.r2c(values, (0, 1), True, 0, None, 1)
    return scipy.fft.rfft2(values, workers=workers)


def inverse_real_transform(
    spectrum: np.ndarray, shape: tuple[int, int], workers: int | None = None
) -> np.ndarray:
    """``scipy.fft.irfft2(spectrum, s=shape, workers=workers)`` for the full spectrum of a real
    array of ``shape`` (as :func:`real_transform` gives it)."""
    if _one_thread(workers) and spectrum.shape == (shape[0], shape[1] // 2 + 1):
        return _pocketfft.c2r(spectrum, (0, 1), shape[1], False, 2, None, 1)
    return scipy.fft.irfft2(spectrum, s=shape, workers=workers)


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
    return real_transform(circulant, workers), (mx, my)


class ToeplitzConvolver:
    """y = T * x for boxes of up to the full (nx, ny) lattice; ``workers`` goes to scipy.fft.

    Two ways of caching the kernel's transform, one product:

    - ``even=False`` (any table): the transform of the circulant for each box shape
      (:func:`box_kernel_transform`), the last eight kept;
    - ``even=True`` (a table with T(-di, dj) = T(di, dj) = T(di, -dj)): the transform per *padded*
      FFT shape, holding every offset that fits, so a fracture whose bounding box grows one cell
      at a time reuses it until the padded size steps up; the transform of an even kernel is
      real, so only its real part is kept, in the working precision ``dtype``.
    """

    def __init__(
        self,
        table: np.ndarray,
        workers: int | None = None,
        *,
        even: bool = False,
        dtype=np.float64,
    ):
        table = np.asarray(table, dtype=np.float64)
        if table.ndim != 2 or table.shape[0] % 2 == 0 or table.shape[1] % 2 == 0:
            raise ValueError("the table must have odd shape (2 nx - 1, 2 ny - 1)")
        self.table = table
        self.shape = ((table.shape[0] + 1) // 2, (table.shape[1] + 1) // 2)
        self.workers = workers
        self.even = bool(even)
        self.dtype = np.dtype(dtype)
        if self.even:
            self._transform = lru_cache(maxsize=4)(self._even_kernel_transform)
        else:
            self._transform = lru_cache(maxsize=8)(self._kernel_transform)

    @staticmethod
    def padded_shape(box: tuple[int, int]) -> tuple[int, int]:
        return _padded_shape(int(box[0]), int(box[1]))

    def _kernel_transform(self, box: tuple[int, int]):
        return box_kernel_transform(self.table, box, self.workers)

    def _even_kernel_transform(self, padded: tuple[int, int]):
        """The transform at the FFT shape ``padded`` (already :meth:`padded_shape` of a box: it
        is the cache key, and padding it once more would double every FFT's size)."""
        nx, ny = self.shape
        mx, my = padded = tuple(padded)
        kx = min((mx - 1) // 2, nx - 1)  # largest offset that fits without wrapping onto another
        ky = min((my - 1) // 2, ny - 1)
        local = self.table[nx - 1 - kx : nx + kx, ny - 1 - ky : ny + ky]
        circulant = np.zeros((mx, my))
        circulant[: kx + 1, : ky + 1] = local[kx:, ky:]
        circulant[: kx + 1, my - ky :] = local[kx:, :ky]
        circulant[mx - kx :, : ky + 1] = local[:kx, ky:]
        circulant[mx - kx :, my - ky :] = local[:kx, :ky]
        transform = real_transform(circulant, self.workers)
        return np.ascontiguousarray(transform.real, dtype=self.dtype), padded

    def embedded_shape(self, box: tuple[int, int]) -> tuple[int, int]:
        """The circulant shape (mx, my) the product of a (bx, by) box runs at."""
        return self.padded_shape(box)

    def embedded_product(self, embedded: np.ndarray, box: tuple[int, int]) -> np.ndarray:
        """The product of a (bx, by) box whose values are already embedded, zero-padded, in an
        array of shape :meth:`embedded_shape` (box values at [:bx, :by], zeros elsewhere): the
        circulant result, of which [:bx, :by] is the box's product. The same FFTs as
        :meth:`__call__` (bit for bit), without its padding and cropping copies."""
        key = self.padded_shape(box) if self.even else tuple(box)
        transform, shape = self._transform(key)
        if embedded.shape != tuple(shape):
            raise ValueError(f"embedded values have shape {embedded.shape}, expected {shape}")
        spectrum = real_transform(embedded.astype(self.dtype, copy=False), self.workers)
        spectrum *= transform
        return inverse_real_transform(spectrum, shape, self.workers)

    def __call__(self, values: np.ndarray) -> np.ndarray:
        """Product on a (bx, by) box of lattice values (bx <= nx, by <= ny) -> same shape."""
        bx, by = values.shape
        key = self.padded_shape((bx, by)) if self.even else (bx, by)
        transform, shape = self._transform(key)
        embedded = np.zeros(shape, dtype=self.dtype)
        embedded[:bx, :by] = values
        spectrum = real_transform(embedded, self.workers)
        spectrum *= transform
        return inverse_real_transform(spectrum, shape, self.workers)[:bx, :by]


@lru_cache(maxsize=256)
def _padded_shape(bx: int, by: int) -> tuple[int, int]:
    return (
        scipy.fft.next_fast_len(2 * bx - 1, real=True),
        scipy.fft.next_fast_len(2 * by - 1, real=True),
    )
