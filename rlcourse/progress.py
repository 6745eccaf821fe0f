"""The progress bars every training loop in the course shows.

In a notebook a bar is a widget while it runs; once closed it leaves its last state behind as text
(and a drawn bar, in HTML), so a notebook opened again the next day, with a new kernel, still shows
what ran instead of "Error displaying widget: model not found". Elsewhere the bars are tqdm's text.
"""

from __future__ import annotations

import html
import math
import sys

from tqdm.auto import tqdm as _auto_tqdm
from tqdm.notebook import tqdm as _notebook_tqdm

from rlcourse.budgets import TrainingBudget
from rlcourse.saved_outputs import note_metadata

# colours of JupyterLab's (Bootstrap's) bar styles: tqdm's success and danger
_BAR_COLOURS = {"success": "#5cb85c", "danger": "#d9534f", "": "#2196f3"}


class LastingNotebookBar(_notebook_tqdm):
    """tqdm's notebook widget, replaced when it closes by its last state as text and HTML (no widget).

    A widget needs the kernel that drew it: saved in a notebook it shows an error once that kernel is
    gone. The text line is what tqdm prints outside a notebook; the HTML draws the same bar, green when
    it finished and red when it stopped early.
    """

    def __init__(self, *args, **kwargs):
        from IPython.display import display

        kwargs["display"] = False  # shown here, with a display id to replace it by later
        super().__init__(*args, **kwargs)
        self._handle = None
        if not self.disable:
            self._handle = display(self.container, display_id=True, metadata=note_metadata(
                {"text/plain": f"{self.desc}: a progress bar that stopped when its kernel did"}))
            self.displayed = True

    def close(self):
        if self.disable or getattr(self, "_lasting_closed", False):
            return super().close()
        self._lasting_closed = True
        super().close()
        if self._handle is not None:
            style = self.container.children[1].bar_style or ""
            self._handle.update(self.final_bundle(style), raw=True)
            self.container.close()  # its comm is not needed any more

    def final_bundle(self, style: str) -> dict:
        """The bar's last state: ``text/plain`` (tqdm's text line) and ``text/html`` (the same, drawn)."""
        meter = dict(self.format_dict)
        meter["ncols"] = 80
        text = self.format_meter(**meter)
        fraction = min(max(self.n / self.total, 0.0), 1.0) if self.total else 1.0
        left, right = (self.desc or "", text[len(self.desc or ""):].lstrip(": "))
        colour = _BAR_COLOURS.get(style, _BAR_COLOURS[""])
        drawn = (f'<div class="rlcourse-progress" style="display:flex;align-items:center;gap:0.6em;'
                 f'font-family:var(--jp-code-font-family,monospace);font-size:var(--jp-code-font-size,13px)">'
                 f"<span>{html.escape(left)}</span>"
                 f'<span style="flex:0 0 16em;height:1em;background:#e0e0e0;border-radius:2px">'
                 f'<span style="display:block;height:100%;width:{100 * fraction:.1f}%;background:{colour}"></span>'
                 f"</span><span>{html.escape(_without_bar(right))}</span></div>")
        return {"text/plain": text, "text/html": drawn}


def _without_bar(right: str) -> str:
    """tqdm's line after its description, without the drawn bar: "100%|####| 5/5 [...]" -> "100% 5/5 [...]"."""
    parts = right.split("|")
    return f"{parts[0].strip()} {parts[-1].strip()}" if len(parts) >= 3 else right


def _tqdm(**kwargs):
    """A :class:`LastingNotebookBar` where tqdm would draw a notebook widget, tqdm's text bar elsewhere."""
    cls = LastingNotebookBar if issubclass(_auto_tqdm, _notebook_tqdm) else _auto_tqdm
    return cls(**kwargs)


def progress_bar(total: int, description: str, unit: str = "step"):
    """A tqdm bar (a widget in notebooks, text elsewhere) for a loop of ``total`` ``unit``s.

    Show the current return with ``bar.set_postfix(ret=f"{mean_return:.1f}")`` and advance it
    with ``bar.update(n)``; close it with ``bar.close()`` or use it in a ``with`` block.
    """
    return _tqdm(total=total, desc=description, unit=unit, unit_scale=True, dynamic_ncols=True, mininterval=0.5)


SECONDS_FORMAT = "{l_bar}{bar}| {n:.0f}/{total:.0f} s [{elapsed}<{remaining}{postfix}]"
"""the bar of a wall-time budget: whole seconds, not tqdm's scaled units ("0.00/1.20k")"""


