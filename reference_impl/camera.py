"""Camera matrices exactly as OpenGL / glm build them, and rays through pixel centres.

Conventions (SPEC §3): right-handed world, y up; images indexed (row, col) with row 0
at the top; pixel (row, col) is sampled at its centre.
"""

from __future__ import annotations

import numpy as np

from .scene import Camera


def normalize(v: np.ndarray) -> np.ndarray:
    """``v / |v|`` along the last axis (GLSL ``normalize``), for setting up camera and geometry.

    The fragment pipeline has its own, for its layout: :func:`reference_impl.lighting.normalize`.
    """
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def look_at(eye, target, up) -> np.ndarray:
    """The view matrix of ``glm::lookAt(eye, target, up)`` (row-major NumPy 4x4).

    Camera space has the camera at the origin looking down -z, with y up.
    """
    eye, target, up = (np.asarray(a, dtype=np.float64) for a in (eye, target, up))
    f = normalize(target - eye)
    s = normalize(np.cross(f, up))
    u = np.cross(s, f)
    view = np.eye(4)
    view[0, :3], view[1, :3], view[2, :3] = s, u, -f
    view[:3, 3] = -view[:3, :3] @ eye
    return view


def perspective(fov_y_deg: float, aspect: float, near: float, far: float) -> np.ndarray:
    """The projection matrix of ``glm::perspective`` (OpenGL clip space, z in [-w, w])."""
    f = 1.0 / np.tan(np.radians(fov_y_deg) / 2.0)
    proj = np.zeros((4, 4))
    proj[0, 0] = f / aspect
    proj[1, 1] = f
    proj[2, 2] = (far + near) / (near - far)
    proj[2, 3] = 2.0 * far * near / (near - far)
    proj[3, 2] = -1.0
    return proj


def view_matrix(camera: Camera) -> np.ndarray:
    return look_at(camera.eye, camera.target, camera.up)


def projection_matrix(camera: Camera) -> np.ndarray:
    return perspective(camera.fov_y, camera.width / camera.height, camera.near, camera.far)


def pixel_ndc(camera: Camera, cols: range | None = None, rows: range | None = None) -> tuple[np.ndarray, np.ndarray]:
    """NDC coordinates of the pixel centres: ``x`` per column, ``y`` per row.

    Pixel (row, col) has its centre at ``x = 2 (col + 0.5) / W - 1``,
    ``y = 1 - 2 (row + 0.5) / H`` (row 0 is the top row of the image). ``cols`` and
    ``rows`` choose the pixels (default: the whole image); indices beyond the image
    give the centres of the pixels that would continue it.
    """
    W, H = camera.width, camera.height
    cols, rows = range(W) if cols is None else cols, range(H) if rows is None else rows
    j, i = np.arange(cols.start, cols.stop), np.arange(rows.start, rows.stop)
    return 2.0 * (j + 0.5) / W - 1.0, 1.0 - 2.0 * (i + 0.5) / H


def ray_matrix(camera: Camera) -> np.ndarray:
    """The 3x3 matrix ``M`` with ``M @ (x, y, 1)`` the world-space direction of the ray through NDC ``(x, y)``.

    The direction is not unit length; it is a positive multiple of the ray from the eye
    through the pixel centre (:func:`pixel_ndc`), so the rays of a whole image are
    three affine functions of ``x`` and ``y`` and need no per-pixel matrix product.

    Notes
    -----
    The point on the far plane is ``P = inverse(proj @ view) @ (x, y, 1, 1)`` in
    homogeneous coordinates, with ``P_w = 1 / far > 0`` for every pixel, so
    ``P_xyz / P_w - eye`` is a positive multiple of ``P_xyz - P_w eye``: linear in ``(x, y, 1)``.
    This is the very ray the rasteriser's projection maps to the pixel centre.
    """
    inv_vp = np.linalg.inv(projection_matrix(camera) @ view_matrix(camera))
    eye = np.asarray(camera.eye, dtype=np.float64)
    P = np.column_stack([inv_vp[:, 0], inv_vp[:, 1], inv_vp[:, 2] + inv_vp[:, 3]])  # P(x, y) = P @ (x, y, 1)
    return P[:3] - np.outer(eye, P[3])


def pixel_centre_rays(camera: Camera) -> tuple[np.ndarray, np.ndarray]:
    """World-space rays through every pixel centre.

    Returns
    -------
    origin : (3,) ndarray
        The eye.
    directions : (H, W, 3) ndarray
        Unit directions; row 0 is the top row of the image.
    """
    x, y = pixel_ndc(camera)
    M = ray_matrix(camera)
    d = x[None, :, None] * M[:, 0] + y[:, None, None] * M[:, 1] + M[:, 2]
    return np.asarray(camera.eye, dtype=np.float64), normalize(d)
