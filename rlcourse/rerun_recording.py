"""Rerun recordings of MuJoCo rollouts: saved as ``.rrd`` files and shown inline.

A recording holds each geom of the model once, as a Rerun primitive under its body, the
bodies' world poses at every step (sent in one ``send_columns`` call per body), and any
scalar series you add (reward, distance, ...), all on the timeline ``time`` (seconds).

Example::

    recorder = RerunRecorder(model, "tour")
    for _ in range(300):
        mujoco.mj_step(model, data)
        recorder.add_step(data, reward=reward)
    path = recorder.save(rlcourse.runs_dir("00") / "pendulum.rrd")
    rlcourse.show_rrd(path)

Layout: a recording carries a blueprint, the viewer's layout, saved in the same ``.rrd``
(:func:`lesson_blueprint`, :func:`robot_view`): the 3D view framed on the robot takes most of
the space, the time series sit in one column beside it. Without one, Rerun gives every series
a tile of its own and the robot a small corner.

Offline viewing: ``import rlcourse`` sets ``RERUN_NOTEBOOK_ASSET=serve-local`` (unless you set
it), so the inline viewer's code is served by the kernel from the installed rerun-notebook
package on localhost instead of being fetched from a CDN, and no viewer code is stored in
the notebook. Outside a notebook open a file with ``rerun file.rrd --bind 127.0.0.1``.
"""

from __future__ import annotations

import html
import os
import uuid
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from rlcourse.checkpoints import atomic_write_bytes
from rlcourse.paths import REPO_ROOT
from rlcourse.saved_outputs import note_metadata

TIMELINE = "time"


def new_recording(application_id: str) -> rr.RecordingStream:
    """A fresh recording stream (a new recording id, so re-running a cell never merges recordings)."""
    return rr.RecordingStream(application_id, recording_id=uuid.uuid4())


def mujoco_to_rerun_quaternion(quat_wxyz: np.ndarray) -> np.ndarray:
    """MuJoCo quaternions are (w, x, y, z); Rerun's are (x, y, z, w). Shape (..., 4) -> (..., 4)."""
    quat_wxyz = np.asarray(quat_wxyz)
    return np.concatenate([quat_wxyz[..., 1:], quat_wxyz[..., :1]], axis=-1)


def body_entity(model, body_id: int, root: str = "world") -> str:
    """The entity path of a body: ``world/<name>`` (``world/body<id>`` for unnamed bodies)."""
    import mujoco

    name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY, body_id) or f"body{body_id}"
    return root if body_id == 0 else f"{root}/{name}"


def log_mujoco_geoms(recording: rr.RecordingStream, model, root: str = "world") -> None:
    """Log every visible geom of ``model`` once (static), as a primitive in its body's frame.

    Bodies are flat children of ``root`` (``world/<body>``) so that each body's transform is a
    world pose; each geom is ``world/<body>/<geom>`` with its fixed offset in the body.
    """
    import mujoco

    recording.log(root.split("/")[0], rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)  # MuJoCo is z-up
    for g in range(model.ngeom):
        rgba = _geom_rgba(model, g)
        if rgba[3] == 0 or model.geom_group[g] > 2:  # invisible or hidden by default
            continue
        name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_GEOM, g) or f"geom{g}"
        entity = f"{body_entity(model, int(model.geom_bodyid[g]), root)}/{name}"
        shape = _geom_primitive(model, g, rgba)
        if shape is None:
            continue
        recording.log(entity, rr.Transform3D(translation=model.geom_pos[g],
                                             quaternion=mujoco_to_rerun_quaternion(model.geom_quat[g])),
                      static=True)
        recording.log(entity, shape, static=True)


def _geom_rgba(model, g: int) -> np.ndarray:
    matid = model.geom_matid[g]
    rgba = model.mat_rgba[matid] if matid >= 0 else model.geom_rgba[g]
    return (np.clip(rgba, 0, 1) * 255).astype(np.uint8)


