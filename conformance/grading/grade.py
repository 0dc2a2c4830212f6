"""Grade one submission: the `gl` backend against the admissible range, a diagnosis for
every failure, and a score per rubric item.

``python -m conformance.grading.grade SUBMISSION --out DIR`` grades one submission in
its own process; ``conformance grade`` runs many of those side by side
(:mod:`conformance.grading.batch`).
"""

from __future__ import annotations

import argparse
import re
import statistics
import sys
from collections import Counter
from pathlib import Path

from conformance.backends.base import BackendError
from conformance.backends.gl import GLBackend
from conformance.cases import Case, load_cases
from conformance.grading import diagnosis as diagnosis_module
from conformance.grading.diagnosis import (
    blamed_terms,
    diagnose,
    listed,
    mistake_record,
    mistakes_shown,
    nan_output,
    remember_tellable_in,
    sentence,
)
from conformance.grading.glsl import (
    NOPERSPECTIVE,
    READS_FRAGCOORD,
    USED_BUT_REMOVED,
    declarations,
    only_places_vertices,
    strip_comments,
)
from conformance.grading.variants import MISTAKES, grading_expectation
from conformance.harness import ReferenceFailure, Run
from conformance.memory import keep_freed_memory
from conformance.results import reason_headline, write_results
from reference_impl.expectation import expectation as strict_expectation

RUBRIC = (  # item, case tag
    ("ambient", "ambient"), ("diffuse", "diffuse"), ("specular", "specular"),
    ("point light", "point"), ("directional light", "directional"),
    ("Phong", "phong"), ("Gouraud", "gouraud"), ("flat", "flat"),
)  # fmt: skip


# A draw call this many times slower than the lab's shaders' on the same case is a runaway loop: the lab's draw a
# 256 x 256 case in about 3 ms on llvmpipe, a reviewer's `while (k < n)` without `++k` took 1.1-4.0 s. Both are timed
# warm, and only for a render slower than SUSPECT_RENDER_S: llvmpipe's first draw of a program or a texture compiles
# it (0.1-0.4 s), which a teacher's loop-free shaders were told as a loop, at random with the machine's load.
SLOW_RENDER_FACTOR = 50.0
SUSPECT_RENDER_S = 0.1
RUNAWAY_WARNING = "runaway loop?"  # how the warning of a right image drawn that slowly starts


def _runaway_diagnosis(seconds: float) -> dict:
    """The diagnosis of a render that ran away: no term is blamed, the case counts against its mode and its light."""
    return {"mistakes": [], "terms": {}, "runaway_seconds": seconds, "sentence": (
        f"The render took more than {SLOW_RENDER_FACTOR:g} times the lab's shaders' time: a loop that runs far longer "
        "than it should (one whose counter never changes?). llvmpipe stops such a loop after many iterations, so what "
        "it drew, right or wrong, is not what the shader means; on a GPU the draw may never end.")}  # fmt: skip


def _expectation(case: Case, kind: str):
    """What grading judges against: the case's expectation widened to the admissible variants."""
    return grading_expectation(case.scene, strict_expectation(case.scene, kind))


def grading_run(backend: GLBackend, out_dir: Path, command=None) -> Run:
    """A :class:`Run` that judges against the admissible range and diagnoses failures."""

    lab = []  # the lab's shaders, started when a render is slow enough to be timed against them

    def runaway(case, seconds: float) -> float | None:
        """The submission's warm render time where it is a runaway's, else None."""
        if seconds <= SUSPECT_RENDER_S:
            return None
        try:
            seconds = min(seconds, backend.render(case, "mesh").seconds["render"])
        except BackendError:  # drawn once, slowly, and not again within the limit
            pass
        if seconds <= SUSPECT_RENDER_S:
            return None
        if not lab:
            lab.append(GLBackend(timeout=backend.timeout))
        if not lab[0].availability().ok:
            return None
        try:  # the faster of two, the first may start the context
            lab_seconds = min(lab[0].render(case, "mesh").seconds["render"] for _ in range(2))
        except BackendError:
            return None
        return seconds if seconds > SLOW_RENDER_FACTOR * max(lab_seconds, 1e-4) else None

    declared_by_mode = {}  # the uniforms each shading mode's shaders declare, read once
    derivatives_by_mode = {}  # whether they take dFdx or dFdy, read with them

    def on_failure(case, _backend, render, exp, verdict):
        def rerender(modified):
            return backend.render(modified, "mesh").image

        mode = case.scene.shading
        if mode not in declared_by_mode:
            pair = backend.submission.programs.get(mode)
            sources = (pair.vertex_source, pair.fragment_source) if pair else ()
            declared = {d.name for source in sources for d in declarations(source) if d.storage == "uniform"}
            # a view matrix that only places the vertices (gl_Position = proj * view * world * p) is no sign of
            # lighting in view space: such shaders need the eye position
            declared_by_mode[mode] = declared - {n for n in backend.profile.uniforms["view"]
                                                 if pair and only_places_vertices(n, *sources)}  # fmt: skip
            derivatives_by_mode[mode] = any(re.search(r"\bdFd[xy]\b", strip_comments(source)) for source in sources)
        declared = declared_by_mode[mode]
        try:
            seconds = runaway(case, render.seconds.get("render", 0.0))
            if seconds is not None:  # its image is wherever the driver stopped the loop: it tells nothing of the terms
                return {"diagnosis": _runaway_diagnosis(seconds)}
            return {"diagnosis": _what_the_shaders_use(case, diagnose(case, render.image, exp, rerender), render.info,
                                                       backend.profile, declared, derivatives_by_mode[mode])}  # fmt: skip
        except BackendError as exc:
            return {"diagnosis": {"mistakes": [], "terms": {}, "sentence": f"diagnosis impossible: {exc}"}}

    def on_pass(case, _backend, render):
        """A right image drawn as slowly as a runaway loop's (one in a term the case zeroes, or whose result is not
        used) is a warning, and the grade stands: a correct loop of 20 000 iterations (pow written as a loop, on an
        exponent of 20 001) takes as long as one llvmpipe cut short, so time alone does not prove a hang."""
        if runaway(case, render.seconds.get("render", 0.0)) is None:
            return {}
        warning = (f"{RUNAWAY_WARNING}: the {case.scene.shading} shaders drew right images, but some took more than "
                   f"{SLOW_RENDER_FACTOR:g} times the lab's shaders' time: a loop that runs far longer than it should "
                   "(one whose counter never changes?), which llvmpipe stops after many iterations and a GPU may not")
        return {"info": {**render.info, "warnings": [*render.info.get("warnings", []), warning]}}

    run = Run([backend], out_dir, command, expectation=_expectation, on_failure=on_failure, on_pass=on_pass)
    close = run.close

    def close_with_the_lab():
        for b in lab:
            b.close()
        return close()

    run.close = close_with_the_lab
    return run


