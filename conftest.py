"""Test configuration shared by the unit tests and the notebook runs.

Every notebook that nbval executes runs in quick mode (small budgets, every cell still runs):
the kernels it starts inherit this process's environment.
"""

import os

os.environ["RLCOURSE_QUICK"] = "1"
# Tiny networks: one thread each is faster than two fighting over a busy machine's cores
# (set before torch loads, here and in the notebook kernels, which inherit it).
os.environ.setdefault("OMP_NUM_THREADS", "1")
# Results of test runs go to a scratch folder, never to results/ (the benchmark's).
os.environ.setdefault("RLCOURSE_RESULTS_DIR", os.path.join(os.path.dirname(__file__), "runs", "test_results"))
os.environ.setdefault("RERUN_ANALYTICS", "0")