def _geom_primitive(model, g: int, rgba: np.ndarray):
    import mujoco

    kind = mujoco.mjtGeom(model.geom_type[g])
    size = model.geom_size[g]
    if kind == mujoco.mjtGeom.mjGEOM_PLANE:
        half = [size[0] or 5.0, size[1] or 5.0, 0.001]
        return rr.Boxes3D(half_sizes=[half], colors=[rgba])
    if kind == mujoco.mjtGeom.mjGEOM_BOX:
        return rr.Boxes3D(half_sizes=[size], colors=[rgba], fill_mode="solid")
    if kind == mujoco.mjtGeom.mjGEOM_SPHERE:
        return rr.Ellipsoids3D(half_sizes=[[size[0]] * 3], colors=[rgba], fill_mode="solid")
    if kind == mujoco.mjtGeom.mjGEOM_ELLIPSOID:
        return rr.Ellipsoids3D(half_sizes=[size], colors=[rgba], fill_mode="solid")
    if kind == mujoco.mjtGeom.mjGEOM_CAPSULE:
        # Rerun's capsule starts at the origin and runs along +z; MuJoCo's is centred.
        return rr.Capsules3D(lengths=[2 * size[1]], radii=[size[0]], translations=[[0, 0, -size[1]]],
                             colors=[rgba])
    if kind == mujoco.mjtGeom.mjGEOM_CYLINDER:
        return rr.Cylinders3D(lengths=[2 * size[1]], radii=[size[0]], colors=[rgba], fill_mode="solid")
    if kind == mujoco.mjtGeom.mjGEOM_MESH:
        mesh = model.geom_dataid[g]
        v0, nv = model.mesh_vertadr[mesh], model.mesh_vertnum[mesh]
        f0, nf = model.mesh_faceadr[mesh], model.mesh_facenum[mesh]
        return rr.Mesh3D(vertex_positions=model.mesh_vert[v0:v0 + nv],
                         triangle_indices=model.mesh_face[f0:f0 + nf], albedo_factor=rgba)
    return None  # height fields and SDFs are not drawn


def robot_view(name: str, *, eye: Sequence[float], look_at: Sequence[float], origin: str = "world",
               follow: str | None = None) -> rrb.Spatial3DView:
    """A 3D view of ``origin`` whose camera starts at ``eye`` (3,) looking at ``look_at`` (3,), in metres.

    ``follow``: an entity (a body, say ``world/torso``) the camera moves along with, for robots
    that walk out of the picture.
    """
    return rrb.Spatial3DView(origin=origin, name=name, eye_controls=rrb.EyeControls3D(
        position=list(map(float, eye)), look_target=list(map(float, look_at)), eye_up=[0.0, 0.0, 1.0],
        tracking_entity=follow))


def lesson_blueprint(main: rrb.View | rrb.Container, plots: Mapping[str, Sequence[str]] | None = None, *,
                     main_share: float = 2.5) -> rrb.Blueprint:
    """The course's layout: ``main`` (the robot in 3D, a game's screens) beside one column of plots.

    Args:
        main: the view (or container of views) that takes most of the width.
        plots: readable title -> the entity paths it plots together, e.g.
            ``{"position error (m)": ["plots/position_error"]}``. Up to four stack in a column;
            more become tabs of that column.
        main_share: the main view's width against the plots' column (2.5: about 70%).

    The side panels (the entity tree, the selection) start collapsed and the timeline compact:
    the viewer in a notebook is small, and the robot is what a learner came to see.
    """
    panels = [rrb.BlueprintPanel(state="collapsed"), rrb.SelectionPanel(state="collapsed"),
              rrb.TimePanel(state="collapsed")]
    if not plots:
        return rrb.Blueprint(main, *panels)
    views = [rrb.TimeSeriesView(origin="/", contents=list(paths), name=title) for title, paths in plots.items()]
    column = rrb.Vertical(*views) if len(views) <= 4 else rrb.Tabs(*views)
    return rrb.Blueprint(rrb.Horizontal(main, column, column_shares=[main_share, 1.0]), *panels)