# A "missing" term whose coefficient the shaders do use is there but shows (almost) nowhere: where to look instead.
_PRESENT_BUT_UNSEEN = {
    "missing-specular": ("Ks", ("the shaders use Ks, but the highlight shows (almost) nowhere: check r = reflect(-l, "
                                "n) (the incident direction first, then the normal), dot(e, r) and the guard ndl > 0")),
    "missing-diffuse": ("Kd", ("the shaders use Kd, but the diffuse light shows (almost) nowhere: check the light "
                               "vector (l = normalize(light_pos - position) for a point light, -normalize(light_dir) "
                               "for a directional one) and clamp(dot(l, n), 0, 1)")),
}  # fmt: skip


def _what_the_shaders_use(case, diagnosis: dict, info: dict, profile, declared: set[str] = frozenset(),
                          derivatives: bool = True) -> dict:  # fmt: skip
    """``diagnosis`` told in the light of the uniforms the shaders leave unused (their binding warnings).

    - The case's light uniform unused (``light_dir`` declared, the directional light never written): that is
      the diagnosis, whatever mistake the render resembles (a reviewer's was named light-direction-sign).
    - A term "missing" whose coefficient is unused is there but unscaled: it is wrong, and the coefficient named.
    - A "missing" mistake whose coefficient is used is a term that shows (almost) nowhere: where to look (a
      reviewer's reflect(n, -l) and guard ndl > 0.1 were told to add the specular term they had written).
    - The eye position declared and unused, by shaders that do not light in view space (``declared``: the
      uniforms they declare, less a view matrix that only places the vertices): no highlight mistake explains
      them, the view vector is the diagnosis.
    - The normal matrix declared and unused where the diffuse term is off: said, beside any mistake named.
    """
    from conformance.grading.diagnosis import sentence

    if diagnosis.get("nothing_drawn"):  # that is the diagnosis: the coefficients used and unused tell nothing more
        return diagnosis
    warnings = info.get("warnings", [])
    if nan_output(diagnosis.get("terms", {})) and not diagnosis.get("mistakes") and (
            said := [w for w in warnings if NOPERSPECTIVE in w]):  # fmt: skip
        # Mesa's clipper, not the shader's arithmetic: a teacher reviewer's Gouraud lighting varying, noperspective,
        # was told to look for a division by 0 on the two cases whose triangles are clipped at the viewport's sides
        mistake = next(m for m in MISTAKES if m.id == "noperspective-varyings")
        named = mistake_record(mistake, {})
        where = ", ".join(w.split(": in ")[0] for w in said)
        kept = [m for m in diagnosis.get("ruled_out", []) if m != mistake.id]  # named here, so not ruled out
        return {**diagnosis, "mistakes": [named], "ruled_out": kept, "sentence": sentence([named], {}) + (
            f" The NaN come from it too ({where}): Mesa's clipper gets a noperspective varying wrong, NaN even, where "
            "it clips a triangle at the viewport's sides.")}  # fmt: skip

    def unused(role, declared=False):
        return _unused_in(role, profile.uniforms, warnings, declared)

    # the rubric's items read it: they must not ask view-space shaders for eye_pos either
    view_space = any(n in declared for n in profile.uniforms["view"]) and unused("view", declared=True) is None
    seen = {**diagnosis, "view_space": True} if view_space else diagnosis
    removed = _removed_code(diagnosis.get("terms", {}), profile.uniforms, warnings)
    if removed and not diagnosis.get("mistakes"):
        # not "never used": the terms are written, and the compiler dropped them (a teacher reviewer's endless loop)
        said, lost = removed
        return {**seen, "sentence": said, "removed_code": lost}

    kind = case.scene.light.kind
    light_role, to_light = _LIGHT_ROLES[kind]
    # A term none of whose coefficients the shaders use is not written at all: missing, not wrong.
    absent = {term for term, roles in _FACTORS.items() if all(unused(role) for role in roles)}
    named = {m["id"] for m in diagnosis.get("mistakes", [])}
    # The light uniform unused is the diagnosis where the light's terms are written (a reviewer's was named
    # light-direction-sign), not where they are not: the lab's template does no lighting, and one that lights
    # with the ambient term alone uses no light position either (a teacher's were told to implement the light).
    if (name := unused(light_role, declared=True)) is not None and "no-lighting" not in named and not (
            {"diffuse", "specular"} <= absent):  # fmt: skip
        return {**seen, "mistakes": [],
                "sentence": f"The shaders never use {name}: the {kind} light is not implemented (toLight = "
                            f"{to_light.format(name)})."}  # fmt: skip
    # a position from window coordinates: whatever mistake the light and view vectors then resemble (a teacher
    # reviewer's p = gl_FragCoord.xyz was headed normal-inward, with advice about derivatives)
    fragcoord = next((w.split(":")[0] for w in warnings if f": {READS_FRAGCOORD}" in w), None)
    off = {t for t, status in diagnosis.get("terms", {}).items() if status in ("missing", "wrong")}
    if fragcoord and off & {"diffuse", "specular"}:
        return {**seen, "mistakes": [],
                "sentence": f"The {listed(sorted(off, key=list(_FACTORS).index))} "
                            f"{'terms are' if len(off) > 1 else 'term is'} off, and "
                            f"{fragcoord} reads gl_FragCoord, which is in window coordinates (pixels, and depth from "
                            "0 to 1): the light and view vectors start from the world position the vertex shader "
                            "hands on (vs_out_pos), not from it."}  # fmt: skip
    terms, notes = dict(diagnosis.get("terms", {})), []
    for term, roles in _FACTORS.items():
        if terms.get(term) == "missing" and (names := [n for role in roles if (n := unused(role))]):
            if term in absent and "no-lighting" not in named:  # which says to compute all three
                notes.append(f"The shaders {_not_written(term, names, warnings, explained=bool(named))}.")
            else:
                terms[term] = "wrong"
                notes.append(f"The shaders never use {_multiply_by(term, names)}.")
    spoils = {m.id: m.terms for m in MISTAKES}
    # nor the eye taken from a view matrix by shaders that read none for it (a teacher's Ks inside the pow and
    # swapped reflect() arguments were named eye-from-view-matrix, with no view uniform declared)
    no_view = not any(n in declared for n in profile.uniforms["view"])
    # A mistake in how a term is written cannot be made by shaders that do not write it (a teacher's ambient-only
    # shaders were told their directional light pointed the wrong way): only its being missing can.
    mistakes = [dict(m) for m in diagnosis.get("mistakes", [])
                if not (spoils.get(m["id"]) and set(spoils[m["id"]]) <= absent
                        and m["id"] not in {f"missing-{t}" for t in absent})
                and not (m["id"] == "eye-from-view-matrix" and no_view)]  # fmt: skip
    for m in mistakes:
        role, fix = _PRESENT_BUT_UNSEEN.get(m["id"], (None, None))
        if role and not unused(role):
            m["fix"] = fix
        if m["id"] == "normal-inward" and not derivatives:
            # shaders that take no derivatives get no advice about them (teacher reviewers' reversed light vectors)
            m["fix"] = ("make the normal point out of the surface: n = (worldIT * vec4(vs_in_norm, 0)).xyz, not its "
                        "negative (and gl_FrontFacing, if used, the right way round); or, if the normal is right, "
                        "check that the light vector points from the surface to the light")  # fmt: skip
    # the eye position goes unused where no specular term is written: that says nothing of a view vector
    eye = None if view_space or "specular" in absent else unused("eye", declared=True)
    specular_only = {m.id for m in MISTAKES if m.terms == ("specular",)}
    if eye and terms.get("specular") in ("missing", "wrong", None) and all(m["id"] in specular_only for m in mistakes):
        # every highlight mistake assumes a view vector from eye_pos: one the shaders never read rules them out
        # (a reviewer's e = normalize(-position) was named reflect-sign in one item and missing-specular in another)
        if terms.get("specular") == "missing":
            terms["specular"] = "wrong"
        mistakes = []
        notes.append(f"The shaders never use the eye position {eye}: the view vector is e = normalize({eye} - position).")
    eye_name = profile.uniforms["eye"][0] if profile.uniforms.get("eye") else "eye_pos"
    view_name = next((n for n in profile.uniforms["view"] if n in declared), "view")
    if (view_space and diagnosis.get("terms", {}).get("diffuse") in ("missing", "wrong") and not mistakes
            and not any(unused(role) for role in _FACTORS["diffuse"])):  # fmt: skip
        # the diffuse light too: not the eye alone (a teacher reviewer's normal alone through view * worldIT was
        # told e = normalize(-position), which would have spoilt the highlight further)
        notes.append(f"The shaders read {view_name}, and the diffuse light is wrong too: the position, the normal, "
                     "the light and the eye must all be in one space. In world space, as the lab: n = (worldIT * "
                     f"vec4(vs_in_norm, 0)).xyz and no {view_name}; in view space all four go through it.")  # fmt: skip
    elif view_space and terms.get("specular") == "wrong" and not mistakes:
        if not any(n in declared for n in profile.uniforms.get("eye", ())):
            # a teacher reviewer's eye from the wrong column, inverse(view)[2].xyz, was told it read eye_pos
            notes.append(f"The shaders declare no eye position and read {view_name}: the eye it holds is "
                         f"inverse({view_name})[3].xyz in world space (its fourth column), and the origin in view "
                         "space, e = normalize(-position) there.")  # fmt: skip
        elif unused("eye", declared=True) is None:
            # a teacher's view-space shader kept the world eye position: only "the specular term is wrong" was said
            notes.append(f"The shaders light in view space and read {eye_name}, which is in world space: in view "
                         "space the eye is at the origin, e = normalize(-position) (or move the eye too: "
                         f"(view * vec4({eye_name}, 1)).xyz).")  # fmt: skip
    normal_matrix = unused("worldIT", declared=True)
    # (not where the normal named is the face's, from derivatives: that one needs no normal matrix)
    if (normal_matrix and terms.get("diffuse") in ("missing", "wrong") and "diffuse" not in absent
            and not any(m["id"] == "phong-face-normal" for m in mistakes)):  # fmt: skip
        # a reviewer's normal through inverse(transpose(view * world)) was told to check the light vector
        # by its file: a teacher reviewer's Gouraud and flat shaders skipped it, and "the shaders" read as all of them
        files = sorted({m.group(1) for w in warnings if (m := re.match(rf"([^:\s]+):\d+: uniform {re.escape(normal_matrix)} ", w))})
        who = f"{' and '.join(files)} declare{'s' if len(files) == 1 else ''}" if files else "The shaders declare"
        uses = "uses" if len(files) == 1 else "use"
        notes.append(f"{who} {normal_matrix} but never {uses} it: normals go to world space "
                     f"through it, n = ({normal_matrix} * vec4(vs_in_norm, 0)).xyz.")
    named = {m["id"] for m in mistakes}
    explained = set().union(*({"ambient", "diffuse", "specular"} if spoils.get(i) is None else set(spoils[i])
                              for i in named if i in spoils))  # fmt: skip
    for mistake_id, (role, where) in _PRESENT_BUT_UNSEEN.items():
        # a term "missing" with its coefficient used shows nowhere (a reviewer's light_pos - eye_pos lit nothing),
        # unless a mistake named says why (a teacher's light-direction-sign was told to check light_pos too)
        term = mistake_id.removeprefix("missing-")
        if terms.get(term) == "missing" and mistake_id not in named and term not in explained and not unused(role):
            notes.append(f"{where[0].upper()}{where[1:]}.")
    if not notes and terms == diagnosis.get("terms", {}) and mistakes == diagnosis.get("mistakes", []):
        return seen
    said = sentence(mistakes, terms, specular_power=diagnosis.get("specular_power"))
    return {**seen, "mistakes": mistakes, "terms": terms,
            "sentence": " ".join([said, *diagnosis.get("notes", []), *notes])}


