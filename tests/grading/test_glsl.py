"""Reading GLSL without a GPU: declarations (as students write them) and compile logs."""

import pytest

from conformance.grading.glsl import (
    compile_messages,
    declarations,
    declared_location,
    names_in_code,
    only_places_vertices,
    portability_warnings,
    uniform_block_members,
    unset_local_warnings,
)

SOURCE = """#version 330 core
// uniform vec3 commented_out;
layout(location = 1) in vec3 vs_in_norm;
uniform vec3 light_pos = vec3( 0, 5, 5 );   /* the lab's code gives defaults */
uniform vec4 La = vec4(0.1f, 0.1f, 0.1f, 1), Ld;
flat out vec3 vs_out_light;
float helper(in vec2 s);
void f(in vec3 x) { }
"""


def test_declarations_with_initializers_layouts_and_lists():
    found = {(d.storage, d.type, d.name, d.line) for d in declarations(SOURCE)}
    assert found == {
        ("in", "vec3", "vs_in_norm", 3),
        ("uniform", "vec3", "light_pos", 4),
        ("uniform", "vec4", "La", 5),
        ("uniform", "vec4", "Ld", 5),
        ("out", "vec3", "vs_out_light", 6),
    }


def test_code_the_preprocessor_leaves_out_declares_nothing():
    """A teacher's light_dir inside #if 0 was read as declared and unused, so the directional cases were judged and
    failed ("never use light_dir"); with the lines deleted they are skipped. Conditions that are a number or
    [!]defined(NAME) are evaluated, anything else keeps every branch."""
    lines = ["#version 330 core", "#if 0", "uniform vec3 light_dir;", "#endif", "uniform vec3 light_pos;",
             "#ifdef GL_ES", "uniform float es;", "#else", "uniform float desktop;", "#endif",
             "#define USE_X", "#ifndef USE_X", "uniform float not_x;", "#elif 1", "uniform float elif_one;",
             "#endif", "#if GL_ARB_shading_language_420pack", "uniform float unknown;", "#else",
             "uniform float unknown_else;", "#endif", "#if 0", "#if 1", "uniform float nested;", "#endif",
             "#else", "uniform float else_on;", "#endif", "#if 1", "uniform float one;", "#elif 1",
             "uniform float never;", "#endif", "void main() {}"]  # fmt: skip
    source = "\n".join(lines)
    found = {d.name: d.line for d in declarations(source)}
    assert found == {"light_pos": 5, "desktop": 9, "elif_one": 15, "unknown": 18, "unknown_else": 20, "else_on": 27,
                     "one": 30}  # fmt: skip
    # a diff reviewer's: an extension's macro may be defined (Mesa defines this one), a name defined in a branch that
    # may not run may be too, and a core shader's compatibility macro is not defined
    kept = ["#version 330 core", "#ifdef GL_ARB_explicit_attrib_location", "layout(location = 0) out vec4 a;",
                       "#else", "out vec4 b;", "#endif", "#if __VERSION__ >= 400", "#define HIGH", "#endif",
                       "#ifndef HIGH", "uniform vec3 c;", "#endif", "#ifdef GL_compatibility_profile", "uniform vec3 d;",
                       "#else", "uniform vec3 e;", "#endif", "void main() {}"]  # fmt: skip
    assert [d.name for d in declarations("\n".join(kept))] == ["a", "b", "c", "e"]


def test_a_condition_on_macros_the_file_defines_to_numbers_is_evaluated():
    """A teacher reviewer's correct shader was warned of the discard in its ``#if USE_BLINN``, two lines after
    ``#define USE_BLINN 0``. Names defined to numbers, ``defined``, ``!``, ``&&``, ``||``, comparisons and
    parentheses are read by C's precedence; a name that may be defined otherwise, or an operator not read, keeps
    every branch."""
    from conformance.grading.glsl import discard_warnings

    head = ["#version 330 core", "#define A 0", "#define B 2", "#if __VERSION__ >= 400", "#define MAYBE 1", "#endif",
            "#define OCT 00"]  # fmt: skip
    for condition, read in [("A", False), ("B", True), ("!A && B == 2", True), ("A || B < 2", False),
                            ("(A || B) && !defined(GL_ES)", True), ("B > 1 && (A", True), ("MAYBE", True),
                            ("A + 1", True), ("UNKNOWN", True), ("defined(A) && A", False), ("1 2", True),
                            ("definedA", True), ("OCT", True), ("010", True)]:  # fmt: skip
        source = "\n".join([*head, f"#if {condition}", "uniform float x;", "#endif", "void main() {}"])
        assert bool(declarations(source)) == read, condition
    off = "#version 330 core\n#define USE_BLINN 0\nvoid main() {\n#if USE_BLINN\n  discard;\n#endif\n}\n"
    assert discard_warnings(off, "phong.frag") == []
    assert discard_warnings(off.replace("USE_BLINN 0", "USE_BLINN 1"), "phong.frag")


