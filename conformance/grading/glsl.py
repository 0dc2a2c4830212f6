"""Reading GLSL sources without a GPU: declarations with their lines, and compile logs.

The GL driver removes unused uniforms and attributes, and Mesa links a fragment
shader that reads an input the vertex shader never writes; telling "declared but
unused" from "not declared", and checking the interface, needs the source itself.
"""

from __future__ import annotations

import re
from bisect import bisect_left, bisect_right
from dataclasses import dataclass
from itertools import pairwise

_QUALIFIERS = (r"(?:(?:highp|mediump|lowp|flat|smooth|noperspective|centroid|invariant|precise|sample|patch)"
               r"\s+)*")
# Each statement (the text between two of ; { }) is read from its last storage keyword on: matched there, not
# searched for, so that no input makes the reading worse than linear (a regular expression searched over the
# whole source took a minute on a student's 200 KB of "uniform flat flat ...").
_KEYWORD = re.compile(r"\b(?:uniform|in|out)\b")
_DECL = re.compile(r"(uniform|in|out)\s+" + _QUALIFIERS + r"(\w+)\s+(.+)", re.DOTALL)
_DELIMITER = re.compile(r"[;{}]")
_NAME = re.compile(r"\s*(\w+)(?:\s*(\[[^\]]*\]))?\s*")  # fullmatch; no two \s* side by side (quadratic)
_LAYOUT = re.compile(r"\blayout\s*\(")
_STRUCT = re.compile(r"^\s*struct\s+\w+\s*$")
_USED_NAME = re.compile(r"(?<![.\w])[A-Za-z_]\w*")  # not a member access


# The binding warning of a uniform or input that code names but the compiler removed: nothing computed from it
# reaches the output (an endless loop before it, a return, a value overwritten), which grading tells apart from
# one never used ("is declared but unused").
USED_BUT_REMOVED = "is used in the code, but the compiler removed it"
# The warning of a fragment shader that reads gl_FragCoord other than for its own depth: grading reads it too.
READS_FRAGCOORD = "reads gl_FragCoord, which is in window coordinates"
# Warnings of what another driver may draw otherwise: one of them heads the summary's row of a submission that
# passes every case (a teacher reviewer's pow of a bare dot scored 100 % with an empty headline).
NEGATIVE_POWER = "takes the power of a value that may be negative"
UNDEFINED_READ = "is undefined (Mesa reads 0, another driver anything)"
NOT_IN_PROFILE = "Mesa accepts it, stricter drivers refuse to compile it"
WRITES_FRAGDEPTH = "writes gl_FragDepth, so the depth test compares that"
NEVER_SET = "the harness never sets it"  # then ", so it stays 0", or keeps the value it is declared with
NO_MIPMAPS = "the harness uploads one level, no mipmaps, so it changes nothing here"
# ... or another light or texture: a kind told by light_dir.y alone passed every case, whose directional lights all
# have y != 0, and a discard of dark texels passed every case, whose textures have none that dark
PARTIAL_LIGHT_KIND = "tells the light's kind by part of"
KIND_BY_POSITION = "tells the light's kind by the light's position"
NORMALISED_KIND = "tells the light's kind by the normalised"
BLENDS_BOTH = "blends two values by a weight of 0 or 1"
DISCARDS = "discards fragments, and the lab's model draws every fragment of the object"
# not among the marks that head a passing row: a value the same at every vertex may well be flat (a teacher
# reviewer's correct ambient varying was)
FLAT_INPUT = ("declared flat: one value per triangle, its provoking vertex's, not interpolated (right for a value "
              "the same at every vertex, wrong for a position, a normal or a uv)")
DRIVER_DEPENDENT = (NEGATIVE_POWER, UNDEFINED_READ, NEVER_SET, PARTIAL_LIGHT_KIND, KIND_BY_POSITION, BLENDS_BOTH,
                    DISCARDS, NO_MIPMAPS, NOT_IN_PROFILE, WRITES_FRAGDEPTH, READS_FRAGCOORD, USED_BUT_REMOVED)  # fmt: skip


@dataclass(frozen=True)
class Declaration:
    storage: str  # uniform | in | out
    type: str
    name: str
    line: int  # 1-based, in the file as written


def strip_comments(source: str) -> str:
    """Blank out comments, keeping every newline so line numbers stay right.

    A scan from comment to comment (linear time: a regular expression for ``/* ... */``
    is quadratic on a file of unterminated ``/*``). An unterminated one runs to the end.
    """
    out, i = [], 0
    while (found := _COMMENT_START.search(source, i)) is not None:
        start = found.start()
        if found.group(0) == "/*":
            end = source.find("*/", start + 2)
            end = len(source) if end < 0 else end + 2
        else:
            end = source.find("\n", start)
            end = len(source) if end < 0 else end
        out.append(source[i:start])
        out.append(re.sub(r"[^\n]", " ", source[start:end]))
        i = end
    out.append(source[i:])
    return "".join(out)


_COMMENT_START = re.compile(r"/[*/]")


# Built-ins GLSL 1.30 deprecated and the core profile removed: Mesa accepts them under #version 330 core, a strict
# driver (macOS, some Windows ones) refuses to compile them. name -> what core has instead
_REMOVED_IN_CORE = {"texture2D": "texture", "texture2DProj": "textureProj", "texture2DLod": "textureLod",
                    "texture1D": "texture", "texture3D": "texture", "textureCube": "texture", "shadow2D": "texture",
                    "gl_FragColor": "an out vec4 variable"}  # fmt: skip
_CORE_VERSION = re.compile(r"(?m)^[ \t]*#[ \t]*version[ \t]+(\d+)[ \t]*(\w*)")


def portability_warnings(source: str, file: str) -> list[str]:
    """What a core-profile shader uses that only a lenient driver compiles (a teacher's texture2D under
    ``#version 330 core`` scored 100 % on Mesa), one warning per name with its first line."""
    version = _CORE_VERSION.search(source)
    if version is None or int(version.group(1)) < 150 or version.group(2) == "compatibility":
        return []
    profile = "ES" if version.group(2) == "es" else "core profile"
    comments_out = strip_comments(source)
    code, warnings = _without_directives(comments_out), []
    for name, instead in _REMOVED_IN_CORE.items():
        if re.search(rf"(?m)^[ \t]*#[ \t]*define[ \t]+{name}\b", comments_out):
            continue  # a #define texture2D texture shim: the name is the shader's own
        if (found := re.search(rf"\b{name}\b", code)) is not None:
            line = code.count("\n", 0, found.start()) + 1
            warnings.append(f"{file}:{line}: {name} is not in GLSL {version.group(1)} {profile}: {NOT_IN_PROFILE}; "
                            f"use {instead}")  # fmt: skip
    return warnings