def rubric(records: list[dict], profile: str = "elte") -> dict:
    """Per rubric item: cases judged, passed, score, and one sentence per failed item.

    ``profile`` (a name or file): the GLSL names the feedback looks for in the binding warnings.
    """
    from conformance.grading.profiles import load_profile

    names = load_profile(profile).uniforms
    # Where the failures share more than one property (every one textured and lit by a point light), the hint
    # goes to the property with the most passing twins: the failures' own evidence of what differs. One light and
    # one mode that both show are said together (below).
    evidence = [_confined_to(records, has, twin) for _, has, twin, _ in _CONFINEMENTS]
    # One failing case has every property of its own: two are the least that show a pattern (a teacher's exponent
    # capped at 128 failed case 11 alone, and was told to look at the directional light).
    confined = {dimension for (dimension, *_), n in zip(_CONFINEMENTS, evidence) if n >= 2 and n == max(evidence)}
    shown = {dimension for (dimension, *_), n in zip(_CONFINEMENTS, evidence) if n >= 2}  # every pattern there is
    pervasive = _output_mistake_on_most(records)
    out = {}
    for item, tag in RUBRIC:
        # A render that broke undiagnosed (a compile error, a timeout), or drew nothing, says nothing of the lighting
        # terms: it counts against the shading mode, the light and the score, not against ambient, diffuse or
        # specular. One whose NaN output a mistake explains counts where that mistake's terms are.
        judged = [r for r in records if tag in r["tags"] and r["status"] in ("passed", "failed", "error")
                  and not (tag in _TERM_TAGS and _shows_no_term(r))]  # fmt: skip
        if not judged:
            broke = [r for r in records if tag in r["tags"] and r["status"] == "error"]
            empty = [r for r in records if tag in r["tags"] and r.get("diagnosis", {}).get("nothing_drawn")]
            ran_away = [r for r in records if tag in r["tags"] and "runaway_seconds" in r.get("diagnosis", {})]
            skipped = [r for r in records if tag in r["tags"]]
            feedback = ("not graded: every case with it broke" if broke and not (empty or ran_away)
                        else "not graded: every case with it broke or drew nothing" if empty and not ran_away
                        else "not graded: every case with it broke, drew nothing or ran away" if ran_away
                        else skipped[0]["reason"] if skipped else "no case tests it")  # fmt: skip
            out[item] = {"judged": 0, "passed": 0, "score": None, "feedback": feedback}
            continue
        # Failures confined to textured cases that spoil every lit term alike are the texture's, not the lighting
        # terms' (swapped uv cost all three); one that spoils one term (specular added after the texture) is its.
        # Likewise the failures that name nothing and spoil every term of a submission whose failures mostly name a
        # mistake of the output (a teacher's sqrt() output went unnamed on the 5 cases of narrow colour range, and
        # those charged all three terms).
        # A textured failure there that a texture mistake explains as well as a term's is the texture's too (a
        # teacher reviewer's uv from the normal gave case 01 one texel's colour, no-texture or ambient-not-textured).
        failed = [r for r in judged if _fails_item(r, tag)
                  and not (tag in _TERM_TAGS and ((every_term_off(r) or _names_a_texture_mistake(r))
                                                  and "texture" in confined and _textured(r)
                                                  or every_term_off(r) and pervasive and not _diagnosed(r)))]  # fmt: skip
        passed = len(judged) - len(failed)
        entry = {"judged": len(judged), "passed": passed, "score": passed / len(judged), "feedback": ""}
        if failed:
            entry["feedback"] = _feedback(item, failed, len(judged), names, records, "texture" in confined)
        out[item] = entry
    # A named mistake confined the same way: where it is (a teacher's shaders lost the highlight of the directional
    # light only, and were told to check reflect() with no word that every point-light highlight was right).
    if not confined:
        evidence = [_confined_to(records, has, twin, named_too=True) for _, has, twin, _ in _CONFINEMENTS]
        for (dimension, *_), n in zip(_CONFINEMENTS, evidence):
            if n >= 2 and n == max(evidence) and out.get(dimension, {}).get("feedback"):
                out[dimension]["feedback"] += " " + _ONLY_THERE[dimension]
    hints = {dimension: hint for dimension, _, _, hint in _CONFINEMENTS if dimension in confined}
    # Failures confined to one light and to one mode at once (a teacher's light vector from the eye in phong.frag
    # alone was told only to look at the Phong shaders): one hint that says both, on both items.
    light, mode = (next((d for d in group if d in shown), None) for group in (_LIGHT_HINT, _MODE_SHADERS))
    if light and mode and (light in confined or mode in confined):
        hints = {d: h for d, h in hints.items() if d not in (light, mode)}
        hints[light] = hints[mode] = _joint_hint(light, mode)
    elif mode and "texture" in shown and ("texture" in confined or mode in confined):
        # the textured cases of one mode (a teacher reviewer's Phong ambient alone textured was told, on the Phong
        # item, to compare the lighting formula with the Gouraud one, beside a headline that the lighting is right)
        hints = {d: h for d, h in hints.items() if d not in ("texture", mode)}
        hints["texture"] = hints[mode] = (
            f"Only the textured {mode} cases fail (their untextured twins pass, and so do the textured cases of the "
            f"other shading modes), so look at how the {mode} shaders apply the texture: the whole lighting, "
            "ambient + diffuse + specular, multiplied once by texture(texImage, uv).rgb in the fragment shader.")
    for dimension, hint in hints.items():  # said on the dimension's own item, else on the first that fails
        failing = [i for i, _ in RUBRIC if out[i]["score"] is not None and out[i]["score"] < 1]
        for item in ([dimension] if dimension in out else failing[:1]):
            if out[item].get("hint") != hint:
                out[item]["feedback"] += " " + hint
                out[item]["hint"] = hint  # the summary's headline where no mistake or error says more
    return out


