"""Learning curves (a mean line with a band over seeds or episodes, static or updating live) and training signals."""

from __future__ import annotations

import warnings
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.ticker import EngFormatter, MaxNLocator

WINDOW_POINTS = 10  # the points band="window" takes the standard deviation over


def _rolling_std(values: np.ndarray, window: int) -> np.ndarray:
    """(T,) the standard deviation of the ``window`` points centred on each point (NaNs skipped)."""
    half = window // 2
    out = np.full(len(values), np.nan)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        for i in range(len(values)):
            out[i] = np.nanstd(values[max(0, i - half): i - half + window])
    return out


def plot_learning_curve(x: Sequence[float], returns, *, label: str | None = None, ax=None,
                        band: str = "std", xlabel: str = "env steps", ylabel: str = "return",
                        color=None):
    """Plot the mean of ``returns`` against ``x`` with a shaded band.

    Args:
        x: (T,) the horizontal axis (env steps, updates, seconds).
        returns: (T,) one run, or (runs, T) several seeds.
        band: over several runs, ``"std"`` (mean +- one standard deviation over runs) or
            ``"minmax"``; for one run, ``"window"`` (+- the standard deviation of the 10 points
            centred on each point, a measure of how noisy the curve is there); ``"none"`` for no band.
            A band that needs several runs is not drawn for one (and ``"window"`` not for several).
        ax: draw into this matplotlib Axes; a new figure when None.

    Returns:
        The Axes.
    """
    x = np.asarray(x, dtype=float)
    values = np.asarray(returns, dtype=float)
    if values.ndim == 1:
        values = values[None]
    if values.ndim != 2 or values.shape[1] != len(x):
        raise ValueError(f"returns must be (T,) or (runs, T) with T = len(x) = {len(x)}, got shape {values.shape}")
    if ax is None:
        _, ax = plt.subplots(figsize=(6, 3.5))
    with warnings.catch_warnings():  # a point where every run is NaN (nothing measured yet) stays a gap
        warnings.simplefilter("ignore", RuntimeWarning)
        mean = np.nanmean(values, axis=0)
    if band not in ("std", "minmax", "window", "none"):
        raise ValueError(f"band must be 'std', 'minmax' (over runs), 'window' (one run) or 'none', got {band!r}")
    (line,) = ax.plot(x, mean, label=label, color=color)
    if band == "window" and values.shape[0] == 1:
        spread = _rolling_std(values[0], WINDOW_POINTS)
        ax.fill_between(x, mean - spread, mean + spread, color=line.get_color(), alpha=0.25, linewidth=0)
    elif values.shape[0] > 1 and band in ("std", "minmax"):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            if band == "std":
                spread = np.nanstd(values, axis=0)
                low, high = mean - spread, mean + spread
            else:
                low, high = np.nanmin(values, axis=0), np.nanmax(values, axis=0)
        ax.fill_between(x, low, high, color=line.get_color(), alpha=0.25, linewidth=0)
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.grid(alpha=0.3)
    if label:
        ax.legend()
    return ax


class LiveLearningCurve:
    """A learning curve that redraws in place in a notebook while training runs.

    Example::

        curve = LiveLearningCurve("REINFORCE", target=0)
        for update in range(n):
            ...
            curve.add(env_steps, mean_return)   # redraws at most every `every_s` seconds
        curve.close()                           # final drawing, returns the figure

    Outside a notebook it just collects the points (``curve.x``, ``curve.y``).
    """

    def __init__(self, title: str = "", *, target: float | None = None, every_s: float = 2.0,
                 xlabel: str = "env steps", ylabel: str = "return"):
        import time

        self._clock = time.monotonic
        self._last_draw = -np.inf
        self.every_s = every_s
        self.x: list[float] = []
        self.y: list[float] = []
        self.fig, self.ax = plt.subplots(figsize=(6, 3.5))
        self.ax.set_title(title)
        self.ax.set_xlabel(xlabel)
        self.ax.set_ylabel(ylabel)
        self.ax.grid(alpha=0.3)
        (self._line,) = self.ax.plot([], [], label="training")
        if target is not None:
            self.ax.axhline(target, color="grey", linestyle="--", label=f"target {target:g}")
        self.ax.legend(loc="lower right")
        plt.close(self.fig)  # we display it ourselves
        self._handle = None
        try:
            from IPython import get_ipython
            from IPython.display import display

            if get_ipython() is not None:
                self._handle = display(self.fig, display_id=True)
        except ImportError:
            pass

    def add(self, x: float, y: float) -> None:
        self.x.append(float(x))
        self.y.append(float(y))
        if self._clock() - self._last_draw >= self.every_s:
            self._draw()

    def _draw(self) -> None:
        self._line.set_data(self.x, self.y)
        self.ax.relim()
        self.ax.autoscale_view()
        if self._handle is not None:
            self._handle.update(self.fig)
        self._last_draw = self._clock()

    def close(self):
        """Draw the final curve and return the figure."""
        self._draw()
        return self.fig


