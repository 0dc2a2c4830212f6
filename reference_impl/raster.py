"""A rasteriser that decides coverage the way OpenGL on llvmpipe does, vectorised.

Pipeline, as the GL spec orders it (OpenGL 4.5 core, §13.6 and §14.6):

1. ``gl_Position = MVP * vec4(vs_in_pos, 1)`` (done by the caller: clip coordinates);
2. clipping against the near and far planes (``-w <= z <= w``); x and y need none,
   pixels outside the viewport are simply never visited (a guard band), except for
   a triangle that reaches beyond the guard band (a vertex near ``w = 0``, which only
   a broken transform makes): it is clipped against the band's edges, as llvmpipe
   clips what exceeds its fixed-point range, and its visible part is drawn;
3. perspective divide and viewport transform to window coordinates (y up);
4. coverage: window positions snapped to 1/256 pixel (``GL_SUBPIXEL_BITS = 8``),
   exact integer edge functions at pixel centres, and a tie rule for centres exactly
   on an edge: the pixel goes to the triangle on its right (an edge whose interior
   lies in +x), or above (+y) for a horizontal edge. Every pixel on an edge shared by
   two triangles is covered exactly once;
5. attributes: perspective-correct barycentrics from the *unsnapped* float positions
   (llvmpipe sets up interpolation from them, see ``shared/notes/platform.md``);
6. depth test ``GL_LESS``: the nearest fragment wins, the first drawn on a tie.

Work is proportional to the pixels a triangle covers: for each (triangle, row) the
three edges bound a span of columns (in floating point, slightly widened), and the
(triangle, pixel) pairs of all spans are enumerated at once with ``np.repeat``, never
a loop over pixels or triangles; the exact integer tests then decide every pair of a
span. The pairs within ``band`` pixels of an edge are kept
as *alternatives*: a rasteriser that rounds slightly differently could legally pick
them, and the expectation turns them into don't-care pixels where that changes the
colour.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from itertools import pairwise

import numpy as np

from .blocks import block_items

SUBPIXEL = 256  # 1 / 2**GL_SUBPIXEL_BITS pixel
_GUARD_BAND_PX = 2.0**21  # window coordinates beyond +-2^21 px are not drawn (fixed point < 2^29)
# GL's window depth: z_c / w_c from float32 clip coordinates (~8u of |z_ndc| + 1), interpolated in
# float32 and stored in 24 bits: within this of ours. Two surfaces nearer than that tie.
DEPTH_TIE = 2.0**-20
# (triangle, pixel) pairs per pixel and triangle beyond which a raster is refused: ordinary scenes make about
# one or two; only an edge band many pixels wide (item 8b, far from the origin) makes more, and it ran a stress
# case out of memory (118 M pairs, 24 GB) where the case could not have been judged anyway.
MAX_PAIRS_PER_ELEMENT = 16


class TooManyFragments(Exception):
    """A raster whose edge band is so wide that its (triangle, pixel) pairs would not fit in memory."""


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
    inv_w_slope: np.ndarray  # (N,) |grad(1/w)|_1 / (1/w) at each covered pixel centre, per pixel
    alt_inv_w_slope: np.ndarray  # (M,) the same for the alternatives
    aspect: np.ndarray  # (N,) (L_max + max(W, H)) / h_min of the triangle drawn at each covered pixel (item 7e)
    alt_aspect: np.ndarray  # (M,) the same for the alternatives
    alt_tie: np.ndarray  # (M,) bool: an alternative only because its depth ties with the owner's, away from edges
    # Only when asked for (rasterize(..., bary_gradient=True)): the largest |grad b_i|_2 (per px) of the
    # perspective-correct barycentrics at each covered pixel centre, and at each alternative's
    bary_gradient: np.ndarray | None = None  # (N,)
    alt_bary_gradient: np.ndarray | None = None  # (M,)
    band: float = 1 / 128  # the edge band the alternatives were kept within (px)
    # Fragments of a triangle whose unsnapped area is zero, where snapping gave it an area: their barycentrics,
    # which GL divides by that area, are undefined (set to 1/3 each here). (One within float rounding of zero the
    # expectation finds by item 7e's set-up error at its cap.)
    undefined: np.ndarray | None = None  # (N,) bool
    alt_undefined: np.ndarray | None = None  # (M,) bool
    setup: _InterpolationSetup | None = field(default=None, repr=False)  # the planes, for own_barycentrics
    local_tri: np.ndarray | None = field(default=None, repr=False)  # (N,) the clipped triangle of each covered pixel

    @property
    def covered(self) -> np.ndarray:
        return self.owner >= 0

    def own_barycentrics(self, k: np.ndarray, offset: tuple[float, float]) -> tuple[np.ndarray, np.ndarray]:
        """Barycentrics of the triangle drawn at covered pixels ``pix[k]``, ``offset`` (px; x right, y up) from
        their centres, past its edges too (its attributes' planes extended): (N,) triangles, (N, 3) weights."""
        tri, bary, _, _, _ = self.setup.barycentrics(self.local_tri[k], self.pix[k], self.width, self.height,
                                                     offset=offset)  # fmt: skip
        return tri, bary


def clip_to_volume(clip: np.ndarray, triangles: np.ndarray, guard_ndc: tuple[float, float]):
    """Clip triangles against ``z >= -w`` and ``z <= w``, and against the guard band (Sutherland–Hodgman).

    Parameters
    ----------
    guard_ndc : (float, float)
        Half-widths of the guard band in x and y, in normalised device coordinates: a
        triangle with a corner beyond ``|x| <= gx w`` or ``|y| <= gy w`` is clipped there
        too. The band lies far outside the viewport, so this changes no visible pixel; it
        only keeps window coordinates finite where a corner sits near ``w = 0``.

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
    gx, gy = guard_ndc
    # Each plane is n . (x, y, z, w) >= 0: near, far, then the guard band's four edges.
    planes = np.array([[0, 0, 1, 1], [0, 0, -1, 1], [-1, 0, 0, gx], [1, 0, 0, gx], [0, -1, 0, gy], [0, 1, 0, gy]], float)
    inside = np.einsum("pk,tck->ptc", planes, corners)  # (6, T, 3) signed distances
    all_in = np.all(inside >= 0, axis=(0, 2))
    any_plane_all_out = np.any(np.all(inside < 0, axis=2), axis=0)
    partial = np.flatnonzero(~all_in & ~any_plane_all_out)
    keep = np.flatnonzero(all_in)
    if len(partial) == 0:
        return corners[keep], keep, None
    out_corners, out_source, out_weights = [corners[keep]], [keep], [np.broadcast_to(np.eye(3), (len(keep), 3, 3))]
    for t in partial:  # rare: only triangles that cross the near or far plane, or the guard band
        poly = clip_polygon(np.hstack([corners[t], np.eye(3)]), planes[np.any(inside[:, t] < 0, axis=1)])
        for k in range(1, len(poly) - 1):
            fan = poly[[0, k, k + 1]]
            out_corners.append(fan[None, :, :4])
            out_weights.append(fan[None, :, 4:])
            out_source.append(np.array([t]))
    return np.concatenate(out_corners), np.concatenate(out_source), np.concatenate(out_weights)


def clip_polygon(points: np.ndarray, planes: np.ndarray) -> np.ndarray:
    """Sutherland–Hodgman: the convex polygon ``points`` (n, 4 + k), clip coordinates then any attributes carried
    along linearly, clipped in turn to each plane ``p . (x, y, z, w) >= 0`` of ``planes`` (m, 4)."""
    poly = list(points)
    for plane in planes:
        dist = [float(plane @ p[:4]) for p in poly]
        new = []
        for k in range(len(poly)):
            p0, p1, d0, d1 = poly[k], poly[(k + 1) % len(poly)], dist[k], dist[(k + 1) % len(poly)]
            if d0 >= 0:
                new.append(p0)
            if (d0 >= 0) != (d1 >= 0):
                new.append(p0 + d0 / (d0 - d1) * (p1 - p0))
        poly = new
    return np.array(poly).reshape(-1, points.shape[1])


def rasterize(clip: np.ndarray, triangles: np.ndarray, width: int, height: int, band: float = 1 / 128,
              bary_gradient: bool = False, depth_slack: float = 0.0) -> Raster:  # fmt: skip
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
    bary_gradient : bool
        Also give how fast the barycentrics change at each fragment (:attr:`Raster.bary_gradient`).
    depth_slack : float
        How far (window depth) a vertex's depth may be off beyond what moving it by ``band``
        does (error model item 8b); default 0.
    """
    # The guard band: window coordinates within +-2^19 px of the viewport (item 2 of the module docstring).
    guard_ndc = (2.0**20 / width, 2.0**20 / height)
    corners, source, weights = clip_to_volume(np.asarray(clip, dtype=np.float64), triangles, guard_ndc)
    w = corners[..., 3]
    with np.errstate(divide="ignore", invalid="ignore"):
        ndc = corners[..., :3] / w[..., None]
        xw = (ndc[..., 0] + 1.0) * (0.5 * width)  # window coordinates, y up
        yw = (ndc[..., 1] + 1.0) * (0.5 * height)
        zw = (ndc[..., 2] + 1.0) * 0.5
        # Clipped geometry lies within the guard band and has w > 0 but at the clip space
        # origin (w = x = y = z = 0, a collapsed transform); such corners are not drawn,
        # and the band keeps the int64 edge products below 2^62.
        drawable = np.all((w > 0) & (np.abs(xw) < _GUARD_BAND_PX) & (np.abs(yw) < _GUARD_BAND_PX), axis=1)
    if not drawable.all():
        corners, source, w, xw, yw, zw = (a[drawable] for a in (corners, source, w, xw, yw, zw))
        weights = None if weights is None else weights[drawable]
    X = np.rint(xw * SUBPIXEL).astype(np.int64)
    Y = np.rint(yw * SUBPIXEL).astype(np.int64)

    area = (X[:, 1] - X[:, 0]) * (Y[:, 2] - Y[:, 0]) - (X[:, 2] - X[:, 0]) * (Y[:, 1] - Y[:, 0])
    # A triangle of zero area after snapping covers no pixel here, but one that rounds
    # its corners otherwise (another GPU, a ray tracer) may draw it: such a *ghost*
    # takes part as an alternative only. One of zero area before and after snapping is dropped; one of zero
    # area before snapping only is drawn, but GL's interpolation divides by that zero area (Raster.undefined).
    float_area = (xw[:, 1] - xw[:, 0]) * (yw[:, 2] - yw[:, 0]) - (xw[:, 2] - xw[:, 0]) * (yw[:, 1] - yw[:, 0])
    live = np.flatnonzero((area != 0) | (float_area != 0))
    ghost = area[live] == 0
    # Orient every triangle counter-clockwise for the coverage test (swap corners 1 and 2).
    order = np.where((area[live] > 0)[:, None], [0, 1, 2], [0, 2, 1])
    Xc = np.take_along_axis(X[live], order, 1)
    Yc = np.take_along_axis(Y[live], order, 1)
    area_c = np.abs(area[live])
    # Edge i is opposite corner i: from corner i+1 to corner i+2.
    x1, y1 = Xc[:, [1, 2, 0]], Yc[:, [1, 2, 0]]
    dx, dy = Xc[:, [2, 0, 1]] - x1, Yc[:, [2, 0, 1]] - y1
    tie_inside = (dy < 0) | ((dy == 0) & (dx > 0))  # interior towards +x, or +y when horizontal
    with np.errstate(divide="ignore"):
        inv_len = 1.0 / np.hypot(dx, dy)
    inv_len[np.isinf(inv_len)] = 0.0  # a ghost's edge of length 0: no distance to keep from it
    # A ghost's edges bound nothing (and a pixel near one need not be background); the
    # edges its neighbours share with it count as outline, so pixels near them are not
    # surely covered.
    outline = np.zeros(Xc.shape, dtype=bool)
    outline[~ghost] = _outline_edges(Xc[~ghost], Yc[~ghost])

    # Pixel-centre boxes, widened by the band; row index counts from the top.
    band_fx = band * SUBPIXEL
    half = SUBPIXEL // 2
    c0 = np.maximum(np.ceil((Xc.min(1) - band_fx - half) / SUBPIXEL), 0).astype(np.int64)
    c1 = np.minimum(np.floor((Xc.max(1) + band_fx - half) / SUBPIXEL), width - 1).astype(np.int64)
    ylo = np.maximum(np.ceil((Yc.min(1) - band_fx - half) / SUBPIXEL), 0).astype(np.int64)
    yhi = np.minimum(np.floor((Yc.max(1) + band_fx - half) / SUBPIXEL), height - 1).astype(np.int64)

    # Edge i as E_i(P) = A_i Px + B_i Py + C_i, exact in int64.
    A, B = -dy, dx
    C = dy * x1 - dx * y1
    zc = np.take_along_axis(zw[live], order, 1) / np.where(ghost, 1, area_c)[:, None]
    zc[ghost] = 0.0  # a ghost's pairs take its nearest corner's depth instead (below)
    # Depth slack of a fragment moved by the band, plus a 24-bit depth buffer's step.
    z_slack = (np.abs((A * zc).sum(1)) + np.abs((B * zc).sum(1))) * 2 * band_fx + 2.0**-23 + depth_slack

    # The (triangle, row) spans, then their pixels in chunks that keep the temporaries in
    # cache, keeping only pairs inside or within the band of the triangle. A pair is *clear*
    # when its pixel is farther than the band from every outline edge of the triangle:
    # whatever the rounding, the pixel is covered by the triangle or by its neighbours
    # across interior edges, if those are clear too (see the depth test below).
    sp = _row_spans(c0, c1, ylo, yhi, A, B, C, inv_len, band_fx)
    counts = np.maximum(sp.last - sp.first + 1, 0)
    limit = MAX_PAIRS_PER_ELEMENT * (width * height + len(triangles))
    if counts.sum() > limit:
        raise TooManyFragments(f"the case cannot be judged: its edge band of {band:.3g} px (the rounding of the "
                               f"coordinates, error model item 8b) makes {counts.sum()} (triangle, pixel) pairs, more "
                               f"than {limit} ({MAX_PAIRS_PER_ELEMENT} per pixel and triangle). Fix the case: the "
                               "scene nearer the origin, the eye farther from the surface (the band grows as the view "
                               "depth shrinks), or larger triangles")  # fmt: skip
    span_start = np.cumsum(counts) - counts  # index of each span's first pair
    Px0, Py = sp.first * SUBPIXEL + half, sp.row * SUBPIXEL + half  # the first pixel centre of each span
    pix0 = (height - 1 - sp.row) * width + sp.first  # its flat pixel index (rows counted from the top)
    # Per span and edge: E_i at the first pixel centre (exact), its step from one pixel to the
    # next, the tie rule as a threshold (E_i > -1 owns a centre on the edge, E_i > 0 does not),
    # 1 / |edge|, and the distance a pixel must keep from the edge to be clear (outline edges only).
    E_first = [A[sp.tri, i] * Px0 + B[sp.tri, i] * Py + C[sp.tri, i] for i in range(3)]
    E_step = [A[sp.tri, i] * SUBPIXEL for i in range(3)]
    E_floor = [-tie_inside[sp.tri, i].astype(np.int64) for i in range(3)]
    inv_s = [inv_len[sp.tri, i] for i in range(3)]
    clear_reach = [np.where(outline[sp.tri, i], band_fx, -np.inf) for i in range(3)]
    zc_s = [zc[sp.tri, i] for i in range(3)]
    chunk = block_items()  # pairs per chunk: the temporaries stay in cache, their memory reused
    chunk_ends = np.searchsorted(np.cumsum(counts), np.arange(1, counts.sum() // chunk + 1) * chunk)
    bounds = np.unique(np.concatenate([[0], chunk_ends, [len(counts)]]))
    parts = []
    for lo, hi in pairwise(bounds):
        s = np.repeat(np.arange(lo, hi), counts[lo:hi])  # the span of each pair
        k = np.arange(span_start[lo], span_start[lo] + len(s)) - span_start[s]  # its column within the span
        inside = np.ones(len(s), dtype=bool)
        clear = np.ones(len(s), dtype=bool)
        d_all = np.full(len(s), np.inf)  # distance to the nearest edge, negative outside
        E = []
        for i in range(3):
            Ei = E_first[i][s] + E_step[i][s] * k
            inside &= Ei > E_floor[i][s]
            di = Ei * inv_s[i][s]  # signed distance, 1/256 px
            np.minimum(d_all, di, out=d_all)
            clear &= di > clear_reach[i][s]
            E.append(Ei)
        keep = np.flatnonzero(d_all >= -band_fx)
        span = s[keep]
        z = E[0][keep] * zc_s[0][span] + E[1][keep] * zc_s[1][span] + E[2][keep] * zc_s[2][span]
        parts.append((sp.tri[span], pix0[span] + k[keep], z, inside[keep], clear[keep]))
    if not parts:  # nothing in view
        parts = [(np.zeros(0, np.int64), np.zeros(0, np.int64), np.zeros(0), np.zeros(0, bool), np.zeros(0, bool))]
    t_local, pix_all, z, inside, clear = (np.concatenate(a) for a in zip(*parts))
    if ghost.any():  # edge functions of collinear corners: never inside (opposite edges, opposite tie rules)
        at_ghost = np.flatnonzero(ghost[t_local])
        z[at_ghost] = zw[live][t_local[at_ghost]].min(axis=1)

    # Depth test: nearest wins, the first drawn on a tie (live is in draw order).
    cand = np.flatnonzero(inside)
    pix_c, z_c = pix_all[cand], z[cand]
    zmin = np.full(width * height, np.inf)
    np.minimum.at(zmin, pix_c, z_c)
    front = cand[z_c == zmin[pix_c]]
    owner_rt = np.full(width * height, len(live), dtype=np.int64)
    np.minimum.at(owner_rt, pix_all[front], t_local[front])
    owner_rt[owner_rt == len(live)] = -1

    # Alternatives: fragments a legal rasteriser could make visible instead of the owner,
    # i.e. not behind the nearest surely-covering surface; and the background where
    # no surface covers for sure. A pixel is surely covered at depth zsure when a clear
    # pair covers it and no triangle at that depth or nearer passes an outline edge
    # within the band of it: such an edge (a fold, a border, a sliver next to the
    # covering triangle) is where the surface may end, whatever covers the pixel here.
    sure = clear & inside
    zsure = np.full(width * height, np.inf)
    np.minimum.at(zsure, pix_all[sure], z[sure])
    ends_near = ~clear & (z <= zsure[pix_all] + z_slack[t_local])
    zsure[pix_all[ends_near]] = np.inf
    is_touched = np.zeros(width * height, dtype=bool)  # pixels some edge band passes through
    is_touched[pix_all[~clear | ~inside]] = True
    touched = np.flatnonzero(is_touched)
    at_touched = np.flatnonzero(is_touched[pix_all])
    possible = at_touched[z[at_touched] <= zsure[pix_all[at_touched]] + z_slack[t_local[at_touched]]]
    alt = possible[t_local[possible] != owner_rt[pix_all[possible]]]
    bg_alt = touched[np.isinf(zsure[touched]) & (owner_rt[touched] >= 0)]
    # Coincident or intersecting surfaces: a covering fragment within DEPTH_TIE of the front one
    # may win on a GPU that rounds depth otherwise, edges or not.
    tie = cand[(z_c <= zmin[pix_c] + z_slack[t_local[cand]] + DEPTH_TIE) & (t_local[cand] != owner_rt[pix_c])]
    only_tie = np.setdiff1d(tie, alt, assume_unique=True)
    alt = np.concatenate([alt, only_tie])
    alt_tie = np.r_[np.zeros(len(alt) - len(only_tie), bool), np.ones(len(only_tie), bool)]

    setup = _InterpolationSetup(xw[live], yw[live], w[live], source[live], None if weights is None else weights[live],
                                max(width, height))
    pix = np.flatnonzero(owner_rt >= 0)
    tri, bary, slope, gradient, undefined = setup.barycentrics(owner_rt[pix], pix, width, height, bary_gradient)
    alt_tri, alt_bary, alt_slope, alt_gradient, alt_undefined = setup.barycentrics(
        t_local[alt], pix_all[alt], width, height, bary_gradient)
    owner = np.full(width * height, -1, dtype=np.int64)
    owner[pix] = tri
    return Raster(width, height, owner, pix, tri, bary, pix_all[alt], alt_tri, alt_bary, bg_alt, slope, alt_slope,
                  setup.aspect[owner_rt[pix]], setup.aspect[t_local[alt]], alt_tie, gradient, alt_gradient, band,
                  undefined, alt_undefined, setup, owner_rt[pix])  # fmt: skip


@dataclass
class _Spans:
    """Per (triangle, row): the columns ``first..last`` that may hold pixels of the triangle."""

    tri: np.ndarray  # (S,) raster triangle
    row: np.ndarray  # (S,) GL window row, counted from the bottom
    first: np.ndarray  # (S,) first column
    last: np.ndarray  # (S,) last column; last < first for an empty span


def _row_spans(c0, c1, ylo, yhi, A, B, C, inv_len, reach) -> _Spans:
    """The columns of each (triangle, row) whose pixel centre may lie within ``reach`` of the triangle.

    Edge i keeps the centres with ``E_i >= -reach |edge_i|``: for ``A_i > 0`` a lower bound
    on the column, for ``A_i < 0`` an upper bound, for ``A_i = 0`` (horizontal) all or
    nothing. The bounds are computed in floating point with a margin (1/16 pixel), so a
    span holds every pair that the exact tests of :func:`rasterize` keep, and a few more.
    """
    nrow = np.maximum(yhi - ylo + 1, 0)
    tri = np.repeat(np.arange(len(nrow)), nrow)
    row = np.repeat(ylo, nrow) + np.arange(nrow.sum()) - np.repeat(np.cumsum(nrow) - nrow, nrow)
    Py = row * SUBPIXEL + SUBPIXEL // 2
    first, last = c0[tri].astype(np.float64), c1[tri].astype(np.float64)
    margin = SUBPIXEL / 16
    for i in range(3):
        a = A[tri, i]
        with np.errstate(divide="ignore", invalid="ignore"):  # inv_len 0: a ghost's edge of length 0, no bound
            rhs = -(reach + margin) / inv_len[tri, i] - (B[tri, i] * Py + C[tri, i])  # need a * Px >= rhs
            col = (rhs / a - SUBPIXEL // 2) / SUBPIXEL  # where a * Px = rhs, in columns
        first = np.where(a > 0, np.maximum(first, np.ceil(col)), first)
        last = np.where(a < 0, np.minimum(last, np.floor(col)), last)
        last = np.where((a == 0) & (rhs > 0), first - 1, last)  # horizontal edge with the row outside
    return _Spans(tri, row, first.astype(np.int64), last.astype(np.int64))


def _outline_edges(Xc: np.ndarray, Yc: np.ndarray) -> np.ndarray:
    """True for directed edges (all triangles counter-clockwise) that bound the drawn surface.

    ``Xc, Yc`` are the snapped corners (T, 3); edge i runs from corner i+1 to corner i+2.
    An edge is interior when another triangle has it reversed: the two lie on opposite
    sides of it, so one of them covers any pixel near it. Otherwise (a mesh border, or a
    fold where a front and a back triangle meet: the silhouette) a pixel near it may be
    covered or not. Positions are numbered first, so an edge is one integer.
    """
    x, y = Xc.ravel(), Yc.ravel()
    order = np.lexsort((y, x))
    xs, ys = x[order], y[order]
    new_point = np.ones(len(x), dtype=bool)
    new_point[1:] = (xs[1:] != xs[:-1]) | (ys[1:] != ys[:-1])
    point = np.empty(len(x), dtype=np.int64)
    point[order] = np.cumsum(new_point) - 1
    point = point.reshape(Xc.shape)
    n = int(point.max()) + 1 if point.size else 1
    start, end = point[:, [1, 2, 0]], point[:, [2, 0, 1]]
    forward = np.sort((start * n + end).ravel())
    reverse = end * n + start
    found = forward[np.minimum(np.searchsorted(forward, reverse), len(forward) - 1)] == reverse
    return ~found


class _InterpolationSetup:
    """Per raster triangle, the screen-space planes of ``lambda_i / w_i`` from the unsnapped positions."""

    def __init__(self, xw, yw, w, source, weights, window_size):
        self.source, self.weights = source, weights  # weights: (R, 3, 3) clipped corners, or None
        self.planes = []
        for i in range(3):
            j, k = (i + 1) % 3, (i + 2) % 3
            a = -(yw[:, k] - yw[:, j])
            b = xw[:, k] - xw[:, j]
            c = -b * yw[:, j] - a * xw[:, j]
            self.planes.append((a / w[:, i], b / w[:, i], c / w[:, i]))
        # Their sum is the plane of 1/w (times twice the signed area): its gradient, |.|_1.
        self.inv_w_gradient = np.abs(sum(p[0] for p in self.planes)) + np.abs(sum(p[1] for p in self.planes))
        # How thin each triangle is, for error model item 7e: (L_max + max(W, H)) / h_min, h_min = |2 area| / L_max.
        dx, dy = xw[:, [1, 2, 0]] - xw, yw[:, [1, 2, 0]] - yw  # the three edges
        twice_area = dx[:, 0] * dy[:, 1] - dx[:, 1] * dy[:, 0]
        with np.errstate(divide="ignore"):
            longest = np.sqrt(np.max(dx * dx + dy * dy, axis=1))
            self.aspect = longest * (longest + window_size) / np.abs(twice_area)

    def barycentrics(self, rt: np.ndarray, pix: np.ndarray, width: int, height: int, gradient: bool = False,
                     offset: tuple[float, float] = (0.0, 0.0)):  # fmt: skip
        """Perspective-correct barycentrics of the original triangle at pixel centres.

        Screen-space weights ``lambda_i`` come from the unsnapped window positions;
        ``b_i = (lambda_i / w_i) / sum_j (lambda_j / w_j)`` (GL 4.5 §14.6.1, eq. 14.9).
        Also returns ``|grad(1/w)|_1 / (1/w)`` at each centre, per pixel: how fast the
        perspective divisor changes, which conditions the interpolation (error model 7c);
        and, with ``gradient``, the largest ``|grad b_i|_2``: with ``P_i = lambda_i / w_i``
        (times twice the area) and ``S = sum P_j``, ``grad b_i = (grad P_i - b_i grad S) / S``
        (error model 8b), else None; and which fragments' barycentrics are undefined (a
        triangle of unsnapped area 0: :attr:`Raster.undefined`).
        """
        row, col = np.divmod(pix, width)
        px, py = col + (0.5 + offset[0]), (height - 1 - row) + (0.5 + offset[1])
        bary = np.empty((3, len(rt))).T  # stored channel by channel, see reference_impl.lighting
        for i, (a, b, c) in enumerate(self.planes):
            bary[:, i] = a[rt] * px + b[rt] * py + c[rt]
        inv_w = bary.sum(axis=1)  # 1/w times twice the signed area, like the gradient
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            slope = np.abs(self.inv_w_gradient[rt] / inv_w)
            bary /= inv_w[:, None]
        undefined = ~np.isfinite(bary).all(axis=1)  # a sliver of unsnapped area 0: 1 / 0, or 0 / 0
        if undefined.any():
            bary[undefined], slope[undefined], inv_w[undefined] = 1 / 3, 0.0, 1.0
        steepest = None
        if gradient:
            gs = [sum(p[k] for p in self.planes)[rt] for k in (0, 1)]
            steepest = np.zeros(len(rt))
            for i, (a, b, _) in enumerate(self.planes):
                np.fmax(steepest, np.hypot(a[rt] - bary[:, i] * gs[0], b[rt] - bary[:, i] * gs[1]), out=steepest)
            with np.errstate(divide="ignore", invalid="ignore"):
                steepest /= np.abs(inv_w)
            if self.weights is not None:  # b = bc @ W: |grad b_j| <= max_i |grad bc_i| * sum_i W_ij
                steepest *= np.abs(self.weights[rt]).sum(axis=1).max(axis=1)
        if self.weights is not None:
            bary = np.einsum("ni,nij->nj", bary, self.weights[rt])
        return self.source[rt], bary, slope, steepest, undefined