def light_kind_warnings(source: str, file: str, directions, positions=()) -> list[str]:
    """A light's kind told by part of its direction, one component or two (``light_dir.x != 0.0 ? ...``,
    ``light_dir.xy != vec2(0)``): a directional light with that part 0 (straight down has x = z = 0) is then taken
    for a point light at the origin. Teacher
    reviewers' students tested x, y and z; the cases cannot hold every direction, so it is warned of, with the line.
    Every component compared (``light_dir.x != 0.0 || light_dir.y != 0.0 || ...``) is the whole vector: no warning.
    A kind told by the position (``light_pos != vec3(0)``, ``length(light_pos) > 0``) takes a point light at the
    origin for a directional one (a teacher reviewer's scored 100 %: no case puts a light there). A kind told by the
    direction normalised first (``dir = normalize(light_dir); dir != vec3(0) ? ...``) takes every point light for a
    directional one of direction NaN (another's was told depth-reversed and normal-inward case by case).
    ``directions``, ``positions``: the GLSL names of the light direction and light position uniforms."""
    code = active_code(source)

    def whole(n: str):  # a test of the whole vector: n != vec3(0), length(n) > 0, any(notEqual(n, ...)), dot(n, n)
        return re.search(rf"\b{n}\s*(?:\.\s*[xyzrgbstp]{{1,4}}\s*)?[!=]=|[!=]=\s*{n}\b|\b(?:length|any|all|"
                         rf"notEqual|equal)\s*\(\s*{n}\s*[,)]|\bdot\s*\(\s*{n}\s*,\s*{n}\s*\)", code)  # fmt: skip

    for name in directions:  # the kind told by the direction normalised: NaN where it is (0, 0, 0)
        for given in re.finditer(rf"(?<![\w.])(\w+)\s*=(?!=)\s*-?\s*normalize\s*\(\s*{re.escape(name)}\s*\)\s*;", code):
            if told := whole(re.escape(given.group(1))):
                line = code.count("\n", 0, told.start()) + 1
                said = (f"{file}:{line}: {NORMALISED_KIND} {name}, {given.group(1)}: for a point light the harness "
                        f"sets {name} to (0, 0, 0), whose normalize is NaN, and NaN != 0 is true, so the point light "
                        f"is lit as a directional one of direction NaN. Test {name} itself: {name} != vec3(0)")  # fmt: skip
                return [said]
    # the direction tested whole anywhere decides the kind (a teacher reviewer's light_dir == vec3(0) ? ... :
    # light_pos == vec3(0) ? ..., a leftover choosing between two equal sides, had been warned of)
    tested = any(whole(re.escape(name)) for name in directions)
    for name in positions if not tested else ():
        told = whole(re.escape(name))
        if told:
            line = code.count("\n", 0, told.start()) + 1
            direction = next(iter(directions), "light_dir")
            said = (f"{file}:{line}: {KIND_BY_POSITION}, {name}: a point light at the origin is then taken for a "
                    f"directional light. For a point light the harness sets {direction} to (0, 0, 0): tell the kind "
                    f"by the direction, {direction} != vec3(0)")  # fmt: skip
            return [said]
    for name in directions:
        # one component or a swizzle of two (a teacher reviewer's light_dir.xy != vec2(0) missed a light along z)
        # ... also inside a call compared (a teacher reviewer's abs(light_dir.y) > 0.0, length(light_dir.xz) > 0.0)
        compared = list(re.finditer(rf"\b{re.escape(name)}\s*(?:\.\s*([xyzrgbstp]{{1,3}})\b|\[\s*([0-2])\s*\])"
                                    r"(?:\s*\))?\s*(?:[!=]=|[<>]=?)", code))  # fmt: skip
        axes = {"xrs0": "x", "ygt1": "y", "zbp2": "z"}
        parts = {axis for m in compared for c in (m.group(1) or m.group(2))
                 for letters, axis in axes.items() if c in letters}  # fmt: skip
        if compared and parts != {"x", "y", "z"}:
            found = compared[0]
            line = code.count("\n", 0, found.start()) + 1
            part = found.group(1) or f"[{found.group(2)}]"
            said = (f"{file}:{line}: {PARTIAL_LIGHT_KIND} {name}, its {part}: a directional light whose {part} is 0 "
                    "(one straight down has x = z = 0, one along z x = y = 0) is then taken for a point light. Compare "
                    f"the whole vector: {name} != vec3(0)")  # fmt: skip
            return [said]
    return []


def discard_warnings(source: str, file: str) -> list[str]:
    """``discard`` in a fragment shader (``if (texel.r < 0.2) discard;``): the lab's model draws every fragment of
    the object, and a discarded one shows the background or the object behind it. Warned of, with the line, because
    the cases may not send a fragment there (a teacher reviewer's discard of dark texels scored 100 %)."""
    code = active_code(source)
    if (found := re.search(r"\bdiscard\b", code)) is None:
        return []
    line = code.count("\n", 0, found.start()) + 1
    return [(f"{file}:{line}: {DISCARDS} (a discarded one shows the background, or what is behind it): write the "
            "colour of every fragment")]


NOPERSPECTIVE = "declared noperspective: interpolated linearly on the screen, not perspective-correctly"


def noperspective_warnings(source: str, file: str) -> list[str]:
    """The fragment shader's inputs declared ``noperspective``, each with its line: the lab's are ``smooth`` (the
    default). Grading reads the warning where the render holds NaN: Mesa's clipper makes a noperspective varying NaN
    where it clips a triangle at the viewport's sides (a teacher reviewer's Gouraud lighting varying was told to look
    for a division by 0)."""
    return _qualified_inputs(source, file, "noperspective", NOPERSPECTIVE)


def flat_input_warnings(source: str, file: str) -> list[str]:
    """A Phong or Gouraud fragment shader's inputs declared ``flat``, each with its line: the lab interpolates them
    (a teacher reviewer's flat position and flat normal in phong.frag were told only that two terms are wrong). Flat
    shading's own shaders are not read: their lighting is the provoking vertex's by design. Said in the warnings,
    not at the head of a passing row: a value the same at every vertex is right flat (another's ambient varying)."""
    return _qualified_inputs(source, file, "flat", FLAT_INPUT)


