"""Other ways to write the model: known mistakes, and admissible (correct) variants.

The reference (``reference_impl``) computes the one true model. Grading needs two
more things, both built here from the reference's own pieces:

- :data:`MISTAKES`: the model as students get it wrong, one flag per mistake, so the
  diagnosis can render a case under each and see which explains a submission;
- :data:`ADMISSIBLE`: the ways the lab admits of writing it right. Most give the
  same image to rounding (listed, with why); the ones that do not widen the grading
  expectation to the range they span (:func:`grading_expectation`).

Teachers extend either list by adding a :class:`Variant` (``docs/grading.md``).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, replace

import numpy as np

from reference_impl import texture as tex
from reference_impl.camera import normalize, view_matrix
from reference_impl.expectation import Expectation, clip_positions, drawn_mesh, mesh_raster, mvp_matrix
from reference_impl.geometry import normal_matrix
from reference_impl.lighting import ambient_term, diffuse_term, power, reflect, specular_term
from reference_impl.raster import rasterize
from reference_impl.scene import Scene
from reference_impl.tolerance import EDGE_BAND


@dataclass(frozen=True)
class Variant:
    """One way of writing the shader; every field at its default is the lab's solution."""

    id: str
    description: str
    fix: str = ""  # one sentence for the student, for mistakes
    changes_image: bool = True  # admissible variants: False when equal to rounding (see why)
    why: str = ""
    # mistakes: the lighting terms it spoils (None: all of them); () for one outside the lighting (the geometry, the
    # texture, the output), which counts against the shading mode, the light and the score, not against the terms
    terms: tuple[str, ...] | None = None
    # lighting terms
    ambient: bool = True
    ambient_guarded: bool = False  # the ambient term inside the ndl > 0 test: none where the light does not reach
    diffuse: bool = True
    specular: bool = True
    texture: bool = True
    lighting: bool = True  # False: texture only
    diffuse_clamp: bool = True
    diffuse_abs: bool = False  # abs(dot(l, n)): light from behind lights the surface
    half_lambert: bool = False  # 0.5 dot(l, n) + 0.5 (wrap lighting, half-Lambert unsquared): lit down to ndl = -1
    diffuse_step: bool = False  # step(0, dot(l, n)): 1 wherever the light reaches, the cosine lost (a toon shader)
    swap_kd_ks: bool = False  # Kd in the specular product, Ks in the diffuse one
    swap_ka_ks: bool = False  # Ka in the specular product, Ks in the ambient one
    texture_ambient: bool = True  # False: the texture multiplies diffuse + specular only
    texture_specular: bool = True  # False: the specular light is added after the texture
    texture_added: bool = False  # True: lighting + texel, not lighting * texel
    lighting_clamp: bool = False  # True: clamp(ambient + diffuse + specular, 0, 1) before the texture multiplies it
    lighting_clamp_per_fragment: bool = False  # Gouraud: min(vs_out_light, 1), the interpolated lighting clamped
    specular_cosine_interpolated: bool = False  # Gouraud: dot(e, r) per vertex, interpolated, pow per fragment
    ndl_guard: bool = True
    guard_model_normal: bool = False  # the ndl > 0 guard taken on the untransformed normal, dot(toLight, vs_in_norm)
    specular_clamp: bool = True
    specular_abs: bool = False  # pow(abs(dot(e, r)), s): the highlight mirrored where e and r point apart
    power_of_product: bool = False  # pow(Ls * Ks * dot(e, r), s): the coefficients raised to the power too
    specular_against_normal: bool = False  # pow(dot(e, n), s): the view against the normal, no reflection
    reflect_incident_sign: float = -1.0  # reflect(-l, n); +1: reflect(l, n)
    reflect_swapped: bool = False  # reflect(n, -l): the arguments in the other order, the normal reflected
    reflect_plus_light: bool = False  # r written by hand as 2 dot(n, l) n + l, not 2 dot(n, l) n - l
    view_sign: float = 1.0  # e = normalize(c - p); -1: normalize(p - c)
    view_normalize: bool = True  # False: e = c - p
    view_from_origin: bool = False  # True: e = normalize(c), the eye position taken for a direction
    eye_from_view: bool = False  # c = view[3].xyz, the view matrix's translation (-R c), not the eye
    blinn: bool = False
    blinn_power_scale: float = 1.0  # Blinn-Phong's exponent as a multiple of specular_power
    light_direction_sign: float = -1.0  # l = -normalize(d); +1: normalize(d)
    light_direction_normalize: bool = True  # False: l = -d, as long as d is
    light_direction_as_position: bool = False  # l = normalize(d - p): the direction taken for a light's position
    light_vector_normalize: bool = True  # point light, False: l = q - p, as long as the distance
    light_vector_sign: float = 1.0  # point light, l = normalize(q - p); -1: normalize(p - q), from the light
    light_from_origin: bool = False  # point light, True: l = normalize(q), the position taken for a direction
    light_from_eye: bool = False  # point light, True: l = normalize(q - c), from the eye, the same at every point
    reflect_light_normalize: bool = True  # False: reflect(-L, n) with L = q - p or -d unnormalised, ndl from l
    specular_point_light: bool = False  # the highlight reflects normalize(light_pos - p) whatever the light
    guard_point_light: bool = False  # the ndl > 0 guard takes normalize(light_pos - p) whatever the light
    point_light_always: bool = False  # the point light's diffuse and specular added whatever the light
    light_world: bool = False  # the light position goes through world as if it were the object's
    eye_world: bool = False  # the eye position goes through world as if it were the object's
    light_direction_world: bool = False  # the light direction goes through world as if it were a normal
    # vertex stage
    renormalize: bool = True  # normalise the interpolated normal
    face_normal: bool = False  # Phong: the fragment's triangle's normal, normalize(cross(dFdx(p), dFdy(p))), not vs_out_norm
    unnormalized_in: str = ""  # "diffuse" or "specular": that term alone takes the interpolated normal unnormalised
    vectors_per_vertex: bool = False  # toLight and toEye normalised per vertex, interpolated, normalised again
    vertex_normalize: bool = False  # normalise it in the vertex shader too
    lit_normal_normalize: bool = True  # Gouraud and flat: normalise the transformed normal before lighting
    normal_through: str = "worldIT"  # worldIT | world | world_inverse | world_w1 | mvp | model (not transformed)
    normal_sign: float = 1.0  # -1: the normal points into the surface
    world_position: bool = True
    world_translation: bool = True  # False: (world * vec4(p, 0)).xyz, the world position without the translation
    world_transposed: bool = False  # (vec4(p, 1) * world).xyz = world^T p: the rotation undone, no translation
    position_through_normal_matrix: bool = False  # (worldIT * vec4(p, 1)).xyz: world^-T p, no translation
    clip_position: bool = False  # the position handed to the lighting is MVP's, (MVP * vec4(p, 1)).xyz, not world's
    per_vertex: bool = False  # lighting in the vertex shader whatever the mode
    per_pixel: bool = False  # the Gouraud program lights per pixel (Phong's shaders)
    flat_interpolated: bool = False  # the flat program interpolates its lighting (Gouraud's shaders, no flat qualifier)
    gouraud_flat: bool = False  # the Gouraud program's lighting varying declared flat: its provoking vertex's colour
    noperspective: bool = False  # the varyings are interpolated linearly in window space, not perspective-correctly
    # output
    srgb: str = ""  # "gamma": pow(c, 1/2.2); "curve": the sRGB transfer function (IEC 61966-2-1)
    channels_reversed: bool = False  # the object's colour written blue, green, red (the background is the harness's)
    flipped: bool = False
    mirrored: bool = False  # left and right swapped (x of gl_Position negated: a handedness flip)
    depth_reversed: bool = False  # z of gl_Position negated (or a GREATER depth test): the farthest fragment shows
    # "v-flipped": (u, 1 - v); "u-flipped": (1 - u, v); "turned": (1 - u, 1 - v); "swapped": (v, u);
    # "half-texel": linear filtering without - 0.5
    uv_change: str = ""
    texels_srgb_decoded: bool = False  # the texels decoded from sRGB (an sRGB texture format for linear values)
    transposed_mvp: bool = False
    placed_without_world: bool = False  # gl_Position = proj * view * vec4(p, 1): drawn unplaced, lit where world puts it
    # a port's rasteriser (no GLSL shader can make these: shaders/mistakes/ has no folder for them)
    provoking_first: bool = False  # flat shading from the first vertex (Direct3D's, Vulkan's default)
    # where pixels are sampled, off their centres, in px of window coordinates (y up): (-0.5, -0.5) is at integer
    # window coordinates (x, y), Direct3D 9's convention; (-0.5, 0.5) a ray caster's (col, row) from the top left
    sample_offset: tuple[float, float] = (0.0, 0.0)
    filter_swapped: bool = False  # the texture filtered with the other filter (nearest for linear, and back)
    wrap_swapped: bool = False  # the texture wrapped the other way (clamp to edge for repeat, and back)
    output_8bit: bool = False  # the output rounded to 8 bits (an 8-bit framebuffer read back as floats)
    image_transposed: bool = False  # rows and columns swapped (a square image: another shape is an error already)
    graded: bool = True  # False: named for a port only (a student's render never shows it, and its fix is a port's)
    # admissible ways whose image equals the lab's but whose own rounding is wider: (scene, exact) -> (H, W, 3)
    extra_tolerance: Callable[[Scene, Expectation], np.ndarray] | None = None

    @property
    def shifts_samples(self) -> bool:
        """Whether pixels are sampled off their centres."""
        return self.sample_offset != (0.0, 0.0)

    @property
    def in_glsl(self) -> bool:
        """Whether a GLSL shader can make this mistake (then shaders/mistakes/ID holds one)."""
        return not (self.provoking_first or self.shifts_samples or self.filter_swapped or self.wrap_swapped
                    or self.output_8bit or self.image_transposed or self.texels_srgb_decoded
                    or self.uv_change == "half-texel")  # fmt: skip

    @property
    def in_texture_stage(self) -> bool:
        """Whether this is a mistake of the texture's lookup alone (``no-texture``, a uv changed, the filter, the
        wrap, the texels' decoding), which spoils no lighting term."""
        return self.terms == () and bool(not self.texture or self.uv_change or self.filter_swapped
                                         or self.wrap_swapped or self.texels_srgb_decoded)  # fmt: skip

    @property
    def light_kind_only(self) -> str | None:
        """The light kind whose cases alone this changes (its image is the lab's under the other), or None."""
        if (self.light_direction_sign != -1.0 or not self.light_direction_normalize or self.light_direction_world
                or self.specular_point_light or self.guard_point_light or self.point_light_always
                or self.light_direction_as_position):  # fmt: skip
            return "directional"
        point = (self.light_vector_sign != 1.0 or not self.light_vector_normalize or self.light_from_origin
                 or self.light_world or self.light_from_eye)  # fmt: skip
        return "point" if point else None


