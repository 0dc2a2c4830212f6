"""Closed-form ray casting of the ideal surfaces at pixel centres (the `analytic` expectation).

The plane ``y = 0`` (a rectangle) and the sphere ``|p| = r`` are intersected in object
space: a ray ``o + t d`` becomes ``o' + t d'`` with ``o' = world^-1 o`` and
``d' = world^-1 d``, so a non-uniformly scaled sphere (an ellipsoid) is still a
quadratic with a closed-form root, and ``t`` is the same parameter in both spaces.

Only what the image needs is computed. The ray directions are affine in the pixel's NDC
coordinates (:func:`reference_impl.camera.ray_matrix`), so each component over the image
is one outer sum and ``d`` need not be unit length (the hit point does not depend on
it). A sphere is cast only inside the bounding box of its outline; the distance to the
outline is evaluated only where it can be small; points, normals and uv are computed
for covered pixels only, and uv only when a texture is sampled.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .blocks import rows_per_block
from .camera import pixel_ndc, ray_matrix
from .geometry import normal_matrix, sphere_uv
from .scene import Scene
from .tolerance import EDGE_BAND, ray_cast_chord_error, ray_cast_normal_error


@dataclass
class SurfaceHits:
    """Where each pixel-centre ray meets the surface (arrays over the N covered pixels)."""

    pix: np.ndarray  # (N,) flat pixel indices, ascending
    position: np.ndarray  # (N, 3) world space
    normal: np.ndarray  # (N, 3) world space, through worldIT, unnormalised
    uv: np.ndarray | None  # (N, 2); None when not asked for
    edge_distance: np.ndarray  # (H, W) estimated distance to the outline, pixels, where <= edge_limit; else +inf
    # What a float32 ray caster may get wrong beyond EPS_DIR (error model item 7d); None for the plane:
    normal_error: np.ndarray | None = None  # (N,) direction error of the unit normal
    position_error: np.ndarray | None = None  # (N,) of the hit point, world units


def _affine_grid(c, x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """``c[0] x + c[1] y + c[2]`` on the grid of ``x`` (one per column) and ``y`` (one per row)."""
    return (c[0] * x + c[2])[None, :] + (c[1] * y)[:, None]


def _outline_distance(f: np.ndarray, ahead: np.ndarray, out: np.ndarray, limit: float, slack: float = 0.0) -> None:
    """Write ``max(|f| - slack, 0) / |grad f|``, the distance in pixels to the band ``|f| <= slack`` around the
    curve ``f = 0`` (``slack``: how far a caster's ``f`` may be off), where it is at most ``limit``.

    Parameters
    ----------
    f : (h + 2, w + 2) ndarray
        The function on a block of pixels grown by one pixel on every side.
    ahead : (h, w) bool ndarray
        Pixels of the block where the estimate applies.
    out : (h, w) ndarray
        Receives the distances; left as it is elsewhere.

    Notes
    -----
    The gradient is the central difference ``(f[+1] - f[-1]) / 2`` along each axis.
    The bound ``hypot(gx, gy) <= |gx| + |gy|`` finds the pixels cheaply (``hypot`` is
    slow), with room for rounding: ``|f| <= 2 limit (|gx| + |gy|)``.
    """
    centre = f[1:-1, 1:-1]
    dx = f[1:-1, 2:] - f[1:-1, :-2]  # 2 gx
    dy = f[2:, 1:-1] - f[:-2, 1:-1]  # 2 gy
    np.abs(dx, out=dx)
    np.abs(dy, out=dy)
    with np.errstate(invalid="ignore"):
        # ahead & (|centre| - slack <= limit (dx + dy)), in two arrays
        reach = np.add(dx, dy)
        reach *= limit
        size = np.abs(centre)
        size -= slack
        band = np.less_equal(size, reach)
        band &= ahead
        # np.nonzero's row and column indices, from the flat ones: a 2-D nonzero costs 10 times as much
        near = np.divmod(np.flatnonzero(band), centre.shape[1])
    with np.errstate(invalid="ignore", divide="ignore"):
        out[near] = np.maximum(np.abs(centre[near]) - slack, 0.0) / np.hypot(0.5 * dx[near], 0.5 * dy[near])


def _conic_extent(alpha: float, beta: float, gamma: float) -> tuple[float, float] | None:
    """The interval where ``alpha s^2 + 2 beta s + gamma >= 0`` when ``alpha < 0``; None if unbounded or empty."""
    disc = beta * beta - alpha * gamma
    if not alpha < 0 or not disc >= 0:
        return None
    roots = (-beta + np.sqrt(disc)) / alpha, (-beta - np.sqrt(disc)) / alpha
    return min(roots), max(roots)


def sphere_window(o, Md, radius: float, width: int, height: int, margin: int = 2) -> tuple[slice, slice]:
    """Rows and columns within ``margin`` pixels of the bounding box of a sphere's outline.

    Parameters
    ----------
    o : (3,) ndarray
        The eye in object space.
    Md : (3, 3) ndarray
        Object-space ray directions: ``d = Md @ (x, y, 1)`` at NDC ``(x, y)``.

    Notes
    -----
    A ray meets the sphere where ``Q = (o.d)^2 - |d|^2 (|o|^2 - r^2) > 0``: a quadratic
    form ``z^T q z`` in ``z = (x, y, 1)``. When the sphere lies wholly in front of the
    eye the outline ``Q = 0`` is an ellipse; the lines ``x = const`` tangent to it are
    where the quadratic in ``y`` has a double root, which gives the extent in ``x``
    (and likewise in ``y``). Otherwise the whole image is returned. Two pixels beyond the
    outline the distance estimate of :func:`_outline_distance` is still about two pixels
    (for a quadric ``|f| / |grad f|`` grows with the distance), so no pixel outside the
    window is within the silhouette band.
    """
    beta = Md.T @ o
    q = np.outer(beta, beta) - (o @ o - radius**2) * (Md.T @ Md)
    det = q[0, 1] ** 2 - q[0, 0] * q[1, 1]
    xs = _conic_extent(det, q[0, 1] * q[1, 2] - q[1, 1] * q[0, 2], q[1, 2] ** 2 - q[1, 1] * q[2, 2])
    ys = _conic_extent(det, q[0, 1] * q[0, 2] - q[0, 0] * q[1, 2], q[0, 2] ** 2 - q[0, 0] * q[2, 2])
    if xs is None or ys is None or not (q[0, 0] < 0 and q[1, 1] < 0):
        return slice(0, height), slice(0, width)
    col = [(x + 1.0) * (0.5 * width) - 0.5 for x in xs]  # NDC -> pixel index
    row = [(1.0 - y) * (0.5 * height) - 0.5 for y in ys[::-1]]
    cols = slice(int(np.clip(np.floor(col[0]) - margin, 0, width)), int(np.clip(np.ceil(col[1]) + margin + 1, 0, width)))
    rows = slice(int(np.clip(np.floor(row[0]) - margin, 0, height)), int(np.clip(np.ceil(row[1]) + margin + 1, 0, height)))
    return rows, cols


def _row_blocks(rows: slice, width: int):
    """Consecutive blocks of ``rows`` of about :func:`~reference_impl.blocks.block_items` pixels each."""
    step = rows_per_block(width)
    for start in range(rows.start, rows.stop, step):
        yield slice(start, min(start + step, rows.stop))


def intersect(scene: Scene, uv: bool = True, edge_limit: float = 2 * EDGE_BAND) -> SurfaceHits:
    """Cast the ray through every pixel centre against the case's plane or sphere.

    Parameters
    ----------
    uv : bool
        Compute texture coordinates (only needed when a texture is sampled).
    edge_limit : float
        ``edge_distance`` is evaluated where it is at most this many pixels.
    """
    edge_distance = np.full((scene.camera.height, scene.camera.width), np.inf)
    blocks = list(cast_blocks(scene, edge_distance, uv, edge_limit))

    def joined(name, columns):
        parts = [getattr(b, name) for b in blocks]
        return np.concatenate([p.T for p in parts], axis=1).T if parts else np.zeros((0, columns))

    pix = np.concatenate([b.pix for b in blocks]) if blocks else np.zeros(0, np.int64)
    errors = [np.concatenate([getattr(b, name) for b in blocks]) if blocks and blocks[0].normal_error is not None else None
              for name in ("normal_error", "position_error")]  # fmt: skip
    return SurfaceHits(pix, joined("position", 3), joined("normal", 3), joined("uv", 2) if uv else None, edge_distance,
                       *errors)  # fmt: skip


def cast_blocks(scene: Scene, edge_distance: np.ndarray, uv: bool = True, edge_limit: float = 2 * EDGE_BAND):
    """:func:`intersect` by blocks of image rows: yields the :class:`SurfaceHits` of each block.

    Each block's temporaries stay in cache and their memory is reused by the next block
    (fresh memory costs a page fault per 4 KiB). ``edge_distance`` (H, W), filled with +inf
    by the caller, receives the outline distances of each block; every yielded hit refers to it.
    """
    camera, surface, world = scene.camera, scene.surface, scene.world
    H, W = camera.height, camera.width
    inv = np.linalg.inv(world)
    o = inv[:3, :3] @ np.asarray(camera.eye, dtype=np.float64) + inv[:3, 3]
    ray = ray_matrix(camera)  # world-space direction ray @ (x, y, 1), not unit
    Md = inv[:3, :3] @ ray  # object-space direction d = Md @ (x, y, 1)
    world_it = normal_matrix(world)[:3, :3]
    chord_slack = 0.0  # how far a caster's h^2 may be off (sphere: item 7d)
    if surface.kind == "sphere":
        sigma = np.linalg.svd(world[:3, :3], compute_uv=False)
        cond, eye_distance = sigma[0] / sigma[-1], float(np.linalg.norm(o))
        # the world coordinates the caster's ray origin is rounded in, in object units (item 7d)
        origin_magnitude = float(np.linalg.norm(camera.eye) + np.linalg.norm(world[:3, 3])) / sigma[-1]
        # over every direction: a unit world direction is 1 / sigma_max to 1 / sigma_min long in object space
        chord_slack = float(np.max(ray_cast_chord_error(eye_distance, surface.radius, 1 / sigma[[0, -1]], cond,
                                                        origin_magnitude)))  # fmt: skip
    if surface.kind == "plane":
        rows, cols = slice(0, H), slice(0, W)
    elif surface.kind == "sphere":  # the window of the outline of h^2 = -chord_slack, which holds the uncertain band
        rows, cols = sphere_window(o, Md, np.sqrt(surface.radius**2 + chord_slack), W, H,
                                   margin=max(2, int(np.ceil(edge_limit)) + 1))  # fmt: skip
    else:
        raise ValueError(f"surface {surface.kind!r} has no closed form: the analytic expectation is for plane and sphere")
    # Each block is cast on a grid one pixel wider on every side, beyond the image where
    # need be (the rays are affine in the pixel's position): the neighbours the central
    # differences of the outline distance take.
    xs, _ = pixel_ndc(camera, cols=range(cols.start - 1, cols.stop + 1), rows=range(0))
    w = cols.stop - cols.start
    if surface.kind == "sphere":  # what a float32 ray caster may get wrong (error model item 7d)
        # |ray @ (x, y, 1)|^2 = q_x + (r_x + G11 y) y, with q_x and r_x per column: the world rays' lengths
        G = ray.T @ ray
        q_x, r_x = (G[0, 0] * xs + 2 * G[0, 2]) * xs + G[2, 2], 2 * (G[0, 1] * xs + G[1, 2])
    inner = slice(1, -1), slice(1, -1)
    for block in _row_blocks(rows, w):
        _, ys = pixel_ndc(camera, cols=range(0), rows=range(block.start - 1, block.stop + 1))
        d = [_affine_grid(Md[k], xs, ys) for k in range(3)]
        if surface.kind == "plane":
            with np.errstate(divide="ignore", invalid="ignore"):
                t = -o[1] / d[1]
                hit_x, hit_z = o[0] + t * d[0], o[2] + t * d[2]
                inside = np.minimum(surface.size[0] / 2 - np.abs(hit_x), surface.size[1] / 2 - np.abs(hit_z))  # > 0 on it
            ahead = np.isfinite(t[inner]) & (t[inner] > 0)
            # Rays that never meet the plane are nowhere near its outline.
            _outline_distance(np.where(np.isfinite(t) & (t > 0), inside, 0.0), ahead, edge_distance[block, cols], edge_limit)
            covered = ahead & (inside[inner] > 0)
        else:
            a = d[0] * d[0] + d[1] * d[1] + d[2] * d[2]
            b = _affine_grid(Md.T @ o, xs, ys)  # o . d is affine in (x, y) too
            disc = b * b - a * (o @ o - surface.radius**2)  # > 0 where the ray's line meets the sphere
            ahead = b[inner] < 0  # t = -b / a at the outline: a sphere behind the eye has none in the image
            _outline_distance(disc / a, ahead, edge_distance[block, cols], edge_limit, chord_slack)  # disc / a = h^2
            covered = (disc[inner] > 0) & ahead
        # np.nonzero(covered), from the flat indices and the count per row (a 2-D nonzero costs 10 times as much)
        flat, per_row = np.flatnonzero(covered), np.count_nonzero(covered, axis=1)
        i = np.repeat(np.arange(len(per_row)), per_row)
        j = flat - i * w
        k = flat + 2 * i + (w + 3)  # flat indices into the grown grid: (i + 1) (w + 2) + (j + 1)
        if surface.kind == "plane":
            t_k = t.ravel()[k]
            p_obj = np.stack([hit_x.ravel()[k], o[1] + t_k * d[1].ravel()[k], hit_z.ravel()[k]])  # (3, N)
            n_obj = np.zeros_like(p_obj)
            n_obj[1] = 1.0
            tex = np.stack([p_obj[0] / surface.size[0] + 0.5, p_obj[2] / surface.size[1] + 0.5], axis=1) if uv else None
        else:
            a_k, b_k, disc_k = a.ravel()[k], b.ravel()[k], disc.ravel()[k]
            t = np.negative(b_k, out=b_k)  # t = (-b - sqrt(disc)) / a, the near root (the camera is outside),
            t -= np.sqrt(disc_k)  # in place
            t /= a_k
            p_obj = np.empty((3, len(k)))
            for c in range(3):
                np.multiply(t, d[c].ravel()[k], out=p_obj[c])
                p_obj[c] += o[c]
            n_obj = p_obj / surface.radius
            tex = sphere_uv(n_obj.T) if uv else None
            y_k, j1 = np.repeat(ys[1:-1], per_row), j + 1  # ys[i + 1]
            # q_x[j + 1] + (r_x[j + 1] + G11 y) y, in place
            world_length2 = np.multiply(G[1, 1], y_k)
            world_length2 += r_x[j1]
            world_length2 *= y_k
            world_length2 += q_x[j1]
            # a unit world direction's length in object space: what a scale does to the caster (item 7d)
            direction_scale = np.sqrt(np.divide(a_k, world_length2, out=world_length2), out=world_length2)
            half_chord = np.sqrt(np.divide(disc_k, a_k, out=disc_k), out=disc_k)
            normal_obj_error = ray_cast_normal_error(half_chord, eye_distance, surface.radius, direction_scale, cond,
                                                     origin_magnitude)  # fmt: skip
        pix = flat + i * (W - w) + (block.start * W + cols.start)  # (i + block.start) W + (j + cols.start)
        # (3, N) products transposed: (N, 3) arrays stored channel by channel, see reference_impl.lighting
        position = (world[:3, :3] @ p_obj + world[:3, 3:]).T
        normal = (world_it @ n_obj).T
        if surface.kind == "plane":
            yield SurfaceHits(pix, position, normal, tex, edge_distance)
        else:  # through world: normals turn by up to its condition number, positions scale by up to sigma_max
            yield SurfaceHits(pix, position, normal, tex, edge_distance, np.minimum(cond * normal_obj_error, 2.0),
                              sigma[0] * surface.radius * normal_obj_error)  # fmt: skip