def test_compile_logs_name_the_file_and_line():
    mesa = "GLSL Compiler failed\n\nfragment_shader\n=============\n0:12(5): error: `Kx' undeclared\n"
    nvidia = "vertex_shader\n=====\n0(7) : error C1008: undefined variable \"Kx\"\n"
    files = {"vertex_shader": "phong.vert", "fragment_shader": "phong.frag"}
    assert compile_messages(mesa, files) == ["phong.frag:12:5: error: `Kx' undeclared"]
    assert compile_messages(nvidia, files) == ['phong.vert:7: error C1008: undefined variable "Kx"']
    # a #line directive renumbers the lines: the file's own line is given (a teacher's #line 9000 3 on line 23)
    source = "\n".join(["#version 330 core"] + ["// ..."] * 21 + ["#line 9000 3"] + ["float a = 1.0;"] * 10)
    renumbered = "fragment_shader\n=====\n3:9008(2): error: syntax error\n"
    said = ("phong.frag:32:2: error: syntax error (the compiler's line 9008 of source string 3: a #line directive "
            "renumbers the lines)")
    assert compile_messages(renumbered, files, {"phong.frag": source}) == [said]


def test_built_ins_the_core_profile_removed_are_warned_of():
    """A teacher's texture2D under #version 330 core scored 100 % on Mesa; a strict driver refuses to compile it."""
    source = "#version 330 core\n// texture2D in a comment is fine\nvoid main() {\n  c = texture2D(t, uv);\n}\n"
    assert portability_warnings(source, "flat.frag") == [
        ("flat.frag:4: texture2D is not in GLSL 330 core profile: Mesa accepts it, stricter drivers refuse to "
         "compile it; use texture")]  # fmt: skip
    shim = source.replace("// texture2D in a comment", "#define texture2D texture\n//")
    assert portability_warnings(shim, "f") == []  # the name is the shader's own macro
    assert "GLSL 300 ES" in portability_warnings(source.replace("330 core", "300 es"), "f")[0]
    assert portability_warnings(source.replace("core", "compatibility"), "f") == []
    assert portability_warnings(source.replace("330 core", "120"), "f") == []
    assert portability_warnings("#version 330 core\nvoid main() { gl_FragColor = c; }", "f")[0].startswith(
        "f:2: gl_FragColor is not in")


def test_names_in_code_skip_comments_declarations_blocks_structs_and_members():
    source = """#define SHININESS 1
uniform vec3 Ka; // Ka in a comment
layout(binding = (1)) uniform Material { vec3 Kd; vec3 Ks; } material;
struct Light { vec3 La; };
in vec3 p;
layout(location = 0) out vec4 colour;
vec3 shade(in vec3 a) { return a * Ls; }  /* Ks */
void main() { vec3 e = normalize(eye_pos - p); colour = vec4(material.Kd + light.Ka, 1); }
"""
    names = ("Ka", "Kd", "Ks", "La", "Ls", "eye_pos", "p", "colour", "SHININESS")
    named = set(names) & names_in_code([source])
    assert named == {"Ls", "eye_pos", "p", "colour"}  # Kd and Ka only as members of something else


def test_names_in_code_is_linear_on_a_long_statement():
    # the pattern that made a searched regular expression take a minute (see glsl._KEYWORD)
    assert "Ka" not in names_in_code(["uniform flat " * 40_000 + "{" + "x " * 100_000])


