"""A submission: a folder with ``phong.vert`` + ``phong.frag`` and optionally
``gouraud.*`` and ``flat.*`` (SPEC §6). A ``shaders.toml`` in it may map other names::

    [phong]
    vertex = "myVert.glsl"
    fragment = "myFrag.glsl"
"""

from __future__ import annotations

import errno
import re
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

from conformance.grading.glsl import strip_comments
from reference_impl.geometry import control_characters
from reference_impl.scene import SHADING_MODES

MAX_SOURCE_BYTES = 256 * 1024  # of code: what is left without comments and white space
MAX_FILE_BYTES = 1024 * 1024  # of the file: its comments are read past in linear time (about 1.5 s per MiB)


class SubmissionError(ValueError):
    """A submission folder that cannot be graded at all (the message says why and how to fix it)."""


@dataclass(frozen=True)
class ShaderPair:
    vertex: Path
    fragment: Path
    vertex_source: str
    fragment_source: str


@dataclass(frozen=True)
class Submission:
    root: Path
    programs: dict[str, ShaderPair] = field(default_factory=dict)  # shading mode -> shaders
    # shading mode -> why its shaders cannot be used (half a pair, an empty file): its cases are errors, the
    # other modes are graded
    broken: dict[str, str] = field(default_factory=dict)

    @property
    def name(self) -> str:
        return self.root.name


