"""The GL side of the `gl` backend: runs inside a spawned worker process.

Everything that touches OpenGL is here, and the context is created in exactly one
place (:func:`create_context`). The parent process (``gl.py``) sends jobs through a
pipe and enforces the wall-clock limit; a shader that hangs or crashes takes only
this process down.
"""

from __future__ import annotations

import os
import pickle
import re
import struct
import sys
import time
import traceback

import numpy as np

from conformance.grading.glsl import (
    NEVER_SET,
    READS_FRAGCOORD,
    USED_BUT_REMOVED,
    WRITES_FRAGDEPTH,
    active_code,
    blend_warnings,
    compile_messages,
    declarations,
    declared_location,
    discard_warnings,
    flat_input_warnings,
    light_kind_warnings,
    names_in_code,
    negative_power_warnings,
    noperspective_warnings,
    out_parameter_warnings,
    portability_warnings,
    strip_comments,
    texture_level_warnings,
    uniform_block_members,
    unset_local_warnings,
)
from conformance.grading.profiles import ATTRIBUTE_TYPES, OUTPUT_TYPES, UNIFORM_TYPES, Profile
from reference_impl.camera import projection_matrix, view_matrix
from reference_impl.expectation import drawn_mesh
from reference_impl.geometry import normal_matrix

GL_TYPE_NAMES = {
    5124: "int", 5126: "float", 35664: "vec2", 35665: "vec3", 35666: "vec4", 35667: "ivec2", 35668: "ivec3",
    35669: "ivec4", 35670: "bool", 35674: "mat2", 35675: "mat3", 35676: "mat4", 35678: "sampler2D",
}  # fmt: skip


_GL_BOOL_TYPES = (0x8B56, 0x8B57, 0x8B58, 0x8B59)  # GL_BOOL, GL_BOOL_VEC2 ... GL_BOOL_VEC4


class ShaderError(Exception):
    """A problem with the submitted shaders; the message names the file, the line and the fix."""


def create_context():
    """The one place an OpenGL context is created: headless EGL, OpenGL 3.3 core or newer."""
    import moderngl

    return moderngl.create_context(standalone=True, backend="egl", require=330)


def context_info(ctx) -> dict:
    import glcontext
    import moderngl

    return {
        "GL_RENDERER": ctx.info["GL_RENDERER"],
        "GL_VERSION": ctx.info["GL_VERSION"],
        "GL_VENDOR": ctx.info["GL_VENDOR"],
        "GL_MAX_TEXTURE_SIZE": int(ctx.info["GL_MAX_TEXTURE_SIZE"]),
        "moderngl": moderngl.__version__,
        "glcontext": getattr(glcontext, "__version__", "unknown"),
    }


def role_values(case) -> dict:
    """The value of every role the harness can bind, for this case (SPEC §6)."""
    scene = case.scene
    cam, light, m = scene.camera, scene.light, scene.material
    view, proj = view_matrix(cam), projection_matrix(cam)
    values = {
        "MVP": proj @ view @ scene.world, "world": scene.world, "worldIT": normal_matrix(scene.world),
        "view": view, "proj": proj, "eye": cam.eye,
        "La": light.La, "Ld": light.Ld, "Ls": light.Ls, "Ka": m.Ka, "Kd": m.Kd, "Ks": m.Ks,
        "specular_power": m.specular_power, "texture": 0,
    }  # fmt: skip
    # The other light type's uniform is set to (0, 0, 0), so one shader can serve both.
    zero = np.zeros(3)
    values["light_position"] = light.position if light.kind == "point" else zero
    values["light_direction"] = light.direction if light.kind == "directional" else zero
    values["unused_light"] = "light_direction" if light.kind == "point" else "light_position"
    return values


def _written(source: str, name: str) -> bool:
    """Whether the shader may write ``name``: assigns to it (``name = ...``, ``name.rgb *= ...``), passes it to a
    function (an ``out`` parameter), or names it in a macro (which may do either). Its declarations do not count."""
    code = strip_comments(source)
    if re.search(rf"(?m)^[ \t]*#.*\b{re.escape(name)}\b", code):
        return True
    code = re.sub(r"\bout\b[^;{}]*;", ";", code)  # out vec4 fs_out_col, other;
    access = r"(?:\s*(?:\.\s*\w+|\[(?:[^\[\]]|\[[^\]]*\])*\]))*"  # .rgb, [i], [k[0]]
    written = rf"\b{re.escape(name)}\b{access}\s*(?:[-+*/]?=(?!=)|\+\+|--|[,)])|(?:\+\+|--)\s*{re.escape(name)}\b"
    return re.search(written, code) is not None