def test_the_members_of_uniform_blocks_are_read_with_their_block_and_line():
    source = ("#version 330 core\n// uniform Fake { vec3 X; };\nuniform vec3 eye_pos;\nlayout(std140) uniform Lighting {\n"
              "  vec3 La; vec3 Ld, Ls;\n  float shininess[2];\n} lighting;\nuniform mat4 MVP;\n")  # fmt: skip
    assert uniform_block_members(source) == {name: ("Lighting", 4, "lighting") for name in ("La", "Ld", "Ls", "shininess")}
    assert uniform_block_members("uniform vec3 La;\nstruct Light { vec3 La; };\n") == {}
    # GLSL 4.40 member layouts: the qualifier's commas and numbers are no members
    source = "uniform Lighting {\n layout(offset = 0, align = 16) vec3 La;\n layout(offset = 32) vec3 Ld, Ls;\n};\n"
    assert uniform_block_members(source) == {name: ("Lighting", 1, "") for name in ("La", "Ld", "Ls")}


def test_a_view_matrix_that_only_places_the_vertices_is_told_from_view_space_lighting():
    fragment = "uniform vec3 eye_pos;\nout vec4 fs_out_col;\nvoid main() { fs_out_col = vec4(eye_pos, 1); }\n"
    world = ("uniform mat4 proj; uniform mat4 view; uniform mat4 world;\nin vec3 vs_in_pos; out vec3 vs_out_pos;\n"
             "void main() {\n  vec4 w = world * vec4(vs_in_pos, 1);\n  mat4 vp = proj * view;\n  gl_Position = vp * w;\n"
             "  vs_out_pos = w.xyz;\n}\n")  # fmt: skip
    assert only_places_vertices("view", world, fragment)
    # in view space the position (or the light) is brought through view too, or view is used where this cannot follow
    elsewhere = {
        "an output": world.replace("vs_out_pos = w.xyz;", "vs_out_pos = (view * w).xyz;"),
        "a local into an output": world.replace("mat4 vp = proj * view;", "mat4 vp = proj * view; vec4 v = view * w; "
                                                "vs_out_pos.xyz = v.xyz;"),
        "a helper function": world.replace("void main() {", "vec3 eye(vec3 p) { return (view * vec4(p, 1)).xyz; }\n"
                                           "void main() {"),
        "a macro": "#define VIEW view\n" + world,
        "a condition": world.replace("mat4 vp", "if (view[3][3] > 0.0) vs_out_pos = vec3(1);\n  mat4 vp"),
        "an else branch": world.replace("vs_out_pos = w.xyz;", "if (w.w < 0.0) vs_out_pos = vec3(0);\n"
                                        "  else vs_out_pos = (view * w).xyz;"),
    }  # fmt: skip
    for where, vertex in elsewhere.items():
        assert not only_places_vertices("view", vertex, fragment), where
    assert not only_places_vertices("view", world, fragment.replace("vec4(eye_pos, 1)", "view * vec4(eye_pos, 1)"))


def test_following_the_view_matrix_is_linear_on_long_member_chains():
    """A diff reviewer's `view.a.a.a...` of 64 KiB took 329 s: every member of the chain started a match."""
    main = "uniform mat4 view;\nvoid main() {\n  vec4 x = view" + ".a" * 32_000 + ";\n  gl_Position = x;\n}\n"
    assert only_places_vertices("view", main, "void main() {}")


def test_the_location_of_an_output_is_read_in_either_qualifier_order():
    cases = {"layout(location = 1) out vec4 c;": 1, "out layout(location = 0x2) vec4 c;": 2, "out vec4 c;": None,
             "layout(location = 3, index = 0) out highp vec4 c;": 3, "layout(location = 2) out vec4 d;\nout vec4 c;": None,
             "#define L 1\nlayout(location = L) out vec4 c;": 1, "#define L 0x0\nlayout(location=L) out vec4 c;": 0,
             "layout(location = L) out vec4 c;": None, "#define L (1)\nlayout(location = L) out vec4 c;": 1,
             "#define M 2\n#define L M\nlayout(location = L) out vec4 c;": 2,  # a diff reviewer's
             "#define L M\n#define M L\nlayout(location = L) out vec4 c;": None}  # fmt: skip
    for source, location in cases.items():
        assert declared_location(source, "c") == location, source
    assert declared_location("layout(x) out " + "out " * 20_000 + "vec4 c;", "c") is None  # linear, not 35 s