MISTAKES = [
    Variant("no-lighting", "no lighting at all: the texture only", "compute ambient + diffuse + specular and multiply the texture by it", lighting=False),
    Variant("missing-ambient", "the ambient term is missing", "add the ambient term La * Ka", ambient=False, terms=('ambient',)),
    # a teacher reviewer's Gouraud shader with it was told only "the ambient term is wrong"
    # where nothing but the background lies behind them, the same as those fragments discarded (diagnose_discarded
    # tells the two apart where the far side shows through)
    Variant("ambient-inside-guard", "the ambient term is added inside the ndl > 0 test (or the fragments there are "
            "discarded): where the light does not reach, the surface gets no light at all", "add the ambient term "
            "La * Ka everywhere, outside the ndl > 0 test (only the highlight is guarded), and discard nothing",
            ambient_guarded=True, terms=('ambient',)),
    Variant("missing-diffuse", "the diffuse term is missing", "add the diffuse term Ld * Kd * clamp(dot(l, n), 0, 1)", diffuse=False, terms=('diffuse',)),
    Variant("missing-specular", "the specular term is missing", "add the specular term Ls * Ks * pow(clamp(dot(e, r), 0, 1), specular_power)", specular=False, terms=('specular',)),
    Variant("no-diffuse-clamp", "dot(l, n) is not clamped: light from behind darkens the surface", "clamp the diffuse factor: clamp(dot(l, n), 0, 1)", diffuse_clamp=False, terms=('diffuse',)),
    Variant("no-ndl-guard", "a light behind the surface still makes a highlight", "add no specular light where dot(l, n) <= 0", ndl_guard=False, terms=('specular',)),
    Variant("no-specular-clamp", "dot(e, r) is not clamped before pow", "clamp before pow: pow(clamp(dot(e, r), 0, 1), specular_power)", specular_clamp=False, terms=('specular',)),
    Variant("normal-not-normalized", "the interpolated normal is not re-normalised", "normalize the normal in the fragment shader", renormalize=False, terms=('diffuse', 'specular')),
    # a teacher reviewer's student, who had learnt the derivative normal for flat shading
    Variant("phong-face-normal", "the Phong shader lights with the face normal, normalize(cross(dFdx(p), dFdy(p))): every triangle is lit as a plane, faceted", "light with the interpolated vertex normal, normalize(vs_out_norm): Phong shading interpolates the normal across the triangle", face_normal=True, terms=('diffuse', 'specular')),
    Variant("vertex-normal-not-normalized", "the vertex shader lights with the transformed normal unnormalised",
            "normalize((worldIT * vec4(vs_in_norm, 0)).xyz) before lighting", lit_normal_normalize=False,
            terms=('diffuse', 'specular')),
    # a teacher reviewer's normalize(vs_out_norm) in one term and the raw vs_out_norm in the other
    Variant("normal-not-normalized-specular", "the highlight reflects about the interpolated normal unnormalised "
            "(the diffuse term normalises it)", "normalise the interpolated normal once and use it in every term: "
            "n = normalize(vs_out_norm), r = reflect(-toLight, n)", unnormalized_in="specular", terms=('specular',)),
    Variant("normal-not-normalized-diffuse", "the diffuse term takes the interpolated normal unnormalised (the "
            "highlight normalises it)", "normalise the interpolated normal once and use it in every term: "
            "n = normalize(vs_out_norm), ndl = dot(toLight, n)", unnormalized_in="diffuse",
            terms=('diffuse',)),
    # a teacher reviewer's: unit vectors per vertex interpolate to shorter, turned ones (unnormalised ones would not)
    Variant("vectors-normalized-per-vertex", "the light and view vectors are normalised in the vertex shader and "
            "interpolated: the interpolation of unit vectors is not the unit vector of the interpolated position",
            "hand on the position (or the unnormalised light_pos - position and eye_pos - position, which interpolate "
            "exactly) and normalise per fragment", vectors_per_vertex=True, terms=('diffuse', 'specular')),
    Variant("normal-world-matrix", "normals go through world instead of inverse(transpose(world))", "transform normals with worldIT = inverse(transpose(world))", normal_through="world", terms=('diffuse', 'specular')),
    Variant("normal-not-transformed", "the normal is used as the vertex gives it, in model space",
            "transform the normal to world space: (worldIT * vec4(vs_in_norm, 0)).xyz", normal_through="model",
            terms=('diffuse', 'specular')),
    # a teacher reviewer's student: the normal through the matrix that places the vertices, into clip space
    Variant("normal-through-mvp", "the normal goes through MVP, into clip space, like the position",
            "transform the normal to world space, where the light and the eye are: (worldIT * vec4(vs_in_norm, 0)).xyz",
            normal_through="mvp", terms=('diffuse', 'specular')),
    # a teacher reviewer's inverse(mat3(world)) * n: told only "the diffuse and specular terms are wrong"
    Variant("normal-inverse-not-transposed", "the normal goes through inverse(world), not its transpose: right for "
            "a scale alone, while a rotation turns the normal the other way", "transform normals with "
            "transpose(inverse(world)), the harness's worldIT: (worldIT * vec4(vs_in_norm, 0)).xyz",
            normal_through="world_inverse", terms=('diffuse', 'specular')),
    Variant("normal-translated", "the normal goes through world with w = 1 and picks up the translation", "transform the normal as a direction: (worldIT * vec4(n, 0)).xyz", normal_through="world_w1", terms=('diffuse', 'specular')),
    # a teacher reviewer's reflect(normal, -toLight): told only that the specular term is wrong
    Variant("reflect-arguments-swapped", "the reflection's arguments are swapped, reflect(n, -l): the normal is reflected about the light vector", "reflect(I, N) takes the incident direction first and the normal second: r = reflect(-toLight, normal)", reflect_swapped=True, terms=('specular',)),
    Variant("reflect-sign", "the reflection is reflect(l, n)", "reflect the incoming direction: r = reflect(-l, n)", reflect_incident_sign=1.0, terms=('specular',)),
    Variant("view-vector-sign", "the view vector points from the eye to the surface", "e = normalize(eye_pos - position), from the surface to the eye", view_sign=-1.0, terms=('specular',)),
    Variant("blinn-phong", "Blinn-Phong's half vector instead of the reflection vector", "use the reflection vector r = reflect(-l, n) and dot(e, r), not the half vector", blinn=True, terms=('specular',)),
    # the exponent tutorials give Blinn-Phong to match Phong's highlight (a teacher reviewer's student)
    Variant("blinn-phong-4x", "Blinn-Phong's half vector with 4 times the exponent instead of the reflection vector", "use the reflection vector r = reflect(-l, n) and pow(clamp(dot(e, r), 0, 1), specular_power), not the half vector with a larger exponent", blinn=True, blinn_power_scale=4.0, terms=('specular',)),
    Variant("vertex-lighting", "lighting is computed per vertex (Gouraud) where per-pixel lighting is asked", "compute the lighting in the fragment shader from interpolated position and normal", per_vertex=True,
            terms=('diffuse', 'specular')),  # the ambient term is constant: per vertex is per pixel
    Variant("no-texture", "the texture is not multiplied in", "multiply the lighting by texture(texImage, uv)", texture=False, terms=()),
    Variant("srgb-output", "the output is gamma-encoded", "write linear values: no pow(colour, 1/2.2)", srgb="gamma", terms=()),
    Variant("srgb-curve-output", "the output is encoded with the sRGB curve (an sRGB framebuffer, or a port's "
            "display transform)", "write linear values: no sRGB encoding of the output", srgb="curve", terms=()),
    # a teacher reviewer's student reused gl_Position's product: told only that the light vector is off
    Variant("position-clip-space", "the position handed to the lighting is in clip space, (MVP * vec4(vs_in_pos, "
            "1)).xyz, like gl_Position", "pass the world position: (world * vec4(vs_in_pos, 1)).xyz; MVP's is "
            "for gl_Position only", clip_position=True, terms=('diffuse', 'specular')),
    # a teacher reviewer's vec4(p, 1) * world: told only that the diffuse and specular terms are wrong
    Variant("world-position-transposed", "the world position is vec4(vs_in_pos, 1) * world, the vector times the "
            "matrix: the transpose of world, which turns the other way and drops the translation",
            "multiply matrix * vector: (world * vec4(vs_in_pos, 1)).xyz", world_transposed=True,
            terms=('diffuse', 'specular')),
    # a teacher reviewer's: told only that two terms are wrong
    Variant("position-w0", "the world position is taken with w = 0, (world * vec4(vs_in_pos, 0)).xyz: without the world's translation", "a position has w = 1: (world * vec4(vs_in_pos, 1)).xyz (a direction, such as the normal, has w = 0)", world_translation=False, terms=('diffuse', 'specular')),
    # a teacher reviewer's was named position-w0, which gives the same image where world has no scale
    Variant("position-through-normal-matrix", "the world position goes through the normal matrix, (worldIT * "
            "vec4(vs_in_pos, 1)).xyz: the inverse transpose turns it as world does only where world does not scale, "
            "and leaves out the translation", "positions go through world: (world * vec4(vs_in_pos, 1)).xyz; "
            "worldIT is for normals", position_through_normal_matrix=True, terms=("diffuse", "specular")),
    Variant("model-space-position", "positions are used in model space", "pass the world position: (world * vec4(vs_in_pos, 1)).xyz", world_position=False, terms=('diffuse', 'specular')),
    # a teacher reviewer's, one of the lab's commonest slips; it had been told normal-inward, with advice on dFdx
    Variant("light-vector-sign", "the point light's vector points from the light to the surface, normalize(position - light_pos)", "the light vector points from the surface to the light: toLight = normalize(light_pos - position)", light_vector_sign=-1.0, terms=('diffuse', 'specular')),
    Variant("light-direction-sign", "the directional light is taken to point at the light", "light_dir is the direction the light travels: toLight = -normalize(light_dir)", light_direction_sign=1.0, terms=('diffuse', 'specular')),
    # a teacher reviewer's: named light-direction-sign, and on six cases told to make the normal point out
    Variant("light-direction-as-position", "the directional light's direction is taken for a light's position: "
            "toLight = normalize(light_dir - position)", "light_dir is the direction the light travels, the same at "
            "every point: toLight = -normalize(light_dir)", light_direction_as_position=True,
            terms=('diffuse', 'specular')),
    Variant("light-direction-not-normalized", "the directional light's direction is used without normalising it",
            "normalise the direction: toLight = -normalize(light_dir)", light_direction_normalize=False,
            terms=('diffuse', 'specular')),
    Variant("light-vector-not-normalized", "the point light's vector light_pos - position is used without normalising it",
            "normalise the light vector: toLight = normalize(light_pos - position)", light_vector_normalize=False,
            terms=('diffuse', 'specular')),
    # plausible slips a teacher would expect: vectors from the origin, the guard on the attribute as it comes in
    # a teacher reviewer's light_pos - eye_pos was named light-vector-sign, whose fix leaves the eye in the formula
    Variant("light-vector-from-eye", "the point light's vector is taken from the eye, normalize(light_pos - eye_pos), "
            "not from the point lit: the same at every pixel", "toLight = normalize(light_pos - position), from the "
            "surface point the fragment lights (vs_out_pos)", light_from_eye=True, terms=('diffuse', 'specular')),
    Variant("light-vector-from-origin", "the point light's vector is normalize(light_pos), the light's position "
            "taken for a direction from the origin, not light_pos - position", "the light vector runs from the "
            "surface to the light: toLight = normalize(light_pos - position)", light_from_origin=True,
            terms=('diffuse', 'specular')),
    Variant("view-vector-from-origin", "the view vector is normalize(eye_pos), the eye's position taken for a "
            "direction from the origin, not eye_pos - position", "the view vector runs from the surface to the eye: "
            "e = normalize(eye_pos - position)", view_from_origin=True, terms=('specular',)),
    Variant("ndl-guard-model-normal", "the highlight's ndl > 0 guard is taken on the untransformed normal "
            "(dot(toLight, vs_in_norm)), while the lighting uses the world-space one: a turned object loses its "
            "highlight where the two disagree", "take the guard on the normal the lighting uses: ndl = dot(toLight, "
            "normal) with normal = normalize((worldIT * vec4(vs_in_norm, 0)).xyz)", guard_model_normal=True,
            terms=('specular',)),
    # a teacher reviewer's: the directional light added to the diffuse term only, its highlight toward the origin
    Variant("specular-point-light-only", "the highlight reflects the point light's vector, normalize(light_pos - "
            "position), whatever the light: under a directional light (light_pos is (0, 0, 0)) it comes from the "
            "origin", "reflect the light vector the diffuse term uses: r = reflect(-toLight, n), with toLight = "
            "-normalize(light_dir) for a directional light", specular_point_light=True, terms=('specular',)),
    Variant("reflect-light-not-normalized", "the light vector reflected for the highlight is not normalised "
            "(light_pos - position, or -light_dir)", "reflect the normalised light vector: r = reflect(-toLight, n) "
            "with toLight = normalize(light_pos - position)", reflect_light_normalize=False, terms=('specular',)),
    # a teacher reviewer's student: the translation column of the view matrix is not the camera's position
    # a teacher reviewer's, named specular-point-light-only, whose fix the student's reflection already had
    Variant("guard-point-light-only", "the highlight's ndl > 0 guard takes the point light's vector, "
            "normalize(light_pos - position), whatever the light: under a directional light (light_pos is (0, 0, 0)) "
            "it tests a light at the origin", "guard with the ndl of the case's light, the one the diffuse term uses",
            guard_point_light=True, terms=('specular',)),
    # a teacher reviewer's, told to look at the directional light's vector, which was the lab's
    Variant("point-light-always", "the point light's diffuse and specular light are added whatever the light: under "
            "a directional light (light_pos is (0, 0, 0)) a second light shines from the origin",
            "light with one light, the case's: the point light only where light_dir is (0, 0, 0)",
            point_light_always=True, terms=('diffuse', 'specular')),
    Variant("eye-from-view-matrix", "the eye position is taken from the view matrix's translation, view[3].xyz, "
            "which is -R * eye (the world origin seen from the camera), not the eye",
            "use eye_pos, the eye's world position (the eye is inverse(view)[3].xyz, not view[3].xyz)",
            eye_from_view=True, terms=('specular',)),
    # a teacher reviewer's flat shader: normalize(cross(dFdy(p), dFdx(p))), the operands the other way round
    Variant("normal-inward", "the normal points into the surface: lit from behind, dark where the light falls",
            "make the normal point out of the surface (a face normal from derivatives is "
            "normalize(cross(dFdx(p), dFdy(p))); the other operand order points in)", normal_sign=-1.0,
            terms=('diffuse', 'specular')),
    Variant("view-vector-not-normalized", "the view vector eye_pos - position is used without normalising it",
            "normalise the view vector: e = normalize(eye_pos - position)", view_normalize=False, terms=('specular',)),
    Variant("light-position-world", "the light position goes through world, like the object's vertices",
            "light_pos is already in world space: use it as it is", light_world=True, terms=('diffuse', 'specular')),
    # a teacher reviewer's, told on single cases a wrong guard, a wrong reflection or the power of the product
    Variant("eye-position-world", "the eye position goes through world, like the object's vertices",
            "eye_pos is already in world space: use it as it is, e = normalize(eye_pos - position)", eye_world=True,
            terms=('specular',)),
    # a teacher reviewer's student; under a rotation alone its image is normal-not-transformed's, named together
    Variant("light-direction-world", "the light direction goes through world, like a normal",
            "light_dir is already in world space: use it as it is, toLight = -normalize(light_dir)",
            light_direction_world=True, terms=('diffuse', 'specular')),
    Variant("diffuse-abs", "the diffuse factor is abs(dot(l, n)): light from behind lights the surface",
            "clamp the diffuse factor: clamp(dot(l, n), 0, 1), not abs (where only faces seen from behind differ: "
            "light them with the normal the mesh gives, not one turned towards the eye by gl_FrontFacing or taken "
            "from dFdx and dFdy)", diffuse_abs=True, terms=('diffuse',)),
    # a teacher reviewer's: told only "the diffuse term is wrong"
    # a teacher reviewer's toon shader, told on the planes it saturates to normalise the light vector
    Variant("diffuse-step", "the diffuse factor is step(0, dot(l, n)): 1 wherever the light reaches, the cosine lost",
            "the diffuse factor is the cosine, clamp(dot(l, n), 0, 1)", diffuse_step=True, terms=('diffuse',)),
    Variant("half-lambert", "the diffuse factor is half-Lambert's 0.5 dot(l, n) + 0.5 (wrap lighting): the side "
            "away from the light is lit too", "the lab's diffuse factor is clamp(dot(l, n), 0, 1)", half_lambert=True,
            terms=('diffuse',)),
    # a teacher reviewer's: told only "the specular term is wrong"
    Variant("reflection-plus-l", "the reflection is written 2 dot(n, l) n + l: reflecting l about n is "
            "2 dot(n, l) n - l", "r = reflect(-l, n), which is 2 dot(n, l) n - l", reflect_plus_light=True,
            terms=('specular',)),
    # a teacher reviewer's: told only that the specular term is wrong
    Variant("specular-against-normal", "the highlight's cosine is dot(e, normal), the view against the normal, not "
            "against the reflected light vector: the highlight stays where the surface faces the eye",
            "si = pow(clamp(dot(e, r), 0.0, 1.0), specular_power) with r = reflect(-toLight, normal)",
            specular_against_normal=True, terms=('specular',)),
    # a teacher reviewer's: a highlight (Ls Ks)^s times too weak, named reflect-arguments-swapped, whose fix it had
    Variant("specular-power-of-product", "the power is taken of the whole specular product, pow(Ls * Ks * dot(e, r), "
            "specular_power), not of the cosine alone: the coefficients are raised to the power too",
            "specular = Ls * Ks * pow(clamp(dot(e, r), 0.0, 1.0), specular_power)", power_of_product=True,
            terms=('specular',)),
    # a case reviewer's port: a second highlight where the view looks away from the reflection, at the outline
    Variant("specular-abs", "the specular base is abs(dot(e, r)): a second highlight where e and r point apart",
            "clamp the base: pow(clamp(dot(e, r), 0, 1), specular_power), not abs", specular_abs=True,
            terms=('specular',)),
    # a teacher reviewer's: told of case 09 alone that the ambient light is La * Ks
    Variant("ka-ks-swapped", "Ka and Ks are swapped: Ks in the ambient term, Ka in the specular one",
            "ambient = La * Ka and specular = Ls * Ks * si", swap_ka_ks=True, terms=('ambient', 'specular')),
    Variant("kd-ks-swapped", "Kd and Ks are swapped: Ks in the diffuse term, Kd in the specular one",
            "diffuse = Ld * Kd * di and specular = Ls * Ks * si", swap_kd_ks=True, terms=('diffuse', 'specular')),
    Variant("ambient-not-textured", "the texture multiplies the diffuse and specular light but not the ambient",
            "multiply the whole lighting by the texel: (ambient + diffuse + specular) * texture(texImage, uv)",
            texture_ambient=False, terms=('ambient',)),
    Variant("specular-not-textured", "the texture multiplies the ambient and diffuse light but not the specular",
            "multiply the whole lighting by the texel: (ambient + diffuse + specular) * texture(texImage, uv)",
            texture_specular=False, terms=('specular',)),
    Variant("texture-diffuse-only", "the texture multiplies the diffuse light only, as a diffuse map would",
            "multiply the whole lighting by the texel: (ambient + diffuse + specular) * texture(texImage, uv)",
            texture_ambient=False, texture_specular=False, terms=('ambient', 'specular')),
    # a teacher reviewer's student; case 13 is there to catch it, and was told "no lighting: the texture only"
    Variant("texture-added", "the texture is added to the lighting instead of multiplying it",
            "multiply the lighting by the texel: (ambient + diffuse + specular) * texture(texImage, uv), not +",
            texture_added=True, terms=()),
    Variant("lighting-clamped-before-texture", "the lighting is clamped to 1 before the texture multiplies it",
            "multiply first, then let the output clamp: (ambient + diffuse + specular) * texture(texImage, uv), no "
            "clamp (or min) of the lighting sum", lighting_clamp=True, terms=()),
    # a teacher reviewer's: told only that the specular term is wrong
    Variant("gouraud-specular-power-per-fragment", "the Gouraud shaders interpolate the highlight's cosine, "
            "dot(e, r), and take its power in the fragment shader: a power of the interpolated cosine, not the "
            "interpolated power", "in the Gouraud shaders, compute the whole specular term, Ls * Ks * pow(clamp(dot(e, "
            "r), 0, 1), specular_power), in the vertex shader and interpolate the lighting",
            specular_cosine_interpolated=True, terms=('specular',)),
    # a teacher reviewer's min(vs_out_light, 1) in gouraud.frag was told that the texture differs: the clamp of the
    # interpolated lighting differs from the vertices' clamped where a triangle's vertices lie either side of 1
    Variant("gouraud-light-clamped-per-fragment", "the Gouraud fragment shader clamps the interpolated lighting to 1 "
            "before the texture multiplies it", "multiply first, then let the output clamp: vec4(vs_out_light, 1) * "
            "texture(texImage, uv), no clamp (or min) of vs_out_light", lighting_clamp_per_fragment=True, terms=()),
    Variant("gouraud-per-pixel", "the Gouraud program lights per pixel (it is the Phong program)",
            "in the Gouraud shaders, evaluate the model in the vertex shader and interpolate the colour",
            per_pixel=True, terms=('diffuse', 'specular')),
    Variant("flat-interpolated", "the flat shaders' lighting varies inside each triangle (interpolated without "
            "the flat qualifier, or lit per fragment)", "light once per triangle: compute the lighting in the vertex "
            "shader and declare its varying flat in both shaders (flat out vec3 ... / flat in vec3 ...), so that the whole triangle takes "
            "its last (provoking) vertex's colour (a face normal from dFdx/dFdy lit per fragment still varies)",
            flat_interpolated=True, terms=()),
    # a teacher reviewer's: told only that two terms are wrong, and to compare the formula with Phong's
    Variant("gouraud-flat-qualifier", "the Gouraud shaders' lighting varying is declared flat: each triangle takes "
            "its last (provoking) vertex's colour", "drop the flat qualifier from the Gouraud shaders' lighting "
            "varying (out vec3 ... / in vec3 ...): Gouraud shading interpolates the colour across the triangle",
            gouraud_flat=True, terms=()),
    # a teacher reviewer's student: noperspective on every varying, which only a scene seen in perspective shows
    Variant("noperspective-varyings", "the varyings are declared noperspective: they are interpolated linearly on "
            "the screen, not perspective-correctly", "remove the noperspective qualifier from the in and out "
            "variables: OpenGL's default (smooth) interpolation is perspective-correct", noperspective=True, terms=()),
    Variant("image-mirrored", "the image is mirrored left to right", "do not negate x of gl_Position; check the "
            "projection and the handedness (OpenGL's camera looks down -z, with +x to the right)", mirrored=True, terms=()),
    # a teacher reviewer's gl_Position.z = -gl_Position.z, a port reviewer's GL_GREATER: had been named
    # normal-through-mvp and normal-inward (with advice about dFdx), or nothing
    Variant("depth-reversed", "the depth test keeps the farthest fragment: the object shows its far side, seen "
            "through the near one (z of gl_Position negated, or a depth test other than LESS)",
            "leave gl_Position as MVP * vec4(vs_in_pos, 1) gives it, and test depth with LESS (the nearest "
            "fragment is kept)", depth_reversed=True, terms=()),
    Variant("texture-v-flipped", "the texture is upside down: v is flipped", "use the texture coordinate as the "
            "vertex gives it: uv, not (u, 1 - v) (texel row 0 is v = 0)", uv_change="v-flipped", terms=()),
    # a teacher reviewer's 1 - uv had scored 100 % (every checker looked the same turned) and (1 - u, v) was told
    # v-flipped: cases 30-32's texture is a ramp in u and v
    Variant("texture-u-flipped", "the texture is mirrored: u is flipped", "use the texture coordinate as the vertex "
            "gives it: uv, not (1 - u, v)", uv_change="u-flipped", terms=()),
    Variant("texture-turned", "the texture is turned by 180 degrees: both u and v are flipped", "use the texture "
            "coordinate as the vertex gives it: uv, not 1 - uv", uv_change="turned", terms=()),
    Variant("texture-uv-swapped", "u and v are swapped", "use the texture coordinate as the vertex gives it: uv, "
            "not uv.yx", uv_change="swapped", terms=()),
    Variant("image-flipped", "the image is upside down", "do not negate y of gl_Position; check the projection (a port: row 0 of the image is the top row, and a PFM file stores the bottom row first)", flipped=True, terms=()),
    Variant("provoking-first", "flat shading takes the first vertex of each triangle, not the last",
            "flat shading uses the last (provoking) vertex, as OpenGL does: pass its lighting, or set the provoking "
            "vertex to the last", provoking_first=True, terms=('diffuse', 'specular')),
    Variant("half-pixel-shift", "pixels are sampled at integer window coordinates, half a pixel off their centres",
            "sample at pixel centres (x + 0.5, y + 0.5), as OpenGL does", sample_offset=(-0.5, -0.5), terms=()),
    # a port engineer's ray caster: rays through (col, row), y down, or x alone off
    Variant("half-pixel-shift-top-left", "pixels are sampled at their top-left corners, (col, row) with row 0 at "
            "the top, half a pixel off their centres", "sample at pixel centres: (col + 0.5, row + 0.5) in image "
            "coordinates, (x + 0.5, y + 0.5) in window ones", sample_offset=(-0.5, 0.5), terms=(), graded=False),
    Variant("half-pixel-shift-x", "pixels are sampled half a pixel off their centres in x alone",
            "sample at pixel centres, x + 0.5 as well as y + 0.5", sample_offset=(-0.5, 0.0), terms=(), graded=False),
    # a port reviewer's window y half a pixel up: 19 of 24 cases told "outline", 2 half-pixel-shift (both axes)
    Variant("half-pixel-shift-y", "pixels are sampled half a pixel off their centres in y alone",
            "sample at pixel centres, y + 0.5 as well as x + 0.5", sample_offset=(0.0, -0.5), terms=(), graded=False),
    # a port reviewer's read-back slip, img[H - y] for img[H - 1 - y]: had been told "outline" (vertex placement)
    *(Variant(f"image-one-{name}", f"the whole image is moved by one pixel, {way} (an index off by one where the image "
              "is read back or flipped, such as row H - y for H - 1 - y)", "index the image exactly: row 0 at the top, "
              "a flipped read-back's row r is H - 1 - r, its column c is c; rays through (col + 0.5, row + 0.5)",
              sample_offset=offset, terms=(), graded=False)
      for name, way, offset in (("row-down", "down a row", (0.0, 1.0)), ("row-up", "up a row", (0.0, -1.0)),
                                ("column-right", "right a column", (-1.0, 0.0)),
                                ("column-left", "left a column", (1.0, 0.0)))),
    Variant("channels-swapped", "the colour channels come out in the other order (blue, green, red)",
            "write red, green, blue in that order (an image made with OpenCV is BGR: convert it)",
            channels_reversed=True, terms=()),
    Variant("image-transposed", "the image is transposed: its rows are the expected columns",
            "index the image [row, col], row 0 at the top (a NumPy image is (height, width, 3))",
            image_transposed=True, terms=(), graded=False),
    Variant("texture-wrap-swapped", "the texture is wrapped the other way (repeat for clamp, or clamp for repeat)",
            "wrap as the case says (texture.wrap): repeat is GL_REPEAT, clamp is GL_CLAMP_TO_EDGE (a shader samples "
            "texture(texImage, uv) with the uv as given: no fract() or clamp() of it)",
            wrap_swapped=True, terms=()),
    Variant("texture-filter-swapped", "the texture is filtered with the other filter (nearest for linear, or "
            "linear for nearest)", "filter as the case says (texture.filter): GL_NEAREST or GL_LINEAR, no mipmaps; a shader samples "
            "with texture(texImage, uv), neither texelFetch (one texel, unfiltered) nor a uv rounded to texel "
            "centres, (floor(uv * size) + 0.5) / size (nearest by hand: a teacher reviewer's)",
            filter_swapped=True, terms=()),
    # a port reviewer's two texture slips, undiagnosed: an sRGB texture format, and bilinear weights from u W
    Variant("texture-srgb-decoded", "the texels are decoded from sRGB (an sRGB texture format holding the case's "
            "linear texels)", "upload the texels as linear values (GL_RGBA32F or GL_RGBA8, not GL_SRGB8_ALPHA8): the "
            "case's texels are linear already", texels_srgb_decoded=True, terms=(), graded=False),
    Variant("texture-half-texel", "linear filtering weighs the texels from u W instead of u W - 0.5: the texture "
            "is moved by half a texel", "filter as GL_LINEAR does: x = u W - 0.5, texels floor(x) and floor(x) + 1, "
            "weight fract(x) (texel centres at (i + 0.5) / W)", uv_change="half-texel", terms=(), graded=False),
    Variant("output-8bit", "the output is rounded to 8 bits (an 8-bit framebuffer or image, written out as floats)",
            "render into a float framebuffer and write the float values: 8 bits cannot hold the precision judged",
            output_8bit=True, terms=()),
    # a teacher reviewer's: the outline, where the world moves or scales the object; where it only turns it, the
    # ambient, diffuse and specular terms all wrong (the outline is the same), and the ambient item charged
    Variant("gl-position-without-world", "gl_Position leaves out the world matrix, proj * view * vec4(vs_in_pos, 1): "
            "the object is drawn where the model places it and lit where the world matrix does",
            "gl_Position = MVP * vec4(vs_in_pos, 1) (or proj * view * world * ...), the world transform the lit "
            "position takes", placed_without_world=True, terms=()),
    Variant("matrix-transposed", "the transpose of MVP is applied (vector * matrix)", "multiply matrix * vector: MVP * vec4(vs_in_pos, 1)", transposed_mvp=True, terms=()),
]  # fmt: skip

