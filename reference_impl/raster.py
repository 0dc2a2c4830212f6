"""A rasteriser that decides coverage the way OpenGL on llvmpipe does, vectorised.

Pipeline, as the GL spec orders it (OpenGL 4.5 core, §13.6 and §14.6):

1. ``gl_Position = MVP * vec4(vs_in_pos, 1)`` (done by the caller: clip coordinates);
2. clipping against the near and far planes (``-w <= z <= w``); x and y need none,
   pixels outside the viewport are simply never visited (a guard band);
3. perspective divide and viewport transform to window coordinates (y up);
4. coverage: window positions snapped to 1/256 pixel (``GL_SUBPIXEL_BITS = 8``),
   exact integer edge functions at pixel centres, and a tie rule for centres exactly
   on an edge: the pixel goes to the triangle on its right (an edge whose interior
   lies in +x), or above (+y) for a horizontal edge. Every pixel on an edge shared by
   two triangles is covered exactly once;
5. attributes: perspective-correct barycentrics from the *unsnapped* float positions
   (llvmpipe sets up interpolation from them, see ``shared/notes/platform.md``);
6. depth test ``GL_LESS``: the nearest fragment wins, the first drawn on a tie.

Work is proportional to the pixels inside each triangle's bounding box: the
(triangle, pixel) pairs of all boxes are enumerated at once with ``np.repeat``, never
a loop over pixels or triangles. The pairs within ``band`` pixels of an edge are kept
as *alternatives*: a rasteriser that rounds slightly differently could legally pick
them, and the expectation turns them into don't-care pixels where that changes the
colour.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

SUBPIXEL = 256  # 1 / 2**GL_SUBPIXEL_BITS pixel
_CHUNK_PAIRS = 1 << 16  # pairs per chunk: the temporaries stay in cache


@dataclass
class Raster:
    """What the rasteriser decided for an image of ``height x width`` pixels.

    Pixels are flat indices ``row * width + col`` (row 0 at the top).
    """

    width: int
    height: int
    owner: np.ndarray  # (H*W,) original triangle id of the visible fragment, -1 for background
    pix: np.ndarray  # (N,) covered pixels, ascending
    tri: np.ndarray  # (N,) their original triangle ids
    bary: np.ndarray  # (N, 3) perspective-correct barycentrics of each covered pixel
    alt_pix: np.ndarray  # (M,) pixels where another triangle could legally be visible ...
    alt_tri: np.ndarray  # (M,) ... that triangle
    alt_bary: np.ndarray  # (M, 3) its barycentrics at the pixel centre
    bg_alt_pix: np.ndarray  # covered pixels that could legally be background (silhouette)

    @property
    def covered(self) -> np.ndarray:
        return self.owner >= 0


def clip_near_far(clip: np.ndarray, triangles: np.ndarray):
    """Clip triangles against ``z >= -w`` and ``z <= w`` (Sutherland–Hodgman).

    Returns
    -------
    corners : (R, 3, 4) ndarray
        Clip coordinates of the triangles to rasterise.
    source : (R,) ndarray
        The original triangle each one comes from.
    weights : (R, 3, 3) ndarray or None
        ``weights[r, k]`` expresses corner k as barycentric weights of the original
        triangle (``None`` when nothing was clipped: all identity).
    """
    corners = clip[triangles]  # (T, 3, 4)
    inside = np.stack([corners[..., 3] + corners[..., 2], corners[..., 3] - corners[..., 2]])  # (2, T, 3)
    all_in = np.all(inside >= 0, axis=(0, 2))
    any_plane_all_out = np.any(np.all(inside < 0, axis=2), axis=0)
    partial = np.flatnonzero(~all_in & ~any_plane_all_out)
    keep = np.flatnonzero(all_in)
    if len(partial) == 0:
        return corners[keep], keep, None
    out_corners, out_source, out_weights = [corners[keep]], [keep], [np.broadcast_to(np.eye(3), (len(keep), 3, 3))]
    for t in partial:  # rare: only triangles that cross the near or far plane
        poly = [(corners[t, k], np.eye(3)[k]) for k in range(3)]
        for sign in (1.0, -1.0):  # near: w + z >= 0; far: w - z >= 0
            dist = [p[3] + sign * p[2] for p, _ in poly]
            new = []
            for k in range(len(poly)):
                (p0, b0), (p1, b1), d0, d1 = poly[k], poly[(k + 1) % len(poly)], dist[k], dist[(k + 1) % len(poly)]
                if d0 >= 0:
                    new.append((p0, b0))
                if (d0 >= 0) != (d1 >= 0):
                    s = d0 / (d0 - d1)
                    new.append((p0 + s * (p1 - p0), b0 + s * (b1 - b0)))
            poly = new
        for k in range(1, len(poly) - 1):
            fan = (poly[0], poly[k], poly[k + 1])
            out_corners.append(np.array([[p for p, _ in fan]]))
            out_weights.append(np.array([[b for _, b in fan]]))
            out_source.append(np.array([t]))
    return np.concatenate(out_corners), np.concatenate(out_source), np.concatenate(out_weights)


def rasterize(clip: np.ndarray, triangles: np.ndarray, width: int, height: int, band: float = 1 / 128) -> Raster:
    """Rasterise triangles given in clip coordinates.

    Parameters
    ----------
    clip : (V, 4) ndarray
        ``gl_Position`` of every vertex.
    triangles : (T, 3) ndarray
        Vertex indices, in draw order.
    band : float
        Half-width, in pixels, of the strip along each edge whose pixels another
        legal rasteriser could decide differently (see module docstring).
    """
    corners, source, weights = clip_near_far(np.asarray(clip, dtype=np.float64), triangles)
    w = corners[..., 3]
    ndc = corners[..., :3] / w[..., None]
    xw = (ndc[..., 0] + 1.0) * (0.5 * width)  # window coordinates, y up
    yw = (ndc[..., 1] + 1.0) * (0.5 * height)
    zw = (ndc[..., 2] + 1.0) * 0.5
    X = np.rint(xw * SUBPIXEL).astype(np.int64)
    Y = np.rint(yw * SUBPIXEL).astype(np.int64)

    area = (X[:, 1] - X[:, 0]) * (Y[:, 2] - Y[:, 0]) - (X[:, 2] - X[:, 0]) * (Y[:, 1] - Y[:, 0])
    live = np.flatnonzero(area != 0)  # zero area after snapping: nothing drawn
    # Orient every triangle counter-clockwise for the coverage test (swap corners 1 and 2).
    order = np.where((area[live] > 0)[:, None], [0, 1, 2], [0, 2, 1])
    Xc = np.take_along_axis(X[live], order, 1)
    Yc = np.take_along_axis(Y[live], order, 1)
    area_c = np.abs(area[live])
    # Edge i is opposite corner i: from corner i+1 to corner i+2.
    x1, y1 = Xc[:, [1, 2, 0]], Yc[:, [1, 2, 0]]
    dx, dy = Xc[:, [2, 0, 1]] - x1, Yc[:, [2, 0, 1]] - y1
    tie_inside = (dy < 0) | ((dy == 0) & (dx > 0))  # interior towards +x, or +y when horizontal
    inv_len = 1.0 / np.hypot(dx, dy)
    outline = _outline_edges(x1, y1, x1 + dx, y1 + dy)

    # Pixel-centre boxes, widened by the band; row index counts from the top.
    band_fx = band * SUBPIXEL
    half = SUBPIXEL // 2
    c0 = np.maximum(np.ceil((Xc.min(1) - band_fx - half) / SUBPIXEL), 0).astype(np.int64)
    c1 = np.minimum(np.floor((Xc.max(1) + band_fx - half) / SUBPIXEL), width - 1).astype(np.int64)
    ylo = np.maximum(np.ceil((Yc.min(1) - band_fx - half) / SUBPIXEL), 0).astype(np.int64)
    yhi = np.minimum(np.floor((Yc.max(1) + band_fx - half) / SUBPIXEL), height - 1).astype(np.int64)
    ncol, nrow = np.maximum(c1 - c0 + 1, 0), np.maximum(yhi - ylo + 1, 0)
    counts = ncol * nrow

    # Edge i as E_i(P) = A_i Px + B_i Py + C_i, exact in int64; one contiguous array per edge.
    A, B = -dy, dx
    C = dy * x1 - dx * y1
    edges = [(A[:, i].copy(), B[:, i].copy(), C[:, i].copy(), tie_inside[:, i].copy(), inv_len[:, i].copy(),
              outline[:, i].copy()) for i in range(3)]  # fmt: skip
    zc = np.take_along_axis(zw[live], order, 1) / area_c[:, None]
    # Depth slack of a fragment moved by the band, plus a 24-bit depth buffer's step.
    z_slack = (np.abs((A * zc).sum(1)) + np.abs((B * zc).sum(1))) * 2 * band_fx + 2.0**-23
    zc = [zc[:, i].copy() for i in range(3)]

    # Enumerate the (triangle, pixel) pairs of all boxes in chunks that stay in cache,
    # keeping only pairs inside or within the band of the triangle. A pair is *sure*
    # when its pixel is covered by this triangle or its neighbours across interior
    # edges whatever the rounding: farther than the band from every outline edge.
    chunk_ends = np.searchsorted(np.cumsum(counts), np.arange(1, counts.sum() // _CHUNK_PAIRS + 1) * _CHUNK_PAIRS)
    bounds = np.unique(np.concatenate([[0], chunk_ends, [len(live)]]))
    parts = []
    for lo, hi in zip(bounds[:-1], bounds[1:]):
        cnt = counts[lo:hi]
        t_local = np.repeat(np.arange(lo, hi), cnt)
        k = np.arange(len(t_local), dtype=np.int64) - np.repeat(np.cumsum(cnt) - cnt, cnt)
        nc = ncol[t_local]
        q, rem = np.divmod(k, nc)
        gx = c0[t_local] + rem  # column
        gy = ylo[t_local] + q  # GL window row, counted from the bottom
        Px = gx * SUBPIXEL + half
        Py = gy * SUBPIXEL + half
        inside = np.ones(len(t_local), dtype=bool)
        d_outline = np.full(len(t_local), np.inf)  # distance to the nearest outline edge
        d_all = np.full(len(t_local), np.inf)
        E = []
        for Ai, Bi, Ci, tie_i, inv_i, outline_i in edges:
            Ei = Ai[t_local] * Px + Bi[t_local] * Py + Ci[t_local]
            inside &= (Ei > 0) | ((Ei == 0) & tie_i[t_local])
            di = Ei * inv_i[t_local]  # signed distance, 1/256 px
            np.minimum(d_all, di, out=d_all)
            np.minimum(d_outline, np.where(outline_i[t_local], di, np.inf), out=d_outline)
            E.append(Ei)
        keep = np.flatnonzero(d_all >= -band_fx)
        tk = t_local[keep]
        z = E[0][keep] * zc[0][tk] + E[1][keep] * zc[1][tk] + E[2][keep] * zc[2][tk]
        parts.append((tk, (height - 1 - gy[keep]) * width + gx[keep], z, inside[keep], d_outline[keep] > band_fx))
    if not parts:  # nothing in view
        parts = [(np.zeros(0, np.int64), np.zeros(0, np.int64), np.zeros(0), np.zeros(0, bool), np.zeros(0, bool))]
    t_local, pix_all, z, inside, sure = (np.concatenate(a) for a in zip(*parts))

    # Depth test: nearest wins, the first drawn on a tie (live is in draw order).
    cand = np.flatnonzero(inside)
    zmin = np.full(width * height, np.inf)
    np.minimum.at(zmin, pix_all[cand], z[cand])
    front = cand[z[cand] == zmin[pix_all[cand]]]
    owner_rt = np.full(width * height, len(live), dtype=np.int64)
    np.minimum.at(owner_rt, pix_all[front], t_local[front])
    owner_rt[owner_rt == len(live)] = -1

    # Alternatives: fragments a legal rasteriser could make visible instead of the owner,
    # i.e. not behind the nearest surely-covering surface; and the background where
    # no surface covers for sure.
    zsure = np.full(width * height, np.inf)
    np.minimum.at(zsure, pix_all[sure], z[sure])
    ambiguous = np.flatnonzero(~sure | ~inside)
    touched = np.unique(pix_all[ambiguous])  # pixels some edge band passes through
    at_touched = np.flatnonzero(np.isin(pix_all, touched))
    possible = at_touched[z[at_touched] <= zsure[pix_all[at_touched]] + z_slack[t_local[at_touched]]]
    alt = possible[t_local[possible] != owner_rt[pix_all[possible]]]
    bg_alt = touched[np.isinf(zsure[touched]) & (owner_rt[touched] >= 0)]

    setup = _InterpolationSetup(xw[live], yw[live], w[live], source[live], None if weights is None else weights[live])
    pix = np.flatnonzero(owner_rt >= 0)
    tri, bary = setup.barycentrics(owner_rt[pix], pix, width, height)
    alt_tri, alt_bary = setup.barycentrics(t_local[alt], pix_all[alt], width, height)
    owner = np.full(width * height, -1, dtype=np.int64)
    owner[pix] = tri
    return Raster(width, height, owner, pix, tri, bary, pix_all[alt], alt_tri, alt_bary, bg_alt)


def _outline_edges(x0, y0, x1, y1) -> np.ndarray:
    """True for directed edges (all triangles counter-clockwise) that bound the drawn surface.

    An edge is interior when another triangle has it reversed: the two lie on opposite
    sides of it, so one of them covers any pixel near it. Otherwise (a mesh border, or a
    fold where a front and a back triangle meet: the silhouette) a pixel near it may be
    covered or not.
    """
    fwd = np.stack([x0, y0, x1, y1], -1).reshape(-1, 4)
    rev = np.stack([x1, y1, x0, y0], -1).reshape(-1, 4)
    _, ids = np.unique(np.concatenate([fwd, rev]), axis=0, return_inverse=True)
    ids = ids.ravel()
    n = len(fwd)
    interior = np.isin(ids[n:], ids[:n])
    return ~interior.reshape(x0.shape)


class _InterpolationSetup:
    """Per raster triangle, the screen-space planes of ``lambda_i / w_i`` from the unsnapped positions."""

    def __init__(self, xw, yw, w, source, weights):
        self.source, self.weights = source, weights  # weights: (R, 3, 3) clipped corners, or None
        self.planes = []
        for i in range(3):
            j, k = (i + 1) % 3, (i + 2) % 3
            a = -(yw[:, k] - yw[:, j])
            b = xw[:, k] - xw[:, j]
            c = -b * yw[:, j] - a * xw[:, j]
            self.planes.append((a / w[:, i], b / w[:, i], c / w[:, i]))

    def barycentrics(self, rt: np.ndarray, pix: np.ndarray, width: int, height: int):
        """Perspective-correct barycentrics of the original triangle at pixel centres.

        Screen-space weights ``lambda_i`` come from the unsnapped window positions;
        ``b_i = (lambda_i / w_i) / sum_j (lambda_j / w_j)`` (GL 4.5 §14.6.1, eq. 14.9).
        """
        px = (pix % width) + 0.5
        py = (height - 1 - pix // width) + 0.5
        bary = np.empty((len(rt), 3))
        for i, (a, b, c) in enumerate(self.planes):
            bary[:, i] = a[rt] * px + b[rt] * py + c[rt]
        bary /= bary.sum(axis=1, keepdims=True)
        if self.weights is not None:
            bary = np.einsum("ni,nij->nj", bary, self.weights[rt])
        return self.source[rt], bary