def test_a_local_read_where_it_may_have_no_value_is_warned_of():
    """A teacher's `vec3 specular;` set only under `if (ndl > 0.0)` passed on llvmpipe (Mesa reads 0)."""
    body = "#version 330 core\nout vec4 c;\nvoid main()\n{{\n{}\n}}\n"
    branch = "vec3 s;\nif (k > 0.0) {\n  s = vec3(1);\n}\nc = vec4(s, 1);"
    assert unset_local_warnings(body.format(branch), "p.frag") == [(
        "p.frag:9: s is read here but given a value only inside a block above it (an if without else, or a loop): "
        "where that block does not run, it is undefined (Mesa reads 0, another driver anything). Fix: give it a "
        "value where it is declared: vec3 s = vec3(0);")]  # fmt: skip
    braceless = "vec3 s;\nif (k > 0.0) s = vec3(1);\nc = vec4(s, 1);"  # the teacher's own pattern, without braces
    assert "p.frag:7: s is read here but given a value only inside a block" in unset_local_warnings(
        body.format(braceless), "p.frag")[0]
    accumulated = "float d;\nfor (int i = 0; i < 2; i++) d += 1.0;\nc = vec4(d);"
    assert "p.frag:6: d is read here before it is given a value" in unset_local_warnings(body.format(accumulated), "p.frag")[0]
    assert "float d = 0.0;" in unset_local_warnings(body.format(accumulated), "p.frag")[0]
    fine = [
        "vec3 s;\ns = vec3(1);\nc = vec4(s, 1);",  # given a value in its own block
        "vec3 s;\nif (k > 0.0) s = vec3(1); else s = vec3(0);\nc = vec4(s, 1);",  # perhaps on every path
        "vec3 s;\ns.x = 1.0; s.yz = vec2(0);\nc = vec4(s, 1);",  # written in part: not judged
        "vec3 s = vec3(0);\nif (k > 0.0) s = vec3(1);\nc = vec4(s, 1);",
        # a diff reviewer's correct ones: read inside the block that set it, in a loop, below it; a switch; modf
        "vec3 s;\nif (k > 0.0) {\n  s = vec3(1);\n  c += vec4(s, 1);\n}",
        "float m;\nfor (int i = 0; i < 2; i++) {\n  m = float(i);\n  c.x += m;\n}",
        "vec3 r;\nif (k > 0.0) {\n  r = vec3(1);\n  if (k > 1.0) { c.x = r.x; }\n}",
        "float s;\nswitch (n) { case 0: s = 1.0; break; default: s = 2.0; }\nc = vec4(s);",
        "float ip;\nfloat f = modf(k, ip);\nc = vec4(ip);",
    ]
    for text in fine:
        assert unset_local_warnings(body.format(text), "p.frag") == [], text
    struct = "#version 330 core\nstruct L { vec3 p; float k; };\nuniform L l;\nvoid main() { float k = l.k; }\n"
    assert unset_local_warnings(struct, "p.frag") == []  # a member, not a local
    out_param = "void f(out vec3 v) { v = vec3(1); }\nvoid main() { vec3 s; f(s); c = vec4(s, 1); }"
    assert unset_local_warnings(out_param, "p.frag") == []  # set by the call: not judged


def test_recursion_is_placed_at_the_recursive_overload():
    """Mesa says static recursion at 0:0 with the function's signature; a diff reviewer's overloads were placed at
    the first function of the name."""
    from conformance.backends.gl_worker import _recursion_located

    src = "#version 330 core\nfloat twice(float x) { return 2.0 * x; }\nvec3 twice(vec3 v) { return twice(v); }\n"
    (said,) = _recursion_located(["p.frag:0:0: error: function `vec3 twice(vec3)' has static recursion"], {"p.frag": src})
    assert said.startswith("p.frag:3:1: error: function `vec3 twice(vec3)' has static recursion: GLSL has no recursion")


def test_a_power_of_a_bare_dot_product_is_warned_of():
    """A teacher's clamp(pow(dot(e, r), p), 0, 1) scored 100 %: Mesa's NaN for pow of a negative base came out 0 after
    the clamp, which GLSL does not promise."""
    from conformance.grading.glsl import negative_power_warnings

    lines = ["float a = clamp(pow(dot(e, r), s), 0.0, 1.0);", "float b = pow(clamp(dot(e, r), 0.0, 1.0), s);",
             "float c = pow(max(dot(e, r), 0.0), s);", "// pow(dot(e, r), s) in a comment", "float d = pow(dot(n,\n  h), s);"]
    source = "\n".join(lines)
    said = negative_power_warnings(source, "phong.frag")
    assert [w.split(" takes")[0] for w in said] == ["phong.frag:1: pow(dot(e, r), ...)", "phong.frag:5: pow(dot(n, h), ...)"]
    assert "clamp the base first" in said[0]