def _highlight_bound(x: np.ndarray, ndl: np.ndarray, x_moved: np.ndarray, ndl_moved: np.ndarray, s: float) -> np.ndarray:
    """How far the guarded highlight ``pow(x, s)`` (0 where ``ndl <= 0``) may move where ``x = dot(e, r)`` moves by
    up to ``x_moved`` and ``ndl`` by up to ``ndl_moved``: to ``pow(x + x_moved, s)`` where the light is in front,
    the whole of it where the guard may flip, nothing where the light is firmly behind (no highlight either way)."""
    spec = np.power(np.minimum(x + x_moved, 1.0), s) - np.where(ndl > ndl_moved, np.power(x, s), 0.0)
    return np.where(ndl >= -ndl_moved, spec, 0.0)


def derivative_normal_tolerance(scene: Scene, exact: Expectation) -> np.ndarray:
    """What flat shading's face normal costs when a shader takes it per pixel as ``normalize(cross(dFdx(p),
    dFdy(p)))`` (lighting still at the provoking vertex): the same value as the lab's in exact arithmetic.

    ``a = dFdx(p)`` is the difference of two fragments' interpolated positions, each off by
    ``(4u + eps_interp) |P|_max`` (:func:`reference_impl.tolerance.interpolation_error`; ``P`` the triangle's
    corners), plus the subtraction's ``u |a|``: ``|da| <= (9u + 2 eps_interp) |P|_max``, and ``db`` alike.
    A pixel step moves across the surface by at least ``w / f`` (``w`` the fragment's view depth, ``f``
    the focal length in pixels) and ``|a x b| >= |a| |b| cos(psi)`` shrinks with the same ``cos(psi)`` that
    stretches the longer of the two, so the normal turns by at most ``(|da| + |db|) f / w`` (times 1.5 for rays
    off the axis). The colour then moves by ``Ld Kd dn`` (diffuse) and by ``Ls Ks`` times what ``pow`` does over
    ``x = dot(e, r)`` moved by ``4 dn``; where ``|dot(l, n)| <= dn`` the ``ndl > 0`` guard may flip and the whole
    specular term may come or go. The texture multiplies it (at most its brightest texel). A teacher's student
    wrote this; llvmpipe's colours were 2-5 times the lab's tolerance off, 1e-4 at most.
    """
    from reference_impl.shading import vertex_shader
    from reference_impl.tolerance import U, interpolation_error

    H, W = scene.camera.height, scene.camera.width
    widen = np.zeros((H * W, 3))
    r = exact.raster
    if scene.shading != "flat" or r is None or not len(r.pix):
        return widen.reshape(H, W, 3)
    mesh = drawn_mesh(scene)
    world_space = vertex_shader(mesh, scene.world)
    corners = world_space.vs_out_pos[mesh.triangles[r.tri]]  # (N, 3, 3) world space
    magnitude = np.linalg.norm(corners, axis=2).max(axis=1)
    clip_w = clip_positions(scene)[:, 3]
    w = np.maximum(np.einsum("nj,nj->n", r.bary, clip_w[mesh.triangles[r.tri]]), scene.camera.near)
    focal = H / (2 * np.tan(np.radians(scene.camera.fov_y) / 2))
    step = (9 * U + 2 * interpolation_error(r.inv_w_slope, W, H)) * magnitude
    dn = np.minimum(1.5 * 2 * step * focal / w, 2.0)
    # the model at the provoking vertex, with the face normal (the unwelded mesh carries it)
    p = corners[:, 2]
    n = normalize(world_space.vs_out_norm[mesh.triangles[r.tri, 2]])
    light, m = scene.light, scene.material
    l, e = _unit_vectors(scene, p)
    ndl = np.sum(l * n, axis=1)
    x = np.clip(np.sum(e * reflect(-l, n), axis=1), 0.0, 1.0)
    s = m.specular_power
    spec = _highlight_bound(x, ndl, 4 * dn, dn, s)
    brightest = 1.0 if scene.texture.is_white else float(np.max(scene.texture.texels))
    widen[r.pix] = brightest * (np.asarray(light.Ld) * m.Kd * dn[:, None] + np.asarray(light.Ls) * m.Ks * spec[:, None])
    return widen.reshape(H, W, 3)