_LIGHT_HINT = {  # light -> (the other light, what only it does)
    "point light": ("directional light", ("the light vector normalize(light_pos - position), with no fall-off with "
                                          "distance (the lab's point light has no attenuation)")),
    "directional light": ("point light", ("toLight = -normalize(light_dir), the same at every pixel (light_dir is the "
                                          "direction the light travels, not a position)")),
}  # fmt: skip
_MODE_SHADERS = {"Phong": "fragment shader", "Gouraud": "vertex shader", "flat": "vertex shader"}


def _joint_hint(light: str, mode: str) -> str:
    """Where to look when only the cases of one shading mode lit by one kind of light fail."""
    other, what = _LIGHT_HINT[light]
    return (f"Only the {mode} cases with a {light} fail (their twins in the other shading modes pass, and so do "
            f"the {mode} cases with a {other}), so look at what the {mode} {_MODE_SHADERS[mode]} does with the "
            f"{light}: {what}.")


_TERM_TAGS = ("ambient", "diffuse", "specular")
_ONLY_THERE = {  # where a named mistake is, when only one kind of case shows it
    "point light": "Only the point-light cases show it (their directional-light twins pass): look at what only the "
                   "point light does.",
    "directional light": "Only the directional-light cases show it (their point-light twins pass): look at what only "
                         "the directional light does.",
    **{mode: f"Only the {mode} cases show it (the same cases in the other shading modes pass): look at the {mode} "
             "shaders." for mode in ("Gouraud", "flat", "Phong")},
}


def every_term_off(record: dict) -> bool:
    """Whether the term check found every term the case lights off (as a wrong texture makes them)."""
    statuses = [v for v in record.get("diagnosis", {}).get("terms", {}).values() if v != "not in case"]
    return bool(statuses) and all(v in ("missing", "wrong") for v in statuses)


_TEXTURE_STAGE = frozenset(m.id for m in MISTAKES if m.in_texture_stage)


def _names_a_texture_mistake(record: dict) -> bool:
    """Whether the diagnosis names a mistake of the texture's lookup (:attr:`Variant.in_texture_stage`)."""
    return any(m["id"] in _TEXTURE_STAGE for m in record.get("diagnosis", {}).get("mistakes", []))


def _shows_no_term(record: dict) -> bool:
    """A render that broke with no mistake to explain it, drew nothing of the object, or ran away (its image is
    wherever the driver stopped the loop)."""
    undiagnosed_error = record["status"] == "error" and not _diagnosed(record)
    diagnosis = record.get("diagnosis", {})
    return undiagnosed_error or bool(diagnosis.get("nothing_drawn")) or "runaway_seconds" in diagnosis


