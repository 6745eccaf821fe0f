"""scripts/course.py, behind `make lab` and `make test`: the set-up each of them does first.

No real pip install here: the install is faked; the venv checks use a venv made without pip.
"""

import importlib.util
import json
import os
import re
import subprocess
import sys
import venv as venv_module
from pathlib import Path
from types import SimpleNamespace

import pytest

from rlcourse.gl_backend import APT_GET_LINE

ROOT = Path(__file__).resolve().parent.parent
spec = importlib.util.spec_from_file_location("course_script", ROOT / "scripts" / "course.py")
course = importlib.util.module_from_spec(spec)
spec.loader.exec_module(course)


def fake_root(tmp_path: Path) -> Path:
    root = tmp_path / "repo"
    (root / "rlcourse").mkdir(parents=True)
    (root / "environment.txt").write_text("numpy==2.4.6\n-e .\n")
    (root / "pyproject.toml").write_text("[project]\nname = 'rlcourse'\n")
    (root / "rlcourse" / "gl_backend.py").write_bytes((ROOT / "rlcourse" / "gl_backend.py").read_bytes())
    return root


def libraries(*present):
    return lambda name: f"lib{name}.so.1" if name in present else None


# ---------------------------------------------------------------- the install stamp

def test_installs_when_the_stamp_is_missing_or_the_requirements_changed(tmp_path):
    root = fake_root(tmp_path)
    venv = root / ".venv"
    venv.mkdir()
    assert course.needs_install(venv, root)  # no stamp yet
    course.write_stamp(venv, root)
    assert not course.needs_install(venv, root)  # same files: nothing to do
    (root / "environment.txt").write_text("numpy==2.4.7\n-e .\n")
    assert course.needs_install(venv, root)
    course.write_stamp(venv, root)
    assert not course.needs_install(venv, root)
    (root / "pyproject.toml").write_text("[project]\nname = 'rlcourse'\nversion = '2'\n")
    assert course.needs_install(venv, root)


def test_the_stamp_is_a_hash_not_a_time(tmp_path):
    root = fake_root(tmp_path)
    venv = root / ".venv"
    venv.mkdir()
    course.write_stamp(venv, root)
    os.utime(root / "environment.txt", (1, 1))  # a git checkout changes mtimes, not contents
    assert not course.needs_install(venv, root)
    (venv / course.STAMP_NAME).write_text("not json")
    assert course.needs_install(venv, root)


def test_the_stamp_is_written_only_after_a_successful_install(tmp_path):
    root = fake_root(tmp_path)
    venv = root / ".venv"
    venv.mkdir()
    calls = []

    def failing_pip(command, **kwargs):
        calls.append(command)
        return SimpleNamespace(returncode=1 if "-r" in command else 0)

    with pytest.raises(course.SetupError, match="pip install -r environment.txt failed"):
        course.install_requirements(venv, root, run=failing_pip)
    assert course.needs_install(venv, root)
    assert calls[-1][-3:] == ["install", "-r", "environment.txt"]
    assert calls[-1][0] == str(course.venv_python(venv))  # into .venv, not the system's Python

    course.install_requirements(venv, root, run=lambda command, **kwargs: SimpleNamespace(returncode=0))
    assert not course.needs_install(venv, root)


def test_a_second_setup_installs_nothing(tmp_path, monkeypatch):
    root = fake_root(tmp_path)
    installs = []
    monkeypatch.setattr(course, "missing_gl_libraries", lambda **kwargs: None)
    monkeypatch.setattr(course, "make_venv", lambda venv, python=sys.executable: venv.mkdir(exist_ok=True))
    monkeypatch.setattr(course, "venv_works", lambda venv: venv.exists())
    monkeypatch.setattr(course, "install_requirements",
                        lambda venv, root: (installs.append(venv), course.write_stamp(venv, root)))
    monkeypatch.setattr(course, "check_rendering", lambda venv, root: "egl")
    assert course.setup(root) == root / ".venv"
    assert len(installs) == 1
    course.setup(root)
    assert len(installs) == 1
    (root / "environment.txt").write_text("numpy==2.4.7\n-e .\n")
    course.setup(root)
    assert len(installs) == 2