def view_space_tolerance(scene: Scene, exact: Expectation) -> np.ndarray:
    """What lighting a point light in view space costs beyond the lab's rounding: ``l = normalize((view *
    vec4(light_pos, 1)).xyz - p_view)`` is the lab's ``light_pos - p`` turned by the view matrix, but a difference
    of two points each as far from the origin as the eye ``c`` is.

    ``view * x`` of a world point is ``R x + t`` with unit rows and ``|t| = |c|``: the translation adds about
    ``3 sqrt(3) u |c|`` to each of ``q_view`` and ``p_view`` (the lab's world-space ``q - p`` has the rest), and
    interpolating ``p_view`` adds ``eps_interp |c|``: ``delta = (11 u + eps_interp) |c|``, which turns the light
    vector by ``dl = delta / |q - p|``. The eye vector ``normalize(-p_view)`` and the normal keep their relative
    rounding. The colour moves by ``Ld Kd dl`` (diffuse, none where ``dot(l, n) < -dl`` clamps it to 0 either way)
    and by ``Ls Ks`` times what ``pow`` does over ``x = dot(e, r)`` moved by ``2 dl`` where the light is in front
    (``dot(l, n) > dl``); where ``|dot(l, n)| <= dl`` the guard may flip and the highlight come or go. Taken where the shading mode lights: at the fragment (Phong), at
    its triangle's corners (Gouraud, the largest), at the provoking corner (flat). A case reviewer's eye 3 000 away
    from a unit sphere (fov 0.01) failed the view-space shaders by up to 11 times the lab's tolerance on 69 % of the
    pixels (1.8e-4 in the diffuse light; this bound is about twice that).
    """
    from reference_impl.shading import vertex_shader
    from reference_impl.tolerance import U, interpolation_error

    H, W = scene.camera.height, scene.camera.width
    widen = np.zeros((H * W, 3))
    r = exact.raster
    if scene.light.kind != "point" or r is None or not len(r.pix):
        return widen.reshape(H, W, 3)
    mesh = drawn_mesh(scene)
    world_space = vertex_shader(mesh, scene.world)
    corners, normals = (a[mesh.triangles[r.tri]] for a in (world_space.vs_out_pos, world_space.vs_out_norm))
    if scene.shading == "phong":
        lit = [(np.einsum("nj,njk->nk", r.bary, corners), normalize(np.einsum("nj,njk->nk", r.bary, normals)))]
    else:
        lit = [(corners[:, k], normalize(normals[:, k])) for k in ((2,) if scene.shading == "flat" else range(3))]
    delta = (11 * U + interpolation_error(r.inv_w_slope, W, H)) * np.linalg.norm(scene.camera.eye)
    light, m = scene.light, scene.material
    worst = np.zeros((len(r.pix), 3))
    for p, n in lit:
        dl = np.minimum(delta / np.maximum(np.linalg.norm(np.asarray(light.position, float) - p, axis=1), 1e-30), 2.0)
        l, e = _unit_vectors(scene, p)
        ndl = np.sum(l * n, axis=1)
        bound = np.asarray(light.Ld) * m.Kd * np.where(ndl >= -dl, dl, 0.0)[:, None]  # clamped at 0 behind
        if np.any(m.Ks):
            x = np.clip(np.sum(e * reflect(-l, n), axis=1), 0.0, 1.0)
            s = m.specular_power
            bound = bound + np.asarray(light.Ls) * m.Ks * _highlight_bound(x, ndl, 2 * dl, dl, s)[:, None]
        worst = np.maximum(worst, bound)
    widen[r.pix] = (1.0 if scene.texture.is_white else float(np.max(scene.texture.texels))) * worst
    return widen.reshape(H, W, 3)


