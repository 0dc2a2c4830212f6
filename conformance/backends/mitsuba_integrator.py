"""The lab's lighting model as a Mitsuba 3 integrator, written in Python with Dr.Jit.

Registered under the id ``"lab_phong"`` (:func:`register`), so it works in any
Mitsuba scene, from a dict or an XML file, rendered with ``mi.render``. It depends on
Mitsuba and Dr.Jit only (not on the rest of this project); see ``docs/mitsuba.md``.

The model (SPEC §2, all vectors in world space)::

    l        = normalize(q - p)  (point light at q)  |  -normalize(d)  (directional, travelling along d)
    ndl      = dot(l, n)
    colour   = La*Ka + clamp(ndl, 0, 1)*Ld*Kd
             + [ndl > 0] * pow(clamp(dot(normalize(c - p), 2 ndl n - l), 0, 1), s) * Ls*Ks
    colour  *= texture(uv).rgb        (when a texture is given)

There is no distance fall-off, no 1/pi, no shadowing and no indirect light: the
primary ray's hit is shaded and that is all. Rays that miss return ``background``
(default black) with alpha 0. ``eye`` defaults to the position of the scene's first
sensor; give it explicitly when the sensor is not a pinhole at the eye.

Shading modes (``shading``):

- ``phong``: the model at every hit, with the interpolated, re-normalised shading
  normal ``si.sh_frame.n``, the hit point ``si.p`` and ``si.uv``;
- ``gouraud``: the model at every mesh vertex (vertex positions and normals as
  stored in the mesh, normalised), stored as the vertex attribute
  ``vertex_lab_lighting`` and interpolated at the hit with the barycentric weights
  of the ray-triangle intersection, as Mitsuba interpolates ``si.p``, ``si.uv`` and
  the shading normal (not with ``Mesh.eval_attribute_3``, see :meth:`gouraud`);
- ``flat``: the model at each triangle's provoking vertex (the last of its three,
  OpenGL's convention), stored as the face attribute ``face_lab_lighting``.

The texture, if any, is looked up per hit in all three modes and multiplies the
lighting. Gouraud and flat need triangle meshes; the attributes are computed by
:meth:`prepare`, which ``render`` calls, and recomputed when the integrator's
parameters change (``mi.traverse``). After changing a mesh's vertices, call
``integrator.prepare(scene, force=True)``.

Every scene constant (light, material, exponent, eye) is held as an *opaque*
Dr.Jit value, so a new case or a parameter update does not compile a new kernel;
only the structure does (light kind, shading mode, texture or not).
"""

from __future__ import annotations

import drjit as dr
import mitsuba as mi

INTEGRATOR_ID = "lab_phong"
VERTEX_ATTRIBUTE = "vertex_lab_lighting"
FACE_ATTRIBUTE = "face_lab_lighting"
SHADING_MODES = ("phong", "gouraud", "flat")
COLOUR_NAMES = ("La", "Ld", "Ls", "Ka", "Kd", "Ks", "background")
#: defaults for parameters a scene leaves out: white light, a grey plastic-like material
DEFAULTS = {
    "La": (1.0, 1.0, 1.0),
    "Ld": (1.0, 1.0, 1.0),
    "Ls": (1.0, 1.0, 1.0),
    "Ka": (0.1, 0.1, 0.1),
    "Kd": (0.6, 0.6, 0.6),
    "Ks": (0.4, 0.4, 0.4),
    "background": (0.0, 0.0, 0.0),
    "specular_power": 20.0,
}

_classes: dict[str, type] = {}


def register() -> type:
    """Register ``lab_phong`` for the current Mitsuba variant (idempotent); returns the class.

    Call it after ``mi.set_variant(...)``, once per variant used.
    """
    variant = mi.variant()
    if variant is None:
        raise RuntimeError("call mi.set_variant(...) before registering the lab_phong integrator")
    if variant not in _classes:
        cls = _make_class()
        mi.register_integrator(INTEGRATOR_ID, lambda props: cls(props))
        _classes[variant] = cls
    return _classes[variant]


def _vec3(props, name, default=None) -> tuple[float, float, float]:
    """A 3-vector property as given by a dict (list, Point3f, Color3f) or XML (point, vector, rgb)."""
    if name not in props:
        if default is None:
            raise ValueError(f"lab_phong: parameter {name!r} is missing")
        return tuple(float(c) for c in default)
    value = props[name]
    try:
        out = tuple(float(value[i]) for i in range(3))
        if len(value) != 3:
            raise ValueError
    except (TypeError, ValueError, IndexError):
        raise ValueError(f"lab_phong: parameter {name!r} must be three numbers, got {value!r}") from None
    return out