class BoundProgram:
    """A linked program and how each role maps onto its declared, active names."""

    def __init__(self, ctx, pair, profile: Profile, mode: str):
        import moderngl

        self.pair, self.profile, self.warnings = pair, profile, []
        vname, fname = pair.vertex.name, pair.fragment.name
        for source, file in ((pair.vertex_source, vname), (pair.fragment_source, fname)):
            _check_main(source, file)  # before the interface: a file of comments also declares nothing
        vdecl, fdecl = declarations(pair.vertex_source), declarations(pair.fragment_source)
        self._check_interface(vdecl, fdecl, vname, fname)
        for source, file in ((pair.vertex_source, vname), (pair.fragment_source, fname)):
            self.warnings += (portability_warnings(source, file) + unset_local_warnings(source, file)
                              + out_parameter_warnings(source, file)
                              + negative_power_warnings(source, file)
                              + blend_warnings(source, file, [*profile.uniforms.get("light_direction", ()),
                                                              *profile.uniforms.get("light_position", ())])
                              + light_kind_warnings(source, file, profile.uniforms.get("light_direction", ()),
                                                    profile.uniforms.get("light_position", ()))
                              + texture_level_warnings(source, file))  # fmt: skip
        self.warnings += discard_warnings(pair.fragment_source, fname) + noperspective_warnings(pair.fragment_source, fname)
        if mode != "flat":  # flat shading's inputs are flat by design
            self.warnings += flat_input_warnings(pair.fragment_source, fname)
        out_names = [d.name for d in fdecl if d.storage == "out"]
        colour = next((n for n in profile.outputs["colour"] if n in out_names), None)
        vec4_outs = [d for d in fdecl if d.storage == "out" and d.type in OUTPUT_TYPES["colour"]]
        if colour is None and len(vec4_outs) == 1:  # one colour output under another name: use it
            colour = vec4_outs[0].name
            self.warnings.append(
                f"{fname}:{vec4_outs[0].line}: the colour output is called {colour}; "
                f"the {profile.name} profile expects {profile.outputs['colour'][0]}"
            )
        if colour is None:
            legacy = ("; it writes gl_FragColor, which the core profile removed (GLSL 1.x)"
                      if "gl_FragColor" in names_in_code([pair.fragment_source]) else "")  # fmt: skip
            if len(vec4_outs) > 1:  # a teacher's fragColor and brightColor: which one is the colour?
                legacy = (f"; it declares {len(vec4_outs)} vec4 outputs ({', '.join(d.name for d in vec4_outs)}), "
                          "and the harness reads one")  # fmt: skip
            raise ShaderError(
                f"{fname}: declares no colour output {' or '.join(profile.outputs['colour'])}{legacy}. "
                f"Fix: declare `out vec4 {profile.outputs['colour'][0]};` and write the colour to it"
            )
        lowered = []  # what was said of a #version the driver refused, for the error too
        for file, source in ((vname, pair.vertex_source), (fname, pair.fragment_source)):
            # moderngl reads #include itself, from files it was given, and raises KeyError for any other
            if found := re.search(r"(?m)^[ \t]*#[ \t]*include[ \t]*([^\n]*)", strip_comments(source)):
                raise ShaderError(f"{file}:{source.count(chr(10), 0, found.start()) + 1}: #include "
                                  f"{found.group(1).strip()}: GLSL has no #include, and the harness compiles "
                                  f"{vname} and {fname} alone. Fix: put the included code into the shader")  # fmt: skip
        try:
            graded = {vname: pair.vertex_source, fname: pair.fragment_source}
            while True:  # each retry rewrites a #version line the driver refused: a finite number
                try:
                    self.prog = ctx.program(vertex_shader=graded[vname], fragment_shader=graded[fname],
                                            fragment_outputs={colour: 0})  # fmt: skip
                    break
                except moderngl.Error as exc:
                    rewritten = _within_supported_version(str(exc), graded)
                    if rewritten is None:
                        raise
                    graded, said = rewritten
                    lowered += said
            self.warnings += lowered
        except moderngl.Error as exc:
            sources = {vname: pair.vertex_source, fname: pair.fragment_source}
            lines = _recursion_located(compile_messages(str(exc), {"vertex_shader": vname, "fragment_shader": fname},
                                                        sources), sources)  # fmt: skip
            causes = _non_ascii_hints(lines, sources) + _version_hints(str(exc), sources) + [
                f"{file}: has no #version line, so it is read as GLSL 1.10 (no in, out or layout); begin it with "
                "#version 330 core, as the lab does" for file, source in sources.items()
                if not re.search(r"(?m)^[ \t]*#[ \t]*version\b", strip_comments(source))]  # fmt: skip
            kind = "link" if "Linker" in str(exc) else "compile"
            fix = "correct the GLSL at the line given (or the line before: a missing ; is reported where the next statement starts)"
            if kind == "link":  # moderngl heads the log "Program", and Mesa runs its errors together on one line: a
                # teacher's uniform array of 200 000 was headed "link error: Program", told to correct a line
                lines = [part for line in lines for part in re.split(r"(?<=\S)(?=error: )", line)
                         if part.strip() not in ("", "Program")]  # fmt: skip
                causes += _interpolation_hints(lines, fname, fdecl)
                fix = ("the linker checks the two shaders together (the vertex shader's outputs against the fragment "
                       "shader's inputs, one main() in each, the resources both use): correct what it names")
            lines = lowered + causes + lines  # the cause first: the summary's headline is the first line
            raise ShaderError(f"{kind} error:\n" + "\n".join(lines) + f"\nFix: {fix}") from None
        # After the compiler (a typo in the output's name is its error): GLSL leaves an unwritten output undefined
        line = next(d.line for d in fdecl if d.storage == "out" and d.name == colour)
        if not _written(pair.fragment_source, colour):
            raise ShaderError(f"{fname}:{line}: out {colour} is declared but never written: the image would be "
                              "whatever the driver reads there (Mesa: another output the shader writes; a strict "
                              f"driver: nothing). Fix: write the colour to {colour}")  # fmt: skip
        if (location := declared_location(pair.fragment_source, colour)) not in (None, 0):
            raise ShaderError(f"{fname}:{line}: out {colour} is at location {location}, and the harness reads the "
                              f"colour at location 0. Fix: layout(location = 0) out vec4 {colour};")  # fmt: skip
        declared = {}
        for d, file in [(d, vname) for d in vdecl] + [(d, fname) for d in fdecl]:
            declared.setdefault((d.storage, d.name), (d, file))
        self._names_in_code = names_in_code((pair.vertex_source, pair.fragment_source))  # read once, for _bind
        # statements of the code compiled (a teacher reviewer's #if 0 debugging block had been warned of); a write
        # anywhere in one (after an if, or +=)
        code = active_code(pair.fragment_source)
        statements = re.split(r"[;{}]", code)
        own_depth = r"\bgl_FragDepth\s*=\s*gl_FragCoord\s*\.\s*z\s*$"  # its own depth handed back: fine
        depth = [st for st in statements if re.search(r"\bgl_FragDepth\s*[-+*/]?=(?!=)", st)]
        if any(not re.search(own_depth, st) for st in depth):
            # a teacher reviewer's gl_FragDepth = 0.5 showed the far side, told only that two terms are wrong
            self.warnings.append(f"{fname}: {WRITES_FRAGDEPTH}, not the fragment's "
                                 "own depth: the nearest surface may not be the one shown (the lab writes none)")  # fmt: skip
        if any(re.search(r"\bgl_FragCoord\b", re.sub(own_depth, "", st)) for st in statements):
            # a teacher reviewer's p = gl_FragCoord.xyz was headed normal-inward, with advice about derivatives
            self.warnings.append(f"{fname}: {READS_FRAGCOORD} (pixels, and depth from 0 to 1), not in world space: "
                                 "light with the interpolated world position the vertex shader hands on")  # fmt: skip
        # Every binding problem at once, not one per attempt: a student fixes them together.
        errors: list[str] = []
        self.attributes = self._bind("in", profile.attributes, ATTRIBUTE_TYPES, declared, errors, only_file=vname)
        self.uniforms = self._bind("uniform", profile.uniforms, UNIFORM_TYPES, declared, errors)
        # An active uniform no role names stays 0: a teacher reviewer's `uniform float intensity;` times the colour
        # was told discarded fragments and missing terms, and the name appeared nowhere. One declared with a value
        # keeps it (another's `uniform float shininess = 25.0;` had been told it stayed 0).
        named = {n for names in profile.uniforms.values() for n in names}
        for (storage, name), (d, file) in declared.items():
            if storage == "uniform" and name not in named and name in self.prog and "sampler" not in d.type:
                self.warnings.append(f"{file}:{d.line}: uniform {d.type} {name} is none of the {profile.name} "
                                     f"profile's uniforms: {NEVER_SET}, so it {self._initial_value(name)} (a "
                                     "constant belongs in the code; a name of the profile's, docs/grading.md, is "
                                     "set)")  # fmt: skip
        # A second sampler reads unit 0 too, the one texture bound: a teacher reviewer's detail map multiplied the
        # texture by itself, told only that the texture differs.
        samplers = [(d, file) for (storage, name), (d, file) in declared.items()
                    if storage == "uniform" and "sampler" in d.type and name in self.prog]  # fmt: skip
        if len(samplers) > 1:
            for d, file in samplers:
                if d.name != self.uniforms.get("texture"):
                    self.warnings.append(f"{file}:{d.line}: uniform {d.type} {d.name}: the harness binds one "
                                         f"texture, the {profile.name} profile's {profile.uniforms['texture'][0]}, to "
                                         f"unit 0, and a sampler it does not set reads unit 0 too: {d.name} samples "
                                         "that same texture (the lab's model has one texture)")  # fmt: skip
        if "position" not in self.attributes:
            known = {n for names in profile.attributes.values() for n in names}
            # a course's own names (LearnOpenGL's aPos): said, with the two fixes (a teacher reviewer's student)
            own = [d.name for d in vdecl if d.storage == "in" and d.type in ATTRIBUTE_TYPES["position"] and d.name not in known]
            which = "if that is the position, name it" if len(own) == 1 else "rename the one that is the position to"
            types = {d.name: d.type for d in vdecl}
            also = (f"; it declares {', '.join(f'in {types[n]} {n}' for n in own)}: {which} "
                    f"{profile.attributes['position'][0]}, or grade with a --profile that maps it (docs/grading.md)"
                    if own else "")  # fmt: skip
            errors.append(
                f"{vname}: no active vertex position attribute ({' or '.join(profile.attributes['position'])}). "
                f"Fix: declare `in vec3 {profile.attributes['position'][0]};` and use it for gl_Position{also}"
            )
        fed = profile.attribute_locations  # a teacher reviewer's locations 1, 2, 3 had scored 100 %
        words = {"position": "position", "normal": "normal", "texcoord": "texture coordinate"}
        for role, name in self.attributes.items():
            location = declared_location(pair.vertex_source, name, "in")
            if role in fed and location not in (None, fed[role]):
                d = next(d for d in vdecl if d.storage == "in" and d.name == name)
                there = next((r for r, at in fed.items() if at == location), None)
                reads = f"the {words[there]}s" if there else "no buffer (a constant)"
                errors.append(f"{vname}:{d.line}: in {name} is at location {location}, and the program feeds the "
                              f"{words[role]} at location {fed[role]} (the profile's [attribute_locations]: the lab "
                              "binds them before linking, which a layout qualifier overrides): there "
                              f"{name} would read {reads}. Fix: layout(location = {fed[role]}) in {d.type} {name}; "
                              "(or no layout qualifier)")  # fmt: skip
        # Roles the code reads from a uniform block (a UBO), which the harness does not bind: a teacher's std140 block
        # of the colours was told "no uniform for Ka"; a member the code never reads is only a leftover.
        blocks = {name: (file, block, line) for file, source in ((vname, pair.vertex_source), (fname, pair.fragment_source))
                  for name, (block, line, instance) in uniform_block_members(source).items()
                  if (instance or name) in self._names_in_code}  # fmt: skip
        in_blocks = {}  # role -> the block member that plays it
        for role, names in profile.uniforms.items():
            member = next((n for n in names if n in blocks), None)
            if role not in self.uniforms and member:
                in_blocks[role] = member
        for file, block, line in sorted({blocks[member] for member in in_blocks.values()}):
            held = {role: member for role, member in in_blocks.items() if blocks[member] == (file, block, line)}
            plain = "; ".join(f"uniform {UNIFORM_TYPES[role][0]} {member}" for role, member in held.items())
            errors.append(f"{file}:{line}: the uniform block {block} holds {', '.join(held.values())}: the harness "
                          "sets plain uniforms and binds no uniform buffer, so they would stay 0. Fix: declare them "
                          f"as plain uniforms ({plain};)")  # fmt: skip
        unnamed = []
        for role in ("La", "Ld", "Ls", "Ka", "Kd", "Ks", "specular_power", "eye"):
            if role not in self.uniforms and role not in in_blocks and not any(("uniform", n) in declared
                                                                                 for n in profile.uniforms[role]):
                unnamed.append(profile.uniforms[role][0])
                # shaders that light in view space need no eye position: say so rather than alarm
                # or take it from the view matrix, inverse(view)[3].xyz (a teacher reviewer's, correct)
                aside = (" (fine if the shaders light in view space or take the eye from the view matrix, "
                         "inverse(view)[3].xyz)" if role == "eye" else "")  # fmt: skip
                self.warnings.append(
                    f"no uniform for {role} ({' or '.join(profile.uniforms[role])}): the harness cannot set it{aside}"
                )
        transform_in_a_block = {"MVP", "proj", "view", "world"} & set(in_blocks)
        if "MVP" not in self.uniforms and not {"proj", "view", "world"} <= set(self.uniforms) and not transform_in_a_block:
            mvp = profile.uniforms["MVP"][0]
            if not _written(pair.vertex_source, "gl_Position"):  # a teacher's was told to declare the MVP it had
                errors.append(f"{vname}: gl_Position is never written, so nothing is drawn. Fix: set gl_Position = "
                              f"{mvp} * vec4(position, 1)")  # fmt: skip
            else:
                errors.append(f"{vname}: no active transform: declare `uniform mat4 {mvp};` (or proj, view and "
                              f"world) and set gl_Position = {mvp} * vec4(position, 1)")  # fmt: skip
        if errors:
            if len(unnamed) > 4:  # most of them: first, so that it heads the report
                errors.insert(0, f"The shaders declare hardly any of the {profile.name} profile's names (none of "
                                 f"{', '.join(unnamed)}): they look written for another course's names. Fix: grade "
                                 "with a --profile that maps them (docs/grading.md)")  # fmt: skip
            elif unnamed:
                errors.append(f"Not declared under the {profile.name} profile's names either: {', '.join(unnamed)} "
                              "(if the course uses other names, grade with a --profile that maps them)")  # fmt: skip
            raise ShaderError("\n".join(errors))

    def _check_interface(self, vdecl, fdecl, vname, fname):
        outs = {d.name: d for d in vdecl if d.storage == "out"}
        for d in fdecl:
            if d.storage != "in":
                continue
            if d.name not in outs:
                stages = sorted(p.name for p in self.pair.vertex.parent.glob(f"{self.pair.vertex.stem}.*")
                                if p.suffix in (".geom", ".tesc", ".tese"))  # fmt: skip
                between = (f" ({', '.join(stages)} {'is' if len(stages) == 1 else 'are'} not used: the harness links {vname} and {fname} alone, so the "
                           f"fragment shader reads what {vname} writes)" if stages else "")  # fmt: skip
                raise ShaderError(
                    f"{fname}:{d.line}: reads `in {d.type} {d.name}` but {vname} never declares it{between}. "
                    f"Fix: declare `out {d.type} {d.name};` in {vname} and write it"
                )
            if outs[d.name].type != d.type:
                o = outs[d.name]
                raise ShaderError(
                    f"{fname}:{d.line}: `in {d.type} {d.name}` does not match `out {o.type} {d.name}` at "
                    f"{vname}:{o.line}. Fix: give both the same type"
                )

    def _initial_value(self, name: str) -> str:
        """What an unset uniform holds, as the driver reports it: 0, or the value it is declared with."""
        try:
            value = np.asarray(self.prog[name].value, dtype=np.float64)
        except (TypeError, ValueError, KeyError, AttributeError):  # a struct, a block: not read
            return "stays 0 unless declared with a value"
        boolean = getattr(self.prog[name], "gl_type", None) in _GL_BOOL_TYPES  # a teacher reviewer's bool was told 1
        if not np.any(value):
            return "stays false" if boolean else "stays 0"
        said = [("true" if v else "false") if boolean else f"{v:g}" for v in value.ravel()]
        shown = said[0] if value.ndim == 0 else "(" + ", ".join(said) + ")"
        return f"keeps the value it is declared with, {shown}"

    def _bind(self, storage, roles, types, declared, errors: list, only_file=None) -> dict:
        """role -> active GLSL name, checking types (a wrong one goes to ``errors``); unused declarations become
        warnings."""
        bound = {}
        for role, names in roles.items():
            for name in names:
                found = declared.get((storage, name))
                if found is None and storage == "uniform" and name in self.prog:
                    # a struct member (material.ambient), or a name a macro gives (#define LIGHT_POSITION light_pos,
                    # then uniform vec3 LIGHT_POSITION: a teacher reviewer's correct shaders scored 6 %): the program
                    # knows it by that name, the parser does not
                    gl_type = GL_TYPE_NAMES.get(getattr(self.prog[name], "gl_type", None))
                    if gl_type in types[role]:
                        bound[role] = name
                    else:
                        errors.append(f"uniform {name} is {gl_type} to the driver; the harness sets it as "
                                      f"{' or '.join(types[role])}")  # fmt: skip
                    break
                if found is None or (only_file and found[1] != only_file):
                    continue
                decl, file = found
                if decl.type not in types[role]:
                    errors.append(
                        f"{file}:{decl.line}: {storage} {name} is declared {decl.type}; the harness sets it as "
                        f"{' or '.join(types[role])}. Fix: declare `{storage} {types[role][0]} {name};`"
                    )
                    break
                if name not in self.prog:
                    if name in self._names_in_code:
                        # a student's endless loop let Mesa drop all the lighting after it
                        self.warnings.append(f"{file}:{decl.line}: {storage} {name} {USED_BUT_REMOVED}: nothing "
                                             "computed from it reaches the output")  # fmt: skip
                    else:
                        self.warnings.append(
                            f"{file}:{decl.line}: {storage} {name} is declared but unused (the compiler removed it)"
                        )
                    break
                member = self.prog[name]
                gl_type = GL_TYPE_NAMES.get(getattr(member, "gl_type", None), decl.type)
                if gl_type not in types[role]:
                    errors.append(
                        f"{file}:{decl.line}: {name} is {gl_type} to the driver; expected {' or '.join(types[role])}"
                    )
                    break
                bound[role] = name
                break
        return bound

    def set_uniforms(self, values: dict) -> None:
        for role, name in self.uniforms.items():
            member, value = self.prog[name], values[role]
            if role == "texture":
                member.value = 0
            elif role == "specular_power":
                member.value = float(value)
            elif member.dimension == 16:
                member.write(np.asarray(value, dtype="f4").T.tobytes())  # moderngl is column-major
            elif member.dimension == 9:  # a mat3 normal matrix: the 4x4 one's upper left
                member.write(np.asarray(value, dtype="f4")[:3, :3].T.copy().tobytes())
            else:
                v = np.asarray(value, dtype="f4")
                # a direction has w = 0, and so has the other light's uniform, (0, 0, 0, 0) as a vec4: a teacher
                # reviewer's correct light_pos != vec4(0) took (0, 0, 0, 1) for a point light at the origin
                w = np.float32(0.0 if role in ("light_direction", values.get("unused_light")) else 1.0)
                member.write(np.append(v, w).tobytes() if member.dimension == 4 else v.tobytes())


