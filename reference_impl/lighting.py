"""The lighting model of the lab (SPEC §2), vectorised over fragments.

Every function works on arrays of shape (N, 3) (or a broadcastable (3,)) and keeps
the dtype it is given, so the same code evaluates the model in float64 (the truth)
and in float32 (what a GPU does). The GLSL names of the lab are reused: ``toLight``
is ``l``, ``toEye`` is ``e``, ``di`` and ``si`` are the diffuse and specular factors.

Source: the lab text, ``../shared/seeds/000_6f18883b916d1e2d.txt`` ("8. Gyakorlat -
01_Lights"), sections *Ambiens / Diffúz / Spekuláris fény számítása* and *Végső
intenzitás számítása*.

Layout: (N, 3) arrays made here are stored channel by channel (``np.zeros((3, N)).T``,
each of x, y, z or r, g, b contiguous). Values are the same in any layout, but NumPy's
loops along a last axis of length 3 are 3 to 4 times faster this way; the functions
below keep the layout they are given (:func:`rgb_scaled` and :func:`take_rows` make it).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from .scene import Light, Material


@dataclass(frozen=True)
class TermPlan:
    """Which parts of the model a case needs; everything else is never computed.

    Built by :func:`plan_for`. :data:`FULL_PLAN` computes everything (used by the
    benchmark to show what the plan saves, and by tests to show it changes nothing).
    """

    ambient: bool = True
    diffuse: bool = True
    specular: bool = True
    texture: bool = True


FULL_PLAN = TermPlan()


def plan_for(material: Material, light: Light, white_texture: bool) -> TermPlan:
    """The terms that can be non-zero for this material, light and texture."""
    return TermPlan(
        ambient=bool(np.any(light.La * material.Ka)),
        diffuse=bool(np.any(light.Ld * material.Kd)),
        specular=bool(np.any(light.Ls * material.Ks)),
        texture=not white_texture,
    )


def normalize(v):
    """GLSL ``normalize``: ``v / length(v)`` row by row, for the fragment pipeline's (N, 3) arrays."""
    return v / np.sqrt(dot(v, v))[..., None]


def dot(a, b):
    """GLSL ``dot`` row by row, summed in the order ``(a0 b0 + a1 b1) + a2 b2``.

    Bit for bit ``np.sum(a * b, axis=-1)`` on arrays stored channel by channel, without
    its (N, 3) temporary: a quarter faster.
    """
    out = a[..., 0] * b[..., 0]
    if np.ndim(out) == 0:
        for k in range(1, a.shape[-1]):
            out += a[..., k] * b[..., k]
        return out
    product = None  # one temporary for the products
    for k in range(1, a.shape[-1]):
        product = np.multiply(a[..., k], b[..., k], out=product)
        out += product
    return out


def rgb_scaled(factor, rgb) -> np.ndarray:
    """``factor[..., None] * rgb``, stored channel by channel (see the module notes on layout)."""
    return np.moveaxis(np.multiply.outer(rgb, factor), 0, -1)


def zeros_rgb(n: int, dtype=np.float64) -> np.ndarray:
    """An (n, 3) array of zeros stored channel by channel."""
    return np.zeros((3, n), dtype).T


def take_rows(v: np.ndarray, index: np.ndarray) -> np.ndarray:
    """``v[index]`` for an (N, k) array, stored channel by channel; a (k,) constant is returned as is."""
    if v.ndim == 1:
        return v
    if isinstance(index, slice):
        return v[index]
    return np.take(v.T, index, axis=1).T


@dataclass(frozen=True)
class Offsets:
    """``eye - p`` and ``q - p`` (``q`` the point light; None for a directional one) at N points, with their
    lengths, in float64: computed once by the error model (:func:`reference_impl.shading.direction_error`)
    and reused by :func:`evaluate_lighting`, whose own evaluation in float64 is the same operations on the
    same values."""

    to_eye: np.ndarray  # (N, 3)
    eye_length: np.ndarray  # (N,)
    to_light: np.ndarray | None  # (N, 3)
    light_length: np.ndarray | None  # (N,)