def _qualified_inputs(source: str, file: str, qualifier: str, told: str) -> list[str]:
    """The inputs declared with ``qualifier``, each with its line and ``told``.

    Every name of a declaration is told (``noperspective in vec3 a, b;``), and the members of an input block
    (``in VS_OUT { noperspective vec3 n; } fs_in;``, or every member where the block is ``noperspective in``) as
    ``instance.member``."""
    code = active_code(source)
    said, line_of, marked = [], _line_numbers(code), re.compile(rf"\b{qualifier}\b")

    def tell(names, at: int) -> None:
        verb = "are" if len(names) > 1 else "is"
        said.append((line_of(at), f"in {', '.join(names)} {verb} {told}"))

    def statements(text: str, offset: int, whole: bool = False):
        """``(names, start)`` of each declaration in ``text`` with the qualifier (every one where ``whole``)."""
        for found in re.finditer(r"[^;{}]*(?:[;{}]|$)", text):  # always matching: linear time, unlike [^;{}]+;
            statement = found.group(0)
            if statement.endswith(";") and (whole or marked.search(statement)):
                declared = re.sub(r"\blayout\s*\([^()]*\)", "", statement)  # layout(location = 0, component = 1)
                if qualifier == "flat" and re.search(r"\b(?:u?int|[iu]vec[234])\b", declared):
                    continue  # an integer input must be flat
                names = re.findall(r"\b(\w+)\s*(?:\[[^\]]*\])?\s*(?=[,;])", declared)
                yield names, offset + found.start() + len(statement) - len(statement.lstrip())

    pieces, end = [], 0  # the declarations outside the blocks: the code with the blocks blanked out, newlines kept
    for block in re.finditer(r"\bin\s+\w+\s*\{([^{}]*)\}\s*(\w*)", code):
        members, instance = block.groups()
        # the block's qualifiers: back to the end of the statement before it (a look-behind pattern is quadratic)
        qualifiers = code[max(end - 1, *(code.rfind(c, end, block.start()) for c in ";{}")) + 1 : block.start()]
        for names, at in statements(members, block.start(1), whole=marked.search(qualifiers) is not None):
            tell([f"{instance}.{n}" if instance else n for n in names], at)
        pieces += [code[end : block.start()], re.sub(r"[^\n]", " ", block.group(0))]
        end = block.end()
    rest = "".join(pieces) + code[end:]
    for names, at in statements(rest, 0):
        if re.search(r"\bin\b", rest[at : rest.index(";", at)]):
            tell(names, at)
    return [f"{file}:{line}: {what} (the lab's varyings are smooth, the default)" for line, what in sorted(said)]


def _line_numbers(code: str):
    """``at -> line`` (from 1) of positions in ``code``: one scan, then a binary search per position, where
    ``code.count("\\n", 0, at)`` per warning is quadratic in a file of many."""
    newlines = [m.start() for m in re.finditer("\n", code)]
    return lambda at: bisect_left(newlines, at) + 1


class _Calls:
    """The parentheses of ``code`` matched in one scan, and each call's top-level arguments by position: a scan, or
    a copy of the arguments, per call is quadratic in a file of nested or unclosed calls (``pow(pow(pow(...``)."""

    def __init__(self, code: str):
        self.code, self.commas, self.closes, open_ = code, {}, {}, []
        for found in re.finditer(r"[(),]", code):
            c, at = found.group(0), found.start()
            if c == "(":
                open_.append(at + 1)
                self.commas[at + 1] = []
            elif open_:
                if c == ",":
                    self.commas[open_[-1]].append(at)
                else:
                    self.closes[open_.pop()] = at

    def spans(self, start: int) -> list[tuple[int, int]]:
        """``(begin, end)`` of each top-level argument, its spaces left out, of the call whose ``(`` ends at
        ``start``; none for a call never closed (it does not compile)."""
        if start not in self.closes:
            return []
        bounds, code, out = [start - 1, *self.commas[start], self.closes[start]], self.code, []
        for a, b in pairwise(bounds):
            a = _SPACES.match(code, a + 1, b).end()
            while b > a and code[b - 1].isspace():
                b -= 1
            out.append((a, b))
        return out

    def is_one_call(self, span: tuple[int, int], name: re.Pattern) -> bool:
        """Whether the argument ``span`` is one call of a function ``name`` matches (up to its ``(``), whole."""
        found = name.match(self.code, *span)
        return found is not None and self.closes.get(found.end()) == span[1] - 1

    def shown(self, span: tuple[int, int], most: int = 80) -> str:
        """The argument as a message shows it: spaces collapsed, cut after ``most`` characters."""
        text = " ".join(self.code[span[0] : min(span[1], span[0] + most + 1)].split())
        return text if span[1] - span[0] <= most else text[:most] + "..."


_SPACES = re.compile(r"\s*")


_ZERO = re.compile(r"0(\.0*)?(?:[eE][-+]?\d+)?[fF]?|0?\.0+(?:[eE][-+]?\d+)?[fF]?")


def texture_level_warnings(source: str, file: str) -> list[str]:
    """A texture sampled with a level-of-detail bias (``texture(s, uv, 3.0)``) or at a level other than 0
    (``textureLod(s, uv, 2.0)``): the harness's textures have one level, so the image is the lab's here, and a lab
    program that makes mipmaps blurs it (a teacher reviewer's bias of 3 scored 100 %)."""
    code = active_code(source)
    calls = _Calls(code)
    for found in re.finditer(r"\b(texture|textureLod)\s*\(", code):
        args = calls.spans(found.end())
        # a bias of 0 or level 0 is the lab's sampling (a teacher reviewer's texture(texImage, uv, 0.0) was warned of)
        if len(args) >= 3 and not _ZERO.fullmatch(code, *args[2]):
            line = code.count("\n", 0, found.start()) + 1
            what = "a level-of-detail bias" if found.group(1) == "texture" else f"level {calls.shown(args[2])}"
            said = (f"{file}:{line}: samples the texture with {what}: {NO_MIPMAPS}, and where the lab makes mipmaps "
                    "it blurs the texture. Sample texture(texImage, uv)")  # fmt: skip
            return [said]
    return []


_NUMBER_ONE, _NUMBER_ZERO = r"1(?:\.0*)?[fF]?", r"(?:0(?:\.0*)?|\.0+)[fF]?"
_ONE_OR_ZERO_CHOICE = rf"\s*(?:{_NUMBER_ONE}\s*:\s*{_NUMBER_ZERO}|{_NUMBER_ZERO}\s*:\s*{_NUMBER_ONE})"
_CHOICE_OF_ONE_OR_ZERO = re.compile(r"[^;{}?]{1,200}\?" + _ONE_OR_ZERO_CHOICE + r"\s*")  # c ? 1.0 : 0.0


