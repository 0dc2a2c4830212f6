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


# Rectangles of texels up to this many on a side are searched texel by texel; a wider one takes the
# range of the whole texture (a bound: only uv far off, many texels, makes one that wide).
_SEARCHED_SIDE = 16


def _index_span(lo: np.ndarray, hi: np.ndarray, size: int, wrap: str):
    """First index and count of the texels ``floor(lo) .. floor(hi)`` along one axis, after wrapping.

    Worked in floating point before any cast to integers, so that a span beyond int64 (or not
    finite) is every texel rather than a wrapped-around integer.
    """
    first, last = np.floor(lo), np.floor(hi)
    if wrap == "repeat":
        whole = ~(last - first + 1 < size)  # a whole period or more, or not finite: every texel once
        first = np.where(whole, 0.0, np.mod(np.where(whole, 0.0, first), size))
        return first.astype(np.int64), np.where(whole, size, last - np.floor(lo) + 1).astype(np.int64)
    # clamp: out-of-range texels are the border's (nan: the whole texture)
    first = np.nan_to_num(np.clip(first, 0, size - 1), nan=0.0)
    last = np.nan_to_num(np.clip(last, 0, size - 1), nan=size - 1.0)
    return first.astype(np.int64), (last - first + 1).astype(np.int64)


def texel_range(texture: Texture, x_lo, x_hi, y_lo, y_hi) -> np.ndarray:
    """Per lookup and channel, ``max - min`` of the texels in columns ``floor(x_lo) .. floor(x_hi)`` and
    rows ``floor(y_lo) .. floor(y_hi)`` (texel coordinates, wrapped as the texture wraps).

    The four bounds are arrays of one shape (lookups); the result has that shape plus the channels.
    Exact for rectangles up to :data:`_SEARCHED_SIDE` texels on a side; a wider one gets the range
    of the whole texture, which bounds it.
    """
    t = texture.texels
    H, W = t.shape[:2]
    shape = np.shape(x_lo)
    col, ncol = _index_span(np.ravel(x_lo), np.ravel(x_hi), W, texture.wrap)
    row, nrow = _index_span(np.ravel(y_lo), np.ravel(y_hi), H, texture.wrap)
    out = np.empty((len(col), t.shape[-1]))
    wide = (ncol > _SEARCHED_SIDE) | (nrow > _SEARCHED_SIDE)
    out[wide] = t.max(axis=(0, 1)) - t.min(axis=(0, 1))
    # Lookups in groups by the size of their rectangle, so that the common 2 x 2 one costs 4 lookups.
    small = np.flatnonzero(~wide)
    side = np.maximum(ncol[small], nrow[small])
    for group in (small[side <= 2], small[(side > 2) & (side <= 4)], small[side > 4]):
        if not len(group):
            continue
        c0, nc, r0, nr = col[group], ncol[group], row[group], nrow[group]
        hi = lo = None
        for dy in range(int(nr.max())):
            r = _wrap(r0 + np.minimum(dy, nr - 1), H, texture.wrap)  # past its own rectangle: its last row again
            for dx in range(int(nc.max())):
                v = _lookup(t, r, _wrap(c0 + np.minimum(dx, nc - 1), W, texture.wrap))
                hi, lo = (v, v) if hi is None else (np.maximum(hi, v), np.minimum(lo, v))
        out[group] = hi - lo
    return out.reshape(*shape, t.shape[-1])


def linear_footprint_range(texture: Texture, uv: np.ndarray, texel_fraction=0.0) -> np.ndarray:
    """Per channel, ``max - min`` of the texels a linear lookup blends, at ``uv`` or within ``texel_fraction``.

    A filter whose weights are off by ``w`` is off by at most ``w`` times this. With
    ``texel_fraction`` (a constant, or one per lookup), every lookup within that many
    texels of ``uv`` along each axis counts: a lookup at ``x`` blends columns
    ``floor(x - 1/2)`` and the next, so those within the box blend columns
    ``floor(x - f - 1/2) .. floor(x + f - 1/2) + 1`` (rows likewise): the range over that
    rectangle, however many texels it spans (a stress review's sphere at x = 3000 had a box
    44 texels wide on a checker of period 4, whose corners all fell on one colour).
    """
    x, y, _, _ = _texel_coords(texture, uv)
    f = np.broadcast_to(np.asarray(texel_fraction, dtype=np.float64), x.shape)
    return texel_range(texture, x - f - 0.5, x + f + 0.5, y - f - 0.5, y + f + 0.5)


def nearest_boundary_ambiguous(texture: Texture, uv: np.ndarray, texel_fraction) -> np.ndarray:
    """True where moving ``uv`` by ``texel_fraction`` of a texel (a constant, or one per lookup) picks another colour.

    Under GL_NEAREST a lookup within rounding of a texel boundary may legally land on
    either side; such pixels are don't-care when the texels the moved lookups can land on,
    columns ``floor(x - f) .. floor(x + f)`` and rows likewise (diagonal ones included),
    are not all one colour.
    """
    x, y, _, _ = _texel_coords(texture, uv)
    f = np.broadcast_to(np.asarray(texel_fraction, dtype=np.float64), x.shape)
    return np.any(texel_range(texture, x - f, x + f, y - f, y + f) > 0, axis=-1)
