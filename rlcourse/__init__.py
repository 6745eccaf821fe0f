"""rlcourse: the library that the course's lessons import.

``import rlcourse`` first chooses MuJoCo's OpenGL backend (before MuJoCo loads) and the Rerun
viewer's offline asset mode, then registers the course's environments with Gymnasium.
"""

import os as _os

from rlcourse.gl_backend import choose_gl_backend as _choose_gl_backend

_choose_gl_backend()
# The inline Rerun viewer's code comes from the installed package via a localhost server the
# kernel starts, not from a CDN: it works with no internet and stores nothing in the notebook.
_os.environ.setdefault("RERUN_NOTEBOOK_ASSET", "serve-local")

from rlcourse.mujoco_log import MujocoWarning  # noqa: E402
from rlcourse.mujoco_log import route_mujoco_warnings as _route_mujoco_warnings  # noqa: E402

_route_mujoco_warnings()  # no MUJOCO_LOG.TXT in the learner's folder: MuJoCo's warnings become Python warnings
import rlcourse.envs  # noqa: E402,F401  (registers rlcourse/... env ids)
from rlcourse.budgets import budget, is_quick, seed_everything, training_seed  # noqa: E402
from rlcourse.checkpoints import (  # noqa: E402
    CheckpointError,
    PeriodicCheckpoint,
    atomic_write_bytes,
    load_checkpoint,
    save_checkpoint,
)
from rlcourse.evaluation import (  # noqa: E402
    ActionSpaceError,
    EvaluationResult,
    evaluate,
    evaluate_vector_env,
    time_to_target,
)
from rlcourse.exercises import check, check_fix, exercise, report_functions_used  # noqa: E402
from rlcourse.gl_backend import RenderingUnavailableError  # noqa: E402
from rlcourse.paths import runs_dir  # noqa: E402
from rlcourse.progress import progress_bar  # noqa: E402
from rlcourse.results import ResultsError, Stopwatch, record_result  # noqa: E402


def __getattr__(name):
    # video, Rerun and plotting pull in mediapy, rerun and matplotlib: load them on first use.
    lazy = {
        "MujocoFrames": "rlcourse.video", "rollout_frames": "rlcourse.video", "show_video": "rlcourse.video",
        "show_videos": "rlcourse.video", "save_video": "rlcourse.video",
        "RerunRecorder": "rlcourse.rerun_recording", "show_rrd": "rlcourse.rerun_recording",
        "lesson_blueprint": "rlcourse.rerun_recording", "robot_view": "rlcourse.rerun_recording",
        "plot_learning_curve": "rlcourse.plotting", "LiveLearningCurve": "rlcourse.plotting",
        "plot_training_signals": "rlcourse.plotting", "Signal": "rlcourse.plotting",
        "show_benchmark": "rlcourse.bench",
        "record_curves": "rlcourse.curves", "show_curves": "rlcourse.curves",
    }
    if name in lazy:
        import importlib

        return getattr(importlib.import_module(lazy[name]), name)
    raise AttributeError(f"module 'rlcourse' has no attribute {name!r}")