_UNSUPPORTED_VERSION = re.compile(r"GLSL (\d)\.(\d\d) is not supported\. Supported versions are: ([^\n]*)")
_UNSUPPORTED_PROFILE = "the compatibility profile is not supported"  # Mesa's words


def _within_supported_version(log: str, sources: dict[str, str]):
    """A valid ``#version`` the driver refuses: newer than its own (a teacher's correct ``#version 460 core``
    scored 0 % on Mesa llvmpipe, which stops at 4.50), or of the compatibility profile (``#version 330
    compatibility``, correct, scored 0 %: Mesa has core contexts only). The sources with every such line
    rewritten, to the newest desktop version the driver lists or to the core profile, and a warning per file;
    None where the log says no such thing."""
    if _UNSUPPORTED_PROFILE in log:
        said, rewritten = [], {}
        for file, source in sources.items():
            line = _version_line(source, r"(\d+)[ \t]+(compatibility)\b")
            if line:
                source = source[: line.start(2)] + "core" + source[line.end(2) :]
                said.append(f"{file}:{_line_number(source, line)}: #version {line.group(1)} compatibility: this "
                            f"grader's OpenGL has no compatibility profile; graded as #version {line.group(1)} core "
                            "(which has no gl_ModelViewMatrix, ftransform or gl_FragColor); write #version 330 core, "
                            "as the lab does")  # fmt: skip
            rewritten[file] = source
        return (rewritten, said) if said else None
    found = _UNSUPPORTED_VERSION.search(log)
    if found is None:
        return None
    listed = [int(a + b) for a, b in re.findall(r"\b(\d)\.(\d\d)\b(?! ES)", found.group(3))]
    newest = max((v for v in listed if v >= 330), default=None)
    if newest is None:
        return None
    lowered, said = {}, []
    for file, source in sources.items():
        line = _version_line(source, r"(\d+)")
        if line and int(line.group(1)) > newest:
            source = source[: line.start(1)] + str(newest) + source[line.end(1) :]
            said.append(f"{file}:{_line_number(source, line)}: #version {line.group(1)} is newer than "
                        f"this grader's OpenGL supports (GLSL {newest // 100}.{newest % 100:02d}): graded as #version "
                        f"{newest}; write #version {newest} or 330 core, as the lab does")  # fmt: skip
        lowered[file] = source
    return (lowered, said) if said else None