ADMISSIBLE = [
    Variant("vertex-normalized", "the normal is normalised in the vertex shader as well",
            why="interpolating unit normals moves the normal by ~1e-3 under non-uniform scale", vertex_normalize=True),
    Variant("max-instead-of-clamp", "max(dot(l, n), 0) instead of clamp(..., 0, 1)", changes_image=False,
            why="dot of unit vectors never exceeds 1 beyond rounding"),
    Variant("reflect-written-out", "r = 2 dot(n, l) n - l instead of reflect(-l, n)", changes_image=False,
            why="the same expression; GLSL reflect is defined as I - 2 dot(N, I) N"),
    Variant("vec4-colours", "colour uniforms declared vec4 instead of vec3", changes_image=False,
            why="the harness sets w = 1 and only RGB is judged"),
    Variant("if-guard", "if (ndl > 0) instead of multiplying by step(0, ndl)", changes_image=False,
            why="the two differ only at ndl == 0, where the ndl-guard mask applies"),
    Variant("normal-w1-inverse-transpose", "the normal goes through worldIT with w = 1", changes_image=False,
            why="worldIT's last column is (0, 0, 0, 1) for an affine world matrix: the translation lands in w"),
    Variant("vectors-in-vertex-shader", "toLight and toEye computed unnormalised in the vertex shader, normalised per pixel",
            changes_image=False, why="q - p and c - p are affine in p, so interpolating them is exact"),
    # admissible where each face is seen from its front, as on every shipped case: a face seen from behind (a case
    # reviewer's open mesh) the lab lights with its own normal, pointing away, and the derivatives' faces the eye
    Variant("flat-normal-from-derivatives", "flat shading whose face normal is normalize(cross(dFdx(p), dFdy(p))) "
            "per pixel, lit at the provoking vertex", changes_image=False,
            why="the same plane's normal where the face is seen from its front; the derivatives' rounding turns it by "
            "up to 1e-4 (derivative_normal_tolerance)", extra_tolerance=derivative_normal_tolerance),
    Variant("view-space", "the model evaluated in view space, the eye at the origin", changes_image=False,
            why="the same vectors turned by the view matrix; a point light's vector is then a difference of two "
            "points as far from the origin as the eye (view_space_tolerance)", extra_tolerance=view_space_tolerance),
]  # fmt: skip