class RerunRecorder:
    """Collect a MuJoCo rollout step by step and write it as one Rerun recording.

    Several rollouts of the same model can share one recording, side by side: give each a
    root (``roots=("world/expert", "world/learner")``) and ``spacing``, the offset in metres
    from one copy to the next, and say which one a step belongs to with ``add_step(..., root=)``.
    Each copy keeps its own clock (episodes of different lengths are fine); its scalars are
    ``plots/<last part of the root>/<name>``.

    Args:
        model: the ``mujoco.MjModel`` being simulated; its geoms are logged once per root at construction.
        application_id: the name the Rerun viewer shows for the recording.
        roots: the entity path of each copy (all under the same first part, ``world``).
        spacing: (3,) metres between consecutive copies.

    Attributes:
        recording: the underlying ``rr.RecordingStream``, for logging anything else
            (images, lidar rays, a target marker) with ``recording.set_time(...)`` and ``recording.log(...)``.
            Give such markers names no body has (``world/goal_marker``, not ``world/goal`` when the
            model has a body ``goal``): an entity under a body's path moves with the body, so a marker
            logged in world coordinates there is drawn at twice its offset.
    """

    def __init__(self, model, application_id: str, roots: Sequence[str] = ("world",),
                 spacing: Sequence[float] = (0.0, 0.0, 0.0)):
        if len({root.split("/")[0] for root in roots}) != 1 or len(set(roots)) != len(roots):
            raise ValueError(f"roots must be distinct and share their first part (say world/a, world/b), got {roots}")
        self.model = model
        self.roots = tuple(roots)
        self.recording = new_recording(application_id)
        self._memory = self.recording.memory_recording()  # everything logged is kept here until save()
        for index, root in enumerate(self.roots):
            log_mujoco_geoms(self.recording, model, root)
            if index:
                self.recording.log(root, rr.Transform3D(translation=index * np.asarray(spacing, dtype=float)),
                                   static=True)
        self._times: dict[str, list[float]] = {root: [] for root in self.roots}
        self._positions: dict[str, list[np.ndarray]] = {root: [] for root in self.roots}  # each (nbody, 3)
        self._quaternions: dict[str, list[np.ndarray]] = {root: [] for root in self.roots}  # each (nbody, 4), wxyz
        self._scalars: dict[str, dict[str, list[float]]] = {root: {} for root in self.roots}

    def add_step(self, data, *, root: str | None = None, **scalars: float) -> None:
        """Record the body poses of ``data`` (a ``mujoco.MjData`` after ``mj_step``/``mj_forward``) and scalars.

        ``root``: which copy this step belongs to (the first one by default).
        """
        root = self.roots[0] if root is None else root
        if root not in self._times:
            raise ValueError(f"unknown root {root!r}: this recorder has {self.roots}")
        step = len(self._times[root])
        own = self._scalars[root]
        for name in scalars:
            if name not in own:
                own[name] = [np.nan] * step
        for name, series in own.items():
            series.append(float(scalars.get(name, np.nan)))
        self._times[root].append(float(data.time))
        self._positions[root].append(data.xpos.copy())
        self._quaternions[root].append(data.xquat.copy())

    def __len__(self) -> int:
        return sum(len(times) for times in self._times.values())

    def save(self, path: str | Path, blueprint: rrb.Blueprint | None = None) -> Path:
        """Send the collected steps (one ``send_columns`` per body and per scalar) and write ``path`` (.rrd).

        ``blueprint``: the viewer's layout (:func:`lesson_blueprint`), saved in the same file.
        Call it once, after the rollout: what it writes is everything recorded so far.
        """
        if not len(self):
            raise ValueError("RerunRecorder.save: no steps recorded; call add_step(data) during the rollout first.")
        path = Path(path)
        for root in self.roots:
            if not self._times[root]:
                continue
            times = rr.TimeColumn(TIMELINE, duration=np.asarray(self._times[root]))
            positions = np.stack(self._positions[root])  # (T, nbody, 3)
            quaternions = mujoco_to_rerun_quaternion(np.stack(self._quaternions[root]))
            for body in range(1, self.model.nbody):
                self.recording.send_columns(
                    body_entity(self.model, body, root),
                    indexes=[times],
                    columns=rr.Transform3D.columns(translation=positions[:, body], quaternion=quaternions[:, body]),
                )
            prefix = "plots" if len(self.roots) == 1 else f"plots/{root.split('/')[-1]}"
            log_scalar_series(self.recording, {k: np.asarray(v) for k, v in self._scalars[root].items()},
                              self._times[root], prefix=prefix)
        return save_recording(self.recording, self._memory, path, blueprint)


def save_recording(recording: rr.RecordingStream, memory, path: str | Path,
                   blueprint: rrb.Blueprint | None = None) -> Path:
    """Write what ``memory`` (``recording.memory_recording()``) holds to ``path`` atomically, with ``blueprint``."""
    if blueprint is not None:
        recording.send_blueprint(blueprint)
    return atomic_write_bytes(path, memory.drain_as_bytes())


def log_scalar_series(recording: rr.RecordingStream, series: Mapping[str, np.ndarray],
                      times: np.ndarray | list[float], prefix: str = "plots") -> None:
    """Log named scalar series, each (T,), against ``times`` (T,) seconds, as ``plots/<name>``."""
    index = rr.TimeColumn(TIMELINE, duration=np.asarray(times, dtype=np.float64))
    for name, values in series.items():
        recording.send_columns(f"{prefix}/{name}", indexes=[index],
                               columns=rr.Scalars.columns(scalars=np.asarray(values, dtype=np.float64)))