def blend_warnings(source: str, file: str, lights=()) -> list[str]:
    """``mix(a, b, float(c))`` or ``mix(a, b, step(e, x))`` where ``a`` or ``b`` normalises a light uniform (``lights``,
    their GLSL names): a blend computes both sides, and GLSL's ``0 * NaN`` is NaN, so where the side weighted 0
    normalises the zero vector the harness gives the other light, the result is NaN. Mesa turns such a mix into a
    select, and a teacher reviewer's ``mix(normalize(light_pos - p), -normalize(light_dir), isDir)``, with ``float isDir
    = float(light_dir != vec3(0));``, scored 100 %; another driver may blend. A ``bvec`` weight selects.
    The weight is one ``float(...)`` or ``step(...)`` call, whole, a choice ``c ? 1.0 : 0.0``, or a name given one."""
    if not lights:
        return []
    code = active_code(source)
    calls = _Calls(code)
    light_at = [m.start() for m in re.finditer(rf"\b(?:{'|'.join(map(re.escape, lights))})\b", code)]

    def lit(span) -> bool:  # a light uniform inside the span
        k = bisect_left(light_at, span[0])
        return k < len(light_at) and light_at[k] < span[1]

    # the spans of normalize(...)'s arguments that hold a light uniform, by their start
    normalised = sorted(a for m in re.finditer(r"\bnormalize\s*\(", code) for a, b in calls.spans(m.end())[:1]
                        if lit((a, b)))  # fmt: skip

    def normalises_a_light(span) -> bool:
        k = bisect_left(normalised, span[0])
        return k < len(normalised) and normalised[k] < span[1]

    weight = re.compile(r"(?:float|step)\s*\(")
    # names given such a weight, whole (float isDir = float(light_dir != vec3(0));)
    given = {m.group(1) for m in re.finditer(r"\b(\w+)\s*=\s*(?=(?:float|step)\s*\()", code)
             if (close := calls.closes.get(weight.match(code, m.end()).end())) is not None
             and re.match(r"\s*;", code[close + 1 : close + 64])}  # fmt: skip
    # ... or a choice of 1 and 0 (a teacher reviewer's float isDir = light_dir != vec3(0) ? 1.0 : 0.0;)
    given |= {m.group(1) for m in re.finditer(r"\b(\w+)\s*=(?!=)[^;{}?]{1,200}\?" + _ONE_OR_ZERO_CHOICE + r"\s*;", code)}
    for found in re.finditer(r"\bmix\s*\(", code):
        args = calls.spans(found.end())
        a, b = args[2] if len(args) == 3 else (0, 0)
        if len(args) != 3 or not (calls.is_one_call((a, b), weight) or (b - a <= 64 and code[a:b].strip() in given)
                                  or _CHOICE_OF_ONE_OR_ZERO.fullmatch(code, a, b)):  # fmt: skip
            continue
        if normalises_a_light(args[0]) or normalises_a_light(args[1]):
            line = code.count("\n", 0, found.start()) + 1
            said = (f"{file}:{line}: mix(..., {calls.shown(args[2])}) {BLENDS_BOTH}: it computes both sides, and "
                    "where the one weighted 0 normalises the zero vector the harness gives the other light, GLSL's "
                    "0 * NaN is NaN. Mesa makes it a select, another driver may not: choose with c ? a : b")  # fmt: skip
            return [said]
    return []


_DOT = re.compile(r"dot\s*\(")


def negative_power_warnings(source: str, file: str) -> list[str]:
    """``pow(x, y)`` whose base is a bare dot product (``pow(dot(e, r), s)``, ``clamp(pow(dot(e, r), s), 0, 1)``),
    or a name every assignment of which is one (``float rde = dot(e, r); ... pow(rde, s)``, a teacher reviewer's):
    GLSL leaves ``pow`` undefined for ``x < 0``. Mesa gives NaN, which a clamp after it turns into 0, so the image
    can come out right here and wrong on a GPU (a teacher's student clamped after the power and scored 100 %).
    The base is read up to its top-level comma; one clamped, max'ed or abs'ed first is not warned of, nor a power
    that runs only where the same base tested positive (``if (dot(e, r) > 0.0) si = pow(dot(e, r), s);``, or the
    test before a ``?``, another teacher reviewer's)."""
    code = active_code(source)
    calls, line_of, warnings = _Calls(code), _line_numbers(code), []
    assigned: dict[str, bool] = {}  # name -> whether every assignment of it is one dot(...) call, whole
    for m in re.finditer(r"(?<![\w.])(\w+)\s*=(?!=)\s*", code):
        close = calls.closes.get(dot.end()) if (dot := _DOT.match(code, m.end())) else None
        bare = close is not None and re.match(r"\s*[;,]", code[close + 1 : close + 64]) is not None
        assigned[m.group(1)] = assigned.get(m.group(1), True) and bare
    dots, (_, closes) = {name for name, bare in assigned.items() if bare}, _braces(code)
    for found in re.finditer(r"\bpow\s*\(", code):
        args = calls.spans(found.end())
        if args and (calls.is_one_call(args[0], _DOT) or code[slice(*args[0])] in dots) and not _tested_positive(
                code, calls, closes, code[slice(*args[0])], found.start()):  # fmt: skip
            line = line_of(found.start())
            warnings.append(f"{file}:{line}: pow({calls.shown(args[0])}, ...) {NEGATIVE_POWER}, which GLSL leaves undefined (Mesa gives NaN, a GPU may give anything): clamp "
                            "the base first, pow(clamp(dot(e, r), 0.0, 1.0), specular_power)")  # fmt: skip
    return warnings


_IF, _BRACE, _ELSE = re.compile(r"\bif\s*\("), re.compile(r"[{}]"), re.compile(r"\belse\b")


def _braces(code: str) -> tuple[list[int], dict[int, int]]:
    """Where the braces are, and each ``{`` matched to its ``}`` in one pass (a scan per block is quadratic in a
    hostile file); an unclosed ``{`` has none."""
    at, closes, stack = [b.start() for b in _BRACE.finditer(code)], {}, []
    for k in at:
        if code[k] == "{":
            stack.append(k)
        elif stack:
            closes[stack.pop()] = k
    return at, closes


def _tested_positive(code: str, calls: _Calls, closes: dict[int, int], base: str, at: int) -> bool:
    """Whether the code at ``at`` runs only where ``base`` (its text) tested positive: inside the statement or the
    braces an ``if`` with ``base > 0`` (``>=``, or ``0 < base``) in its condition runs, or after such a test and a
    ``?`` in the same statement, or after ``base <= 0 ?`` and its ``:``. Looked for among the nearest 8 tests within
    the 2 000 characters before it, an ``if`` within 400 before its test."""
    b = re.escape(" ".join(base.split())).replace(r"\ ", r"\s*")
    zero = f"(?:{_ZERO.pattern})"
    positive = re.compile(rf"(?<![\w.]){b}\s*>=?\s*{zero}(?![\w.])|(?<![\w.]){zero}\s*<=?\s*{b}(?![\w(])")
    negative = re.compile(rf"(?<![\w.]){b}\s*<=?\s*{zero}(?![\w.])|(?<![\w.]){zero}\s*>=?\s*{b}(?![\w(])")
    begin = max(0, at - 2000)
    for test in list(negative.finditer(code, begin, at))[-8:]:  # base <= 0.0 ? ... : pow(base, s)
        between = code[test.end() : at]
        if re.match(r"\s*\?", between) and ":" in between and not re.search(r"[;{}]", between):
            return True
    for test in list(positive.finditer(code, begin, at))[-8:]:  # the nearest few: a hostile file repeats them
        between = code[test.end() : at]
        if "?" in between and not re.search(r"[;{}]", between):
            return True
        condition = next((c for c in _IF.finditer(code, max(begin, test.start() - 400), test.start())
                          if calls.closes.get(c.end(), -1) > test.start()), None)  # fmt: skip
        if condition is None:
            continue
        body = _SPACES.match(code, calls.closes[condition.end()] + 1).end()
        if code.startswith("{", body):
            if body < at < closes.get(body, len(code)):
                return True
        elif body <= at and ";" not in code[body:at]:
            return True
    return False


_LOCAL_DECLARATION = re.compile(r"(?<![\w.])(float|int|uint|bool|[biu]?vec[234]|mat[234])\s+(\w+)\b([^;{}]{0,2000});")


@dataclass(frozen=True)
class _Unset:
    """A variable declared without a value: its type, its name, where its declaration starts and ends."""

    gtype: str
    name: str
    start: int
    end: int


