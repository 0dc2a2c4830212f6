"""The contract every backend fulfils, and the registry that finds them by id.

A backend is a renderer behind four calls: :meth:`Backend.availability` (can it run
here, and if not, why), :meth:`Backend.environment` (what exactly renders: versions,
device), :meth:`Backend.supports` (``None`` or the reason to skip a case) and
:meth:`Backend.render` (the image, timings and whatever else the report should
know). It never judges: the harness judges every backend with the same engine.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass, field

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

    @abstractmethod
    def availability(self) -> Availability: ...

    def environment(self) -> dict:
        return {}

    def supports(self, case: Case, expectation: str) -> str | None:
        """``None`` when ``case`` can be rendered for ``expectation``, else the reason to skip."""
        return None

    @abstractmethod
    def render(self, case: Case, expectation: str) -> Render: ...

    def close(self) -> None:
        """Release contexts and processes."""


_REGISTRY: dict[str, type[Backend]] = {}


def register(cls: type[Backend]) -> type[Backend]:
    _REGISTRY[cls.name] = cls
    return cls


def backend_names() -> list[str]:
    _load_builtin()
    return list(_REGISTRY)


def create_backend(name: str, **options) -> Backend:
    _load_builtin()
    if name not in _REGISTRY:
        raise KeyError(f"unknown backend {name!r}; known: {', '.join(_REGISTRY)}")
    return _REGISTRY[name](**options)


def _load_builtin() -> None:
    # Imported lazily: a backend's heavy dependencies load only when it is asked for.
    from conformance.backends import gl, mitsuba, reference  # noqa: F401
