"""Binding profiles (conformance.grading.profiles): a course's names, checked when the profile is read."""

import re

import pytest

from conformance.grading.profiles import load_profile


def _profile(tmp_path, text):
    path = tmp_path / "course.toml"
    path.write_text(text)
    return path


def test_roles_a_profile_leaves_out_keep_the_elte_names(tmp_path):
    profile = load_profile(_profile(tmp_path, '[outputs]\ncolour = ["FragColor"]\n'))
    assert profile.outputs["colour"] == ("FragColor",)
    assert profile.attributes["position"] == ("vs_in_pos",) and profile.uniforms["Ks"] == ("Ks",)


@pytest.mark.parametrize("text, message", [
    ('[uniform]\nKa = ["u_Ka"]\n', "[uniform] is not a section of a profile; did you mean [uniforms]?"),
    ('[uniforms]\nnormalmatrix = ["normalMatrix"]\n', "[uniforms] normalmatrix: unknown role; roles are MVP"),
    ('[uniforms]\nworld_it = ["normalMatrix"]\n', "[uniforms] world_it: unknown role; did you mean worldIT?"),
    ('[uniforms]\nKa = "u_Ka"\n', '[uniforms] Ka: give a list of GLSL names, e.g. Ka = ["name"]'),
    ('[uniforms]\nlight_position = ["lightPos"]\nlight_direction = ["lightPos"]\n',
     "[uniforms] lightPos is named for both light_position and light_direction"),
    ("uniforms = 3\n", "uniforms must be a [uniforms] table"),
])  # fmt: skip
def test_a_bad_profile_is_named_with_the_fix(tmp_path, text, message):
    """A reviewer's section typo was ignored and every submission headed with an IndexError traceback; a name
    given two roles broke point lights silently."""
    path = _profile(tmp_path, text)
    with pytest.raises(ValueError, match=re.escape(f"{path}: {message}")):
        load_profile(path)


def test_a_bad_profile_stops_grading_before_any_submission(tmp_path):
    import subprocess
    import sys
    from pathlib import Path

    root = Path(__file__).resolve().parents[2]
    path = _profile(tmp_path, '[uniform]\nKa = ["u_Ka"]\n')
    proc = subprocess.run([sys.executable, "-m", "conformance.cli", "grade", str(root / "shaders" / "reference"),
                           "--profile", str(path), "--out", str(tmp_path / "g"), "--quiet"],
                          check=False, capture_output=True, text=True, cwd=root)  # fmt: skip
    assert proc.returncode == 2 and "did you mean [uniforms]?" in proc.stderr and not (tmp_path / "g").exists()


def test_attribute_locations_are_the_profiles_own(tmp_path):
    """The lab binds position, normal and texture coordinate to 0, 1 and 2 (elte.toml says so); a course whose program
    reads the locations back leaves the section out, and is not held to the lab's (a diff reviewer's)."""
    assert load_profile("elte").attribute_locations == {"position": 0, "normal": 1, "texcoord": 2}
    own = tmp_path / "own.toml"
    own.write_text('name = "own"\n[attributes]\nposition = ["aPos"]\n')
    assert load_profile(own).attribute_locations == {}
    own.write_text('[attribute_locations]\nposition = 0\ntexcoord = 1\nnormal = 2\n')
    assert load_profile(own).attribute_locations == {"position": 0, "texcoord": 1, "normal": 2}
    for bad in ("uv = 1", "normal = 1.5", "normal = true", "normal = -1", "normal = \"1\""):
        own.write_text(f"[attribute_locations]\n{bad}\n")
        with pytest.raises(ValueError, match=r"\[attribute_locations\] maps attribute roles .* 0 to 15"):
            load_profile(own)
