"""What a saved notebook keeps of a widget once the kernel that drew it is gone.

A widget (the Rerun viewer, the self-check's buttons) lives in its kernel: a notebook saved with it and
opened again with a new kernel shows "Error displaying widget: model not found" where it was. So the
course displays each such widget with a note in its output's metadata, :func:`note_metadata`: the
kernel's process id and what to show when that process is no longer running (the recording's path
and how to see it again, say). :func:`replace_gone_widgets` puts the notes in place of the widgets
whose kernel is gone; ``make lab``'s JupyterLab runs it on every notebook it opens or saves
(``scripts/jupyter_lab_config.py``), and the course's website on every page.

Only the standard library here: the Jupyter server loads this file without importing ``rlcourse``.
"""

from __future__ import annotations

import os
from collections.abc import Collection, Mapping

WIDGET_VIEW = "application/vnd.jupyter.widget-view+json"
KEY = "rlcourse"
"""the output metadata's key for the note: ``{"kernel_pid": int, "when_gone": {mime type: text}}``"""


def note_metadata(when_gone: Mapping[str, str], *, on_site: bool = True) -> dict:
    """The metadata to display a widget with (``display(widget, metadata=...)``): ``when_gone``, a
    mime bundle such as ``{"text/plain": ..., "text/html": ...}``, takes its place once this kernel is gone.
    ``on_site=False``: the course's website leaves the output out (a note that says "run this cell")."""
    return {KEY: {"kernel_pid": os.getpid(), "when_gone": dict(when_gone), **({} if on_site else {"on_site": False})}}


def replace_gone_widgets(notebook: Mapping, alive_pids: Collection[int] = ()) -> int:
    """Put its note in place of each widget output (of ``notebook``, nbformat 4 as a dict, changed in place)
    that carries one and whose kernel's process id is not in ``alive_pids``; returns how many it replaced."""
    replaced = 0
    for cell in notebook.get("cells", []):
        for output in cell.get("outputs", []) or []:
            data = output.get("data") or {}
            note = (output.get("metadata") or {}).get(KEY)
            if WIDGET_VIEW not in data or not isinstance(note, Mapping) or not note.get("when_gone"):
                continue
            if note.get("kernel_pid") in alive_pids:
                continue
            output["data"] = dict(note["when_gone"])
            output["metadata"] = {}
            replaced += 1
    return replaced