def _output_mistake_on_most(records: list[dict]) -> bool:
    """Whether more than half of the failed cases (two at least) name a mistake of the output (a curve, gamma, the
    sRGB encoding, 8 bits), which spoils every case: not one of the texture or the geometry, which can spare some."""
    outside = {m.id for m in MISTAKES if m.srgb or m.output_8bit} | {"output-curve", "output-capped"}
    failed = [r for r in records if r["status"] in ("failed", "error") and not _shows_no_term(r)]
    named = [r for r in failed if any(m["id"] in outside for m in r.get("diagnosis", {}).get("mistakes", []))]
    return len(named) >= 2 and 2 * len(named) > len(failed)


def _diagnosed(record: dict) -> bool:
    """Whether a known mistake explains the record (a broken render's NaN output may be one's)."""
    return bool(record.get("diagnosis", {}).get("mistakes"))


def _light(r):
    return "point" if "point" in r["tags"] else "directional"


def _textured(r):
    return "texture" in r["tags"]


# Failures confined to the cases with one property, while a case alike but for it passes: where to look.
# (dimension: a rubric item, or "texture"; whether a record has it; what a twin shares; the hint)
_CONFINEMENTS = [
    ("point light", lambda r: _light(r) == "point", lambda r: (r.get("shading"), _textured(r)),
     ("Every directional-light case passes, so look at what only the point light does: the light vector "
     "normalize(light_pos - position) (a NaN there may come out as no light at all), and no fall-off with "
     "distance (the lab's point light has no attenuation).")),
    ("directional light", lambda r: _light(r) == "directional", lambda r: (r.get("shading"), _textured(r)),
     ("Every point-light case passes, so look at what only the directional light does: toLight = "
      "-normalize(light_dir), the same at every pixel (light_dir is the direction the light travels, not a "
      "position).")),
    ("texture", _textured, lambda r: (r.get("shading"), _light(r)),
     ("Every untextured case passes, so look at the texture: the lighting is multiplied by texture(texImage, uv).rgb "
     "once, sampled in the fragment shader with uv as the vertex attribute gives it (not swapped or flipped), and "
     "the texel as it is stored (no gamma).")),
    ("Gouraud", lambda r: r.get("shading") == "gouraud", lambda r: (_light(r), _textured(r)),
     ("Every case in the other shading modes passes, so look at the Gouraud shaders: their vertex shader should "
     "evaluate the formula the Phong fragment shader does (compare the two), with the normal normalised there, "
     "and pass the lighting on to be interpolated.")),
    ("flat", lambda r: r.get("shading") == "flat", lambda r: (_light(r), _textured(r)),
     ("Every case in the other shading modes passes, so look at the flat shaders: one colour per triangle, that "
     "of its last (provoking) vertex, passed with the flat qualifier.")),
    ("Phong", lambda r: r.get("shading") == "phong", lambda r: (_light(r), _textured(r)),
     ("Every case in the other shading modes passes, so look at the Phong shaders: their fragment shader should evaluate "
     "the formula the Gouraud vertex shader does (compare the two), from the position and normal interpolated in "
     "one space (world space, or view space with the light and the eye, at the origin, there too), with the normal "
     "normalised again per fragment.")),
]


def _confined_to(records: list[dict], has, twin, named_too: bool = False) -> int:
    """How many failed cases have a passing twin without the property (the same in ``twin``), when every failed
    case has it and known mistakes explain fewer than half of them (then the property is what differs); else 0.
    ``named_too``: whatever the mistakes explain (then the property says where the named mistake is)."""
    failing = [r for r in records if r["status"] == "failed" or (r["status"] == "error" and _diagnosed(r))]
    passing = {twin(r) for r in records if r["status"] == "passed" and not has(r)}
    if not failing or not all(has(r) for r in failing):
        return 0

    def explained(r):  # by a mistake the other cases do not rule out (a teacher's light vector from the eye looked
        # like normal-inward on 5 point-light cases, which 8 passing cases rule out, and lost the hint to look there)
        mistakes = r.get("diagnosis", {}).get("mistakes") or []
        return bool(mistakes) and not ruled_out(mistakes[0]["id"], records, {r.get("shading")})

    if not named_too and 2 * sum(map(explained, failing)) >= len(failing):
        return 0
    return sum(twin(r) in passing for r in failing)


def _fails_item(record: dict, tag: str) -> bool:
    """Whether a record counts against a rubric item: a failed case counts against the
    ambient, diffuse or specular item only when the diagnosis blames that term."""
    if record["status"] == "passed":
        return False
    if tag not in _TERM_TAGS:
        return True
    blamed = blamed_terms(record.get("diagnosis", {}))
    return blamed is None or tag in blamed


_FACTORS = {"ambient": ("Ka", "La"), "diffuse": ("Kd", "Ld"), "specular": ("Ks", "Ls")}  # the term's product
_LIGHT_ROLES = {"point": ("light_position", "normalize({} - position)"),  # light kind -> its uniform, toLight
                "directional": ("light_direction", "-normalize({})")}  # fmt: skip


def _multiply_by(term: str, unused: list[str]) -> str:
    """The factors of a term the shaders leave out, and the fix: ``Ks and Ls: multiply the specular term by Ls * Ks
    (...)``. The compiler also removes a factor whose product is multiplied by a constant 0 (a reviewer's
    ``(ndl + abs(ndl)) * (1 / 2)``, integer division), so the fix says that too."""
    return (f"{' and '.join(unused)}: multiply the {term} term by {' * '.join(unused[::-1])} (if it is, something "
            "multiplies it by a constant 0, such as the integer division 1 / 2)")


def _not_written(term: str, unused: list[str], warnings: list[str], explained: bool = True) -> str:
    """Every factor of a term left out, and the fix, after "the shaders": ``never use Ks and Ls: the specular term
    is not written (...); add ...``. The compiler removes them too where a constant 0 multiplies the term (see
    :func:`_multiply_by`), or where the term is computed and left out of the sum (then its binding warnings say
    the code uses them: a diff reviewer's missing-ambient was told it never used La and Ka it had multiplied)."""
    add = next(m.fix for m in MISTAKES if m.id == f"missing-{term}")
    names = " and ".join(unused)
    if set(unused) <= _removed_names(warnings):
        return (f"compute with {names}, but nothing computed from them reaches the colour output: the {term} term is "
                f"left out (or a constant 0 multiplies it, such as the integer division 1 / 2); {add}")
    if not explained:
        # no mistake explains the image, missing-<term> included: the term may be there without its factors (a
        # teacher reviewer's white highlight, vec3(1) * pow(...), was told only that it is not written)
        white = " (a highlight in white, say)" if term == "specular" else ""
        return (f"never use {names}: the {term} term is not written, or written without them{white}: multiply it by "
                f"{' * '.join(unused[::-1])}")
    return (f"never use {names}: the {term} term is not written (or a constant 0 multiplies it, such as the "
            f"integer division 1 / 2); {add}")


_REMOVED = re.compile(rf"\buniform (\w+) {re.escape(USED_BUT_REMOVED)}\b")