def log_images(recording: rr.RecordingStream, entity: str, images, times: np.ndarray | list[float],
               jpeg_quality: int | None = None) -> None:
    """Log a sequence of images, each (H, W) or (H, W, 3) uint8, at ``times`` (T,) seconds.

    ``jpeg_quality`` (1-100) compresses each image, which keeps long clips of screens small
    (a 210x160 game screen is about 100 kB raw, a few kB as JPEG); None stores them exactly.
    """
    if len(images) != len(times):
        raise ValueError(f"log_images: {len(images)} images but {len(times)} times")
    for time_s, image in zip(times, images):
        recording.set_time(TIMELINE, duration=float(time_s))
        picture = rr.Image(np.asarray(image))
        recording.log(entity, picture.compress(jpeg_quality) if jpeg_quality else picture)


def show_rrd(path: str | Path, *, width: int | str = "auto", height: int = 480) -> None:
    """Show a saved ``.rrd`` file in an inline Rerun viewer (works offline; see the module docstring).

    The viewer keeps the recording and sends it again whenever its page is shown anew (the
    browser tab reloaded while the kernel runs), so a reloaded notebook still shows it. Once its
    kernel is gone (a restart, the next day), a notebook opened in the course's JupyterLab shows in
    its place a note with the recording's path and how to see it again (run the cell, or
    ``rerun FILE``). Outside a notebook, print how to open the file instead.
    """
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"No Rerun recording at {path}: save one first with RerunRecorder.save(path).")
    try:
        from IPython import get_ipython
    except ImportError:
        get_ipython = lambda: None  # noqa: E731
    shell = get_ipython()
    shown = course_relative(path)
    if shell is None or shell.__class__.__name__ != "ZMQInteractiveShell":
        print(f"Rerun recording saved to {shown}; open it with: rerun {shown} --bind 127.0.0.1")
        return
    from IPython.display import display

    viewer = _recording_viewer_class()(width=width, height=height, rrd=path.read_bytes())
    size_kb = path.stat().st_size / 1e3
    display(viewer, metadata=note_metadata(recording_note(shown, size_kb)))
    print(f"Recording: {shown} ({size_kb:.0f} kB); outside the notebook: rerun {shown} --bind 127.0.0.1")


def course_relative(path: str | Path) -> str:
    """``path`` as a learner reads it: relative to the course's folder when it is inside it, else as it is."""
    path = Path(path)
    try:
        return Path(os.path.abspath(path)).relative_to(REPO_ROOT).as_posix()
    except ValueError:
        return str(path)


def recording_note(shown: str, size_kb: float) -> dict[str, str]:
    """What a saved notebook shows where a Rerun viewer was once its kernel is gone (text and HTML)."""
    again = "run this cell, or outside the notebook"
    command = f"rerun {shown} --bind 127.0.0.1"
    text = (f"Rerun recording {shown} ({size_kb:.0f} kB): its viewer was here while the kernel that drew it ran. "
            f"To see it again, {again}: {command}")
    page = (f'<div class="rlcourse-rerun-note" style="border-left:4px solid #8bc34a;padding:0.4em 0.8em;'
            f'background:rgba(139,195,74,0.08)"><b>Rerun 3D recording</b> <code>{html.escape(shown)}</code> '
            f"({size_kb:.0f} kB). Its viewer was here while the kernel that drew it ran. To see it again, {again}: "
            f"<code>{html.escape(command)}</code></div>")
    return {"text/plain": text, "text/html": page}


def _recording_viewer_class():
    """``rerun_notebook.Viewer`` that sends its recording again each time a page shows it (made on first use)."""
    global _RecordingViewer
    if _RecordingViewer is None:
        import contextlib
        import io

        with contextlib.redirect_stdout(io.StringIO()):  # the asset server's start-up chatter
            import rerun_notebook

        class RecordingViewer(rerun_notebook.Viewer):
            def __init__(self, *, rrd: bytes, **kwargs):
                super().__init__(**kwargs)
                self._rrd = rrd
                self.send_rrd(rrd)  # queued until the first page's viewer says it is ready

            def _on_ready(self) -> None:
                shown_before = self._ready
                super()._on_ready()  # the first time: sends what was queued
                if shown_before:  # a page shown anew (a reload) has an empty viewer: fill it again
                    self.send_rrd(self._rrd)

        _RecordingViewer = RecordingViewer
    return _RecordingViewer


_RecordingViewer = None
