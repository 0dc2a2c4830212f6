"""The contract every backend fulfils, and the registry that finds them by id.

A backend is a renderer behind four calls: :meth:`Backend.availability` (can it run
here, and if not, why), :meth:`Backend.environment` (what exactly renders: versions,
device), :meth:`Backend.supports` (``None`` or the reason to skip a case) and
:meth:`Backend.render` (the image, timings and whatever else the report should
know). It never judges: the harness judges every backend with the same engine.

A backend outside the suite (a port) is found by ``conformance run --backend`` as
``FILE.py:CLASS`` or ``MODULE:CLASS``, or by name once an installed package declares it
as an entry point in the group ``conformance.backends`` (``docs/backends.md``).
"""

from __future__ import annotations

import importlib
import importlib.metadata
import importlib.util
import inspect
import sys
from abc import ABC, abstractmethod
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from conformance.cases import Case


@dataclass(frozen=True)
class Availability:
    ok: bool
    reason: str = ""
    fatal: bool = False  # a configuration the user must fix (wrong device, bad folder): stop the run


@dataclass
class Render:
    image: np.ndarray  # (H, W, 3) linear RGB, row 0 at the top
    seconds: dict = field(default_factory=dict)  # named phases, e.g. compile, render, readback
    info: dict = field(default_factory=dict)  # anything worth reporting (warnings, variant, ...)


class BackendError(Exception):
    """The backend or the code it runs broke (compile error, crash, timeout): status ``error``.

    The message is for people: it names the file, the line and the fix where it can.
    """


class BackendSkip(Exception):
    """Only known once the code is compiled: this case does not apply (status ``skipped``, the message says why)."""


class Backend(ABC):
    name: str = ""
    #: expectations this backend's renders are judged against
    expectations: tuple[str, ...] = ("mesh",)
    #: expectations whose verdict informs but does not count towards the exit status
    informational: tuple[str, ...] = ()
    #: False for a ray caster whose ray-triangle test is not watertight: next to an edge between two
    #: triangles a ray may slip through to the background, which the ``mesh`` judgement then allows
    watertight: bool = True
    #: True for a renderer handed the vertices and the eye in float32 world coordinates (a ray tracer's
    #: scene) rather than through a camera-relative ``MVP``: their rounding moves the outline and each hit's
    #: barycentrics, which the ``mesh`` judgement allows (error model item 8b)
    world_coordinates: bool = False

    @abstractmethod
    def availability(self) -> Availability: ...

    def environment(self) -> dict:
        return {}

    def supports(self, case: Case, expectation: str) -> str | None:
        """``None`` when ``case`` can be rendered for ``expectation``, else the reason to skip.

        By default every case but the ``analytic`` expectation of a mesh from a file, which has no ideal surface.
        """
        from reference_impl.expectation import has_analytic

        if expectation == "analytic" and not has_analytic(case.scene):
            return "a mesh from a file has no analytic surface"
        return None

    @abstractmethod
    def render(self, case: Case, expectation: str) -> Render: ...

    def close(self) -> None:
        """Release contexts and processes."""


_REGISTRY: dict[str, type[Backend]] = {}
_BROKEN: dict[str, str] = {}  # installed backends (entry points) that failed to load: name -> why


def register(cls: type[Backend]) -> type[Backend]:
    _REGISTRY[cls.name] = cls
    return cls


def backend_names() -> list[str]:
    _load_builtin()
    return list(_REGISTRY)


def create_backend(name: str, **options) -> Backend:
    """The backend called ``name`` (or given as ``FILE.py:CLASS`` / ``MODULE:CLASS``), made with the options its
    constructor takes: the command line's ``shaders``, ``timeout``, ... are for the backends that use them."""
    cls = backend_class(name)
    params = inspect.signature(cls).parameters
    if not any(p.kind is inspect.Parameter.VAR_KEYWORD for p in params.values()):
        options = {k: v for k, v in options.items() if k in params}
    return cls(**options)


def backend_class(name: str) -> type[Backend]:
    """The class of a registered backend, or of ``FILE.py:CLASS`` / ``MODULE:CLASS``; ``KeyError`` says why not."""
    _load_builtin()
    if name in _REGISTRY:
        return _REGISTRY[name]
    if name in _BROKEN:
        raise KeyError(_BROKEN[name])
    if ":" not in name and name.endswith(".py"):
        raise KeyError(f"backend {name!r}: say which class in it is the backend: --backend {name}:CLASS")
    if ":" not in name:
        raise KeyError(f"unknown backend {name!r}; known: {', '.join(_REGISTRY)} (or give FILE.py:CLASS or "
                       "MODULE:CLASS for one of your own)")  # fmt: skip
    where, _, attr = name.rpartition(":")
    try:
        if where.endswith(".py"):
            if not Path(where).is_file():
                raise FileNotFoundError(f"{where} does not exist")
            # known by a name of its own while it runs (dataclasses, pickle look modules up); never a real module's
            unique = f"conformance_port_{abs(hash(str(Path(where).resolve())))}_{Path(where).stem}"
            # its own folder on the import path, as `python FILE.py` would have it: a port may import its siblings
            folder = str(Path(where).resolve().parent)
            if folder not in sys.path:
                sys.path.insert(0, folder)
            spec = importlib.util.spec_from_file_location(unique, where)
            module = importlib.util.module_from_spec(spec)
            sys.modules[unique] = module
            spec.loader.exec_module(module)
        else:
            module = importlib.import_module(where)
    except Exception as exc:  # noqa: BLE001 (the user's module: whatever it raises, say which backend and why)
        raise KeyError(f"backend {name!r} cannot be loaded: {type(exc).__name__}: {exc}") from None
    if not hasattr(module, attr):
        found = [k for k, v in vars(module).items() if isinstance(v, type) and issubclass(v, Backend) and v is not Backend]
        raise KeyError(f"backend {name!r}: {where} defines no {attr}"
                       + (f" (Backend classes in it: {', '.join(found)})" if found else " (and no Backend class)"))
    cls = getattr(module, attr)
    if not (isinstance(cls, type) and issubclass(cls, Backend)):
        raise KeyError(f"backend {name!r}: {attr} is not a subclass of conformance.backends.base.Backend")
    return cls


BUILTIN = ("reference", "gl", "mitsuba", "images")


def _load_builtin() -> None:
    # Imported lazily: a backend's heavy dependencies load only when it is asked for.
    from conformance.backends import gl, images, mitsuba, reference  # noqa: F401

    for entry in importlib.metadata.entry_points(group="conformance.backends"):  # installed ports, by their entry's name
        if entry.name in _REGISTRY or entry.name in _BROKEN:
            continue
        try:
            cls = entry.load()
        except Exception as exc:  # noqa: BLE001 - a broken plugin must not stop the built-in backends
            _BROKEN[entry.name] = f"backend {entry.name!r} ({entry.value}) cannot be loaded: {type(exc).__name__}: {exc}"
            continue
        if not (isinstance(cls, type) and issubclass(cls, Backend)):
            _BROKEN[entry.name] = f"backend {entry.name!r} ({entry.value}) is not a subclass of Backend"
        elif cls.name in BUILTIN and cls.name != entry.name:
            _BROKEN[entry.name] = f"backend {entry.name!r} ({entry.value}) calls itself {cls.name!r}, a built-in's name"
        else:
            _REGISTRY[entry.name] = cls