def light_vector(light: Light, position: np.ndarray, dtype=np.float64, offsets: Offsets | None = None) -> np.ndarray:
    """``toLight``: the unit vector from the surface towards the light.

    ``l = normalize(q - p)`` for a point light at ``q``; ``l = -normalize(d)`` for a
    directional light travelling along ``d``, which is one constant (3,) vector: no
    per-fragment work at all. At ``p = q`` GLSL leaves ``normalize(0)`` undefined; the
    reference takes ``l = 0`` there (no diffuse or specular light), and the error model
    makes the pixels it colours don't-care.
    """
    if light.kind == "directional":
        return -normalize(np.asarray(light.direction, dtype=dtype))
    if offsets is None:
        v = np.asarray(light.position, dtype=dtype) - position
        length = np.sqrt(dot(v, v))
    else:
        v, length = offsets.to_light, offsets.light_length
    if not length.size or length.min() > 0:  # min: nan fails it, as np.all(length > 0) does
        return v / length[..., None]
    return v / np.where(length > 0, length, 1.0)[..., None]  # v is 0 where its length is


def ambient_term(La, Ka) -> np.ndarray:
    """Ambient light, independent of position and normal.

    .. math:: L_{ambient} = l_{ambient} * k_{ambient}

    Lab code: ``vec4 ambient = La * Ka;`` (component-wise product).
    """
    return La * Ka


def diffuse_factor(toLight, normal) -> tuple[np.ndarray, np.ndarray]:
    """``ndl = dot(l, n)`` and ``di = clamp(ndl, 0, 1)``.

    Lab code: ``float di = clamp( dot( toLight, normal), 0.0f, 1.0f );``: negative
    light makes no sense, so the cosine is clamped to zero.
    """
    ndl = dot(toLight, normal)
    return ndl, np.clip(ndl, 0.0, 1.0)


def diffuse_term(di, Ld, Kd) -> np.ndarray:
    """Lambertian diffuse light.

    .. math:: L_{diffuse} = \\mathrm{clamp}(\\langle l, n \\rangle, 0, 1) * l_{diffuse} * k_{diffuse}

    Lab code: ``vec4 diffuse = Ld*Kd*di;``.
    """
    return rgb_scaled(di, Ld * Kd)


def reflect(incident, normal) -> np.ndarray:
    """GLSL ``reflect(I, N) = I - 2 dot(N, I) N``; with ``I = -l``: ``r = 2 ndl n - l``."""
    return incident - 2.0 * dot(normal, incident)[..., None] * normal


def specular_factor(toLight, normal, toEye, specular_power, ndl=None) -> tuple[np.ndarray, np.ndarray]:
    """``e_dot_r = dot(e, r)`` with ``r = reflect(-l, n)``, and ``si = pow(clamp(e_dot_r, 0, 1), s)``.

    Lab code: ``float si = pow( clamp( dot(e, r), 0.0f, 1.0f ), specular_power );``.
    The clamp comes first, so ``pow`` never sees a negative base. Callers evaluate it
    only where ``ndl > 0`` (the lab's warning: with an even exponent a light behind the
    surface would otherwise make a highlight).

    ``ndl = dot(l, n)``, when the caller has it, saves computing it again:
    ``r = 2 ndl n - l`` is then bit for bit ``reflect(-l, n) = -l - 2 dot(n, -l) n``,
    because negation is exact and rounding is symmetric in IEEE arithmetic.
    """
    if ndl is None:
        e_dot_r = dot(toEye, reflect(-toLight, normal))
    else:  # dot(e, r), r = 2 ndl n - l, component by component: the same operations without r's (N, 3) array
        twice, e_dot_r, r_k = 2.0 * ndl, None, None
        for k in range(toEye.shape[-1]):
            r_k = np.multiply(twice, normal[..., k], out=r_k)
            r_k -= toLight[..., k]
            if e_dot_r is None:
                e_dot_r = toEye[..., 0] * r_k
            else:  # in place where that is the product's own type
                e_dot_r += np.multiply(toEye[..., k], r_k, out=r_k if r_k.dtype == e_dot_r.dtype else None)
    return e_dot_r, clamped_power(e_dot_r, specular_power)


