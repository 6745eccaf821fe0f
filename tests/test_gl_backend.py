import os
import subprocess
import sys

from rlcourse.gl_backend import APT_GET_LINE, choose_gl_backend, rendering_help

PYTHON = sys.executable


def run(code: str, **env) -> subprocess.CompletedProcess:
    full_env = {k: v for k, v in os.environ.items() if k not in ("MUJOCO_GL", "PYOPENGL_PLATFORM", "DISPLAY", "WAYLAND_DISPLAY")}
    full_env.update(env)
    return subprocess.run([PYTHON, "-c", code], capture_output=True, text=True, env=full_env, timeout=120)


def test_a_users_own_setting_wins(monkeypatch):
    monkeypatch.setenv("MUJOCO_GL", "osmesa")
    assert choose_gl_backend() == "osmesa"


def test_headless_linux_gets_egl_before_mujoco_loads():
    out = run("import os, rlcourse, mujoco; print(os.environ['MUJOCO_GL'])")
    assert out.returncode == 0, out.stderr
    if sys.platform.startswith("linux"):
        assert out.stdout.strip() in ("egl", "osmesa")


def test_rendering_works_headless():
    code = ("import rlcourse, mujoco\n"
            "m = mujoco.MjModel.from_xml_string('<mujoco><worldbody><light pos=\"0 0 2\"/>"
            "<geom type=\"sphere\" size=\".1\" rgba=\"1 0 0 1\"/></worldbody></mujoco>')\n"
            "d = mujoco.MjData(m); mujoco.mj_forward(m, d)\n"
            "with rlcourse.MujocoFrames(m, 48, 64) as v: f = v.capture(d)\n"
            "print(f.shape, f.max())")
    out = run(code)
    assert out.returncode == 0, out.stderr
    assert out.stdout.split("\n")[0].startswith("(48, 64, 3)")


def test_a_backend_that_cannot_work_names_the_apt_get_line():
    # glfw with no display cannot make a context: the error must say what to do, not be a bare FatalError.
    code = ("import rlcourse, mujoco\n"
            "m = mujoco.MjModel.from_xml_string('<mujoco><worldbody><geom type=\"sphere\" size=\".1\"/></worldbody></mujoco>')\n"
            "try:\n"
            "    rlcourse.MujocoFrames(m, 32, 32)\n"
            "except rlcourse.RenderingUnavailableError as e:\n"
            "    print('CLEAR:', e)\n")
    out = run(code, MUJOCO_GL="glfw")
    assert "CLEAR:" in out.stdout, out.stdout + out.stderr
    assert APT_GET_LINE in out.stdout
    assert "MUJOCO_GL=egl" in out.stdout


def test_rendering_help_suggests_osmesa_when_egl_fails(monkeypatch):
    monkeypatch.setenv("MUJOCO_GL", "egl")
    message = str(rendering_help(RuntimeError("Cannot initialize a EGL device display")))
    assert "Cannot initialize a EGL device display" in message
    assert "MUJOCO_GL=osmesa" in message
    assert APT_GET_LINE in message


def test_an_unknown_backend_name_is_a_clear_error_at_import():
    out = run("import rlcourse", MUJOCO_GL="bogus")
    assert out.returncode != 0
    last = out.stderr.strip().splitlines()[-1]
    assert last.startswith("rlcourse.gl_backend.RenderingUnavailableError: MUJOCO_GL='bogus'"), out.stderr
    assert "egl" in last and "osmesa" in last and "unset MUJOCO_GL" in last


def test_an_unreachable_display_is_not_answered_with_apt_get(monkeypatch):
    import pytest

    if not sys.platform.startswith("linux"):
        pytest.skip("X displays are a Linux matter here")
    monkeypatch.delenv("MUJOCO_GL", raising=False)
    monkeypatch.setenv("DISPLAY", ":97")
    message = str(rendering_help(RuntimeError("an OpenGL platform library has not been loaded")))
    assert "DISPLAY=':97' is set" in message
    assert "unset DISPLAY" in message and "MUJOCO_GL=egl" in message
    assert APT_GET_LINE not in message
