"""The lighting model and the Phong shading of ONE pixel, written out line by line.

This is what :func:`reference_impl.lighting.evaluate_lighting` and
:func:`reference_impl.shading.fragment_shader` compute for a whole image at once, here
for a single fragment with plain Python floats and :mod:`math`, in the order and with
the names of the lab's GLSL code (``toLight``, ``toEye``, ``normal``, ``di``, ``si``,
``specular_power``), so that it can be read next to a student's shader.
``tests/reference_impl/test_per_pixel.py`` holds the two equal.

Vectors are tuples ``(x, y, z)``, colours tuples ``(r, g, b)``; products of colours are
component-wise (SPEC §2). Nothing here is used to compute expectations: it is slow on
purpose, one pixel at a time.
"""

from __future__ import annotations

import math

# --- GLSL built-ins, for 3-vectors -------------------------------------------------------


def dot(a, b) -> float:
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def normalize(v):
    length = math.sqrt(dot(v, v))
    return (v[0] / length, v[1] / length, v[2] / length)


def clamp(x: float, lo: float, hi: float) -> float:
    return min(max(x, lo), hi)


def reflect(I, N):
    """``I - 2 dot(N, I) N``: the mirror image of the incident direction ``I`` about ``N``."""
    k = 2.0 * dot(N, I)
    return (I[0] - k * N[0], I[1] - k * N[1], I[2] - k * N[2])


def sub(a, b):
    return (a[0] - b[0], a[1] - b[1], a[2] - b[2])


def neg(a):
    return (-a[0], -a[1], -a[2])


# --- the lab's fragment shader -----------------------------------------------------------


def lighting(position, normal, eye, light, material):
    """``ambient + diffuse + specular`` at one point: the light before the texture (SPEC §2).

    Parameters
    ----------
    position : 3 floats
        World-space position of the fragment (``vs_out_pos``).
    normal : 3 floats
        World-space normal, not necessarily unit (``vs_out_norm``, interpolated).
    eye : 3 floats
        Camera position (``eye_pos``).
    light, material : reference_impl.scene.Light, reference_impl.scene.Material
    """
    La, Ld, Ls = light.La, light.Ld, light.Ls
    Ka, Kd, Ks = material.Ka, material.Kd, material.Ks
    specular_power = float(material.specular_power)

    # vec3 normal = normalize(vs_out_norm);  (interpolation shortens it)
    normal = normalize(normal)

    # vec3 toLight = normalize(light_pos - vs_out_pos);   point light
    # vec3 toLight = -normalize(light_dir);               directional light
    if light.kind == "point":
        toLight = normalize(sub(light.position, position))
    else:
        toLight = neg(normalize(light.direction))

    # vec3 ambient = La * Ka;
    ambient = (La[0] * Ka[0], La[1] * Ka[1], La[2] * Ka[2])

    # float di = clamp(dot(toLight, normal), 0.0, 1.0);
    # vec3 diffuse = Ld * Kd * di;
    ndl = dot(toLight, normal)
    di = clamp(ndl, 0.0, 1.0)
    diffuse = (Ld[0] * Kd[0] * di, Ld[1] * Kd[1] * di, Ld[2] * Kd[2] * di)

    # vec3 toEye = normalize(eye_pos - vs_out_pos);
    # vec3 r = reflect(-toLight, normal);
    # float si = pow(clamp(dot(toEye, r), 0.0, 1.0), specular_power);
    # vec3 specular = Ls * Ks * si;            only where the surface faces the light
    toEye = normalize(sub(eye, position))
    r = reflect(neg(toLight), normal)
    si = math.pow(clamp(dot(toEye, r), 0.0, 1.0), specular_power) if ndl > 0 else 0.0
    specular = (Ls[0] * Ks[0] * si, Ls[1] * Ks[1] * si, Ls[2] * Ks[2] * si)

    return tuple(ambient[c] + diffuse[c] + specular[c] for c in range(3))


def texel(texture, row: int, col: int):
    """One texel, with the texture's wrap mode applied to the indices."""
    H, W = texture.texels.shape[:2]
    if texture.wrap == "repeat":
        row, col = row % H, col % W
    else:  # clamp to edge
        row, col = min(max(row, 0), H - 1), min(max(col, 0), W - 1)
    return tuple(float(t) for t in texture.texels[row, col])


def sample(texture, u: float, v: float):
    """``texture(texImage, vec2(u, v)).rgb``: GL_NEAREST or GL_LINEAR, no mipmaps; white if none."""
    if texture.texels is None:
        return (1.0, 1.0, 1.0)
    H, W = texture.texels.shape[:2]
    x, y = u * W, v * H  # texel space: texel (row, col) covers [col, col + 1) x [row, row + 1)
    if texture.filter == "nearest":
        return texel(texture, math.floor(y), math.floor(x))
    x, y = x - 0.5, y - 0.5  # linear: blend the four texels whose centres surround (x, y)
    col, row = math.floor(x), math.floor(y)
    a, b = x - col, y - row
    t00, t01 = texel(texture, row, col), texel(texture, row, col + 1)
    t10, t11 = texel(texture, row + 1, col), texel(texture, row + 1, col + 1)
    return tuple((1 - b) * ((1 - a) * t00[c] + a * t01[c]) + b * ((1 - a) * t10[c] + a * t11[c]) for c in range(3))


def phong_fragment(scene, vs_out_pos, vs_out_norm, vs_out_tex):
    """``fs_out_col.rgb`` of the lab's Phong fragment shader: the light times the texture."""
    light = lighting(vs_out_pos, vs_out_norm, scene.camera.eye, scene.light, scene.material)
    tex = sample(scene.texture, vs_out_tex[0], vs_out_tex[1])
    return (light[0] * tex[0], light[1] * tex[1], light[2] * tex[2])


def interpolate(values, bary):
    """``b0 values[0] + b1 values[1] + b2 values[2]``: a vertex attribute at a fragment."""
    return tuple(bary[0] * values[0][k] + bary[1] * values[1][k] + bary[2] * values[2][k] for k in range(len(values[0])))


def phong_pixel(scene, vertex_outputs, triangle, bary):
    """The Phong colour of a pixel of a mesh: interpolate the three vertices' outputs, then shade.

    Parameters
    ----------
    vertex_outputs : reference_impl.shading.VertexOutputs
        World-space positions, normals and uv of every vertex.
    triangle : int
        The triangle that covers the pixel.
    bary : 3 floats
        The perspective-correct barycentric weights of the pixel centre in it.
    """
    corners = [int(i) for i in vertex_outputs.triangles[triangle]]
    position = interpolate([vertex_outputs.vs_out_pos[i] for i in corners], bary)
    normal = interpolate([vertex_outputs.vs_out_norm[i] for i in corners], bary)
    uv = interpolate([vertex_outputs.vs_out_tex[i] for i in corners], bary)
    return phong_fragment(scene, position, normal, uv)