def _removed_names(warnings: list[str]) -> set[str]:
    """The uniforms the code uses but the compiler removed (their binding warnings say so)."""
    return {m.group(1) for w in warnings if (m := _REMOVED.search(w))}


def _removed_code(terms: dict, names: dict, warnings: list[str]) -> tuple[str, list[str]] | None:
    """What to say, and the terms lost, where every term that fails has factors the code uses but the compiler
    removed: nothing computed from them reaches the output. Mesa drops the code after a loop that never ends (a
    teacher reviewer's ``for`` without ``++i``: every uniform was warned unused, and the student told to write the
    terms). A failing term with no such factor is another fault, which the terms' own sentence tells."""
    removed = _removed_names(warnings)
    failing = [t for t in _FACTORS if terms.get(t) in ("missing", "wrong")]
    factors = {t: [n for role in _FACTORS[t] for n in names[role] if n in removed] for t in failing}
    if not failing or not all(factors.values()):
        return None
    used = list(dict.fromkeys(n for t in failing for n in factors[t]))
    it = "it" if len(used) == 1 else "them"
    lost = f"the {listed(failing)} term{'s' if len(failing) > 1 else ''} {'are' if len(failing) > 1 else 'is'} lost"
    said = (f"The shaders compute with {listed(used)}, but the compiler removed that code: nothing computed from "
            f"{it} reaches the colour output, so {lost}. Look for a loop that never ends (a counter that never "
            "changes), a return before the output is written, or a value computed and then overwritten or left out.")
    return said, failing


def whose_said(said: str, saying: list[dict], records: list[dict]) -> str:
    """``said`` with its "The shaders" as :func:`_whose` of the records ``saying`` it: a teacher reviewer's
    flat.vert alone lacked the directional light, and the summary was headed "The shaders never use light_dir"
    beside Phong and Gouraud shaders that pass every directional case. (Each case's sentence is of its own mode's
    program, which cannot know the others.)"""
    who = _whose(saying, records) if saying else "the shaders"
    return _SHADERS_SENTENCE.sub(who[0].upper() + who[1:] + " ", said)


_SHADERS_SENTENCE = re.compile(r"(?:^|(?<=\. ))The shaders ")  # a sentence of the feedback that starts so


def _whose(failed: list[dict], records: list[dict]) -> str:
    """"the shaders", or "the Gouraud shaders" where only those modes failed and the submission's other modes
    were judged too (their programs are other files)."""
    modes = {r.get("shading") for r in failed}
    if not records or modes >= {r.get("shading") for r in records}:
        return "the shaders"
    return f"the {' and '.join(item for item, tag in RUBRIC if tag in modes)} shaders"


def _unused(role: str, names: dict, records: list[dict]) -> str | None:
    """The GLSL name of a role the shaders leave out (declared and optimised away, or not declared), if any."""
    return _unused_in(role, names, [w for r in records for w in r.get("info", {}).get("warnings", [])])


def _unused_in(role: str, names: dict, warnings: list[str], declared: bool = False) -> str | None:
    """:func:`_unused`, read from binding warnings; ``declared``: only a name declared and optimised away (one not
    declared may be a course's own name, which a --profile maps)."""
    for w in warnings:
        if not declared and w.startswith(f"no uniform for {role} ("):
            return names[role][0]
        for name in names[role]:
            # used in code the compiler removed counts as unused: what it computes never reaches the output
            if re.search(rf"\buniform {re.escape(name)} (?:is declared but unused|{re.escape(USED_BUT_REMOVED)})\b", w):
                return name
    return None


def _sentence_naming(mistake_id: str, failed: list[dict], records: list[dict]) -> str:
    """The diagnosis sentence of a record whose best mistake is ``mistake_id``, of those that name the fewest
    beside it (a case where Ks = 0 cannot tell swapped Kd and Ks from a missing diffuse term), without the ones
    ruled out (:func:`told_sentence`)."""
    naming = [r for r in failed if (r.get("diagnosis", {}).get("mistakes") or [{}])[0].get("id") == mistake_id]
    return told_sentence(min(naming, key=lambda r: len(r["diagnosis"]["mistakes"])), records or failed)


def _rule_out_by_passes(records: list[dict], cases: list[Case]) -> None:
    """Give each passed record ``ruled_out``: the mistakes named on failures in its shading mode whose image
    would fail its case (a teacher's directional light lit as a point at light_dir was named normal-inward on the 7
    directional cases, and every point-light case, which that mistake fails, passed)."""
    named = {}  # mistake id -> the shading modes of the failures that name it (beside others: the same image)
    for r in records:
        for m in r.get("diagnosis", {}).get("mistakes", []) if r["status"] == "failed" else ():
            named.setdefault(m["id"], set()).add(r.get("shading"))
    by_case, by_id = {c.name: c for c in cases}, {m.id: m for m in MISTAKES}
    for r in records:
        ids = [m for m, modes in named.items() if m in by_id and r.get("shading") in modes]
        if r["status"] == "passed" and ids and (case := by_case.get(r["case"])):
            expected = _expectation(case, "mesh")
            r["ruled_out"] = mistakes_shown(case, [by_id[m] for m in ids], expected)


def naming_modes(records: list[dict]) -> dict[str, set]:
    """Mistake id -> the shading modes of the records that name it: the cases :func:`ruled_out` weighs it over."""
    modes = {}
    for r in records:
        for m in r.get("diagnosis", {}).get("mistakes", []):
            modes.setdefault(m["id"], set()).add(r.get("shading"))
    return modes


def _tell_what_other_cases_rule_out(records: list[dict]) -> None:
    """Give each failed record's diagnosis the sentence :func:`told_sentence` says, and the mistakes it leaves out as
    ``ruled_out_by_other_cases``: a case's own page had named what the submission's other cases rule out (a teacher
    reviewer's toon diffuse, step(0, ndl), normalises the light, and the planes it saturates were told to normalise
    it: the sphere cases, which that would fail otherwise, do not name it)."""
    modes = naming_modes(records)
    for r in records:
        diagnosis = r.get("diagnosis") or {}
        ruled = [m["id"] for m in diagnosis.get("mistakes", []) if ruled_out(m["id"], records, modes[m["id"]])]
        if r["status"] == "failed" and ruled:
            said = told_sentence(r, records)
            diagnosis["ruled_out_by_other_cases"] = ruled
            diagnosis["sentence"] = said


