"""Texture sampling as OpenGL does it (no mipmaps), and procedural textures.

``texels[row, col]``: row 0 is the first row uploaded, so ``uv = (0, 0)`` is the
corner of ``texels[0, 0]``; ``u`` runs along columns, ``v`` along rows (SPEC §3).
"""

from __future__ import annotations

import numpy as np

from .scene import Texture


def checker(cells=(8, 8), colors=((1.0, 1.0, 1.0), (0.25, 0.25, 0.25)), texels_per_cell: int = 1) -> np.ndarray:
    """A checkerboard of ``cells = (columns, rows)``; ``colors[0]`` in the (0, 0) cell."""
    cols, rows = cells
    j, i = np.meshgrid(np.arange(cols * texels_per_cell), np.arange(rows * texels_per_cell))
    parity = ((i // texels_per_cell) + (j // texels_per_cell)) % 2
    return np.asarray(colors, dtype=np.float64)[parity]


def _lookup(texels: np.ndarray, row: np.ndarray, col: np.ndarray) -> np.ndarray:
    """``texels[row, col]``, stored channel by channel (see :mod:`reference_impl.lighting`)."""
    flat = texels.reshape(-1, texels.shape[-1]).T  # (channels, texels)
    return np.moveaxis(np.take(flat, row * texels.shape[1] + col, axis=1), 0, -1)


def _wrap(index: np.ndarray, size: int, wrap: str) -> np.ndarray:
    return np.mod(index, size) if wrap == "repeat" else np.clip(index, 0, size - 1)


def _texel_coords(texture: Texture, uv: np.ndarray):
    H, W = texture.texels.shape[:2]
    return uv[..., 0] * W, uv[..., 1] * H, W, H


def sample_nearest(texture: Texture, uv: np.ndarray) -> np.ndarray:
    """GL_NEAREST: the texel whose square contains ``(u W, v H)``."""
    x, y, W, H = _texel_coords(texture, uv)
    col = _wrap(np.floor(x).astype(np.int64), W, texture.wrap)
    row = _wrap(np.floor(y).astype(np.int64), H, texture.wrap)
    return _lookup(texture.texels, row, col)


def _linear_corners(texture: Texture, uv: np.ndarray):
    x, y, W, H = _texel_coords(texture, uv)
    x, y = x - 0.5, y - 0.5
    x0, y0 = np.floor(x), np.floor(y)
    a, b = x - x0, y - y0
    c0, c1 = (_wrap(k.astype(np.int64), W, texture.wrap) for k in (x0, x0 + 1))
    r0, r1 = (_wrap(k.astype(np.int64), H, texture.wrap) for k in (y0, y0 + 1))
    t = texture.texels
    return _lookup(t, r0, c0), _lookup(t, r0, c1), _lookup(t, r1, c0), _lookup(t, r1, c1), a[..., None], b[..., None]


def sample_linear(texture: Texture, uv: np.ndarray) -> np.ndarray:
    """GL_LINEAR: bilinear blend of the 2 x 2 texels around ``(u W - 1/2, v H - 1/2)``."""
    t00, t01, t10, t11, a, b = _linear_corners(texture, uv)
    return (1 - b) * ((1 - a) * t00 + a * t01) + b * ((1 - a) * t10 + a * t11)


def sample(texture: Texture, uv: np.ndarray) -> np.ndarray:
    """``texture(texImage, uv).rgb`` for N texture coordinates, shape (N, 3)."""
    return (sample_linear if texture.filter == "linear" else sample_nearest)(texture, uv)


def linear_footprint_range(texture: Texture, uv: np.ndarray, texel_fraction=0.0) -> np.ndarray:
    """Per channel, ``max - min`` of the texels a linear lookup blends, at ``uv`` or within ``texel_fraction``.

    A filter whose weights are off by ``w`` is off by at most ``w`` times this. With
    ``texel_fraction`` (a constant, or one per lookup), every lookup within that many
    texels of ``uv`` along each axis counts: a lookup just across a texel-centre line
    blends the next texel in. The 2 x 2 footprint only changes at those lines, so the
    four corners of the box hold every footprint inside it.
    """
    H, W = texture.texels.shape[:2]
    step = np.asarray(texel_fraction, dtype=np.float64)[..., None] * np.array([1 / W, 1 / H])
    shifts = ((0, 0),) if not np.any(texel_fraction) else ((-1, -1), (-1, 1), (1, -1), (1, 1))
    hi = lo = None
    for sx, sy in shifts:
        t00, t01, t10, t11 = _linear_corners(texture, uv + step * np.array([sx, sy]))[:4]
        top = np.maximum(np.maximum(t00, t01), np.maximum(t10, t11))
        bottom = np.minimum(np.minimum(t00, t01), np.minimum(t10, t11))
        hi, lo = (top, bottom) if hi is None else (np.maximum(hi, top), np.minimum(lo, bottom))
    return hi - lo


def nearest_boundary_ambiguous(texture: Texture, uv: np.ndarray, texel_fraction) -> np.ndarray:
    """True where moving ``uv`` by ``texel_fraction`` of a texel (a constant, or one per lookup) picks another colour.

    Under GL_NEAREST a lookup within rounding of a texel boundary may legally land on
    either side; such pixels are don't-care when the two texels differ.
    """
    H, W = texture.texels.shape[:2]
    centre = sample_nearest(texture, uv)
    ambiguous = np.zeros(len(uv), dtype=bool)
    for du, dv in ((1, 0), (-1, 0), (0, 1), (0, -1)):
        shifted = uv + np.asarray(texel_fraction)[..., None] * np.array([du / W, dv / H])
        ambiguous |= np.any(sample_nearest(texture, shifted) != centre, axis=-1)
    return ambiguous