def _lighting(scene: Scene, p, n, v: Variant, model_normal=None, specular_normal=None, vectors=None):
    """The model at points ``p`` with normals ``n`` (already normalised as the variant does).

    ``model_normal``: the untransformed normals, where ``v.guard_model_normal`` takes the guard on them;
    ``specular_normal``: the normal the highlight reflects about, where it is not ``n``; ``vectors``: the unit
    ``(toLight, toEye)`` where they are not computed from ``p`` (interpolated, ``v.vectors_per_vertex``).

    Returns the lighting and, of it, the light the texture does not multiply (``v.texture_ambient``,
    ``v.texture_specular``), both (N, 3).
    """
    light, m = scene.light, scene.material
    N = len(p)
    untextured = np.zeros((N, 3))
    if not v.lighting:
        return np.ones((N, 3)), untextured
    Kd, Ks = (m.Ks, m.Kd) if v.swap_kd_ks else (m.Kd, m.Ks)
    Ka, Ks = (Ks, m.Ka) if v.swap_ka_ks else (m.Ka, Ks)
    if light.kind == "directional":
        d = np.asarray(light.direction, float)
        d = scene.world[:3, :3] @ d if v.light_direction_world else d
        unnormalized = np.broadcast_to(v.light_direction_sign * d, (N, 3))
        unnormalized = d - p if v.light_direction_as_position else unnormalized
        toLight = normalize(unnormalized) if v.light_direction_normalize else unnormalized
    else:
        q = np.asarray(light.position, float)
        q = scene.world[:3, :3] @ q + scene.world[:3, 3] if v.light_world else q
        unnormalized = np.broadcast_to(q, (N, 3)) if v.light_from_origin else v.light_vector_sign * (q - p)
        unnormalized = np.broadcast_to(q - scene.camera.eye, (N, 3)) if v.light_from_eye else unnormalized
        toLight = normalize(unnormalized) if v.light_vector_normalize else unnormalized
    if vectors is not None:
        toLight = vectors[0]
    ndl = np.sum(toLight * n, axis=-1)
    di = np.clip(np.abs(ndl) if v.diffuse_abs else ndl, 0.0, 1.0) if v.diffuse_clamp else ndl
    di = 0.5 * ndl + 0.5 if v.half_lambert else di
    di = (ndl >= 0).astype(np.float64) if v.diffuse_step else di
    total = np.zeros((N, 3))
    if v.ambient:
        ambient = ambient_term(light.La, Ka)
        ambient = np.where((ndl > 0)[:, None], ambient, 0.0) if v.ambient_guarded else ambient
        total = total + ambient
        if not v.texture_ambient:
            untextured = untextured + ambient
    if v.diffuse:
        total = total + diffuse_term(di, light.Ld, Kd)
    if v.specular:  # computed even with Ks = 0: NaN * 0 is still NaN, as on a GPU
        eye = view_matrix(scene.camera)[:3, 3] if v.eye_from_view else np.asarray(scene.camera.eye)
        eye = scene.world[:3, :3] @ eye + scene.world[:3, 3] if v.eye_world else eye
        toEye = v.view_sign * (np.broadcast_to(eye, (N, 3)) if v.view_from_origin else eye - p)
        toEye = normalize(toEye) if v.view_normalize else toEye
        toEye = toEye if vectors is None else vectors[1]
        n = n if specular_normal is None else specular_normal
        if v.blinn:
            x = np.sum(n * normalize(toLight + toEye), axis=-1)
        else:
            reflected = toLight if v.reflect_light_normalize else unnormalized
            if v.specular_point_light and light.kind == "directional":  # light_pos is (0, 0, 0) there
                reflected = normalize(-p)
            if v.reflect_swapped:
                r = reflect(n, -reflected)
            elif v.reflect_plus_light:
                r = 2.0 * np.sum(n * reflected, axis=-1)[:, None] * n + reflected
            else:
                r = reflect(v.reflect_incident_sign * reflected, n)
            x = np.sum(toEye * (n if v.specular_against_normal else r), axis=-1)
        base = np.clip(np.abs(x) if v.specular_abs else x, 0.0, 1.0) if v.specular_clamp else x
        # GLSL's pow(x, y) = exp2(y log2 x) is undefined for x < 0: NaN on llvmpipe
        exponent = m.specular_power * (v.blinn_power_scale if v.blinn else 1.0)
        si = np.where(base < 0, np.nan, power(np.abs(base), exponent))  # the reference's own power
        if v.ndl_guard:
            guard = np.sum(toLight * model_normal, axis=-1) if v.guard_model_normal else ndl
            if v.guard_point_light and light.kind == "directional":  # light_pos is (0, 0, 0) there
                guard = np.sum(normalize(-p) * n, axis=-1)
            si = np.where(guard > 0, si, 0.0)
        specular = specular_term(si, light.Ls, Ks)
        if v.power_of_product:  # pow(Ls * Ks * x, s): the coefficients raised to the power with the cosine
            product = np.asarray(light.Ls, float) * Ks * base[:, None]
            specular = np.where(np.isnan(si)[:, None] | (product < 0), np.nan, power(np.abs(product), exponent))
            specular = np.where((si == 0)[:, None], 0.0, specular)  # the guard's 0
        total = total + specular
        if not v.texture_specular:
            untextured = untextured + specular
    if v.point_light_always and light.kind == "directional":  # the point light's terms too, from light_pos = 0
        origin = replace(scene, light=replace(light, kind="point", position=np.zeros(3), direction=None))
        extra, extra_untextured = _lighting(origin, p, n, replace(v, point_light_always=False, ambient=False),
                                            model_normal, specular_normal)  # fmt: skip
        total, untextured = total + extra, untextured + extra_untextured
    if v.lighting_clamp:  # where the shader computes it: per fragment in Phong, per vertex in Gouraud and flat
        total = np.clip(total, 0.0, 1.0)
    return total, untextured