def told_sentence(record: dict, records: list[dict]) -> str:
    """The record's sentence without the mistakes the submission's other cases rule out (:func:`ruled_out`), or
    where every one is, what its terms say: a teacher's gl_FragCoord position was headed normal-inward, which the
    mistakes column had already dropped; a teacher reviewer's Gouraud light_dir sign was headed "light-direction-sign
    or normal-inward", which its passing Gouraud cases rule out."""
    diagnosis = record["diagnosis"]
    if "ruled_out_by_other_cases" in diagnosis:  # told already (:func:`_tell_what_other_cases_rule_out`)
        return diagnosis["sentence"]
    mistakes, modes = diagnosis.get("mistakes", []), naming_modes(records)
    kept = [m for m in mistakes if not ruled_out(m["id"], records, modes[m["id"]])]
    described = all("description" in m and "fix" in m for m in mistakes)
    if len(kept) == len(mistakes) or not (described or not kept):
        return diagnosis["sentence"]
    said = sentence(kept, diagnosis.get("terms", {}), specular_power=diagnosis.get("specular_power"))
    named = sentence(mistakes, {}) if described else None  # between the lead (an absurd output) and the notes
    if named and named in diagnosis["sentence"]:
        return diagnosis["sentence"].replace(named, said, 1)
    return " ".join([said, *diagnosis.get("notes", [])])  # the notes still hold (a fitted exponent)


def ruled_out(mistake_id: str, records: list[dict], shadings: set) -> bool:
    """Whether more of the submission's cases in these shading modes (the same shaders) that could show
    ``mistake_id`` rule it out than name it: failing ones that do not name it (a teacher's clip-space position
    looked like reflect-sign on 3 directional cases, not on the 7 others that could tell), and passing ones
    (:func:`_rule_out_by_passes`)."""
    same = [r for r in records if r.get("shading") in shadings]
    named = sum(any(m["id"] == mistake_id for m in r.get("diagnosis", {}).get("mistakes", [])) for r in same)
    if _fails_the_other_light_alike(mistake_id, same) > named:
        return True
    return sum(mistake_id in r.get("diagnosis", {}).get("ruled_out", r.get("ruled_out", [])) for r in same) > named


def _fails_the_other_light_alike(mistake_id: str, records: list[dict]) -> int:
    """How many failures of the other light kind's cases a mistake of one kind's alone leaves unexplained, with its
    terms off and nothing named; where they outnumber the cases naming it, the term's own failure explains more (a
    teacher reviewer's squared exponent failed 15 point-light highlights, and its directional item was told
    specular-point-light-only, which changes no point-light case)."""
    mistake = next((m for m in MISTAKES if m.id == mistake_id), None)
    kind = None if mistake is None else mistake.light_kind_only
    if kind is None:
        return 0
    spoilt = set(mistake.terms or ("ambient", "diffuse", "specular"))
    return sum(r["status"] == "failed" and _light(r) != kind and not r.get("diagnosis", {}).get("mistakes")
               and spoilt <= {t for t, v in r.get("diagnosis", {}).get("terms", {}).items() if v in ("missing", "wrong")}
               for r in records)  # fmt: skip


def _feedback(item: str, failed: list[dict], judged: int, names: dict, records: list[dict] = (),
              texture_confined: bool = False) -> str:  # fmt: skip
    prefix = f"{len(failed)} of {judged} {item} cases fail"
    warnings = [w for r in failed for w in r.get("info", {}).get("warnings", [])]
    # the code is there, and never reaches the output: said where it loses this item's term (or, for the other
    # items, where it explains most of their failures)
    removed = [r for r in failed if (lost := r.get("diagnosis", {}).get("removed_code"))
               and (item not in _FACTORS or item in lost)]  # fmt: skip
    if removed and 2 * len(removed) >= len(failed):
        said = removed[0]["diagnosis"]["sentence"]
        return f"{prefix}: {said[0].lower()}{said[1:]}"
    # zeroing a coefficient the shaders never use changes nothing, and the term would look missing
    unused = [f for role in _FACTORS.get(item, ()) if (f := _unused(role, names, failed))]
    absent = {term for term, roles in _FACTORS.items() if all(_unused(role, names, failed) for role in roles)}
    if unused and item in absent:  # none of its coefficients: the term is not written (a teacher's commented out)
        explained = any(r.get("diagnosis", {}).get("mistakes") for r in failed)
        return f"{prefix}: {_whose(failed, records)} {_not_written(item, unused, warnings, explained)}."
    if unused:
        # whose shaders: the others may use them (a teacher's Gouraud specular by Kd was told "the shaders never
        # use Ks", beside a passing Phong and flat), and how the term is written, where the term check found it
        how = next((n for r in failed for n in r.get("diagnosis", {}).get("notes", [])
                    if n.startswith(f"The {item} light ")), None)  # fmt: skip
        if how:
            return f"{prefix}: {_whose(failed, records)} never use {' and '.join(unused)}. {how}"
        return f"{prefix}: {_whose(failed, records)} never use {_multiply_by(item, unused)}."
    if item == "specular" and (power := _unused("specular_power", names, failed)):
        # whose: a teacher's flat.vert alone hard-coded the exponent
        return (f"{prefix}: {_whose(failed, records)} never use {power}: the highlight is "
                f"pow(clamp(dot(e, r), 0, 1), {power}).")  # fmt: skip
    light = _LIGHT_ROLES.get(item.removesuffix(" light"))  # the point light and directional light items
    # a light's uniform goes unused where neither of its terms is written: that is what to say (the terms' items do)
    if light and not {"diffuse", "specular"} <= absent and (name := _unused_in(light[0], names, warnings, declared=True)):
        return (f"{prefix}: {_whose(failed, records)} never use {name}: implement the {item} (toLight = "
                f"{light[1].format(name)}).")  # fmt: skip
    view_space = any(r.get("diagnosis", {}).get("view_space") for r in failed)  # such shaders need no eye_pos
    eye = _unused("eye", names, failed) if item == "specular" and not view_space else None
    if eye and not any(w.startswith("no uniform for eye") for r in failed for w in r.get("info", {}).get("warnings", [])):
        return (f"{prefix}: {_whose(failed, records)} never use the eye position {eye}: the view vector is "
                f"normalize({eye} - position).")  # fmt: skip
    mistakes = Counter(m["id"] for r in failed for m in r.get("diagnosis", {}).get("mistakes", [])[:1])
    top, named = mistakes.most_common(1)[0] if mistakes else (None, 0)
    ruled = top if top and ruled_out(top, records, {r.get("shading") for r in failed}) else None
    if ruled:
        top, named = None, 0
    # A mistake one case names is the item's explanation only where it explains at least half of its failures
    # (a reviewer's swapped Kd and Ks: one case of 16 looked like a wrong light direction).
    if 2 * named >= len(failed):
        return f"{prefix}. {_sentence_naming(top, failed, records)}"
    # one named in under a quarter of them is left out (a teacher's view-space normal: 1 case of 10 looked like a
    # wrong light direction, and the advice would break the point light)
    minority = f"; in {named} of them: {_sentence_naming(top, failed, records)}" if top and 4 * named >= len(failed) else ""
    if item in _TERM_TAGS:
        statuses = Counter(s for r in failed if (s := r.get("diagnosis", {}).get("terms", {}).get(item)) in ("missing", "wrong"))
        if statuses:
            status = statuses.most_common(1)[0][0]
            if top == f"missing-{item}" and status == "missing":  # the minority would say the same again
                minority = ""
            if status == "missing" and f"missing-{item}" in _PRESENT_BUT_UNSEEN:  # its coefficients are used here
                return f"{prefix}: {_PRESENT_BUT_UNSEEN[f'missing-{item}'][1]}{minority or '.'}"
            # how it is written wrong, where the term check found it (a teacher reviewer's La * Ka * Kd: "The
            # ambient light is La * Ka * Kd: it is La * Ka." was in every other item, not in the ambient one)
            how = Counter(n for r in failed for n in r.get("diagnosis", {}).get("notes", [])
                          if n.startswith(f"The {item} light "))  # fmt: skip
            said = f" {how.most_common(1)[0][0]}" if how and not minority else ""
            if said and 2 * how.most_common(1)[0][1] < len(failed):  # one case's finding, told as that case's (a
                # teacher's highlight times ndl was "0.039 times the model's" on the plane of case 08 alone)
                where = [r["case"] for r in failed if said[1:] in r.get("diagnosis", {}).get("notes", [])]
                said = f" In {', '.join(where)} ({len(where)} of {len(failed)}): {said[1].lower()}{said[2:]}"
            fits = [f for r in failed if (f := r.get("diagnosis", {}).get("specular_power"))]
            if item == "specular" and not said and not minority and 2 * len(fits) >= len(failed):
                # a teacher's halved exponent was told so in the Phong and light items, not in the specular one
                ratio = statistics.median(f["fitted"] / f["case"] for f in fits)
                relation = diagnosis_module.exponent_relation(fits) or f"{ratio:.2g} x specular_power"
                first = diagnosis_module.exponent_said(fits[0]["fitted"])
                said = (f" The highlights look like pow(..., {relation}) (pow(..., {first}) where "
                        f"specular_power is {fits[0]['case']:g}): use the exponent as it is given.")  # fmt: skip
            return f"{prefix}: the {item} term is {status}{minority or '.'}{said}"
    errors = [r for r in failed if r["status"] == "error" and not _diagnosed(r)]
    if 2 * len(errors) >= len(failed):  # mostly broken renders: what broke comes first, and where, when it is few
        headline = reason_headline(errors[0]["reason"])
        alike = [r["case"] for r in errors if reason_headline(r["reason"]) == headline]
        where = (f" ({'case' if len(alike) == 1 else 'cases'} {', '.join(alike)})"
                 if len(alike) <= 3 and len(failed) < judged else "")  # fmt: skip
        return f"{prefix}: {headline}{where}" + minority
    def told(r):  # a texture that spoils every term looks like every term wrong: where the texture hint holds, say so
        if texture_confined and _textured(r) and every_term_off(r):
            return "The texture is what differs here, not the lighting terms."
        # without the mistakes the other cases rule out (a teacher reviewer's guard at ndl > 0.3: the Phong item said
        # reflect-sign, which seven passing Phong cases rule out, and the light items "e.g. 10_...: 1205 pixels")
        return told_sentence(r, records or failed)

    sentences = [(r, told(r)) for r in failed if r.get("diagnosis", {}).get("sentence")]
    said = Counter(s for _, s in sentences)
    if said:  # what the diagnosis says most often, of the shaders of the modes that say it
        common, n = said.most_common(1)[0]
        common = whose_said(common, [r for r, s in sentences if s == common], records or failed)
        return f"{prefix}; {'each' if n == len(failed) else f'in {n} of them'}: {common}"
    first = failed[0]
    return f"{prefix}; e.g. {first['case']}: {first['reason']}"