@dataclass(frozen=True)
class Signal:
    """One training signal to plot: ``field`` of a trainer's history against ``x``.

    Attributes:
        field: the history's list to plot (``"approx_kl"``, ``"mean_q"``, ...).
        title: what the small plot is called.
        x: the history's list for the horizontal axis (same length as ``field``).
        healthy: (low, high): a band shaded as what a healthy run shows, or None.
        log: a logarithmic vertical axis.
    """

    field: str
    title: str
    x: str = "env_steps"
    healthy: tuple[float, float] | None = None
    log: bool = False


def _history_list(history, name: str) -> np.ndarray:
    values = history.get(name) if isinstance(history, Mapping) else getattr(history, name, None)
    if values is None:
        raise KeyError(f"the history has no field {name!r}")
    return np.asarray(values, dtype=float)


def plot_training_signals(runs: Mapping[str, object], signals: Sequence[Signal], *, ncols: int = 3,
                          xlabel: str = "env steps", suptitle: str | None = None):
    """A grid of small plots, one per signal, one line per run (for reading a run's health).

    Args:
        runs: label -> a trainer's history (an object with list attributes, or a dict of lists),
            e.g. ``{"your run": history, "planted bug": buggy_history}``.
        signals: what to plot (:class:`Signal`); a signal a run's history lacks is an error.
        ncols: plots per row.

    Returns:
        The matplotlib Figure.
    """
    if not runs:
        raise ValueError("runs is empty: give at least one {label: history}")
    if not signals:
        raise ValueError("signals is empty: give at least one Signal")
    nrows = -(-len(signals) // ncols)
    fig, axes = plt.subplots(nrows, min(ncols, len(signals)), figsize=(4.2 * min(ncols, len(signals)), 2.8 * nrows),
                             squeeze=False)
    for ax, signal in zip(axes.flat, signals):
        for label, history in runs.items():
            x, y = _history_list(history, signal.x), _history_list(history, signal.field)
            if len(x) != len(y):
                raise ValueError(f"{label!r}: {signal.field!r} has {len(y)} entries but {signal.x!r} has {len(x)}")
            ax.plot(x, y, label=label, linewidth=1.2)
        if signal.healthy is not None:
            ax.axhspan(*signal.healthy, color="tab:green", alpha=0.12, linewidth=0, label="healthy")
        if signal.log:
            ax.set_yscale("log")
        ax.set_title(signal.title, fontsize=10)
        ax.set_xlabel(xlabel, fontsize=9)
        ax.xaxis.set_major_formatter(EngFormatter(sep=""))  # 200k, 1.5M: readable in a small plot
        ax.xaxis.set_major_locator(MaxNLocator(4))
        ax.grid(alpha=0.3)
    for ax in list(axes.flat)[len(signals):]:
        ax.set_visible(False)
    handles, labels = axes.flat[0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="upper center", ncol=len(labels), bbox_to_anchor=(0.5, 1.0), frameon=False)
    if suptitle:
        fig.suptitle(suptitle, y=1.06)
    fig.tight_layout(rect=(0, 0, 1, 0.93))
    return fig