def shader_output(v: Variant, colour: np.ndarray) -> np.ndarray:
    """What the variant's output stage makes of colours (..., 3): its encoding (gamma, the sRGB curve) and its
    channel order."""
    if v.srgb == "gamma":
        colour = np.power(np.clip(colour, 0.0, None), 1 / 2.2)
    elif v.srgb == "curve":
        c = np.clip(colour, 0.0, None)
        colour = np.where(c <= 0.0031308, 12.92 * c, 1.055 * np.power(c, 1 / 2.4) - 0.055)
    return colour[..., ::-1] if v.channels_reversed else colour


def _vertex_stage(scene: Scene, mesh, v: Variant):
    world = scene.world
    translation = world[:3, 3] if v.world_translation else 0.0
    pos = mesh.positions @ world[:3, :3].T + translation if v.world_position else mesh.positions
    if v.world_transposed:  # world's last row is (0, 0, 0, 1): w contributes nothing to x, y, z
        pos = mesh.positions @ world[:3, :3]
    if v.position_through_normal_matrix:  # worldIT's last column is (0, 0, 0, 1) for an affine world
        pos = mesh.positions @ normal_matrix(world)[:3, :3].T
    if v.clip_position:  # gl_Position's x, y, z, before the division by w
        mvp = mvp_matrix(scene)
        pos = mesh.positions @ mvp[:3, :3].T + mvp[:3, 3]
    if v.normal_through == "worldIT":
        norm = mesh.normals @ normal_matrix(world)[:3, :3].T
    elif v.normal_through == "world":
        norm = mesh.normals @ world[:3, :3].T
    elif v.normal_through == "world_inverse":  # GLSL's inverse(mat3(world)) * n
        norm = mesh.normals @ np.linalg.inv(world[:3, :3]).T
    elif v.normal_through == "model":
        norm = mesh.normals
    elif v.normal_through == "mvp":  # the line above it, gl_Position's, with w = 0
        norm = mesh.normals @ mvp_matrix(scene)[:3, :3].T
    else:  # world with w = 1
        norm = mesh.normals @ world[:3, :3].T + world[:3, 3]
    norm = v.normal_sign * norm
    if v.vertex_normalize:
        norm = normalize(norm)
    return pos, norm


def _variant_raster(scene: Scene, v: Variant):
    """The rasterisation of a variant whose vertex positions differ from the reference's, else None."""
    if not (v.transposed_mvp or v.shifts_samples or v.depth_reversed or v.placed_without_world):
        return None
    mesh = drawn_mesh(scene)
    homogeneous = np.c_[mesh.positions, np.ones(len(mesh.positions))]
    mvp = mvp_matrix(scene) @ np.linalg.inv(scene.world) if v.placed_without_world else mvp_matrix(scene)  # P V
    clip = homogeneous @ mvp if v.transposed_mvp else homogeneous @ mvp.T  # v^T MVP
    if v.depth_reversed:  # -w <= -z <= w as z is: the same triangles are clipped
        clip[:, 2] = -clip[:, 2]
    if v.shifts_samples:  # sampling at centre + d sees the image moved by -d
        W, H = scene.camera.width, scene.camera.height
        dx, dy = v.sample_offset
        clip = clip + np.outer(clip[:, 3], [-2.0 * dx / W, -2.0 * dy / H, 0.0, 0.0])  # window y runs up, as in GL
    return rasterize(clip, mesh.triangles, scene.camera.width, scene.camera.height, EDGE_BAND)