def course_names(profile: str) -> str:
    """Where a profile's names differ from the lab's, which the feedback's fixes use: "Ka is u_Ka, ..."; else ""."""
    from conformance.grading.profiles import load_profile

    course, lab = load_profile(profile), load_profile("elte")
    pairs = [(lab_names[0], names[0]) for section in ("attributes", "outputs", "uniforms")
             for role, names in getattr(course, section).items()
             if names and (lab_names := getattr(lab, section).get(role)) and names[0] not in lab_names]  # fmt: skip
    if not pairs:
        return ""
    return "the fixes use the lab's names: " + ", ".join(f"{a} is {b}" for a, b in pairs)


def grade_submission(folder: Path, cases: list[Case], out_dir: Path, profile="elte", timeout=20.0, command=None) -> dict:
    """Grade one submission folder; writes ``out_dir/results.json`` (as it goes) and the report."""
    from conformance.report import write_reports

    backend = GLBackend(shaders=folder, timeout=timeout, profile=profile)
    run = grading_run(backend, out_dir, command)
    if not backend.availability().ok:
        run.results["submission"] = {"path": str(folder), "error": backend.availability().reason}
    for case in cases:
        run.case(case)
    results = run.close()
    for r in results["records"]:  # the suite's own bug costs the student nothing (said in the record all the same)
        if r["status"] == "error" and r["reason"].startswith(ReferenceFailure.PREFIX):
            r["status"] = "skipped"
    _rule_out_by_passes(results["records"], cases)
    results["submission"] = {"path": str(folder), **results.get("submission", {})}
    glossary = course_names(profile)
    if glossary:
        results["submission"]["names in the feedback"] = glossary
    results["rubric"] = rubric(results["records"], profile)
    _tell_what_other_cases_rule_out(results["records"])
    write_results(results, out_dir)
    write_reports(results, out_dir)
    return results


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description="Grade one submission (used by `conformance grade`).")
    parser.add_argument("submission")
    parser.add_argument("--out", required=True)
    parser.add_argument("--cases", required=True)
    parser.add_argument("--case", action="append")
    parser.add_argument("--profile", default="elte")
    parser.add_argument("--timeout", type=float, default=20.0)
    parser.add_argument("--tellable", help="a folder where the processes of a batch share which mistakes each case "
                                           "can tell (removed when the batch ends)")  # fmt: skip
    args = parser.parse_args(argv)
    keep_freed_memory()  # as conformance run does (conformance/memory.py)
    if args.tellable:
        remember_tellable_in(Path(args.tellable))
    cases = load_cases(args.cases, args.case)
    # what regrades this one submission into this folder, runnable as it stands (the summary is left alone; the
    # batch's shared folder is gone by then)
    given = sys.argv[1:] if argv is None else list(argv)
    if "--tellable" in given:
        at = given.index("--tellable")
        given = given[:at] + given[at + 2 :]
    given = [a for a in given if not a.startswith("--tellable=")]
    command = [sys.executable, "-P", "-m", "conformance.grading.grade", *given]
    grade_submission(Path(args.submission), cases, Path(args.out), args.profile, args.timeout, command)
    return 0


if __name__ == "__main__":
    sys.exit(main())