def _version_line(source: str, rest: str) -> re.Match | None:
    """The ``#version`` line whose words after it match ``rest``, found with the comments blanked (the same
    offsets, so the match's spans hold in ``source``): not one inside a comment."""
    return re.search(r"(?m)^[ \t]*#[ \t]*version[ \t]+" + rest, strip_comments(source))


def _line_number(source: str, match: re.Match) -> int:
    return source.count("\n", 0, match.start()) + 1


def _check_main(source: str, file: str) -> None:
    """A shader without ``void main()`` (a teacher's student renamed it mainImage and was told "link error:
    Program"; a file of comments only was told about a varying): said as such, with the function that looks meant."""
    code = strip_comments(source)
    if re.search(r"\bmain\s*\(", code) or re.search(r"(?m)^[ \t]*#.*\bmain\b", code):  # a macro may name it
        return
    defined = sorted(set(re.findall(r"\bvoid\s+(\w+)\s*\(\s*(?:void\s*)?\)\s*\{", code)))
    hint = (f" (it defines {', '.join(f'{n}()' for n in defined)}: is that the entry point?)" if defined
            else " (it holds only comments, declarations or a #version line)")  # fmt: skip
    raise ShaderError(f"{file}: has no void main(){hint}. Fix: write the shader's work in void main() {{ ... }}, "
                      "which the GPU runs for each vertex or fragment")  # fmt: skip