class BudgetBar:
    """A trainer's progress bar over its :class:`TrainingBudget`: it fills as the budget that binds is spent.

    With only ``max_env_steps`` it counts env steps; with only ``max_seconds`` it counts seconds (and
    shows the env steps beside them); with both, it counts whichever is nearer its end, so the bar
    and its ETA are always those of the limit that will stop training. ``enabled=False`` shows nothing.

    Example::

        with BudgetBar(budget, "PPO, default level") as bar:
            while not budget.exhausted(env_steps):
                ...
                bar.update(env_steps, ret=f"{recent_return:.1f}")
    """

    def __init__(self, budget: TrainingBudget, description: str, *, enabled: bool = True, every_s: float = 0.5):
        self.budget = budget
        self.bar = None
        self.every_s = every_s  # redraw at most this often: a trainer may call update() every env step
        self._last_draw = -float("inf")
        self._postfix: dict[str, str] = {}
        self._budget_said_done = False
        if enabled:
            asked = budget.exhausted

            def exhausted(env_steps: int) -> bool:  # the trainer's loop asks this; close() reads its last answer
                self._budget_said_done = asked(env_steps)
                return self._budget_said_done

            budget.exhausted = exhausted  # while the bar is open; close() takes it away
            steps_first = budget.max_seconds is None
            # the first draw happens in tqdm's constructor: give it the unit and format of what it counts
            self.bar = _tqdm(desc=description, dynamic_ncols=True, mininterval=0.5, unit_scale=steps_first,
                            total=budget.max_env_steps if steps_first else budget.max_seconds,
                            unit="step" if steps_first else "s", bar_format=None if steps_first else SECONDS_FORMAT)
            self._count("steps" if steps_first else "seconds")

    def _count(self, what: str) -> None:
        self._counting = what
        bar = self.bar
        if what == "steps":
            bar.total, bar.unit, bar.unit_scale = self.budget.max_env_steps, "step", True
        else:
            bar.total, bar.unit, bar.unit_scale = self.budget.max_seconds, "s", False
            bar.bar_format = SECONDS_FORMAT

    def update(self, env_steps: int, **postfix: str) -> None:
        """Move the bar to ``env_steps`` (and the time now); ``postfix`` is shown beside it (e.g. ``ret="1.5"``)
        and kept until a later call gives new values for its keys."""
        if self.bar is None:
            return
        self._postfix.update({key: _shown(value) for key, value in postfix.items()})
        self._env_steps = env_steps
        now = self.budget.elapsed
        if now - self._last_draw < self.every_s:
            return
        self._last_draw = now
        self._draw(env_steps)

    def _draw(self, env_steps: int) -> None:
        postfix = self._postfix
        steps_fraction, seconds_fraction = self.budget.fractions(env_steps)
        if self.budget.max_env_steps is not None and self.budget.max_seconds is not None:
            wanted = "steps" if steps_fraction >= seconds_fraction else "seconds"
            if wanted != self._counting:
                self.bar.bar_format = None
                self._count(wanted)
        if self._counting == "steps":
            self.bar.n = min(env_steps, self.budget.max_env_steps)
        else:
            self.bar.n = min(self.budget.elapsed, self.budget.max_seconds)
            postfix = {"env steps": _short_count(env_steps), **postfix}
        self.bar.set_postfix(postfix, refresh=False)
        self.bar.refresh()

    def close(self) -> None:
        """Draw the last state and close the bar.

        A trainer closes its bar in a ``finally`` block after a loop ``while not budget.exhausted(...)``:
        when the budget's last answer was "exhausted" and no exception is on its way, the budget ended the
        run, so the bar ends full, as done (its last update may have come a batch before the end); closed
        by an error or an interrupt, it stays where the run stopped (red in a notebook).
        """
        if self.bar is None:
            return
        self.budget.__dict__.pop("exhausted", None)  # the budget's own method again (set in __init__)
        if hasattr(self, "_env_steps"):
            self._draw(self._env_steps)
        if self._budget_said_done and sys.exc_info()[0] is None:  # the budget ended the run, after the last update
            self.bar.n = self.bar.total or self.bar.n
            self.bar.refresh()
        self.bar.close()

    def __enter__(self) -> BudgetBar:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def _shown(value) -> str:
    """A postfix value as a learner reads it: "-" for a number that is not one (NaN, as "nan" or a float)."""
    if isinstance(value, float) and not math.isfinite(value) or str(value).strip().lower().rstrip("%") in ("nan", "-nan"):
        return "-"
    return str(value)


def _short_count(n: int) -> str:
    for size, suffix in ((1e9, "G"), (1e6, "M"), (1e3, "k")):
        if n >= size:
            return f"{n / size:.1f}{suffix}"
    return str(int(n))