def test_a_light_kind_told_by_part_of_the_direction_is_warned_of():
    """Teacher reviewers' students told the light's kind by light_dir.x, .y, .z or .xy alone: a directional light with
    that part 0 is taken for a point light at the origin, and the cases cannot hold every direction (a .y test and an
    .xy one scored 100 %). Every component compared is the whole vector, and the lab's own test is not warned of."""
    from conformance.grading.glsl import PARTIAL_LIGHT_KIND, light_kind_warnings

    for test in ("light_dir.y != 0.0", "light_dir . z > 0.0", "light_dir[0] == 0.0", "light_dir.x==0.0",
                 "light_dir.xy != vec2(0)", "light_dir.rb == vec2(0.0)"):  # fmt: skip
        (said,) = light_kind_warnings(f"void main() {{\n  bool d = {test};\n}}", "phong.frag", ["light_dir"])
        assert said.startswith(f"phong.frag:2: {PARTIAL_LIGHT_KIND} light_dir") and "light_dir != vec3(0)" in said
    for fine in ("light_dir != vec3(0)", "light_dir.x != 0.0 || light_dir.y != 0.0 || light_dir.z != 0.0",
                 "light_dir.xyz != vec3(0)", "light_dir.xy != vec2(0) || light_dir.z != 0.0",
                 "length(light_dir) > 0.0", "-normalize(light_dir).y * 2.0"):  # fmt: skip
        assert light_kind_warnings(f"bool d = {fine};", "phong.frag", ["light_dir"]) == [], fine
    # by the position: a point light at the origin is taken for a directional one (a teacher reviewer's scored 100 %)
    from conformance.grading.glsl import KIND_BY_POSITION

    for test in ("light_pos != vec3(0)", "vec3(0.0) == light_pos", "length(light_pos) > 0.0", "any(notEqual(light_pos, vec3(0)))",
                 "dot(light_pos, light_pos) > 0.0", "light_pos.xyz != vec3(0)"):  # fmt: skip
        (said,) = light_kind_warnings(f"void main() {{\n  bool d = {test};\n}}", "phong.frag", ["light_dir"], ["light_pos"])
        assert said.startswith(f"phong.frag:2: {KIND_BY_POSITION}, light_pos") and "light_dir != vec3(0)" in said, test
    for fine in ("light_pos - vs_out_pos", "length(light_pos - p) > 0.0", "light_dir != vec3(0)", "my_light_pos != a"):
        assert light_kind_warnings(f"bool d = {fine};", "phong.frag", ["light_dir"], ["light_pos"]) == [], fine
    from pathlib import Path

    reference = (Path(__file__).resolve().parents[2] / "shaders" / "reference" / "phong.frag").read_text()
    assert light_kind_warnings(reference, "phong.frag", ["light_dir"]) == []


def test_a_texture_sampled_with_a_bias_or_at_another_level_is_warned_of():
    """A teacher reviewer's texture(texImage, uv, 3.0) scored 100 %: the harness's textures have one level, and a
    lab program with mipmaps would blur them. Level 0 and a plain lookup are the lab's."""
    from conformance.grading.glsl import NO_MIPMAPS, texture_level_warnings

    for call in ("texture(texImage, vs_out_tex0.st, 3.0)", "textureLod(texImage, uv, 2.0)", "textureLod(texImage, uv, b)"):
        (said,) = texture_level_warnings(f"void main() {{\n  vec4 t = {call};\n}}", "phong.frag")
        assert said.startswith("phong.frag:2: samples the texture with") and NO_MIPMAPS in said
    for call in ("texture(texImage, vs_out_tex0.st)", "texture(texImage, vec2(f(a, b), 1.0))", "textureLod(texImage, uv, 0.0)",
                 "texture(texImage, uv, 0.0)"):  # fmt: skip  a bias of 0: a teacher reviewer's was warned of
        assert texture_level_warnings(f"vec4 t = {call};", "phong.frag") == [], call