def _version_hints(log: str, sources: dict[str, str]) -> list[str]:
    """What to write for a ``#version`` line the preprocessor refused (``#version 3.30 core``; one after a
    ``#define``), which Mesa tells in its own terms."""
    hints = []
    for file, source in sources.items():
        dotted = _version_line(source, r"(\d)\.(\d+)")
        if dotted:
            number = dotted.group(1) + dotted.group(2).ljust(2, "0")[:2]
            hints.append(f"{file}:{_line_number(source, dotted)}: #version takes {number}, not "
                         f"{dotted.group(1)}.{dotted.group(2)}: write #version {number} core")  # fmt: skip
    if "#version must" in log:
        hints.append("#version must be the first line of the shader (only comments and blank lines may come "
                     "before it): move #version 330 core above every #define and declaration")  # fmt: skip
    return hints


_INTERPOLATION = re.compile(r"vertex shader output `(\w+)' specifies (\w+) interpolation qualifier, but fragment "
                            r"shader input specifies (\w+) interpolation qualifier")


def _interpolation_hints(lines: list[str], fname: str, fdecl) -> list[str]:
    """The fix of Mesa's "vertex shader output `x' specifies flat interpolation qualifier, but fragment shader input
    specifies no interpolation qualifier" as a declaration of the fragment shader's (a teacher reviewer's student
    left flat off flat.frag's input, a common slip, and was told to correct what the linker names)."""
    hints = []
    for line in lines:
        if m := _INTERPOLATION.search(line):
            name, theirs, ours = m.groups()
            line_no, type_ = next(((d.line, d.type) for d in fdecl if d.storage == "in" and d.name == name), (None, "vec3"))
            qualifier = "" if theirs in ("no", "smooth") else f"{theirs} "
            hints.append(f"{fname}{f':{line_no}' if line_no else ''}: declare the input as the vertex shader "
                         f"declares its output, {qualifier}in {type_} {name}; (the two must agree on "
                         f"{theirs if theirs != 'no' else ours} interpolation)")  # fmt: skip
    return hints