def _unset_declarations(code: str) -> list[_Unset]:
    """The variables declared without a value, one per declarator: ``vec3 specular;``, and the ``specular`` of
    ``vec3 ambient = La * Ka, specular;`` (a teacher reviewer's, read unset and not warned of). A function's
    prototype and what is not a whole declaration (a parenthesis closed that it did not open) are none."""
    found = []
    for m in _LOCAL_DECLARATION.finditer(code):
        rest = m.group(3)
        if rest.lstrip().startswith("("):
            continue  # vec3 f(...);
        depth, cuts = 0, [m.start(2)]
        for i, c in enumerate(rest):
            depth += (c in "([") - (c in ")]")
            if depth < 0:
                break
            if c == "," and depth == 0:
                cuts.append(m.start(3) + i + 1)
        if depth != 0:
            continue
        for a, b in pairwise([*cuts, m.end()]):
            if name := re.fullmatch(r"\s*(\w+)\s*", code[a : b - 1]):  # each part without its , or ;
                found.append(_Unset(m.group(1), name.group(1), m.start(), m.end()))
    return found


_IDENTIFIER = re.compile(r"(?<![\w.])[A-Za-z_]\w*")
_WRITTEN = re.compile(r"\s*=(?!=)")
_WRITTEN_IN_PART = re.compile(r"\s*[.\[][^;=]*=(?!=)")


# built-ins that write an argument (GLSL's out parameters), and a switch: a file with either is not judged
_NOT_JUDGED = re.compile(r"\b(?:modf|frexp|uaddCarry|usubBorrow|umulExtended|imulExtended|switch)\b")
_CONDITIONAL = re.compile(r"\s*(?:else\b|(?:if|for|while)\s*\()")  # a statement that may not run its body


_OUT_PARAMETERS = re.compile(r"\b\w+\s+\w+\s*\(([^(){};]*)\)\s*\{")  # a function's definition: its parameters


def out_parameter_warnings(source: str, file: str) -> list[str]:
    """An ``out`` parameter written only inside an ``if`` (or a loop): ``out`` copies no value in, so where the
    block does not run the caller gets an undefined value back (GLSL 4.60 section 6.1.1), which Mesa makes 0: a
    teacher reviewer's specular term written only where ``ndl > 0`` scored 100 %. Warned of where no write lies at
    the top level of the function's body (a braceless ``if (c) s = ...;`` is inside the ``if``)."""
    code, warnings = active_code(source), []

    def plain(at: int, top: list[tuple[int, int]]) -> bool:  # at the body's level, in no if/else/for/while
        if not any(a <= at < b for a, b in top):
            return False
        begin = max(code.rfind(";", 0, at), code.rfind("{", 0, at), code.rfind("}", 0, at)) + 1
        return not _CONDITIONAL.match(code, begin)

    braces, closes = _braces(code)
    for header in _OUT_PARAMETERS.finditer(code):
        names = re.findall(r"(?:^|,)\s*(?:(?:highp|mediump|lowp|precise)\s+)*out\s+\w+\s+(\w+)", header.group(1))
        body = header.end() - 1
        if not names or body not in closes:
            continue  # no out parameter, or never closed (it does not compile)
        top, level_start = [], body + 1  # the spans at the body's own level, between its inner blocks
        while (k := bisect_right(braces, level_start - 1)) < len(braces) and braces[k] < closes[body]:
            inner = braces[k]
            top.append((level_start, inner))
            if inner not in closes:
                break
            level_start = closes[inner] + 1
        top.append((level_start, closes[body]))
        for name in names:
            write = re.compile(rf"(?<![\w.]){re.escape(name)}\s*(?:\.\s*\w+\s*|\[[^\]]*\]\s*)?[-+*/]?=(?!=)")
            written = [w.start() for w in write.finditer(code, body, top[-1][1])]
            # an else at the body's level with a write on each side: perhaps every path (if ... else)
            either = any(written[0] < e.start() < written[-1] and any(a <= e.start() < b for a, b in top)
                         for e in _ELSE.finditer(code, body, top[-1][1]))  # fmt: skip
            if written and not either and not any(plain(at, top) for at in written):  # none: not this check's
                line = code.count("\n", 0, written[0]) + 1
                warnings.append(f"{file}:{line}: {name}, an out parameter, is written only inside an if or a loop: "
                                f"out copies no value in, so where that block does not run the value handed back "
                                f"{UNDEFINED_READ}. Fix: write it on every path (give it a value first), or make "
                                "it inout")  # fmt: skip
    return warnings


def unset_local_warnings(source: str, file: str, most: int = 10) -> list[str]:
    """A local variable read where no value may have been given to it: declared without one, then read before
    any assignment, or assigned only inside a block (``vec3 specular; if (ndl > 0.0) specular = ...;``, braces
    or none) and read after that block, with no ``else`` in between. GLSL leaves it undefined: Mesa gives 0, so a
    teacher's such shader passed on llvmpipe, and another driver draws garbage. A read inside the block that set
    it is set. Conservative: a file with a function taking an ``out`` or ``inout`` parameter (its own, or a
    built-in's such as ``modf``) or a ``switch``, or a variable written in part (``s.x = ...``), is not judged.
    One pass over the braces and one over the names: linear in the source. At most ``most`` warnings."""
    code = active_code(source)
    if re.search(r"[(,]\s*(?:in)?out\s+\w+\s+\w+", code) or _NOT_JUDGED.search(code):
        return []
    decls = _unset_declarations(code)
    if not decls:
        return []
    # the braces alone are visited: each declaration's own block (its innermost "{") and the outermost one,
    # where each block closes, and the innermost block open after each brace
    braces = [(m.start(), m.group(0)) for m in re.finditer(r"[{}]", code)]
    brace_at = [at for at, _ in braces]
    blocks, stack, close, inside, k = [], [], {}, [], 0
    for at, ch in [*braces, (len(code), "")]:
        while k < len(decls) and decls[k].start < at:
            blocks.append((stack[-1], stack[0]) if stack else None)
            k += 1
        if ch == "{":
            stack.append(at)
        elif ch == "}" and stack:
            close[stack.pop()] = at
        inside.append(stack[-1] if stack else -1)
    statement_ends = [m.start() for m in re.finditer(r"[;{}]", code)]

    def block_of(at: int) -> tuple[int, int]:
        """The span of the innermost block around ``at``: braces, or a statement an if/else/for/while runs."""
        k = bisect_right(statement_ends, at)
        begin = statement_ends[k - 1] + 1 if k else 0
        if _CONDITIONAL.match(code, begin):  # if (c) s = x; without braces: that statement is its block
            return begin, statement_ends[k] if k < len(statement_ends) else len(code)
        k = bisect_right(brace_at, at)
        opening = inside[k - 1] if k else -1
        return (opening, close.get(opening, len(code))) if opening >= 0 else (0, len(code))

    wanted = {d.name for d in decls}
    uses = {}
    for m in _IDENTIFIER.finditer(code):
        if m.group(0) in wanted:
            uses.setdefault(m.group(0), []).append(m.start())
    elses = [m.start() for m in re.finditer(r"\belse\b", code)]
    warnings = []
    for decl, block in zip(decls, blocks):
        if block is None:
            continue  # a global
        own, outer = block
        before = code[max(0, outer - 200) : outer].rstrip()  # a function's body follows its ")"
        if not before.endswith(")"):
            continue  # a struct's or an interface block's member
        name, end, stop = decl.name, decl.end, close.get(own, len(code))
        set_in = []  # the blocks a value was given in, below the declaration's own
        seen = uses[name]
        for j in range(bisect_right(seen, decl.start), len(seen)):  # no slice: a name may be declared often
            at = seen[j]
            if at >= stop:
                break
            if at < end:
                continue
            if _WRITTEN_IN_PART.match(code, at + len(name)):
                break  # written in part: not judged
            if _WRITTEN.match(code, at + len(name)):
                span = block_of(at)
                if span[0] <= own:
                    break  # given a value in its own block: set from here on
                set_in.append(span)
                continue
            if any(a < at < b for a, b in set_in):
                continue  # read inside a block that gave it a value
            if set_in and bisect_right(elses, at) > bisect_right(elses, end):
                break  # if ... else: perhaps set on every path
            line = code.count("\n", 0, at) + 1
            how = ("is read here but given a value only inside a block above it (an if without else, or a loop): "
                   "where that block does not run, it" if set_in else "is read here before it is given a value: it")
            gtype = decl.gtype
            zero = {"float": "0.0", "int": "0", "uint": "0u", "bool": "false"}.get(gtype, f"{gtype}(0)")
            warnings.append(f"{file}:{line}: {name} {how} {UNDEFINED_READ}. "
                            f"Fix: give it a value where it is declared: {gtype} {name} = {zero};")  # fmt: skip
            break
        if len(warnings) >= most:
            break
    return warnings