def _read(path: Path) -> str:
    limit = MAX_SOURCE_BYTES if path.suffix == ".toml" else MAX_FILE_BYTES
    if path.stat().st_size > limit:
        raise SubmissionError(f"{path.name}: larger than {limit // 1024} KiB; is this really a shader?")
    data = path.read_bytes()
    if not data.removeprefix(b"\xef\xbb\xbf").strip() and path.suffix != ".toml":  # a byte order mark alone too
        raise SubmissionError(f"{path.name}: empty; a shader needs at least a main()")
    if data.startswith((b"\xff\xfe", b"\xfe\xff")) or (b"\0" in data and _utf16(data)):
        raise SubmissionError(f"{path.name}: UTF-16 text (as some Windows editors save it), which no GLSL compiler "
                              "reads; save it as UTF-8")  # fmt: skip
    if b"\0" in data:  # where, for a stray one (a teacher reviewer's correct file with one NUL at its end)
        nuls, first = data.count(b"\0"), data.index(b"\0")
        where = f"{nuls} NUL bytes, the first" if nuls > 1 else "a NUL byte"
        raise SubmissionError(f"{path.name}: not text ({where} at offset {first} of {len(data)}); is this really a GLSL "
                              "file?")  # fmt: skip
    data = data.removeprefix(b"\xef\xbb\xbf")  # a byte order mark, as Windows editors save UTF-8: no GLSL compiles it
    if path.suffix == ".toml":  # TOML must be UTF-8; a shader's stray bytes are for the compiler to name
        try:
            return data.decode("utf-8")
        except UnicodeDecodeError as exc:
            raise SubmissionError(f"{path.name}: not UTF-8 text (byte {exc.object[exc.start]:#04x} at offset {exc.start}); "
                                  "save it as UTF-8") from None  # fmt: skip
    text = data.decode("utf-8", errors="replace")
    # A stray byte (a comment in Latin-2 or cp1251, any share of them) is for the compiler to name; control
    # characters, which no text holds, make a file no shader (a teacher's 4 KiB of random bytes, a tenth of them
    # controls, was told it declares no colour output).
    controls = control_characters(text)
    if controls > max(16, len(text) // 50):
        raise SubmissionError(f"{path.name}: not text ({controls} of its {len(text)} characters are control characters); "
                              "is this really a GLSL file?")  # fmt: skip
    # GLSL ends a line at CR, LF or CRLF: one form for the readers of the source (a // comment ends at the line)
    text = text.replace("\r\n", "\n").replace("\r", "\n")
    # a teacher's correct shader padded past 256 KiB with comments (a generated header) was refused
    stripped = strip_comments(text)
    code = len(stripped) - sum(stripped.count(c) for c in " \t\n\f\v")
    if code > MAX_SOURCE_BYTES:
        raise SubmissionError(f"{path.name}: more than {MAX_SOURCE_BYTES // 1024} KiB of code without its comments; is "
                              "this really a shader?")  # fmt: skip
    return text


def _utf16(data: bytes) -> bool:
    """Whether ``data`` without a byte order mark reads as UTF-16 text: nine in ten of its odd (or even) bytes NUL,
    as Latin text has them (an accented letter's high byte is not: ő is 0x51 0x01), and it decodes."""
    for high, codec in ((1, "utf-16-le"), (0, "utf-16-be")):
        if len(data) % 2 == 0 and data[high::2].count(0) >= 0.9 * (len(data) // 2):
            try:
                return bool(data.decode(codec).strip())
            except UnicodeDecodeError:
                pass
    return False


def load_submission(folder: str | Path) -> Submission:
    root = Path(folder)
    if not root.is_dir():
        raise SubmissionError(f"{root}: not a folder; a submission is a folder with phong.vert and phong.frag")
    mapping = {}
    toml_path = _inside(root, "shaders.toml")  # a link out would put another file's text in the report
    if toml_path.is_file():
        try:
            mapping = tomllib.loads(_read(toml_path))
        except tomllib.TOMLDecodeError as exc:
            raise SubmissionError(f"{toml_path}: {exc}") from None
        unknown = sorted(set(mapping) - set(SHADING_MODES))
        if unknown:
            raise SubmissionError(f"{toml_path}: {', '.join(f'[{u}]' for u in unknown)} "
                                  f"{'is not a shading mode' if len(unknown) == 1 else 'are not shading modes'}; use "
                                  f"{', '.join(SHADING_MODES)}")  # fmt: skip
    programs, broken = {}, {}
    for mode in SHADING_MODES:
        try:
            entry = _mapping_entry(toml_path, mode, mapping.get(mode, {}))
            vert = _inside(root, entry.get("vertex", f"{mode}.vert"))
            frag = _inside(root, entry.get("fragment", f"{mode}.frag"))
            for path in (vert, frag):  # a named pipe was told "missing" (a teacher's); reading one would block
                if path.exists() and not path.is_file() and not path.is_dir():  # (a folder is told below)
                    raise SubmissionError(f"{path}: not a regular file (a named pipe, a socket or a device); a "
                                          "shader is a text file")  # fmt: skip
            if vert.is_file() and frag.is_file():
                programs[mode] = ShaderPair(vert, frag, _read(vert), _read(frag))
            elif vert.is_file() != frag.is_file() or entry:
                missing = frag if vert.is_file() else vert
                raise SubmissionError(_missing_half(root, toml_path, mode, entry, missing, vert, frag))
            elif near := _misnamed_pair(root, mode):  # meant as the mode's shaders: told, not skipped in silence
                raise SubmissionError(f"{root}: no {mode}.vert and {mode}.frag{near}")
        except SubmissionError as exc:
            broken[mode] = str(exc)
    if not programs:
        if broken:  # every mode's problem at once: a student fixing one at a time regraded once per mode
            raise SubmissionError("\n".join(broken.values()))
        raise SubmissionError(f"{root}: no shaders found; expected phong.vert + phong.frag (or a shaders.toml mapping)"
                              + (_other_case(root) or _nested(root) or _packed(root)))
    return Submission(root, programs, broken)


def _other_case(root: Path, expected: set[str] | None = None) -> str:
    """The shader files whose names differ from the expected ones in case only (``Phong.vert``), said as such."""
    expected = expected or {f"{mode}.{stage}" for mode in SHADING_MODES for stage in ("vert", "frag")}
    found = sorted(p.name for p in root.iterdir() if p.name.lower() in expected and p.name not in expected)
    return (f"; found {', '.join(found)}: file names are case-sensitive, rename {'them' if len(found) > 1 else 'it'} "
            f"{', '.join(n.lower() for n in found)}") if found else ""


def _misnamed_pair(root: Path, mode: str) -> str:
    """What looks meant as ``mode``'s shaders under other names (``Phong.vert``, ``phong.vs``, ``phong.vert `` with a
    trailing space: a teacher's was graded 100 % on its other modes, the Phong cases skipped unsaid), or ""."""
    names = {f"{mode}.vert", f"{mode}.frag"}
    found = sorted(p.name for p in root.iterdir() if p.name.strip().lower() in names and p.name not in names)
    if {n.strip().lower() for n in found} == names:  # both halves: a pair meant as this mode's (a leftover is not)
        if all(n.strip() == n for n in found):  # another case only
            return _other_case(root, names)
        return f"; found {', '.join(repr(n) for n in found)}: rename them {', '.join(sorted(names))}"
    vertex, fragment = (_other_name(root, mode, key, set()) for key in ("vertex", "fragment"))
    return vertex + fragment if vertex and fragment else ""


def _packed(root: Path) -> str:
    """An archive in the folder (what a learning platform's "download all" gives: a folder per student holding the
    zip they uploaded), told how to unpack."""
    from conformance.grading.batch import archive_problem

    for path in sorted(root.iterdir()):
        problem = archive_problem(path)
        if problem:
            return f"; in the folder, {problem}"
    return ""


def _nested(root: Path, depth: int = 8) -> str:
    """Where below ``root`` the shaders are, when a student handed in a folder around them (``Lab08/phong.vert``)."""
    inside = root.resolve()
    # not a Mac zip's __MACOSX/ copies (._phong.vert), nor any hidden file or folder
    found = sorted({p.parent for p in root.glob("**/*.vert") if p.parent != root and len(p.relative_to(root).parts) <= depth
                    and not any(part.startswith((".", "__MACOSX")) for part in p.relative_to(root).parts)
                    and p.resolve().is_relative_to(inside)},
                   key=lambda folder: (not (folder / "phong.vert").is_file(), str(folder)))  # a Phong pair first
    if not found:
        return ""
    inner = found[0].relative_to(root)
    more = len(found) - 1
    return (f"; found shaders in {inner}/: grade that folder ({found[0]}), or move its files up"
            + (f" ({more} more folder{'s hold' if more > 1 else ' holds'} shaders)" if more else ""))


def _missing_half(root: Path, toml_path: Path, mode: str, entry: dict, missing: Path, vert: Path, frag: Path) -> str:
    """Why half of a shader pair cannot be found, with the files the folder does hold when a name was given."""
    if missing.is_dir():
        return f"{missing}: a folder, not a shader file; the {mode} shaders come as a pair ({vert.name} + {frag.name})"
    key = "vertex" if missing == vert else "fragment"
    if key in entry:
        others = sorted(p.name for p in root.iterdir() if p.is_file() and p.name != toml_path.name)
        listed = ", ".join(others[:10]) + (f" and {len(others) - 10} more" if len(others) > 10 else "")
        return (f"{toml_path}: [{mode}] {key} = {entry[key]!r}, but the folder has no such file (its files: "
                f"{listed or 'none'}); name the file as it is")  # fmt: skip
    return (f"{missing}: missing; the {mode} shaders come as a pair ({vert.name} + {frag.name})"
            + (_other_case(root, {missing.name}) or _other_name(root, mode, key, {vert.name, frag.name})))


def _other_name(root: Path, mode: str, key: str, pair: set[str]) -> str:
    """Files named for the mode and the missing stage under another name (``phong.fs``, ``phong_frag.glsl``,
    ``phong.frag.txt``): rename one, or map it in ``shaders.toml`` (a teacher reviewer's student was told only
    "missing"). A name must carry the stage (``vs``/``vert``/``vertex``, ``fs``/``frag``/``fragment``/``pixel``)
    and not the other one; backups and notes are left out."""
    want, other = _STAGE_WORDS[key], _STAGE_WORDS["fragment" if key == "vertex" else "vertex"]

    def words(name):
        return set(re.split(r"[^a-z0-9]+", name.lower()))

    found = sorted(p.name for p in root.iterdir() if p.is_file() and p.name.lower().startswith(mode)
                   and p.name.lower() not in pair and not p.name.lower().endswith(_NOT_SHADERS)
                   and words(p.name) & want and not words(p.name) & other)  # fmt: skip
    if not found:
        return ""
    expected = f"{mode}.{'vert' if key == 'vertex' else 'frag'}"
    return (f"; found {', '.join(found)}: rename the {key} shader {expected}, or name it in shaders.toml "
            f'([{mode}] {key} = "{found[0]}")')


_STAGE_WORDS = {"vertex": {"vs", "vsh", "vert", "vertex"}, "fragment": {"fs", "fsh", "frag", "fragment", "pixel"}}
_NOT_SHADERS = (".toml", ".md", ".pdf", ".png", ".jpg", ".jpeg", ".zip", ".exe", ".o", ".spv", ".py", ".bak", ".orig",
                "~", ".swp")


def _mapping_entry(toml_path: Path, mode: str, entry) -> dict:
    """A ``[mode]`` table of ``shaders.toml``: ``vertex`` and ``fragment``, each a file name."""
    example = f'[{mode}]\nvertex = "my_{mode}.vert"\nfragment = "my_{mode}.frag"'
    if not isinstance(entry, dict):
        raise SubmissionError(f"{toml_path}: {mode} must be a table of file names, e.g.\n{example}")
    problems = []  # each of the table's, not only the first
    for key, value in entry.items():
        if key not in ("vertex", "fragment"):
            problems.append(f"[{mode}] {key} is not known; use vertex and fragment")
        elif not isinstance(value, str):
            problems.append(f"[{mode}] {key} must be a file name in quotes")
        elif "\0" in value or not value.strip():
            problems.append(f"[{mode}] {key} = {value!r} is no file name (empty, or a NUL character in it)")
    if problems:
        raise SubmissionError(f"{toml_path}: {'; '.join(problems)}, e.g.\n{example}")
    return entry


def _inside(root: Path, name: str) -> Path:
    """``root / name``, refused when it leads out of the submission folder (the grader would show that file), or
    when the file system cannot say what it is (a link to itself, a name too long)."""
    path = root / name
    loop = f"{path}: a link that leads back to itself; put the shader in the folder"
    try:
        resolved = path.resolve(strict=True)
    except FileNotFoundError:  # missing: said as such by the caller
        resolved = path.resolve()
    except RuntimeError:  # a link loop, up to Python 3.12
        raise SubmissionError(loop) from None
    except OSError as exc:  # a link loop from Python 3.13 on (ELOOP), a name too long
        if exc.errno == errno.ELOOP:
            raise SubmissionError(loop) from None
        raise SubmissionError(f"{path}: cannot be read ({exc.strerror or exc}); name the shader as a file in the "
                              "folder") from None  # fmt: skip
    if not resolved.is_relative_to(root.resolve()):
        raise SubmissionError(f"{path}: outside the submission folder (a link, or a name in shaders.toml that "
                              "leads out); put the shader in the folder")  # fmt: skip
    return path
