"""Closed-form ray casting of the ideal surfaces at pixel centres (the `analytic` expectation).

The plane ``y = 0`` (a rectangle) and the sphere ``|p| = r`` are intersected in object
space: a ray ``o + t d`` becomes ``o' + t d'`` with ``o' = world^-1 o`` and
``d' = world^-1 d``, so a non-uniformly scaled sphere (an ellipsoid) is still a
quadratic with a closed-form root, and ``t`` is the same parameter in both spaces.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .camera import pixel_centre_rays
from .geometry import normal_matrix, sphere_uv
from .scene import Scene


@dataclass
class SurfaceHits:
    """Where each pixel-centre ray meets the surface (arrays over the N covered pixels)."""

    pix: np.ndarray  # (N,) flat pixel indices
    position: np.ndarray  # (N, 3) world space
    normal: np.ndarray  # (N, 3) world space, through worldIT, unnormalised
    uv: np.ndarray  # (N, 2)
    edge_distance: np.ndarray  # (H, W) estimated distance to the outline, pixels


def _distance_to_zero(f: np.ndarray) -> np.ndarray:
    """``|f| / |grad f|`` on the pixel grid: distance in pixels to the curve ``f = 0``."""
    gy, gx = np.gradient(f)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.abs(f) / np.hypot(gx, gy)


def intersect(scene: Scene) -> SurfaceHits:
    camera, surface, world = scene.camera, scene.surface, scene.world
    origin, dirs = pixel_centre_rays(camera)
    inv = np.linalg.inv(world)
    o = inv[:3, :3] @ origin + inv[:3, 3]
    d = dirs @ inv[:3, :3].T  # (H, W, 3), not unit
    if surface.kind == "plane":
        with np.errstate(divide="ignore", invalid="ignore"):
            t = -o[1] / d[..., 1]
        hit = o + t[..., None] * d
        hx, hz = surface.size[0] / 2, surface.size[1] / 2
        inside = np.minimum(hx - np.abs(hit[..., 0]), hz - np.abs(hit[..., 2]))  # > 0 on the rectangle
        ahead = np.isfinite(t) & (t > 0)
        covered = ahead & (inside > 0)
        # Rays that never meet the plane are nowhere near its outline.
        edge_distance = np.where(ahead, _distance_to_zero(np.where(ahead, inside, 0.0)), np.inf)
        pix = np.flatnonzero(covered)
        p_obj = hit.reshape(-1, 3)[pix]
        n_obj = np.tile([0.0, 1.0, 0.0], (len(pix), 1))
        uv = np.stack([p_obj[:, 0] / surface.size[0] + 0.5, p_obj[:, 2] / surface.size[1] + 0.5], axis=1)
    elif surface.kind == "sphere":
        a = np.einsum("hwk,hwk->hw", d, d)
        b = d @ o
        c = o @ o - surface.radius**2
        disc = b * b - a * c  # > 0 where the ray meets the sphere
        covered = disc > 0
        edge_distance = _distance_to_zero(disc / a)
        pix = np.flatnonzero(covered)
        a_, b_, disc_ = a.ravel()[pix], b.ravel()[pix], disc.ravel()[pix]
        t = (-b_ - np.sqrt(disc_)) / a_  # the near root: the camera is outside
        p_obj = o + t[:, None] * d.reshape(-1, 3)[pix]
        n_obj = p_obj / surface.radius
        uv = sphere_uv(n_obj)
    else:
        raise ValueError(f"surface {surface.kind!r} has no closed form: the analytic expectation is for plane and sphere")
    position = p_obj @ world[:3, :3].T + world[:3, 3]
    normal = n_obj @ normal_matrix(world)[:3, :3].T
    return SurfaceHits(pix, position, normal, uv, edge_distance)