def test_a_discard_is_warned_of_with_its_line():
    """A teacher reviewer's discard of dark texels scored 100 %: no shipped texture is that dark. A discard in a
    comment, in code the preprocessor leaves out or inside another word is none."""
    from conformance.grading.glsl import DISCARDS, discard_warnings

    (said,) = discard_warnings("void main() {\n  vec4 t = texture(texImage, uv);\n  if (t.r < 0.2) discard;\n}", "phong.frag")
    assert said.startswith(f"phong.frag:3: {DISCARDS}")
    for fine in ("// if (t.r < 0.2) discard;", "#if 0\ndiscard;\n#endif", "float discarded = 1.0;", "/* discard */"):
        assert discard_warnings(f"void main() {{\n{fine}\n}}", "phong.frag") == [], fine


def test_noperspective_inputs_are_warned_of_with_their_lines():
    from conformance.grading.glsl import NOPERSPECTIVE, noperspective_warnings

    source = ("#version 330 core\n// noperspective in vec3 a;\nin vec3 b;\nnoperspective in vec3 light;\n"
              "noperspective out vec4 colour;\nin noperspective vec2 uv[2];\n")  # fmt: skip
    assert noperspective_warnings(source, "gouraud.frag") == [
        f"gouraud.frag:4: in light is {NOPERSPECTIVE} (the lab's varyings are smooth, the default)",
        f"gouraud.frag:6: in uv is {NOPERSPECTIVE} (the lab's varyings are smooth, the default)"]  # fmt: skip


def test_noperspective_inputs_are_told_in_blocks_and_declarations_of_several_names():
    """The review of stop 28: an input block's members and a declaration's second name were missed."""
    from conformance.grading.glsl import NOPERSPECTIVE, noperspective_warnings

    source = ("#version 410 core\nin VS_OUT {\n  vec3 pos;\n  noperspective vec3 normal, tangent;\n} fs_in;\n"
              "noperspective in Lit { vec3 light; vec2 uv[2]; } lit;\nnoperspective in vec3 a, b[3], c;\n"
              "in Smooth { vec3 kept; };\nout vec4 fs_out_col;\n")  # fmt: skip
    said = [w.replace(f" {NOPERSPECTIVE} (the lab's varyings are smooth, the default)", "")
            for w in noperspective_warnings(source, "phong.frag")]  # fmt: skip
    assert said == ["phong.frag:4: in fs_in.normal, fs_in.tangent are", "phong.frag:6: in lit.light is",
                    "phong.frag:6: in lit.uv is", "phong.frag:7: in a, b, c are"], said  # fmt: skip


@pytest.mark.parametrize("source", ["pow(" * 40000, "texture(s, " * 40000, "in x " * 40000,
                                    "noperspective in vec3 a;" * 10000, "pow(dot(" * 40000, "mix(a, b, " * 40000,
                                    "mix(normalize(light_dir), b, float(" * 20000,
                                    "flat in vec3 " + "a" * 100000 + " b;",
                                    "#version 330 core\n#if 1" + " " * 100000 + "+\nuniform float x;\n#endif\n",
                                    "if (x > 0.0) pow(x, 2.0);" * 20000, "x = dot(e, r); pow(x, " * 20000,
                                    "void f(out vec3 s) { if (c) s = a; }" * 10000, "vec3 a, " * 40000,
                                    "void f(out vec3 s) {" * 20000],
                         ids=["pow", "texture", "in", "noperspective", "pow-dot", "mix", "mix-normalize", "long-name",
                              "if-spaces", "pow-guarded", "pow-of-a-name", "out-parameter", "declarators",
                              "out-unclosed"])  # fmt: skip
def test_the_static_checks_take_linear_time_on_a_hostile_file(source):
    """Student code is untrusted: a scan from each unclosed call to the end of the file hung on these (minutes:
    quadratic in the file's length). A guard against a hang, not a speed measure: each check reads them in well
    under a second, and only a quadratic scan comes near the bound."""
    import time

    from conformance.grading import glsl

    checks = [glsl.texture_level_warnings, glsl.negative_power_warnings, glsl.noperspective_warnings,
              glsl.flat_input_warnings, glsl.discard_warnings, glsl.unset_local_warnings, glsl.out_parameter_warnings,
              lambda code, file: glsl.blend_warnings(code, file, ["light_dir", "light_pos"]),
              lambda code, file: glsl.light_kind_warnings(code, file, ["light_dir"], ["light_pos"]),
              lambda code, file: glsl.declarations(code)]  # fmt: skip
    for check in checks:
        t0 = time.process_time()
        check(source, "phong.frag")
        assert time.process_time() - t0 < 10.0, getattr(check, "__name__", check)