def _recursion_located(messages: list[str], sources: dict[str, str]) -> list[str]:
    """Mesa reports static recursion at 0:0 (a teacher's unused ``float fact(float)``): put it at the function's
    definition, and say what GLSL has instead."""
    out = []
    for message in messages:
        found = re.match(r"(\S+?):0:0: (error: function `(\w+) (\w+)\(([^`']*)\)' has static recursion)", message)
        if found and found.group(1) in sources:
            file, said, returns, name, params = found.groups()
            code = strip_comments(sources[file])
            # this overload: its return type and its parameters' types, in order (Mesa names them so)
            types = r"\s*,\s*".join(rf"(?:\w+\s+)*{re.escape(t.strip())}\b[^,)]*" for t in params.split(",") if t.strip())
            where = (re.search(rf"\b{returns}\s+{name}\s*\(\s*{types}\s*\)\s*\{{", code)
                     or re.search(rf"\b\w+\s+{name}\s*\([^;{{}}]*\)\s*\{{", code))  # fmt: skip
            at = f"{code.count(chr(10), 0, where.start()) + 1}:1" if where else "0:0"
            message = f"{file}:{at}: {said}: GLSL has no recursion; write it as a loop"
        out.append(message)
    return out


def _non_ascii_hints(messages: list[str], sources: dict[str, str]) -> list[str]:
    """A note for each line a compiler message names that holds a character GLSL does not allow (not ASCII):
    the compiler itself reports only a syntax error there (a reviewer's "unexpected end of file")."""
    notes = []
    for message in messages:
        found = re.match(r"(\S+?):(\d+):", message)
        if not found or found.group(1) not in sources:
            continue
        lines = sources[found.group(1)].splitlines()
        n = int(found.group(2))
        text = lines[n - 1] if 0 < n <= len(lines) else ""
        text = re.sub(r"/\*.*?(\*/|$)", "", text).split("//", 1)[0]  # a comment may hold anything
        odd = sorted({ch for ch in text if ord(ch) > 127})
        shown = ", ".join("a byte that is not UTF-8" if ch == "\ufffd" else repr(ch) for ch in odd)
        note = f"{found.group(1)}:{n}: holds {shown}: GLSL allows only ASCII outside comments"
        if odd and note not in notes:
            notes.append(note)
    return notes


