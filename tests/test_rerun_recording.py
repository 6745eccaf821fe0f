import mujoco
import numpy as np
import pytest

from rlcourse.rerun_recording import RerunRecorder, mujoco_to_rerun_quaternion

PENDULUM_XML = """<mujoco><worldbody><geom name="floor" type="plane" size="1 1 .1"/>
<body name="pole" pos="0 0 1"><joint type="hinge" axis="0 1 0"/>
<geom name="rod" type="capsule" fromto="0 0 0 0 0 -.5" size=".02"/>
<geom name="bob" type="sphere" pos="0 0 -.5" size=".05"/>
<geom name="tag" type="box" size=".01 .01 .01" pos=".1 0 0"/>
<geom name="can" type="cylinder" size=".02 .03" pos="-.1 0 0"/></body></worldbody></mujoco>"""


def test_quaternion_order_is_converted():
    assert mujoco_to_rerun_quaternion(np.array([1.0, 2, 3, 4])).tolist() == [2, 3, 4, 1]
    assert mujoco_to_rerun_quaternion(np.zeros((5, 3, 4))).shape == (5, 3, 4)


def test_a_rollout_is_saved_as_an_rrd_file_with_poses_and_scalars(tmp_path):
    import shutil
    import subprocess

    model = mujoco.MjModel.from_xml_string(PENDULUM_XML)
    data = mujoco.MjData(model)
    data.qpos[0] = 1.0
    recorder = RerunRecorder(model, "test")
    for _ in range(200):
        mujoco.mj_step(model, data)
        recorder.add_step(data, angle=data.qpos[0])
    path = recorder.save(tmp_path / "pendulum.rrd")
    assert len(recorder) == 200
    assert 1_000 < path.stat().st_size < 200_000
    rerun = shutil.which("rerun")
    if rerun:  # the CLI that ships with rerun-sdk can list what the file holds
        listing = subprocess.run([rerun, "rrd", "print", str(path)], capture_output=True, text=True, timeout=60).stdout
        assert "/world/pole " in listing and "with 200 rows" in listing
        for entity in ("/world/pole/rod", "/world/pole/bob", "/world/pole/tag", "/world/pole/can", "/plots/angle"):
            assert entity in listing


def test_copies_side_by_side_share_one_recording(tmp_path):
    import shutil
    import subprocess

    model = mujoco.MjModel.from_xml_string(PENDULUM_XML)
    recorder = RerunRecorder(model, "race", roots=("world/a", "world/b"), spacing=(0.0, 2.0, 0.0))
    for root, steps in (("world/a", 50), ("world/b", 30)):  # episodes of different lengths
        data = mujoco.MjData(model)
        for _ in range(steps):
            mujoco.mj_step(model, data)
            recorder.add_step(data, root=root, angle=data.qpos[0])
    assert len(recorder) == 80
    path = recorder.save(tmp_path / "race.rrd")
    rerun = shutil.which("rerun")
    if rerun:
        listing = subprocess.run([rerun, "rrd", "print", str(path)], capture_output=True, text=True, timeout=60).stdout
        for entity in ("/world/a/pole/bob", "/world/b/pole/bob", "/plots/a/angle", "/plots/b/angle"):
            assert entity in listing
        assert "with 50 rows" in listing and "with 30 rows" in listing
    with pytest.raises(ValueError, match="unknown root"):
        recorder.add_step(mujoco.MjData(model), root="world/c")
    with pytest.raises(ValueError, match="share their first part"):
        RerunRecorder(model, "bad", roots=("world/a", "other/b"))


def test_saving_an_empty_recording_is_a_clear_error(tmp_path):
    model = mujoco.MjModel.from_xml_string(PENDULUM_XML)
    with pytest.raises(ValueError, match="no steps recorded"):
        RerunRecorder(model, "empty").save(tmp_path / "x.rrd")


