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
    return path.read_text(encoding="utf-8", errors="replace")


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
        entry = mapping.get(mode, {})
        vert = root / entry.get("vertex", f"{mode}.vert")
        frag = root / entry.get("fragment", f"{mode}.frag")
        if vert.is_file() and frag.is_file():
            programs[mode] = ShaderPair(vert, frag, _read(vert), _read(frag))
        elif vert.is_file() != frag.is_file() or entry:
            missing = frag if vert.is_file() else vert
            raise SubmissionError(f"{missing}: missing; the {mode} shaders come as a pair ({vert.name} + {frag.name})")
    if not programs:
        raise SubmissionError(f"{root}: no shaders found; expected phong.vert + phong.frag (or a shaders.toml mapping)")
    return Submission(root, programs)
