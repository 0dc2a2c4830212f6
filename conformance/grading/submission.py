"""A submission: a folder with ``phong.vert`` + ``phong.frag`` and optionally
``gouraud.*`` and ``flat.*`` (SPEC §6). A ``shaders.toml`` in it may map other names::

    [phong]
    vertex = "myVert.glsl"
    fragment = "myFrag.glsl"
"""

from __future__ import annotations

import tomllib
from dataclasses import dataclass, field
from pathlib import Path

from reference_impl.scene import SHADING_MODES

MAX_SOURCE_BYTES = 256 * 1024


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

    @property
    def name(self) -> str:
        return self.root.name


def _read(path: Path) -> str:
    if path.stat().st_size > MAX_SOURCE_BYTES:
        raise SubmissionError(f"{path}: larger than {MAX_SOURCE_BYTES // 1024} KiB; is this really a shader?")
    data = path.read_bytes()
    if not data.strip():
        raise SubmissionError(f"{path}: empty; a shader needs at least a main()")
    if b"\0" in data:
        raise SubmissionError(f"{path}: not text (it holds NUL bytes); is this really a GLSL file?")
    return data.decode("utf-8", errors="replace")


def load_submission(folder: str | Path) -> Submission:
    root = Path(folder)
    if not root.is_dir():
        raise SubmissionError(f"{root}: not a folder; a submission is a folder with phong.vert and phong.frag")
    mapping = {}
    toml_path = root / "shaders.toml"
    if toml_path.is_file():
        try:
            mapping = tomllib.loads(toml_path.read_text())
        except tomllib.TOMLDecodeError as exc:
            raise SubmissionError(f"{toml_path}: {exc}") from None
        unknown = sorted(set(mapping) - set(SHADING_MODES))
        if unknown:
            raise SubmissionError(f"{toml_path}: [{unknown[0]}] is not a shading mode; use {', '.join(SHADING_MODES)}")
    programs = {}
    for mode in SHADING_MODES:
        entry = _mapping_entry(toml_path, mode, mapping.get(mode, {}))
        vert = _inside(root, entry.get("vertex", f"{mode}.vert"))
        frag = _inside(root, entry.get("fragment", f"{mode}.frag"))
        if vert.is_file() and frag.is_file():
            programs[mode] = ShaderPair(vert, frag, _read(vert), _read(frag))
        elif vert.is_file() != frag.is_file() or entry:
            missing = frag if vert.is_file() else vert
            what = "a folder, not a shader file" if missing.is_dir() else "missing"
            raise SubmissionError(f"{missing}: {what}; the {mode} shaders come as a pair ({vert.name} + {frag.name})")
    if not programs:
        raise SubmissionError(f"{root}: no shaders found; expected phong.vert + phong.frag (or a shaders.toml mapping)")
    return Submission(root, programs)


def _mapping_entry(toml_path: Path, mode: str, entry) -> dict:
    """A ``[mode]`` table of ``shaders.toml``: ``vertex`` and ``fragment``, each a file name."""
    example = f'[{mode}]\nvertex = "my_{mode}.vert"\nfragment = "my_{mode}.frag"'
    if not isinstance(entry, dict):
        raise SubmissionError(f"{toml_path}: {mode} must be a table of file names, e.g.\n{example}")
    for key, value in entry.items():
        if key not in ("vertex", "fragment"):
            raise SubmissionError(f"{toml_path}: [{mode}] {key} is not known; use vertex and fragment, e.g.\n{example}")
        if not isinstance(value, str):
            raise SubmissionError(f"{toml_path}: [{mode}] {key} must be a file name in quotes, e.g.\n{example}")
    return entry


def _inside(root: Path, name: str) -> Path:
    """``root / name``, refused when it leads out of the submission folder (the grader would show that file)."""
    path = root / name
    if not path.resolve().is_relative_to(root.resolve()):
        raise SubmissionError(f"{path}: outside the submission folder (a link, or a name in shaders.toml that "
                              "leads out); put the shader in the folder")  # fmt: skip
    return path