class _Shared:
    """What the variants of one case have in common, computed once: the diagnosis renders a failing case under
    every mistake, and most of them interpolate the same attributes and sample the same texels.

    Keyed by the identity of the scene and the raster, both held here so that neither id can be reused while
    cached; a scene is frozen and a raster is never written to. The values are read-only.
    """

    def __init__(self):
        self._owners, self._values = None, {}

    def get(self, scene: Scene, raster, key, compute: Callable[[], np.ndarray]) -> np.ndarray:
        if self._owners is None or self._owners[0] is not scene or self._owners[1] is not raster:
            self._owners, self._values = (scene, raster), {}
        if key not in self._values:
            value = compute()
            value.flags.writeable = False
            self._values[key] = value
        return self._values[key]


_shared = _Shared()


def _unit_vectors(scene: Scene, p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The lab's ``toLight`` and ``toEye`` at points ``p``, (N, 3) each."""
    light = scene.light
    if light.kind == "directional":
        to_light = np.broadcast_to(-normalize(np.asarray(light.direction, float)), p.shape)
    else:
        to_light = normalize(np.asarray(light.position, float) - p)
    return to_light, normalize(np.asarray(scene.camera.eye, float) - p)


def _face_normals(positions: np.ndarray, triangles: np.ndarray) -> np.ndarray:
    """The unit normal of each triangle's plane, (T, 3), either way round."""
    a, b, c = (positions[triangles[:, k]] for k in range(3))
    return normalize(np.cross(b - a, c - a))


def _facing_eye(scene: Scene, n: np.ndarray, p: np.ndarray) -> np.ndarray:
    """``n`` turned towards the eye at points ``p``: ``cross(dFdx(p), dFdy(p))`` maps the window's x and y (up) onto
    the surface, so it faces the viewer whichever way the triangle is wound."""
    toward = np.sum(n * (np.asarray(scene.camera.eye, float) - p), axis=1) >= 0
    return np.where(toward[:, None], n, -n)


def render_variant(scene: Scene, v: Variant, raster=None) -> np.ndarray:
    """The image a shader written as ``v`` renders, rasterised exactly like the reference.

    ``raster`` may carry the case's :func:`reference_impl.expectation.mesh_raster`.
    """
    H, W = scene.camera.height, scene.camera.width
    mesh = drawn_mesh(scene)
    own_raster = _variant_raster(scene, v)
    raster = own_raster or raster or mesh_raster(scene)
    pos, norm = _vertex_stage(scene, mesh, v)
    corners = mesh.triangles[raster.tri]
    bary = raster.bary
    if v.noperspective:  # window-space weights from the perspective-correct ones: lambda_i ~ b_i w_i
        w = (np.c_[mesh.positions, np.ones(len(mesh.positions))] @ mvp_matrix(scene)[3])[corners]
        bary = bary * w / np.sum(bary * w, axis=1, keepdims=True)

    def shared(key, compute: Callable[[], np.ndarray]) -> np.ndarray:  # key: what it depends on besides the case
        if own_raster is not None:  # a raster of this variant's own: nothing to share
            return compute()
        return _shared.get(scene, raster, (key, v.noperspective), compute)

    def interp(a: np.ndarray, key) -> np.ndarray:
        return shared(key, lambda: np.einsum("nj,njk->nk", bary, a[corners]))

    normal_key = ("normal", v.normal_through, v.normal_sign, v.vertex_normalize, v.face_normal)
    mode = "gouraud" if v.per_vertex and scene.shading == "phong" else scene.shading
    mode = "phong" if v.per_pixel and mode == "gouraud" else mode
    mode = "gouraud" if v.flat_interpolated and mode == "flat" else mode
    mode = "flat" if v.gouraud_flat and scene.shading == "gouraud" else mode
    if mode == "phong":
        position_key = ("position", v.world_position, v.clip_position, v.world_translation, v.world_transposed,
                        v.position_through_normal_matrix)  # fmt: skip
        raw = n = interp(norm, normal_key) if not v.face_normal else _facing_eye(
            scene, _face_normals(pos, mesh.triangles)[raster.tri], interp(pos, position_key))
        if v.renormalize:
            n = shared(("unit", normal_key), lambda: normalize(raw))
        model_normal = interp(mesh.normals, ("normal", "model", 1.0, False, False)) if v.guard_model_normal else None
        specular_normal = None
        if v.unnormalized_in == "specular":
            specular_normal = raw
        elif v.unnormalized_in == "diffuse":
            n, specular_normal = raw, n
        vectors = None
        if v.vectors_per_vertex:  # the vertex shader's unit vectors, interpolated and normalised per fragment
            vectors = tuple(normalize(np.einsum("nj,njk->nk", bary, a[corners])) for a in _unit_vectors(scene, pos))
        position = interp(pos, position_key)
        lighting, untextured = _lighting(scene, position, n, v, model_normal, specular_normal, vectors)
    else:
        lit_normal = normalize(norm) if v.lit_normal_normalize else norm
        split = v.specular_cosine_interpolated and mode == "gouraud"  # the highlight's power taken per fragment
        vertex = _lighting(scene, pos, lit_normal, replace(v, specular=False) if split else v, mesh.normals)
        provoking = corners[:, 0 if v.provoking_first else 2]
        lighting, untextured = (np.einsum("nj,njk->nk", bary, a[corners]) if mode == "gouraud" else a[provoking]
                                for a in vertex)  # fmt: skip
        if split and np.any(scene.material.Ks):
            to_light, to_eye = _unit_vectors(scene, pos)
            cosine = np.clip(np.sum(to_eye * reflect(-to_light, lit_normal), axis=-1), 0.0, 1.0)
            cosine = np.where(np.sum(to_light * lit_normal, axis=-1) > 0, cosine, 0.0)  # the ndl > 0 guard's 0
            fragment = np.einsum("nj,nj->n", bary, cosine[corners])
            lighting = lighting + specular_term(power(fragment, scene.material.specular_power), scene.light.Ls,
                                                scene.material.Ks)  # fmt: skip
        if v.lighting_clamp_per_fragment and mode == "gouraud":
            lighting = np.clip(lighting, 0.0, 1.0)
    colour = lighting + 1.0 if v.texture_added and scene.texture.is_white else lighting  # a white texel is 1
    if v.texture and not scene.texture.is_white:
        texture = scene.texture
        if v.filter_swapped:
            texture = replace(texture, filter="nearest" if texture.filter == "linear" else "linear")
        if v.wrap_swapped:
            texture = replace(texture, wrap="clamp" if texture.wrap == "repeat" else "repeat")
        if v.texels_srgb_decoded:
            c = np.asarray(texture.texels, dtype=np.float64)
            texture = replace(texture, texels=np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4))

        def texels():
            uv = interp(mesh.uvs, "uv")
            if v.uv_change in ("v-flipped", "u-flipped", "turned"):
                flip = {"v-flipped": [False, True], "u-flipped": [True, False], "turned": [True, True]}[v.uv_change]
                uv = np.where(flip, 1.0 - uv, uv)
            elif v.uv_change == "swapped":
                uv = uv[:, ::-1]
            elif v.uv_change == "half-texel" and texture.filter == "linear":  # x = u W: uv + 0.5 / W in GL's terms
                uv = uv + 0.5 / np.array([texture.texels.shape[1], texture.texels.shape[0]])
            return tex.sample(texture, uv)

        # every field of the Texture but its texels, which are the scene's unless decoded
        texel = shared(("texel", v.uv_change, texture.filter, texture.wrap, v.texels_srgb_decoded), texels)
        colour = lighting + texel if v.texture_added else (lighting - untextured) * texel + untextured
    colour = shader_output(v, colour)  # the shader's colour: the harness clears the background itself
    image = np.tile(np.asarray(scene.background, float), (H * W, 1))
    image[raster.pix] = colour
    image = image.reshape(H, W, 3)
    if v.output_8bit:
        image = np.round(np.clip(image, 0.0, 1.0) * 255.0) / 255.0
    if v.image_transposed and H == W:
        image = image.transpose(1, 0, 2)
    image = image[:, ::-1] if v.mirrored else image
    return np.ascontiguousarray(image[::-1] if v.flipped else image)


def grading_expectation(scene: Scene, exact: Expectation) -> Expectation:
    """The strict expectation widened to the range the admissible variants span.

    Each pixel's expectation becomes the midpoint of the lowest and highest
    admissible colour, and its tolerance grows by half their spread.
    """
    raster = exact.raster or mesh_raster(scene)
    lo = hi = np.clip(exact.image.astype(np.float64), 0.0, 1.0)
    tolerance = exact.tolerance
    for v in ADMISSIBLE:
        if v.changes_image:
            img = np.clip(render_variant(scene, v, raster), 0.0, 1.0)
            lo, hi = np.minimum(lo, img), np.maximum(hi, img)
        if v.extra_tolerance is not None:
            tolerance = np.maximum(tolerance, exact.tolerance + v.extra_tolerance(scene, replace(exact, raster=raster)))
    return replace(exact, image=(lo + hi) / 2, tolerance=tolerance + (hi - lo) / 2)
