"""Where the course keeps what lessons write, independent of the working directory."""

from __future__ import annotations

import os
from pathlib import Path

# rlcourse is installed in editable mode (`-e .`), so the package sits inside the checkout.
REPO_ROOT = Path(__file__).resolve().parent.parent


def runs_dir(*parts: str) -> Path:
    """``<repo>/runs/<parts>``, created if missing: videos, recordings and checkpoints (git-ignored).

    ``RLCOURSE_RUNS_DIR`` moves it elsewhere.
    """
    base = Path(os.environ.get("RLCOURSE_RUNS_DIR") or REPO_ROOT / "runs")
    path = base.joinpath(*parts)
    path.mkdir(parents=True, exist_ok=True)
    return path