def test_show_rrd_outside_a_notebook_says_how_to_open_the_file(tmp_path, capsys):
    from rlcourse.rerun_recording import show_rrd

    with pytest.raises(FileNotFoundError, match="No Rerun recording"):
        show_rrd(tmp_path / "missing.rrd")
    (tmp_path / "a.rrd").write_bytes(b"x")
    show_rrd(tmp_path / "a.rrd")
    assert "--bind 127.0.0.1" in capsys.readouterr().out


def test_images_are_logged_on_the_timeline_and_compress(tmp_path):
    from rlcourse.rerun_recording import log_images, new_recording

    rng = np.random.default_rng(0)
    smooth = np.linspace(0, 255, 210 * 160 * 3).reshape(210, 160, 3)
    frames = [(smooth + rng.normal(0, 8, smooth.shape)).clip(0, 255).astype(np.uint8) for _ in range(10)]
    sizes = {}
    for quality in (None, 80):
        recording = new_recording("images")
        memory = recording.memory_recording()
        log_images(recording, "game/screen", frames, np.arange(10) / 30, jpeg_quality=quality)
        sizes[quality] = len(memory.drain_as_bytes())
    assert sizes[80] < sizes[None] / 5
    with pytest.raises(ValueError, match="10 images but 3 times"):
        log_images(new_recording("x"), "a", frames, [0, 1, 2])


def test_a_blueprint_is_saved_in_the_recording(tmp_path):
    import shutil
    import subprocess

    import rlcourse

    model = mujoco.MjModel.from_xml_string(PENDULUM_XML)
    data = mujoco.MjData(model)
    recorder = RerunRecorder(model, "framed")
    for _ in range(20):
        mujoco.mj_step(model, data)
        recorder.add_step(data, angle=data.qpos[0], speed=data.qvel[0])
    blueprint = rlcourse.lesson_blueprint(
        rlcourse.robot_view("the pendulum", eye=[0, -2, 1], look_at=[0, 0, 0.8]),
        {"angle (rad)": ["plots/angle"], "speed (rad/s)": ["plots/speed"]})
    path = recorder.save(tmp_path / "framed.rrd", blueprint)
    rerun = shutil.which("rerun")
    if not rerun:
        pytest.skip("the rerun CLI (rerun-sdk) is not on PATH")
    listing = subprocess.run([rerun, "rrd", "print", "--verbose", str(path)], capture_output=True, text=True,
                             timeout=60).stdout
    assert "Blueprint" in listing and "/world/pole/bob" in listing
    assert "EyeControls3D" in listing and "ContainerBlueprint" in listing


def test_many_plot_groups_become_tabs():
    import rerun.blueprint as rrb

    from rlcourse.rerun_recording import lesson_blueprint, robot_view

    view = robot_view("x", eye=[1, 1, 1], look_at=[0, 0, 0])
    few = lesson_blueprint(view, {f"p{i}": [f"plots/p{i}"] for i in range(2)})
    many = lesson_blueprint(view, {f"p{i}": [f"plots/p{i}"] for i in range(6)})
    assert isinstance(few.root_container.contents[1], rrb.Vertical)
    assert isinstance(many.root_container.contents[1], rrb.Tabs)
    assert isinstance(lesson_blueprint(view).root_container, rrb.Container)  # the view alone


def test_the_viewer_sends_its_recording_again_when_a_page_shows_it_anew():
    from rlcourse.rerun_recording import _recording_viewer_class

    viewer = _recording_viewer_class()(width=100, height=100, rrd=b"recording bytes")
    sent = []
    viewer.comm = None  # no front end here: catch what would go to it

    def capture(content, buffers=None):
        sent.append((content["type"], buffers))

    import anywidget

    original = anywidget.AnyWidget.send
    anywidget.AnyWidget.send = lambda self, content, buffers=None: capture(content, buffers)
    try:
        viewer._on_ready()  # the first page: the queued recording goes out
        viewer._on_ready()  # the page reloaded, its viewer empty: the recording goes out again
    finally:
        anywidget.AnyWidget.send = original
    assert sent == [("rrd", [b"recording bytes"]), ("rrd", [b"recording bytes"])]
