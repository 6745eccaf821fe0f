# The JupyterLab that `make lab` starts (scripts/course.py passes --config=<this file>; the browser test too).
#
# - Nothing off the machine: no update check against the package index (the course pins its versions on
#   purpose) and no Jupyter news feed.
# - Notebooks opened or saved again the next day: a widget drawn by a kernel that is gone (the Rerun viewer,
#   the self-check's buttons) is shown as the note it was displayed with (its recording's path and how to
#   see it again), not as "Error displaying widget: model not found" (rlcourse/saved_outputs.py).
import importlib.util
from pathlib import Path

from jupyter_server.services.contents.largefilemanager import AsyncLargeFileManager

c = get_config()  # noqa: F821 (traitlets gives config files this function)

c.LabApp.news_url = None
c.LabApp.check_for_updates_class = "jupyterlab.NeverCheckForUpdate"

# Loaded from its file: importing the rlcourse package would bring torch and MuJoCo into the server.
_spec = importlib.util.spec_from_file_location(
    "rlcourse_saved_outputs", Path(__file__).resolve().parent.parent / "rlcourse" / "saved_outputs.py")
saved_outputs = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(saved_outputs)


class CourseContentsManager(AsyncLargeFileManager):
    """Jupyter's file manager, with each widget whose kernel is gone replaced by its note (on open and on save)."""

    def _alive_pids(self) -> set:
        kernels = getattr(getattr(self, "parent", None), "kernel_manager", None)
        pids = set()
        for kernel_id in list(kernels.list_kernel_ids()) if kernels is not None else []:
            try:
                pid = getattr(getattr(kernels.get_kernel(kernel_id), "provisioner", None), "pid", None)
            except KeyError:
                continue
            if pid is not None:
                pids.add(pid)
        return pids

    def _notes_for_gone_widgets(self, model: dict) -> None:
        if model.get("type") == "notebook" and isinstance(model.get("content"), dict):
            replaced = saved_outputs.replace_gone_widgets(model["content"], self._alive_pids())
            if replaced:
                self.log.info("rlcourse: %d widget(s) of a kernel that is gone shown as notes in %s",
                              replaced, model.get("path"))

    async def get(self, path, content=True, type=None, format=None, **kwargs):
        model = await super().get(path, content=content, type=type, format=format, **kwargs)
        if content:
            self._notes_for_gone_widgets(model)
        return model

    async def save(self, model, path=""):
        self._notes_for_gone_widgets(model)
        return await super().save(model, path)


c.ServerApp.contents_manager_class = CourseContentsManager