def test_a_missing_gl_library_stops_before_the_venv_is_made(tmp_path, monkeypatch):
    root = fake_root(tmp_path)
    monkeypatch.setattr(course, "missing_gl_libraries", lambda **kwargs: "install the GL libraries")
    monkeypatch.setattr(course, "make_venv", lambda *a, **k: pytest.fail("made a venv before the GL check"))
    with pytest.raises(course.SetupError, match="install the GL libraries") as error:
        course.setup(root)
    assert error.value.code != 0
    assert not (root / ".venv").exists()


def test_a_venv_without_python_or_made_elsewhere_does_not_count(tmp_path):
    env_dir = tmp_path / ".venv"
    assert not course.venv_works(env_dir)
    venv_module.create(env_dir, with_pip=False)
    assert course.venv_works(env_dir)
    assert not course.venv_was_moved(env_dir)
    (env_dir / course.STAMP_NAME).write_text(json.dumps({"digest": "x", "venv": "/somewhere/else/.venv"}))
    assert course.venv_was_moved(env_dir)  # its scripts point at the old place: make it again
    course.venv_python(env_dir).unlink()
    assert not course.venv_works(env_dir)


# ---------------------------------------------------------------- the GL pre-check

def test_headless_linux_without_gl_libraries_gets_the_apt_get_line():
    message = course.missing_gl_libraries(environ={}, platform="linux", find_library=libraries(), is_root=False)
    assert APT_GET_LINE in message
    as_root = course.missing_gl_libraries(environ={}, platform="linux", find_library=libraries(), is_root=True)
    assert APT_GET_LINE.replace("sudo ", "") in as_root and "sudo" not in as_root  # a container has no sudo


@pytest.mark.parametrize("environ, platform, present", [
    ({}, "linux", ("EGL", "OpenGL")),
    ({}, "linux", ("EGL", "GL")),
    ({}, "linux", ("OSMesa",)),  # rlcourse falls back to osmesa
    ({"MUJOCO_GL": "osmesa"}, "linux", ("OSMesa",)),
    ({"DISPLAY": ":0"}, "linux", ()),  # a desktop renders with its own OpenGL
    ({"WAYLAND_DISPLAY": "wayland-0"}, "linux", ()),
    ({"MUJOCO_GL": "glfw"}, "linux", ()),  # someone else's choice: the render check judges it
    ({}, "darwin", ()),
    ({}, "win32", ()),
])
def test_no_advice_where_rendering_can_work(environ, platform, present):
    assert course.missing_gl_libraries(environ=environ, platform=platform, find_library=libraries(*present)) is None


@pytest.mark.parametrize("environ, present, named", [
    ({"MUJOCO_GL": "egl"}, ("OSMesa",), "MUJOCO_GL=egl"),  # the user's setting is respected
    ({"MUJOCO_GL": "osmesa"}, ("EGL", "OpenGL"), "MUJOCO_GL=osmesa"),
    ({"MUJOCO_GL": "egl", "DISPLAY": ":0"}, (), "MUJOCO_GL=egl"),
    ({}, ("EGL",), "no display"),  # libEGL without libOpenGL cannot render
])
def test_a_chosen_backend_needs_its_own_library(environ, present, named):
    message = course.missing_gl_libraries(environ=environ, platform="linux", find_library=libraries(*present))
    assert named in message and APT_GET_LINE.replace("sudo ", "") in message


def test_the_apt_get_line_is_rlcourses_own():
    assert course.apt_get_line(ROOT, is_root=False) == APT_GET_LINE
    assert APT_GET_LINE in (ROOT / "README.md").read_text()