class Renderer:
    def __init__(self):
        t0 = time.perf_counter()
        self.ctx = create_context()
        self.context_seconds = time.perf_counter() - t0
        self.info = context_info(self.ctx)
        self.programs: dict = {}

    def program(self, pair, profile, mode: str) -> tuple[BoundProgram, float]:
        key = (pair.vertex_source, pair.fragment_source, profile.name, profile.path, mode)
        if key in self.programs:
            return self.programs[key], 0.0
        t0 = time.perf_counter()
        try:
            bound = BoundProgram(self.ctx, pair, profile, mode)
        except ShaderError as exc:
            bound = exc
        self.programs[key] = bound
        return bound, time.perf_counter() - t0

    def render(self, case, pair, profile) -> tuple[np.ndarray, dict, list]:
        import moderngl

        ctx = self.ctx
        seconds = {"context": self.context_seconds}
        self.context_seconds = 0.0  # counted once, on the first render
        bound, seconds["compile"] = self.program(pair, profile, case.scene.shading)
        if isinstance(bound, ShaderError):
            raise bound
        scene = case.scene
        W, H = scene.camera.width, scene.camera.height
        mesh = drawn_mesh(scene)
        t0 = time.perf_counter()
        streams = {"position": mesh.positions, "normal": mesh.normals, "texcoord": mesh.uvs}
        buffers = [ctx.buffer(np.ascontiguousarray(streams[role], dtype="f4").tobytes()) for role in bound.attributes]
        content = [
            (buf, f"{streams[role].shape[1]}f", name)
            for buf, (role, name) in zip(buffers, bound.attributes.items())
        ]
        ibo = ctx.buffer(np.ascontiguousarray(mesh.triangles, dtype="i4").tobytes())
        vao = ctx.vertex_array(bound.prog, content, ibo)
        texels = np.ones((1, 1, 3)) if scene.texture.is_white else scene.texture.texels
        rgba = np.concatenate([texels, np.ones(texels.shape[:2] + (1,))], axis=-1).astype("f4")
        tex = ctx.texture((rgba.shape[1], rgba.shape[0]), 4, np.ascontiguousarray(rgba).tobytes(), dtype="f4")
        filt = moderngl.LINEAR if scene.texture.filter == "linear" else moderngl.NEAREST
        tex.filter = (filt, filt)
        tex.repeat_x = tex.repeat_y = scene.texture.wrap == "repeat"
        tex.use(0)
        colour = ctx.texture((W, H), 4, dtype="f4")
        depth = ctx.depth_renderbuffer((W, H))
        fbo = ctx.framebuffer(color_attachments=[colour], depth_attachment=depth)
        bound.set_uniforms(role_values(case))
        fbo.use()
        ctx.viewport = (0, 0, W, H)
        ctx.enable(moderngl.DEPTH_TEST)
        ctx.disable(moderngl.CULL_FACE | moderngl.BLEND)
        fbo.clear(*(float(c) for c in scene.background), 0.0, depth=1.0)  # the case's clear colour
        vao.render(moderngl.TRIANGLES)
        ctx.finish()
        seconds["render"] = time.perf_counter() - t0
        t0 = time.perf_counter()
        data = fbo.read(components=4, dtype="f4")
        image = np.frombuffer(data, dtype="f4").reshape(H, W, 4)[::-1, :, :3].copy()  # GL reads bottom row first
        seconds["readback"] = time.perf_counter() - t0
        for obj in (vao, ibo, *buffers, tex, fbo, colour, depth):
            obj.release()
        return image, seconds, list(bound.warnings)


