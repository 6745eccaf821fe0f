"""Set up the course and open it, or test it: one command each, from any shell.

    python3 scripts/course.py lab  [jupyter args]   # what `make lab` runs
    python3 scripts/course.py test [pytest args]    # what `make test` runs
    python3 scripts/course.py setup                 # only the set-up both of them start with
    py scripts\\course.py lab                        # Windows, where make may be missing

Every command first does the set-up it needs, each step only when it is needed:

1. On Linux with no display, checks that the GL libraries MuJoCo renders with (EGL or OSMesa)
   are installed; if not, it stops with the one apt-get line to run, before anything slow.
2. Makes the virtual environment ``.venv`` if it is missing or broken.
3. Installs the pinned requirements (``environment.txt``) into it when they have changed since
   the last install (a hash of environment.txt and pyproject.toml kept in ``.venv``), so a
   second run installs nothing.
4. Checks, in ``.venv``, that MuJoCo renders a frame; if not, it says what to do.

Then it runs JupyterLab on ``notebooks/`` bound to localhost, or pytest, with ``.venv`` active
as ``source .venv/bin/activate`` would make it (no activation needed), and exits with its code.

Only the standard library is used: this runs with the system's Python, before anything is
installed. environment.txt stays the one place where versions are pinned.
"""

from __future__ import annotations

import ctypes.util
import hashlib
import importlib.util
import json
import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
VENV_NAME = ".venv"
STAMP_NAME = ".rlcourse-installed"  # in .venv: what was last installed there, and where
REQUIREMENT_FILES = ("environment.txt", "pyproject.toml")
MIN_PYTHON = (3, 10)
LAB_IP = "127.0.0.1"
LAB_CONFIG = ROOT / "scripts" / "jupyter_lab_config.py"
"""JupyterLab's settings for the course: no update check or news (nothing asked off the machine), and a widget
whose kernel is gone shown as its note (see the file)"""
# pytest's report of the slowest tests; a later --durations in the user's args wins.
TEST_DEFAULT_ARGS = ("--durations=15",)

# Run in .venv after the install: render one small frame the way the lessons do
# (`import rlcourse` first, which picks MUJOCO_GL before MuJoCo loads).
RENDER_CHECK = r"""
import os, sys
try:
    import rlcourse, mujoco
    model = mujoco.MjModel.from_xml_string(
        '<mujoco><worldbody><light pos="0 0 2"/><geom type="sphere" size=".1" rgba="1 0 0 1"/>'
        '</worldbody></mujoco>')
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    renderer = mujoco.Renderer(model, 32, 32)
    renderer.update_scene(data)
    frame = renderer.render()
    renderer.close()
    assert frame.shape == (32, 32, 3) and frame.max() > 0, f"a blank frame {frame.shape}"
except Exception as error:
    from rlcourse.gl_backend import RenderingUnavailableError, rendering_help
    if not isinstance(error, RenderingUnavailableError):
        error = rendering_help(error)
    print(error, file=sys.stderr)
    sys.exit(3)
print(os.environ.get("MUJOCO_GL") or "the platform default")
"""


class SetupError(Exception):
    """A set-up step failed; the message says what to do. Exits with ``code``."""

    def __init__(self, message: str, code: int = 1):
        super().__init__(message)
        self.code = code


def say(message: str) -> None:
    print(f"rlcourse: {message}", flush=True)


# ---------------------------------------------------------------- 1. GL libraries, before anything slow