def test_the_script_stops_with_the_apt_get_line_on_a_machine_without_gl(tmp_path):
    # The script as a learner runs it, with no GL library found: a clear message, a non-zero
    # exit, and no .venv made. (find_library is replaced by a stub through sitecustomize.)
    if not sys.platform.startswith("linux"):
        pytest.skip("the GL pre-check is for headless Linux")
    stub = tmp_path / "stub"
    stub.mkdir()
    (stub / "sitecustomize.py").write_text("import ctypes.util\nctypes.util.find_library = lambda name: None\n")
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY", "MUJOCO_GL", "VIRTUAL_ENV")}
    env["PYTHONPATH"] = str(stub)
    copy = fake_root(tmp_path)
    (copy / "scripts").mkdir()
    (copy / "scripts" / "course.py").write_bytes((ROOT / "scripts" / "course.py").read_bytes())
    out = subprocess.run([sys.executable, str(copy / "scripts" / "course.py"), "test"], capture_output=True,
                         text=True, env=env, timeout=60)
    assert out.returncode == 2, out.stdout + out.stderr
    assert "apt-get install -y libegl1" in out.stderr
    assert not (copy / ".venv").exists()


# ---------------------------------------------------------------- the commands

def test_lab_is_jupyterlab_on_the_notebooks_bound_to_localhost(tmp_path):
    venv = tmp_path / ".venv"
    command = course.lab_command(venv, ["--no-browser"], is_root=False)
    assert command[:3] == [str(course.venv_python(venv)), "-m", "jupyterlab"]
    assert "notebooks" in command and "--ServerApp.ip=127.0.0.1" in command
    assert "--allow-root" not in command and command[-1] == "--no-browser"
    assert "--allow-root" in course.lab_command(venv, is_root=True)


def test_test_passes_its_arguments_to_pytest(tmp_path):
    venv = tmp_path / ".venv"
    command = course.test_command(venv, ["-x", "tests/test_budgets.py"])
    assert command[:3] == [str(course.venv_python(venv)), "-m", "pytest"]
    assert command[-2:] == ["-x", "tests/test_budgets.py"]
    assert "--durations=15" in command


def test_the_commands_run_as_if_the_venv_were_activated(tmp_path):
    venv = tmp_path / ".venv"
    env = course.activated_env(venv, {"PATH": "/usr/bin", "PYTHONHOME": "/x", "HOME": "/root"})
    assert env["PATH"].split(os.pathsep)[0] == str(course.venv_bin(venv))
    assert env["VIRTUAL_ENV"] == str(venv) and "PYTHONHOME" not in env and env["HOME"] == "/root"


def test_make_ci_and_readme_use_the_same_two_commands():
    makefile = (ROOT / "Makefile").read_text()
    assert re.search(r"^lab:\n\t@\$\(PYTHON\) scripts/course.py lab \$\(ARGS\)$", makefile, re.M)
    assert re.search(r"^test:\n\t@\$\(PYTHON\) scripts/course.py test \$\(ARGS\)$", makefile, re.M)
    readme = (ROOT / "README.md").read_text()
    assert "make lab" in readme and "make test" in readme and r"py scripts\course.py" in readme
    ci_lines = [line.strip() for line in (ROOT / ".ci" / "run").read_text().splitlines()]
    assert "make test" in ci_lines  # exactly the README's test command
    assert not any(line.startswith(("pytest", "python -m pytest", "pip ", "python -m pip")) for line in ci_lines)


def test_lab_asks_no_other_machine_and_keeps_notes_for_gone_widgets(tmp_path):
    # issue 45: JupyterLab's update check asked the package index ("A newer version (4.7.0) ... is available")
    command = course.lab_command(tmp_path / ".venv", is_root=False)
    assert f"--config={ROOT / 'scripts' / 'jupyter_lab_config.py'}" in command
    assert "--LabApp.news_url=None" in command
    assert "--LabApp.check_for_updates_class=jupyterlab.NeverCheckForUpdate" in command
    config = (ROOT / "scripts" / "jupyter_lab_config.py").read_text()
    assert "c.LabApp.news_url = None" in config and "c.ServerApp.contents_manager_class" in config