def active_code(source: str) -> str:
    """``source`` without comments, preprocessor lines and the code the preprocessor leaves out, each character of
    them a space (line numbers and columns stay)."""
    return _without_directives(strip_comments(source))


def _without_directives(code: str) -> str:
    """Blank out preprocessor lines (``#version 330 core``, a ``#define`` continued with ``\\``), which end in no ``;``,
    and the code the preprocessor leaves out (:func:`_inactive_lines`)."""
    lines = code.split("\n")
    for i in _inactive_lines(lines):
        lines[i] = " " * len(lines[i])
    code = "\n".join(lines)
    return re.sub(r"(?m)^[ \t]*#(?:[^\n]*\\\r?\n)*[^\n]*", lambda m: re.sub(r"[^\n]", " ", m.group(0)), code)


_CONDITIONAL_DIRECTIVE = re.compile(r"[ \t]*#[ \t]*(if|ifdef|ifndef|elif|else|endif|define|undef)\b[ \t]*(.*)")
_PROFILE_MACROS = {"GL_ES": "es", "GL_core_profile": "core", "GL_compatibility_profile": "compatibility"}


def _predefined(lines: list[str]) -> tuple[set[str], set[str], dict[str, int]]:
    """The names a desktop GL compiler surely defines before the first line, those it surely does not, and the
    values known: the profile's macro of the ``#version`` line (``GL_ES`` only for ``es``: ``#ifdef GL_ES`` blocks
    are WebGL's) and ``__VERSION__``, its number (110 without one: a teacher reviewer's correct shader was warned
    of what a dead ``#if __VERSION__ < 130`` branch does). Any other ``GL_`` name is an extension's, which the
    driver may define (Mesa defines ``GL_ARB_explicit_attrib_location``): unknown, as a name the file defines in a
    branch that may not be taken."""
    version = _CORE_VERSION.search("\n".join(lines))
    profile = (version.group(2) or ("core" if int(version.group(1)) >= 150 else "")) if version else ""
    defined = {"__LINE__", "__FILE__", "__VERSION__"} | {m for m, p in _PROFILE_MACROS.items() if p == profile}
    return defined, set(_PROFILE_MACROS) - defined, {"__VERSION__": int(version.group(1)) if version else 110}


def _condition(kind: str, expression: str, defined: set[str], undefined: set[str], values: dict[str, int]) -> bool | None:
    """The value of an ``#if``/``#ifdef``/``#ifndef``/``#elif`` condition where every name in it is known: surely
    ``defined`` or surely ``undefined`` (0 in an ``#if``, as the preprocessor takes it), or defined to a number
    (``values``: ``#define USE_BLINN 0``, a teacher reviewer's correct shader was warned of the discard in its
    ``#if USE_BLINN``); else None (unknown: its code is read)."""
    if kind in ("ifdef", "ifndef"):
        name = (expression.split() or [""])[0]
        value = True if name in defined else False if name in undefined else None
        return None if value is None else value != (kind == "ifndef")
    expression, tokens, at = expression.strip(), [], 0
    while at < len(expression):  # token by token from where the last ended (finditer would retry every space)
        found = _PP_TOKEN.match(expression, at)
        if found is None:
            return None  # something it does not read (+, *, a function-like macro): unknown
        at = found.end()
        if found.group(1):  # defined NAME, defined(NAME)
            name = found.group(2) or found.group(3)
            tokens.append(1 if name in defined else 0 if name in undefined else None)
        elif found.group(4):
            tokens.append(int(found.group(4)))
        elif found.group(5):
            name = found.group(5)
            tokens.append(values.get(name, 0 if name in undefined else None))
        else:
            tokens.append(found.group(6))
    if None in tokens or not tokens:
        return None
    try:
        value, end = _pp_binary(tokens)
    except (IndexError, ValueError, RecursionError):  # not a well-formed condition: unknown
        return None
    return None if end < len(tokens) else value != 0


# a preprocessor condition's tokens: defined NAME, a number, a name, an operator of the few read
_PP_TOKEN = re.compile(r"\s*(?:(defined)\b\s*(?:\(\s*(\w+)\s*\)|(\w+))|(0|[1-9]\d*)[uU]?\b|([A-Za-z_]\w*)"
                       r"|(&&|\|\||==|!=|<=|>=|[!<>()]))")  # a number in decimal: 010 is octal, unknown here
_PP_BINARY = [("||",), ("&&",), ("==", "!="), ("<", ">", "<=", ">=")]  # loosest first
_PP_OPERATOR = {"||": lambda a, b: a or b, "&&": lambda a, b: a and b, "==": int.__eq__, "!=": int.__ne__,
                "<": int.__lt__, ">": int.__gt__, "<=": int.__le__, ">=": int.__ge__}  # fmt: skip


def _pp_binary(tokens: list, i: int = 0, level: int = 0) -> tuple[int, int]:
    """Evaluate a condition's tokens from ``tokens[i]`` by C's precedence: ``(value, index after it)``."""
    if level == len(_PP_BINARY):
        return _pp_unary(tokens, i)
    value, i = _pp_binary(tokens, i, level + 1)
    while i < len(tokens) and tokens[i] in _PP_BINARY[level]:
        op, (right, i) = tokens[i], _pp_binary(tokens, i + 1, level + 1)
        value = int(_PP_OPERATOR[op](value, right) != 0)
    return value, i