def _make_class() -> type:
    """Define the integrator for the current variant (Mitsuba classes differ per variant)."""
    jit = dr.is_jit_v(mi.Float)

    class LabPhongIntegrator(mi.SamplingIntegrator):
        """Ambient + diffuse + Phong specular light of one point or directional light (SPEC §2)."""

        def __init__(self, props: mi.Properties):
            super().__init__(props)
            self.shading = props.get("shading", "phong")
            if self.shading not in SHADING_MODES:
                raise ValueError(f"lab_phong: shading must be one of {', '.join(SHADING_MODES)}, got {self.shading!r}")
            has_pos, has_dir = ("light_position" in props), ("light_direction" in props)
            if has_pos == has_dir:
                raise ValueError(
                    "lab_phong: give exactly one of light_position (a point light) "
                    "or light_direction (a directional light, the direction it travels)"
                )
            self.light_kind = "point" if has_pos else "directional"
            self._light = _vec3(props, "light_position" if has_pos else "light_direction")
            self._colours = {name: _vec3(props, name, DEFAULTS[name]) for name in COLOUR_NAMES}
            self._power = float(props.get("specular_power", DEFAULTS["specular_power"]))
            if not self._power > 0:
                raise ValueError(f"lab_phong: specular_power must be > 0, got {self._power}")
            self._eye = _vec3(props, "eye") if ("eye" in props) else None
            self.texture = props.get("texture", None) if ("texture" in props) else None
            if self.texture is not None and not isinstance(self.texture, mi.Texture):
                raise ValueError("lab_phong: 'texture' must be a texture plugin, e.g. {'type': 'bitmap', ...}")
            self._version = 0  # bumped on every parameter change: vertex lighting is then stale
            self._prepared: dict[int, int] = {}  # mesh id -> version its attributes were computed for
            self._upload()

        # -- parameters --------------------------------------------------------------------
        def _upload(self) -> None:
            """Turn the parameters into opaque Dr.Jit values (no kernel recompiles when they change)."""
            op = dr.opaque
            self.light = op(mi.Vector3f(*self._light))
            self.colours = {k: op(mi.Color3f(*v)) for k, v in self._colours.items()}
            self.power = op(mi.Float, self._power) if jit else mi.Float(self._power)
            self.eye = None if self._eye is None else op(mi.Point3f(*self._eye))

        def traverse(self, cb) -> None:
            flags = mi.ParamFlags.NonDifferentiable
            cb.put("light_position" if self.light_kind == "point" else "light_direction", self.light, flags)
            for name in COLOUR_NAMES:
                cb.put(name, self.colours[name], flags)
            cb.put("specular_power", self.power, flags)
            if self.eye is not None:
                cb.put("eye", self.eye, flags)
            if self.texture is not None:
                cb.put("texture", self.texture, flags)

        def parameters_changed(self, keys=()) -> None:
            def vec(v):
                return tuple(float(dr.ravel(v[i])[0]) if jit else float(v[i]) for i in range(3))

            self._light = vec(self.light)
            self._colours = {k: vec(v) for k, v in self.colours.items()}
            self._power = float(dr.ravel(self.power)[0]) if jit else float(self.power)
            if self.eye is not None:
                self._eye = vec(self.eye)
            self._upload()
            self._version += 1

        # -- the model -------------------------------------------------------------------
        def lighting(self, p, n, eye):
            """``ambient + diffuse + specular`` at points ``p`` with unit normals ``n`` (SPEC §2)."""
            c = self.colours
            if self.light_kind == "point":
                to_light = dr.normalize(mi.Vector3f(self.light) - mi.Vector3f(p))
            else:
                to_light = -dr.normalize(self.light)
            ambient = c["La"] * c["Ka"]
            ndl = dr.dot(to_light, n)
            diffuse = dr.clip(ndl, 0.0, 1.0) * (c["Ld"] * c["Kd"])
            r = 2.0 * ndl * n - to_light  # reflect(-l, n)
            to_eye = dr.normalize(mi.Vector3f(eye) - mi.Vector3f(p))
            x = dr.clip(dr.dot(to_eye, r), 0.0, 1.0)  # clamp first: pow never sees a negative base
            si = dr.select(ndl > 0.0, dr.power(x, self.power), 0.0)  # no highlight from behind
            return ambient + diffuse + si * (c["Ls"] * c["Ks"])

        def eye_for(self, scene):
            if self.eye is not None:
                return self.eye
            if not scene.sensors():
                raise ValueError("lab_phong: no 'eye' given and the scene has no sensor to take it from")
            origin = mi.Point3f(scene.sensors()[0].world_transform().translation())  # the pinhole
            return dr.opaque(origin) if jit else origin

        # -- per-vertex lighting (gouraud, flat) -------------------------------------------
        def prepare(self, scene, force: bool = False) -> None:
            """Compute the vertex (gouraud) or face (flat) lighting attribute of every mesh."""
            self._scene_eye = self.eye_for(scene)
            if self.shading == "phong":
                return
            name = VERTEX_ATTRIBUTE if self.shading == "gouraud" else FACE_ATTRIBUTE
            for shape in scene.shapes():
                if not shape.is_mesh():
                    raise ValueError(
                        f"lab_phong: {self.shading} shading needs triangle meshes, but the scene has a "
                        f"{shape.class_name()} ({shape.id() or 'unnamed'}); use shading='phong' for it"
                    )
                key = id(shape)
                if not force and self._prepared.get(key) == self._version and _has_attr(shape, name):
                    continue
                values = self._mesh_lighting(shape, self.shading == "flat")
                if _has_attr(shape, name):
                    shape.remove_attribute(name)
                shape.add_attribute(name, 3, values)
                self._prepared[key] = self._version

        def _mesh_lighting(self, mesh, flat: bool):
            eye = self._scene_eye
            positions, normals = mesh.vertex_positions_buffer(), mesh.vertex_normals_buffer()
            if not mesh.has_vertex_normals():
                raise ValueError(f"lab_phong: mesh {mesh.id() or ''} has no vertex normals")
            if jit:
                if flat:  # the provoking (last) vertex of every triangle
                    idx = dr.unravel(mi.Vector3u, mesh.faces_buffer()).z
                    p = dr.gather(mi.Point3f, positions, idx)
                    n = dr.gather(mi.Vector3f, normals, idx)
                else:
                    p = dr.unravel(mi.Point3f, positions)
                    n = dr.unravel(mi.Vector3f, normals)
                out = dr.ravel(self.lighting(p, dr.normalize(n), eye))
                dr.eval(out)
                return out
            # scalar variants: the same function, one vertex at a time
            pos, nrm = list(positions), list(normals)
            if flat:
                faces = list(mesh.faces_buffer())
                verts = [int(faces[3 * f + 2]) for f in range(mesh.face_count())]
            else:
                verts = range(mesh.vertex_count())
            out = []
            for v in verts:
                p = mi.Point3f(pos[3 * v], pos[3 * v + 1], pos[3 * v + 2])
                n = dr.normalize(mi.Vector3f(nrm[3 * v], nrm[3 * v + 1], nrm[3 * v + 2]))
                c = self.lighting(p, n, eye)
                out.extend((c[0], c[1], c[2]))
            return out

        # -- rendering -----------------------------------------------------------------------
        def render(self, scene, sensor=0, seed=0, spp=0, develop=True, evaluate=True):
            self.prepare(scene)
            return mi.SamplingIntegrator.render(self, scene, sensor, seed, spp, develop, evaluate)

        def sample(self, scene, sampler, ray, medium=None, active=True):
            if not hasattr(self, "_scene_eye"):
                self._scene_eye = self.eye_for(scene)
            pi = scene.ray_intersect_preliminary(ray, coherent=True, active=active)
            si = pi.compute_surface_interaction(ray, mi.RayFlags.All, active)
            valid = active & si.is_valid()
            if not jit and not valid:
                return mi.Color3f(self.colours["background"]), False, []  # scalar: no shape to query on a miss
            if self.shading == "phong":
                colour = self.lighting(si.p, dr.normalize(si.sh_frame.n), self._scene_eye)
            elif self.shading == "gouraud":
                colour = self.gouraud(scene, si, pi.prim_uv, valid)
            else:
                colour = si.shape.eval_attribute_3(FACE_ATTRIBUTE, si, valid)
            if self.texture is not None:
                colour = colour * self.texture.eval_3(si, valid)
            return dr.select(valid, colour, self.colours["background"]), valid, []

        def gouraud(self, scene, si, prim_uv, valid):
            """The vertex lighting at the hit, weighted by the intersection's barycentrics ``prim_uv``.

            ``Mesh.eval_attribute_3`` would solve for the weights again from ``si.p`` by
            normal equations, whose determinant ``|du|^2 |dv|^2 - (du.dv)^2`` loses
            ``1 / sin^2`` of the angle at the triangle's first vertex to cancellation in
            float32: 2e-5 off, twice the tolerance, on slivers of aspect 100 (docs/mitsuba.md).
            """
            b1, b2 = prim_uv.x, prim_uv.y
            b0 = 1.0 - b1 - b2

            def weighted(c0, c1, c2):
                return dr.fma(c0, b0, dr.fma(c1, b1, c2 * b2))  # as Mitsuba interpolates

            if not jit:  # one hit, on a known mesh
                buf, fi = si.shape.attribute_buffer(VERTEX_ATTRIBUTE), si.shape.face_indices(si.prim_index)
                return weighted(*(mi.Color3f(*(buf[3 * int(fi[k]) + j] for j in range(3))) for k in range(3)))
            fi = mi.MeshPtr(si.shape).face_indices(si.prim_index, valid)
            colour = mi.Color3f(0.0)
            for shape in scene.shapes():  # prepare() made sure every one is a mesh
                on = valid & (si.shape == mi.ShapePtr(shape))
                buf = shape.attribute_buffer(VERTEX_ATTRIBUTE)
                colour = dr.select(on, weighted(*(dr.gather(mi.Color3f, buf, fi[k], on) for k in range(3))), colour)
            return colour

        def to_string(self):
            return f"LabPhongIntegrator[shading={self.shading}, light={self.light_kind}]"

    return LabPhongIntegrator


def _has_attr(shape, name: str) -> bool:
    has = shape.has_attribute(name)
    return bool(has) if isinstance(has, bool) else bool(dr.all(has))
