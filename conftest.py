"""Test configuration shared by the unit tests and the notebook runs.

Every notebook that nbval executes runs in quick mode (small budgets, every cell still runs):
the kernels it starts inherit this process's environment.
"""

import os

os.environ["RLCOURSE_QUICK"] = "1"
# Tiny networks: one thread each is faster than two fighting over a busy machine's cores
# (set before torch loads, here and in the notebook kernels, which inherit it).
os.environ.setdefault("OMP_NUM_THREADS", "1")
# Results of test runs go to a scratch folder, never to results/ (the benchmark's), even when the
# shell that started pytest exports RLCOURSE_RESULTS_DIR.
os.environ["RLCOURSE_RESULTS_DIR"] = os.path.join(os.path.dirname(__file__), "runs", "test_results")
os.environ.setdefault("RERUN_ANALYTICS", "0")
# Under the tests an exercise check that fails raises (in JupyterLab it only prints); the solution
# notebooks' run sets "all", so that a check left "not done" there fails too.
os.environ["RLCOURSE_STRICT_CHECKS"] = "failed"

# rlcourse picks MuJoCo's headless OpenGL backend only if it loads before mujoco: import it
# first, so that a test module that imports mujoco at its top renders when run on its own too.
import rlcourse  # noqa: E402,F401