def _pp_unary(tokens: list, i: int) -> tuple[int, int]:
    if tokens[i] == "!":
        value, i = _pp_unary(tokens, i + 1)
        return int(not value), i
    if tokens[i] == "(":
        value, i = _pp_binary(tokens, i + 1)
        if tokens[i] != ")":
            raise ValueError("unbalanced")
        return value, i + 1
    if isinstance(tokens[i], int):
        return tokens[i], i + 1
    raise ValueError(f"unexpected {tokens[i]!r}")


def _inactive_lines(lines: list[str]):
    """The indices of the lines (of comment-free code) that conditional compilation leaves out: ``#if 0`` ...
    ``#endif``, the other branch of ``#if 1`` ... ``#else``, ``#ifdef GL_ES`` in a desktop shader, ``#ifndef`` of a
    name the file defines. A condition it cannot evaluate (an extension's macro, a function-like macro) keeps
    every branch (a teacher's ``#if 0`` around a declaration had the directional-light cases judged, and failed,
    as "never used"; a diff reviewer's output declared under ``#ifdef GL_ARB_explicit_attrib_location`` must stay)."""
    defined, undefined, values = _predefined(lines)  # values: names surely defined to a number
    # per open #if: [enclosing active, this branch active, a branch surely taken, an unknown branch seen, this
    # branch surely taken (so what it #defines is sure)]
    stack = []
    for i, line in enumerate(lines):
        active = all(entry[1] for entry in stack)
        m = _CONDITIONAL_DIRECTIVE.match(line)
        if m is None:
            if not active:
                yield i
            continue
        kind, rest = m.groups()
        if kind in ("if", "ifdef", "ifndef"):
            value = _condition(kind, rest, defined, undefined, values) if active else False
            stack.append([active, value is not False, value is True, value is None, value is True])
        elif kind == "elif" and stack:
            outer, _, taken, unknown, _ = stack[-1]
            value = False if not outer or taken else _condition("if", rest, defined, undefined, values)
            stack[-1] = [outer, value is not False, taken or value is True, unknown or value is None,
                         value is True and not unknown]  # fmt: skip
        elif kind == "else" and stack:
            outer, _, taken, unknown, _ = stack[-1]
            stack[-1] = [outer, outer and not taken, True, unknown, outer and not taken and not unknown]
        elif kind == "endif" and stack:
            stack.pop()
        elif active and kind in ("define", "undef") and (name := re.match(r"\w+", rest)):
            name = name.group(0)
            defined.discard(name)
            undefined.discard(name)
            values.pop(name, None)
            if all(entry[4] for entry in stack):  # surely run: the name is surely (un)defined after it
                (defined if kind == "define" else undefined).add(name)
                if kind == "define" and (number := re.fullmatch(r"\w+[ \t]+(0|[1-9]\d*)[uU]?[ \t]*", rest)):
                    values[name] = int(number.group(1))


def _qualifier_prefix(text: str) -> bool:
    """Whether ``text``, what precedes a storage keyword in its statement, can be qualifiers: words and
    ``layout(...)`` groups, nothing else with parentheses (``void f(in vec3 a);`` declares no input)."""
    i = 0
    while (m := _LAYOUT.search(text, i)) is not None:
        if "(" in text[i : m.start()] or ")" in text[i : m.start()]:
            return False
        depth, j = 1, m.end()
        while j < len(text) and depth:
            depth += {"(": 1, ")": -1}.get(text[j], 0)
            j += 1
        i = j
    rest = text[i:]
    return not any(c in rest for c in "()=")


def declarations(source: str) -> list[Declaration]:
    """Global ``uniform``/``in``/``out`` declarations (interface blocks are not read)."""
    code = active_code(source)
    found = []
    start, line, counted = 0, 1, 0  # line: that of offset counted
    for delimiter in _DELIMITER.finditer(code):
        statement, start = (start, delimiter.start()), delimiter.end()
        if delimiter.group(0) != ";":
            continue
        keyword = None
        for keyword in _KEYWORD.finditer(code, *statement):
            pass
        if keyword is None or not _qualifier_prefix(code[statement[0] : keyword.start()]):
            continue
        m = _DECL.fullmatch(code, keyword.start(), statement[1])
        if not m:
            continue
        storage, gtype, names = m.groups()
        line, counted = line + code.count("\n", counted, m.start(1)), m.start(1)
        for part in _top_level_split(names):
            n = _NAME.fullmatch(part.split("=")[0])  # a uniform may have an initializer: = vec3(0, 5, 5)
            if n:
                found.append(Declaration(storage, gtype, n.group(1), line))
    return found


def _top_level_split(text: str) -> list[str]:
    """Split declarators on the commas outside parentheses: ``a = vec2(0, 1), b``."""
    parts, depth, start = [], 0, 0
    for i, ch in enumerate(text):
        depth += {"(": 1, ")": -1}.get(ch, 0)
        if ch == "," and depth == 0:
            parts.append(text[start:i])
            start = i + 1
    return parts + [text[start:]]


_MESA = re.compile(r"^\s*(\d+):(\d+)\((\d+)\):\s*(.*)$")  # SOURCE:LINE(COL): error: ...
_NVIDIA = re.compile(r"^\s*\d+\((\d+)\)\s*:\s*(.*)$")  # 0(LINE) : error C0000: ...


def _physical_line(source: str, string: int, line: int) -> int | None:
    """The line of the file that a compiler reports as ``string:line`` after ``#line`` directives renumbered them
    (``#line N [S]``: the next line is line N of source string S), if one is."""
    number, current = 1, 0
    for physical, text in enumerate(strip_comments(source).split("\n"), start=1):
        if (number, current) == (line, string) and not re.match(r"[ \t]*#[ \t]*line\b", text):
            return physical
        directive = re.match(r"[ \t]*#[ \t]*line[ \t]+(\d+)(?:[ \t]+(\d+))?", text)
        if directive:
            number, current = int(directive.group(1)), int(directive.group(2) or current)
        else:
            number += 1
    return None


def compile_messages(log: str, stage_files: dict[str, str], sources: dict[str, str] | None = None) -> list[str]:
    """Turn a moderngl compile/link error into ``FILE:LINE:COL: message`` lines.

    ``stage_files`` maps moderngl's stage headers (``vertex_shader``,
    ``fragment_shader``) to the file names the user knows. With ``sources`` (file name -> text), a line that a
    ``#line`` directive renumbered is given as the file's own, with the compiler's number beside it (a teacher's
    ``#line 9000 3`` had an error of a 49-line file reported at line 9008).
    """
    out, current = [], None
    for raw in log.splitlines():
        line = raw.strip()
        if line in stage_files:
            current = stage_files[line]
            continue
        if not line or set(line) <= {"="} or line in ("GLSL Compiler failed", "GLSL Linker failed"):
            continue
        m = _MESA.match(line)
        if m:
            string, number, column, message = m.groups()
            source = (sources or {}).get(current or "")
            if source and re.search(r"(?m)^[ \t]*#[ \t]*line\b", source):
                physical = _physical_line(source, int(string), int(number))
                if physical is not None and physical != int(number):
                    said = f"line {number}" + (f" of source string {string}" if string != "0" else "")
                    message += f" (the compiler's {said}: a #line directive renumbers the lines)"
                    number = str(physical)
            out.append(f"{current or '?'}:{number}:{column}: {message}")
            continue
        m = _NVIDIA.match(line)
        if m:
            out.append(f"{current or '?'}:{m.group(1)}: {m.group(2)}")
            continue
        out.append(f"{current}: {line}" if current else line)
    return out


