"""The progress bar every training loop in the course shows."""

from __future__ import annotations

from tqdm.auto import tqdm


def progress_bar(total: int, description: str, unit: str = "step"):
    """A tqdm bar (a widget in notebooks, text elsewhere) for a loop of ``total`` ``unit``s.

    Show the current return with ``bar.set_postfix(ret=f"{mean_return:.1f}")`` and advance it
    with ``bar.update(n)``; close it with ``bar.close()`` or use it in a ``with`` block.
    """
    return tqdm(total=total, desc=description, unit=unit, unit_scale=True, dynamic_ncols=True,
                mininterval=0.5)