# Squaring's bound (s - 1) 2^-53 is 7.3e-12 here, far under the 1e-10 to which tests hold results to
# earlier code; past it, the C library's pow.
SQUARING_MAX_EXPONENT = 1 << 16


def clamped_power(base, s) -> np.ndarray:
    """``pow(clamp(base, 0, 1), s)``, the lab's specular factor of ``base = dot(e, r)``: :func:`power`."""
    return _power_in_place(np.clip(base, 0.0, 1.0), s)


def power(x, s) -> np.ndarray:
    """``x^s`` for ``x >= 0`` (an array) and a scalar ``s``: GLSL's ``pow`` where it is defined.

    In float64, for an integer exponent ``1 <= s <= 65536``, the power is a product by
    repeated squaring (Knuth, *TAOCP* vol. 2, §4.6.3): ``x^25 = x^16 x^8 x`` takes 6
    multiplications, against a C library ``pow`` that costs about 55 (25 ns against 0.46
    per element on an EPYC: NumPy vectorises float64 ``pow`` only with AVX-512); 3-6x
    faster over a block of fragments, for ``s`` from 25 to 65535. A product of ``s`` factors,
    in any order, is within

    .. math:: \\frac{|\\widehat{x^s} - x^s|}{x^s} \\le \\gamma_{s-1} = \\frac{(s - 1) u}{1 - (s - 1) u},
       \\quad u = 2^{-53}

    (Higham, *Accuracy and Stability of Numerical Algorithms*, §3.1) where ``x^s`` is a
    normal number: 1.1e-13 at ``s = 1024``, where a GPU's ``pow`` may be off by 3.4e-4
    relative (:func:`~reference_impl.tolerance.pow_relative_error`; 8.6e-6 at ``s = 25``).
    Below the smallest normal (2.2e-308) it holds in absolute terms only: once a partial
    power underflows, so does the result (for ``x <= 1`` every factor is at least ``x^s``; above 1, a partial
    power that overflows is below ``x^s``).
    Otherwise (float32, which emulates a GPU; another exponent; a 0-d ``x``) ``np.power``.
    """
    return _power_in_place(np.array(x, copy=True), s)


def _power_in_place(x: np.ndarray, s) -> np.ndarray:
    """:func:`power` of an array of the caller's own, which it may overwrite."""
    n = float(s)
    if np.ndim(x) == 0 or x.dtype != np.float64 or not (n.is_integer() and 1 <= n <= SQUARING_MAX_EXPONENT):
        return np.power(x, s)
    n, result, shared = int(n), None, False
    while True:  # the bits of n, lowest first; x holds the base to the power 2^k
        if n & 1:
            if result is None:
                if n == 1:
                    return x  # the highest bit is the only one left: x^(2^k) is the power
                result, shared = x, True  # the next square goes to a new array: no copy
            else:
                np.multiply(result, x, out=result)
        n >>= 1
        if not n:
            return result
        if shared:
            x, shared = np.multiply(x, x), False
        else:
            np.multiply(x, x, out=x)


def specular_term(si, Ls, Ks) -> np.ndarray:
    """Phong specular light.

    .. math:: L_{specular} = \\langle e, r \\rangle^{s} * l_{specular} * k_{specular}
       \\quad \\text{where } \\langle l, n \\rangle > 0, \\text{ else } 0

    Lab code: ``vec4 specular = Ls*Ks*si;``.
    """
    return rgb_scaled(si, Ls * Ks)


@dataclass
class LightingTerms:
    """The three terms at N shading points and the intermediate values the error model needs."""

    ambient: np.ndarray  # (3,)
    diffuse: np.ndarray  # (N, 3)
    specular: np.ndarray  # (N, 3)
    ndl: np.ndarray  # (N,) dot(l, n); zeros when neither diffuse nor specular is planned
    e_dot_r: np.ndarray  # (N,) dot(e, r) where ndl > -guard_band, else 0
    si: np.ndarray  # (N,) the specular factor pow(clamp(e_dot_r, 0, 1), s) where ndl > 0, else 0

    @cached_property
    def total(self) -> np.ndarray:
        """``ambient + diffuse + specular``: the lighting before the texture."""
        return self.ambient + self.diffuse + self.specular