_UNIFORM_BLOCK = re.compile(r"\buniform\s+(\w+)\s*\{([^{}]*)\}\s*(\w*)")  # no nested braces: linear


def uniform_block_members(source: str) -> dict[str, tuple[str, int, str]]:
    """The members of the uniform blocks (``uniform Lighting { vec3 La; ... } lighting;``): name -> (block, line,
    instance name or "").

    Their values live in a uniform buffer, which the harness does not bind (it sets plain uniforms), so a role
    played by one is never set.
    """
    code = active_code(source)
    members = {}
    for block in _UNIFORM_BLOCK.finditer(code):
        line = code.count("\n", 0, block.start()) + 1
        for statement in block.group(2).split(";"):
            # layout(offset = 16, align = 16) and array sizes hold commas and numbers that are no member names
            declarators = re.sub(r"\([^()]*\)|\[[^\]]*\]", "", statement).split(",")
            words = re.findall(r"\w+", declarators[0])
            for name in (words[-1:] if len(words) > 1 else []) + [d.strip() for d in declarators[1:]]:
                if re.fullmatch(r"\w+", name):
                    members[name] = (block.group(1), line, block.group(3))
    return members


def names_in_code(sources) -> set[str]:
    """The names code in ``sources`` uses: not in a comment or a preprocessor line, not in a declaration (a
    statement whose storage keyword has only qualifiers before it), not the members of an interface block or a
    struct, not a member access (``material.Ka``). One pass, linear in the source, statement by statement, like
    :func:`declarations`. A name used only through a macro is not told apart."""
    names = set()
    for source in sources:
        code = active_code(source)
        parts, delimiters = _DELIMITER.split(code), [*_DELIMITER.findall(code), ""]  # statements between ; { }
        block = 0  # depth inside an interface block or a struct
        for statement, delimiter in zip(parts, delimiters):
            if block:
                block += {"{": 1, "}": -1}.get(delimiter, 0)
                continue
            keyword = _KEYWORD.search(statement)
            if (keyword and _qualifier_prefix(statement[: keyword.start()])) or _STRUCT.search(statement):
                block = 1 if delimiter == "{" else 0  # a block's or a struct's members follow
            else:
                names.update(_USED_NAME.findall(statement))
    return names


# x, x.xyz, x[i] op= : a match starts at a name that follows no . or [ (else every member of a chain would start one)
_ASSIGNED = re.compile(r"(?<![\w.\[])(\w+)(?:\s*\[[^\[\]]*\]|\s*\.\s*\w+)*\s*(?:[-+*/%&|^]|<<|>>)?=(?!=)")
_FUNCTION = re.compile(r"^\s*\w+\s+(\w+)\s*\([^()]*\)\s*$")  # the header of a function definition before its {
_LOCAL = re.compile(r"^\s*(?:(?:const|highp|mediump|lowp|precise)\s+)*(?!(?:else|return|case|do)\b)\w+\s+(\w+)\s*"
                    r"(?:\[[^\]]*\]\s*)?(?:=|$)")


def only_places_vertices(name: str, vertex_source: str, fragment_source: str) -> bool:
    """Whether what ``name`` (a uniform: the view matrix) computes reaches ``gl_Position`` and no other output.

    ``gl_Position = proj * view * world * vec4(p, 1)`` places the vertices; lighting in view space also brings
    the position, the normal or the light through ``view``. Read in ``main`` of the vertex shader: the names
    assigned from ``name``, from those, and so on, must be ``gl_Position`` or locals of ``main``. Anything this
    cannot follow counts as more than placing the vertices: ``name`` in the fragment shader, in a macro, in another
    function, in a statement that assigns nothing (a condition, a call with out parameters, a return).
    """
    if name in names_in_code([fragment_source]):
        return False
    code = strip_comments(vertex_source)
    if any(re.search(rf"\b{re.escape(name)}\b", line) for line in re.findall(r"(?m)^[ \t]*#.*$", code)):
        return False
    code = _without_directives(code)
    parts, delimiters = _DELIMITER.split(code), [*_DELIMITER.findall(code), ""]
    statements, locals_, depth, function = [], set(), 0, None  # statements: (function, text)
    for statement, delimiter in zip(parts, delimiters):
        if depth == 0 and delimiter == "{":
            header = _FUNCTION.match(statement)
            function = header.group(1) if header else None
        elif depth:
            statements.append((function, statement))
            if function == "main" and (local := _LOCAL.match(statement)):
                locals_.add(local.group(1))
        depth = max(depth + {"{": 1, "}": -1}.get(delimiter, 0), 0)
    read = [(function, set(_USED_NAME.findall(statement)), statement) for function, statement in statements]
    tainted = {name}
    for _ in range(4):  # passes in statement order; a chain written backwards further than that counts as more
        grew = False
        for function, names, statement in read:
            if tainted.isdisjoint(names):
                continue
            assigned = set(_ASSIGNED.findall(statement))
            if function != "main" or not assigned:
                return False
            grew = grew or not assigned <= tainted
            tainted |= assigned
        if not grew:
            return tainted - {name} <= locals_ | {"gl_Position"}
    return False


def declared_location(source: str, name: str, storage: str = "out") -> int | None:
    """The ``layout(location = N)`` a variable ``name`` of ``storage`` (``out``, ``in``) declares, or None where it
    declares none (or one this cannot read: an expression). ``N`` may be a macro ``#define`` gives an integer.
    Statement by statement, like :func:`declarations`: linear in the source."""
    comments_out = strip_comments(source)
    integer = r"(0[xX][0-9a-fA-F]+|\d+)[uU]?\b"  # GLSL's integer literals: 0x1 hexadecimal, 010 octal
    macros = dict(re.findall(r"(?m)^[ \t]*#[ \t]*define[ \t]+(\w+)[ \t]+([^\n]*?)[ \t]*$", comments_out))

    def value(text: str | None, steps: int = 8) -> str | None:  # through parentheses and macros of macros
        while text is not None and steps:
            text, steps = text.strip(), steps - 1
            while text.startswith("(") and text.endswith(")"):
                text = text[1:-1].strip()
            if re.fullmatch(integer, text):
                return re.fullmatch(integer, text).group(1)
            text = macros.get(text)
        return None

    code = _without_directives(comments_out)
    declared = re.compile(rf"\b{re.escape(name)}\s*(?:\[[^\[\]]*\]\s*)?$")
    for statement in _DELIMITER.split(code):
        if "layout" in statement and re.search(rf"\b{storage}\b", statement) and declared.search(statement):
            for qualifiers in re.findall(r"\blayout\s*\(([^()]*)\)", statement):
                location = re.search(r"\blocation\s*=\s*([^,]*)", qualifiers)
                if location:
                    text = value(location.group(1))
                    if text is None:
                        return None
                    return int(text, 8) if re.fullmatch(r"0\d+", text) else int(text, 0)
    return None