def test_a_blend_by_a_weight_of_0_or_1_of_a_normalised_light_is_warned_of():
    """A teacher reviewer's mix(normalize(light_pos - p), -normalize(light_dir), isDir), isDir = float(light_dir !=
    vec3(0)), scored 100 %: Mesa makes the mix a select, and a driver that blends gets 0 * NaN = NaN from the
    normalised zero vector of the other light. A select, a weight that is more than one float() or step() call, and a
    blend that normalises no light are not warned of (a code reviewer's two-sided normal, float(gl_FrontFacing))."""
    from conformance.grading.glsl import BLENDS_BOTH, blend_warnings

    lights = ["light_dir", "light_pos"]
    for code in ("vec3 l = mix(normalize(light_pos - p), -normalize(light_dir), float(light_dir != vec3(0)));",
                 "float isDir = float(light_dir != vec3(0));\nvec3 l = mix(normalize(light_pos - p), d, isDir);",
                 "vec3 l = mix(a, -normalize(light_dir), step(0.5, k));"):  # fmt: skip
        (said,) = blend_warnings(f"void main() {{\n{code}\n}}", "phong.frag", lights)
        assert said.startswith("phong.frag:") and BLENDS_BOTH in said and "c ? a : b" in said, code
    for fine in ("vec3 l = d != vec3(0) ? -normalize(light_dir) : normalize(light_pos - p);",
                 "vec3 c = mix(a, b, float(k > 0.0));", "vec3 l = mix(normalize(light_pos - p), a, 0.5);",
                 "vec3 l = mix(normalize(light_pos - p), b, bvec3(k));",
                 "vec3 n = mix(-normalize(n0), normalize(n0), float(gl_FrontFacing));",
                 "vec3 l = mix(normalize(light_pos - p), b, float(i) / 10.0);",
                 "float t = float(i) * 0.1;\nvec3 l = mix(normalize(light_pos - p), b, t);",
                 "vec3 l = mix(normalize(light_pos - p), b, step(0.5, x) * 0.5 + 0.25);"):  # fmt: skip
        assert blend_warnings(f"void main() {{\n{fine}\n}}", "phong.frag", lights) == [], fine


def test_flat_inputs_are_told_with_their_names():
    from conformance.grading.glsl import FLAT_INPUT, flat_input_warnings

    source = "#version 330 core\nflat in vec3 vs_out_pos, vs_out_norm;\nin vec2 uv;\nflat out vec4 colour;\n"
    assert flat_input_warnings(source, "phong.frag") == [
        f"phong.frag:2: in vs_out_pos, vs_out_norm are {FLAT_INPUT} (the lab's varyings are smooth, the default)"]
    # a code reviewer's: an integer input must be flat, and a layout's commas name nothing
    source = "flat in int material;\nlayout(location = 0, component = 1) flat in vec3 n;\nflat in ivec2 cell;\n"
    assert flat_input_warnings(source, "phong.frag") == [
        f"phong.frag:2: in n is {FLAT_INPUT} (the lab's varyings are smooth, the default)"]
    # a warning, not the head of a passing row: a teacher reviewer's correct ambient varying was flat
    from conformance.grading.batch import _passing_headline

    assert _passing_headline(flat_input_warnings("flat in vec3 vs_out_ambient;\n", "phong.frag")) == ""