def send_message(stream, obj) -> None:
    """Length-prefixed pickle: the parent and the worker talk through a pair of pipes."""
    data = pickle.dumps(obj, protocol=pickle.HIGHEST_PROTOCOL)
    stream.write(struct.pack("<Q", len(data)) + data)
    stream.flush()


def receive_message(stream):
    header = stream.read(8)
    if len(header) < 8:
        raise EOFError("the other side closed the pipe")
    (size,) = struct.unpack("<Q", header)
    data = stream.read(size)
    if len(data) < size:
        raise EOFError("the other side closed the pipe")
    return pickle.loads(data)


# Bytes of data a worker may allocate: over the shipped cases it peaked at about 0.2 GiB (measured when there were 18).
WORKER_MEMORY = 4 << 30


def limit_memory(limit: int = WORKER_MEMORY) -> None:
    """Bound the worker's heap (``RLIMIT_DATA``): a shader that makes the compiler allocate without end (a
    reviewer's 2 KB of nested macros reached 2.9 GB in 20 s) then fails this render, not the machine."""
    try:
        import resource

        _, hard = resource.getrlimit(resource.RLIMIT_DATA)
        cap = limit if hard == resource.RLIM_INFINITY else min(limit, hard)
        resource.setrlimit(resource.RLIMIT_DATA, (cap, hard))
    except (ImportError, ValueError, OSError):  # not on this OS: the time limit still holds
        pass


def worker_main() -> None:
    """Serve jobs from the parent until stdin closes: ``("info",)`` or ``("render", case, pair, profile)``.

    The protocol uses the original stdout; fd 1 is pointed at stderr first, so
    anything a driver prints cannot corrupt it.
    """
    reply = os.fdopen(os.dup(1), "wb")
    os.dup2(2, 1)
    limit_memory()
    jobs = sys.stdin.buffer
    renderer = None
    while True:
        try:
            job = receive_message(jobs)
        except EOFError:
            return
        try:
            renderer = renderer or Renderer()
            if job[0] == "info":
                send_message(reply, ("ok", renderer.info))
            else:
                send_message(reply, ("ok", *renderer.render(*job[1:])))
        except ShaderError as exc:
            send_message(reply, ("shader-error", str(exc)))
        except Exception as exc:  # noqa: BLE001  the GL stack failed: report it, keep serving
            send_message(reply, ("error", f"{type(exc).__name__}: {exc}\n{traceback.format_exc(limit=3)}"))


if __name__ == "__main__":
    worker_main()