def load_gl_backend(root: Path = ROOT):
    """rlcourse/gl_backend.py loaded by path (it uses only the standard library), so that its
    APT_GET_LINE is the one source of the apt-get line even before rlcourse is installed."""
    spec = importlib.util.spec_from_file_location("_rlcourse_gl_backend", root / "rlcourse" / "gl_backend.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def apt_get_line(root: Path = ROOT, is_root: bool | None = None) -> str:
    """The apt-get line that installs the GL libraries; without ``sudo`` for root (a container
    often has no sudo)."""
    line = load_gl_backend(root).APT_GET_LINE
    if is_root is None:
        is_root = hasattr(os, "geteuid") and os.geteuid() == 0
    if is_root and line.startswith("sudo "):
        line = line[len("sudo "):]
    return line


def missing_gl_libraries(environ=None, platform: str | None = None, find_library=None,
                         root: Path = ROOT, is_root: bool | None = None) -> str | None:
    """What to do when this machine cannot render headless, or None when it can (or may).

    Only Linux with no display needs libraries of its own (a desktop renders with the platform's
    OpenGL). A user's MUJOCO_GL is respected: egl needs libEGL and libOpenGL (or libGL), osmesa
    needs libOSMesa, unset needs either (rlcourse picks the one that is there); any other value
    is left to the render check after the install.
    """
    environ = os.environ if environ is None else environ
    platform = sys.platform if platform is None else platform
    find_library = ctypes.util.find_library if find_library is None else find_library
    if not platform.startswith("linux"):
        return None
    backend = environ.get("MUJOCO_GL", "").strip().lower()
    if not backend and (environ.get("DISPLAY") or environ.get("WAYLAND_DISPLAY")):
        return None
    if backend not in ("", "egl", "osmesa"):
        return None

    def egl_ok() -> bool:
        return bool(find_library("EGL") and (find_library("OpenGL") or find_library("GL")))

    def osmesa_ok() -> bool:
        return bool(find_library("OSMesa"))

    if backend == "egl":
        if egl_ok():
            return None
        missing, setting = "libEGL and libOpenGL", "MUJOCO_GL=egl"
    elif backend == "osmesa":
        if osmesa_ok():
            return None
        missing, setting = "libOSMesa", "MUJOCO_GL=osmesa"
    else:
        if egl_ok() or osmesa_ok():
            return None
        missing, setting = "EGL or OSMesa", "no display"
    return (f"MuJoCo cannot render on this machine ({setting}): the GL libraries ({missing}) are not installed.\n"
            f"On Debian or Ubuntu install them with this one line, then run this command again:\n\n"
            f"    {apt_get_line(root, is_root)}\n\n"
            f"(On a desktop with a display nothing is needed: this check runs only when DISPLAY and "
            f"WAYLAND_DISPLAY are unset. Set MUJOCO_GL yourself to choose a backend.)")


# ---------------------------------------------------------------- 2. the virtual environment

def venv_python(venv: Path) -> Path:
    if os.name == "nt":
        return venv / "Scripts" / "python.exe"
    return venv / "bin" / "python"


def venv_bin(venv: Path) -> Path:
    return venv_python(venv).parent


def venv_works(venv: Path) -> bool:
    """Whether .venv has a Python that starts and is new enough."""
    python = venv_python(venv)
    if not python.exists():
        return False
    try:
        out = subprocess.run([str(python), "-c", f"import sys; print(sys.version_info >= {MIN_PYTHON!r})"],
                             capture_output=True, text=True, timeout=60)
    except (OSError, subprocess.SubprocessError):
        return False
    return out.returncode == 0 and out.stdout.strip() == "True"


def read_stamp(venv: Path) -> dict:
    try:
        stamp = json.loads((venv / STAMP_NAME).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return {}
    return stamp if isinstance(stamp, dict) else {}


def venv_was_moved(venv: Path) -> bool:
    """A venv made elsewhere (a moved or copied clone) has scripts that point to the old place."""
    made_at = read_stamp(venv).get("venv")
    return bool(made_at) and made_at != str(venv.resolve())


def make_venv(venv: Path, python: str = sys.executable) -> None:
    try:
        subprocess.run([python, "-m", "venv", "--clear", str(venv)], check=True)
    except (OSError, subprocess.CalledProcessError) as error:
        raise SetupError(
            f"could not make the virtual environment {venv} ({error}).\n"
            "On Debian or Ubuntu the venv module is a package of its own: sudo apt-get install -y python3-venv"
        ) from error


def ensure_venv(venv: Path) -> bool:
    """Make .venv if it is missing or broken; return True when it was (re)made."""
    if venv.exists() and venv_works(venv) and not venv_was_moved(venv):
        return False
    if not venv.exists():
        say(f"creating the virtual environment {venv.name} with Python {sys.version.split()[0]} ...")
    elif venv_was_moved(venv):
        say(f"{venv.name} was made in {read_stamp(venv)['venv']}, not here: making it again ...")
    else:
        say(f"{venv.name} has no working Python {MIN_PYTHON[0]}.{MIN_PYTHON[1]}+ in it: making it again ...")
    make_venv(venv)
    return True


# ---------------------------------------------------------------- 3. the pinned requirements

def requirements_digest(root: Path = ROOT) -> str:
    """sha256 of what the install depends on (a hash, not mtimes: a git checkout changes those)."""
    digest = hashlib.sha256()
    for name in REQUIREMENT_FILES:
        digest.update(name.encode() + b"\0")
        digest.update((root / name).read_bytes())
        digest.update(b"\0")
    return digest.hexdigest()


def needs_install(venv: Path, root: Path = ROOT) -> bool:
    return read_stamp(venv).get("digest") != requirements_digest(root)


def write_stamp(venv: Path, root: Path = ROOT) -> None:
    stamp = {"digest": requirements_digest(root), "venv": str(venv.resolve()),
             "files": list(REQUIREMENT_FILES)}
    (venv / STAMP_NAME).write_text(json.dumps(stamp, indent=1) + "\n", encoding="utf-8")


def install_requirements(venv: Path, root: Path = ROOT, run=subprocess.run) -> None:
    """pip install -r environment.txt into .venv; the stamp is written only once that succeeded."""
    python = str(venv_python(venv))
    env = activated_env(venv)
    say("installing the pinned requirements of environment.txt into .venv "
        "(about 2.5 GB and a few minutes the first time; pip lists what it fetches) ...")
    upgraded = run([python, "-m", "pip", "install", "--upgrade", "pip"], cwd=str(root), env=env)
    if upgraded.returncode != 0:
        say("could not upgrade pip; going on with the one .venv has")
    result = run([python, "-m", "pip", "install", "-r", "environment.txt"], cwd=str(root), env=env)
    if result.returncode != 0:
        raise SetupError(f"pip install -r environment.txt failed (exit code {result.returncode}); "
                         "see pip's message above. Run this command again once it is fixed.", result.returncode)
    write_stamp(venv, root)
    say("installed")


# ---------------------------------------------------------------- 4. a real render in .venv

def check_rendering(venv: Path, root: Path = ROOT) -> str:
    """Render one frame in .venv; return the backend, or raise SetupError with rlcourse's advice."""
    out = subprocess.run([str(venv_python(venv)), "-c", RENDER_CHECK], cwd=str(root), env=activated_env(venv),
                         capture_output=True, text=True, timeout=300)
    if out.returncode != 0:
        detail = (out.stderr or out.stdout).strip()
        if out.returncode != 3:  # not even rlcourse's advice came back: the install itself is broken
            detail += ("\n\n.venv looks broken (rlcourse or mujoco would not import): delete the .venv "
                       "folder and run this command again.")
        raise SetupError(f"MuJoCo could not render a frame in .venv:\n{detail}", 3)
    return out.stdout.strip().splitlines()[-1] if out.stdout.strip() else "the platform default"


# ---------------------------------------------------------------- 5. the command itself

def activated_env(venv: Path, base=None) -> dict:
    """The environment that `source .venv/bin/activate` gives: .venv's scripts first on PATH (tests
    and notebooks start `rerun`, kernels and so on), VIRTUAL_ENV set, PYTHONHOME unset."""
    env = dict(os.environ if base is None else base)
    env.pop("PYTHONHOME", None)
    env["VIRTUAL_ENV"] = str(venv)
    env["PATH"] = str(venv_bin(venv)) + os.pathsep + env.get("PATH", "")
    return env


def lab_options() -> list:
    """The options of the course's JupyterLab (``make lab`` and the browser test): :data:`LAB_CONFIG`, and the
    same settings of it as flags, so that a config file of the learner's cannot turn the news or update check on."""
    return [f"--config={LAB_CONFIG}", "--LabApp.news_url=None",
            "--LabApp.check_for_updates_class=jupyterlab.NeverCheckForUpdate"]


def lab_command(venv: Path, args=(), is_root: bool | None = None) -> list:
    """JupyterLab on notebooks/, reachable from this machine only, asking nothing of other machines."""
    if is_root is None:
        is_root = hasattr(os, "geteuid") and os.geteuid() == 0
    command = [str(venv_python(venv)), "-m", "jupyterlab", "notebooks", f"--ServerApp.ip={LAB_IP}", *lab_options()]
    if is_root:
        command.append("--allow-root")  # Jupyter refuses to start as root without it (a container)
    return command + list(args)


def test_command(venv: Path, args=()) -> list:
    return [str(venv_python(venv)), "-m", "pytest", *TEST_DEFAULT_ARGS, *args]


def setup(root: Path = ROOT) -> Path:
    """Steps 1 to 4; returns .venv."""
    if sys.version_info < MIN_PYTHON:
        raise SetupError(f"the course needs Python {MIN_PYTHON[0]}.{MIN_PYTHON[1]} or newer; "
                         f"this is {sys.version.split()[0]} ({sys.executable}). Run this script with a newer one.")
    advice = missing_gl_libraries(root=root)
    if advice:
        raise SetupError(advice, 2)
    venv = root / VENV_NAME
    made = ensure_venv(venv)
    if made or needs_install(venv, root):
        if not made:
            say("environment.txt or pyproject.toml changed since the last install: installing again ...")
        install_requirements(venv, root)
    backend = check_rendering(venv, root)
    say(f".venv is up to date and MuJoCo renders (MUJOCO_GL: {backend})")
    return venv


def run_in_venv(command: list, venv: Path, root: Path = ROOT) -> int:
    """Run ``command`` with .venv active in the repository's folder; its exit code is ours."""
    env = activated_env(venv)
    os.chdir(root)
    sys.stdout.flush()
    sys.stderr.flush()
    if os.name == "posix":
        os.execve(command[0], command, env)  # the command takes over: Ctrl-C and exit codes as if run directly
    try:
        return subprocess.call(command, env=env)
    except KeyboardInterrupt:
        return 130


USAGE = """usage: python3 scripts/course.py {lab,test,setup} [args]
  lab    set up, then JupyterLab on notebooks/ (localhost); args go to jupyter lab
  test   set up, then the test suite; args go to pytest (e.g. -x tests/test_budgets.py)
  setup  only the set-up: .venv, the pinned requirements, a render check"""


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    if not argv or argv[0] not in ("lab", "test", "setup"):
        print(USAGE, file=sys.stderr if argv and argv[0] not in ("-h", "--help") else sys.stdout)
        return 0 if argv and argv[0] in ("-h", "--help") else 2
    what, args = argv[0], argv[1:]
    try:
        venv = setup(ROOT)
    except SetupError as error:
        print(f"rlcourse: {error}", file=sys.stderr, flush=True)
        return error.code
    if what == "setup":
        return 0
    if what == "lab":
        say(f"starting JupyterLab on notebooks/, on {LAB_IP} only: it opens your browser, or open the "
            "URL with a token that it prints. Start with 00_tour.ipynb; Ctrl-C twice stops JupyterLab ...")
        return run_in_venv(lab_command(venv, args), venv)
    say("running the tests: " + " ".join(["pytest", *TEST_DEFAULT_ARGS, *args]))
    return run_in_venv(test_command(venv, args), venv)


if __name__ == "__main__":
    sys.exit(main())