def evaluate_lighting(
    position: np.ndarray,
    normal: np.ndarray,
    eye: np.ndarray,
    light: Light,
    material: Material,
    plan: TermPlan = FULL_PLAN,
    dtype=np.float64,
    guard_band: float = 0.0,
    offsets: Offsets | None = None,
) -> LightingTerms:
    """Evaluate the model at N points with unit normals (SPEC §2).

    Parameters
    ----------
    position, normal : (N, 3) ndarray
        World-space position ``p`` and unit normal ``n``.
    eye : (3,) array_like
        Camera position ``c``.
    plan : TermPlan
        Terms to compute; a term left out is exactly zero for this case.
    dtype : numpy dtype
        Arithmetic precision (float64 for the expectation, float32 to emulate a GPU).
    guard_band : float
        ``e_dot_r`` is also computed where ``-guard_band < ndl <= 0`` (the error model
        needs the highlight an implementation could show there); the specular term
        stays zero there.
    offsets : Offsets, optional
        ``eye - p`` and ``q - p`` of these points with their lengths, already computed in float64
        (used only when ``dtype`` is float64).
    """
    position = np.asarray(position, dtype=dtype)
    normal = np.asarray(normal, dtype=dtype)
    N = len(position)
    if np.dtype(dtype) != np.float64:
        offsets = None
    Ka, Kd, Ks = (np.asarray(k, dtype=dtype) for k in (material.Ka, material.Kd, material.Ks))
    La, Ld, Ls = (np.asarray(k, dtype=dtype) for k in (light.La, light.Ld, light.Ls))
    ambient = ambient_term(La, Ka) if plan.ambient else np.zeros(3, dtype)
    ndl = e_dot_r = si = diffuse = specular = None  # those not computed are zeros, made at the end
    if plan.diffuse or plan.specular:
        toLight = light_vector(light, position, dtype, offsets)
        ndl, di = diffuse_factor(toLight, normal)
        if plan.diffuse:
            diffuse = diffuse_term(di, Ld, Kd)
        if plan.specular:
            near = ndl > -guard_band
            s = np.asarray(material.specular_power, dtype=dtype)
            # Gathering the fragments that need dot(e, r) pays only when they are few:
            # copying a fragment costs about as much as the specular arithmetic itself.
            near_lit = np.flatnonzero(near) if np.count_nonzero(near) < N // 2 else slice(None)
            if offsets is None:
                toEye = normalize(np.asarray(eye, dtype=dtype) - take_rows(position, near_lit))
            else:  # normalize(eye - p), its parts already computed
                toEye = take_rows(offsets.to_eye, near_lit) / offsets.eye_length[near_lit][..., None]
            ndl_near = ndl[near_lit]
            x, si_near = specular_factor(take_rows(toLight, near_lit), take_rows(normal, near_lit), toEye, s, ndl_near)
            si_near = np.where(ndl_near > 0, si_near, 0.0).astype(dtype, copy=False)  # the lab's guard: no highlight from behind the surface
            if isinstance(near_lit, slice):
                e_dot_r, si = np.where(near, x, 0.0).astype(dtype, copy=False), si_near
            else:
                e_dot_r, si = np.zeros(N, dtype), np.zeros(N, dtype)
                e_dot_r[near_lit], si[near_lit] = x, si_near
            specular = specular_term(si, Ls, Ks)
    if ndl is None or e_dot_r is None:
        zero = np.zeros(N, dtype)
        ndl = zero if ndl is None else ndl
        e_dot_r = si = zero if e_dot_r is None else e_dot_r
    if diffuse is None or specular is None:
        zero_rgb = zeros_rgb(N, dtype)
        diffuse = zero_rgb if diffuse is None else diffuse
        specular = zero_rgb if specular is None else specular
    return LightingTerms(ambient, diffuse, specular, ndl, e_dot_r, si)