def test_the_static_checks_read_what_a_teacher_reviewer_wrote_around_them():
    """Correct code each check had warned of, and wrong code each had missed (teacher review 30)."""
    from conformance.grading.glsl import (
        light_kind_warnings,
        negative_power_warnings,
        out_parameter_warnings,
        unset_local_warnings,
    )

    def main(body: str) -> str:
        return f"#version 330 core\nvoid main()\n{{\n{body}\n}}\n"

    # a power that runs only where its base tested positive, by if or by ?: is defined
    guarded = ["float si = 0.0;\nif (dot(e, r) > 0.0)\n\tsi = pow(dot(e, r), s);",
               "float si = 0.0;\nif (ndl > 0.0 && dot(e, r) > 0.0) { si = pow(dot(e, r), s); }",
               "float rde = dot(e, r);\nvec3 c = rde <= 0.0 ? vec3(0) : Ls * pow(rde, s);",
               "float si = dot(e, r) > 0.0 ? pow(dot(e, r), s) : 0.0;"]
    for body in guarded:
        assert negative_power_warnings(main(body), "p.frag") == [], body
    # ... and one of a name given a bare dot, or run where the base is not positive, is not
    unguarded = ["float rde = dot(e, r);\nfloat si = clamp(pow(rde, s), 0.0, 1.0);",
                 "float si = 0.0;\nif (dot(e, r) > 0.0) si = 1.0;\nsi = pow(dot(e, r), s);",
                 "float rde = dot(e, r);\nvec3 c = rde <= 0.0 ? Ls * pow(rde, s) : vec3(0);"]
    for body in unguarded:
        assert len(negative_power_warnings(main(body), "p.frag")) == 1, body
    assert negative_power_warnings(main("float x = dot(e, r);\nx = max(x, 0.0);\nfloat si = pow(x, s);"), "p.frag") == []
    # the kind told by the direction first: a later test of the position is a leftover, not the kind's test
    first = main("vec3 l = light_dir == vec3(0) ? normalize(light_pos - p) : light_pos == vec3(0) ? -normalize("
                 "light_dir) : -normalize(light_dir);")  # fmt: skip
    assert light_kind_warnings(first, "p.frag", ["light_dir"], ["light_pos"]) == []
    only = main("vec3 l = light_pos != vec3(0) ? normalize(light_pos - p) : -normalize(light_dir);")
    assert "tells the light's kind by the light's position" in light_kind_warnings(only, "p.frag", ["light_dir"], ["light_pos"])[0]
    # the kind told by the direction normalised first: NaN for every point light
    said = light_kind_warnings(main("vec3 dir = normalize(light_dir);\nvec3 l = dir != vec3(0) ? -dir : "
                                    "normalize(light_pos - p);"), "p.frag", ["light_dir"], ["light_pos"])  # fmt: skip
    assert said and said[0].startswith("p.frag:5: tells the light's kind by the normalised light_dir, dir"), said
    # part of the direction inside a call compared
    for test in ("abs(light_dir.y) > 0.0", "length(light_dir.xz) > 0.0"):
        said = light_kind_warnings(main(f"vec3 l = {test} ? -normalize(light_dir) : normalize(light_pos - p);"),
                                   "p.frag", ["light_dir"], ["light_pos"])  # fmt: skip
        assert said and "tells the light's kind by part of light_dir" in said[0], test
    # a local declared beside another, read unset
    said = unset_local_warnings(main("vec3 ambient = La * Ka, specular;\nif (ndl > 0.0) specular = Ls;\nc = ambient + "
                                     "specular;"), "p.frag")  # fmt: skip
    assert len(said) == 1 and said[0].startswith("p.frag:6: specular is read here but given a value only inside")
    assert unset_local_warnings(main("vec3 a = x, b = y;\nc = a + b;"), "p.frag") == []
    # an out parameter written only inside an if; on both sides of an else, or first of all, it is set
    partial = "void f(vec3 l, out vec3 s)\n{\n\tif (dot(l, n) > 0.0)\n\t\ts = Ls;\n}\n"
    (said,) = out_parameter_warnings(partial, "p.frag")
    assert said.startswith("p.frag:4: s, an out parameter, is written only inside an if or a loop")
    for whole in ("void f(vec3 l, out vec3 s)\n{\n\ts = vec3(0);\n\tif (l.x > 0.0) s = Ls;\n}\n",
                  "void f(vec3 l, out vec3 s)\n{\n\tif (l.x > 0.0) { s = Ls; } else { s = vec3(0); }\n}\n",
                  "void f(vec3 l, inout vec3 s)\n{\n\tif (l.x > 0.0) s = Ls;\n}\n"):
        assert out_parameter_warnings(whole, "p.frag") == [], whole


def test_version_is_read_by_the_preprocessor_reading():
    """A teacher reviewer's dead #if __VERSION__ < 130 branch was read as code: __VERSION__ is the #version line's
    number (110 without one)."""
    from conformance.grading.glsl import discard_warnings

    branch = "void main()\n{\n#if __VERSION__ {}\n\tdiscard;\n#endif\n}\n"
    assert discard_warnings("#version 330 core\n" + branch.replace("{}", "< 130", 1), "p.frag") == []
    assert discard_warnings("#version 330 core\n" + branch.replace("{}", ">= 330", 1), "p.frag")
    assert discard_warnings(branch.replace("{}", "< 130", 1), "p.frag")  # no #version: 110
