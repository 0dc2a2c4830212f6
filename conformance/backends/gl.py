"""The `gl` backend: GLSL shaders through moderngl on a headless EGL context.

Shaders are untrusted input, so every render happens in a separate worker process
(a fresh interpreter, never a fork: forking after EGL hangs, moderngl issue 414),
under a wall-clock limit. A hang or a crash is that case's ``error``; the next case gets a fresh worker.
"""

from __future__ import annotations

import select
import subprocess
import sys
import tempfile
from pathlib import Path

from conformance.backends.base import Availability, Backend, BackendError, Render, register
from conformance.backends.gl_worker import WORKER_MEMORY, receive_message, send_message
from conformance.cases import Case
from conformance.grading.glsl import declarations
from conformance.grading.profiles import load_profile
from conformance.grading.submission import SubmissionError, load_submission

DEFAULT_TIMEOUT = 20.0
START_TIMEOUT = 60.0  # a cold worker imports numpy and moderngl and creates a context


@register
class GLBackend(Backend):
    name = "gl"
    expectations = ("mesh",)

    def __init__(self, shaders=None, gl_renderer: str = "any", timeout: float | None = None, profile="elte"):
        from conformance.cli import DEFAULT_SHADERS

        self.shaders_dir = Path(shaders or DEFAULT_SHADERS)
        self.wanted_renderer = gl_renderer or "any"
        self.timeout = float(timeout or DEFAULT_TIMEOUT)
        self._problem = None
        try:
            self.profile = load_profile(profile)
            self.submission = load_submission(self.shaders_dir)
        except (ValueError, SubmissionError) as exc:
            self._problem = str(exc)
        self._proc = None
        self._info = None
        self._availability = None

    # -- worker management -------------------------------------------------------
    def _start(self):
        # A fresh interpreter (exec, not fork: forking after EGL hangs, moderngl
        # issue 414), which also works from scripts without a __main__ guard.
        self._log = tempfile.TemporaryFile()  # noqa: SIM115  lives as long as the worker; closed in _stop
        self._proc = subprocess.Popen(
            [sys.executable, "-P", "-m", "conformance.backends.gl_worker"],  # -P: nothing imported from the cwd
            stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=self._log,
        )  # fmt: skip

    def _stop(self):
        if self._proc is not None:
            self._proc.kill()
            self._proc.wait(5)
            for stream in (self._proc.stdin, self._proc.stdout, self._log):
                stream.close()
        self._proc = None

    def _worker_log(self) -> str:
        self._log.seek(0)
        tail = self._log.read()[-600:].decode("utf-8", "replace").strip()
        return f"; its last words: {tail}" if tail else ""

    def _ask(self, job, timeout):
        if self._proc is None or self._proc.poll() is not None:
            self._start()
        try:
            send_message(self._proc.stdin, job)
            ready, _, _ = select.select([self._proc.stdout], [], [], timeout)
            if not ready:
                self._stop()
                raise BackendError(f"timeout: no result within {timeout:g} s (the shader ran too long or hung)")
            return receive_message(self._proc.stdout)
        except (EOFError, BrokenPipeError):
            code = self._proc.wait(5)
            detail = self._worker_log()
            self._stop()
            raise BackendError(f"crash: the GL worker died (exit code {code}) while rendering (a shader that makes "
                               f"the compiler exceed the worker's {WORKER_MEMORY >> 30} GiB of memory may do this)"
                               f"{detail}") from None  # fmt: skip

    # -- the contract -------------------------------------------------------------
    def availability(self) -> Availability:
        if self._availability is not None:
            return self._availability
        if self._problem:
            self._availability = Availability(False, self._problem, fatal=True)
            return self._availability
        try:
            status, payload = self._ask(("info",), START_TIMEOUT)
        except BackendError as exc:
            status, payload = "error", str(exc)
        if status != "ok":
            self._availability = Availability(False, f"no OpenGL 3.3 context through EGL: {payload.splitlines()[0]}")
            return self._availability
        self._info = payload
        renderer = payload["GL_RENDERER"]
        if self.wanted_renderer.lower() != "any" and self.wanted_renderer.lower() not in renderer.lower():
            self._availability = Availability(
                False,
                f"GL_RENDERER is {renderer!r}, which does not contain {self.wanted_renderer!r} (--gl-renderer). "
                "Refusing to run on another device than the one asked for",
                fatal=True,
            )
            return self._availability
        self._availability = Availability(True)
        return self._availability

    def environment(self) -> dict:
        env = dict(self._info or {})
        env.update({
            "shaders": str(self.shaders_dir),
            "profile": self.profile.name if not self._problem else None,
            "timeout_s": self.timeout,
            "gl_renderer_required": self.wanted_renderer,
        })  # fmt: skip
        return env

    def supports(self, case: Case, expectation: str) -> str | None:
        if expectation != "mesh":
            return "the gl backend draws triangles: it is judged against the mesh expectation"
        mode = case.scene.shading
        pair = self.submission.programs.get(mode)
        if mode in self.submission.broken:
            return None  # judged: its render is an error that says why
        if pair is None:
            return f"the submission has no {mode} shader ({mode}.vert + {mode}.frag)"
        largest = (self._info or {}).get("GL_MAX_TEXTURE_SIZE")
        texels = case.scene.texture.texels
        if largest and not case.scene.texture.is_white and max(texels.shape[:2]) > largest:  # it would draw black
            return (f"the texture is {texels.shape[1]} x {texels.shape[0]} texels, beyond this driver's "
                    f"GL_MAX_TEXTURE_SIZE of {largest}")  # fmt: skip
        names = {d.name for d in declarations(pair.vertex_source) + declarations(pair.fragment_source) if d.storage == "uniform"}
        point = set(self.profile.uniforms["light_position"]) & names
        directional = set(self.profile.uniforms["light_direction"]) & names
        # Skip only when the shader is written for the other light type; with neither
        # declared it is judged (and fails), so skipping can never make it pass. One declared but
        # unused is judged too: the lab's starting point declares both, and a solution that left the
        # directional light out scored 100 % against 67 % for one that tried it.
        if case.scene.light.kind == "point" and directional and not point:
            return f"the shader declares no uniform for point lights ({', '.join(self.profile.uniforms['light_position'])})"
        if case.scene.light.kind == "directional" and point and not directional:
            return f"the shader declares no uniform for directional lights ({', '.join(self.profile.uniforms['light_direction'])})"
        return None

    def render(self, case: Case, expectation: str) -> Render:
        if case.scene.shading in self.submission.broken:
            raise BackendError(self.submission.broken[case.scene.shading])
        pair = self.submission.programs[case.scene.shading]
        status, *payload = self._ask(("render", case, pair, self.profile), self.timeout)
        if status != "ok":
            raise BackendError(payload[0])
        image, seconds, warnings = payload
        return Render(image, seconds, {"warnings": warnings} if warnings else {})

    def close(self) -> None:
        self._stop()
