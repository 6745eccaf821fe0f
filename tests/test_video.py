import gymnasium as gym
import mujoco
import numpy as np
import pytest

import rlcourse
from rlcourse.video import MujocoFrames, rollout_frames, save_video

BALL_XML = """<mujoco><visual><global offwidth="64" offheight="48"/></visual><worldbody>
<light pos="0 0 3" castshadow="true"/><geom type="plane" size="1 1 .1"/>
<body pos="0 0 .5"><freejoint/><geom type="sphere" size=".1" rgba="1 0 0 1"/></body></worldbody></mujoco>"""


def test_mujoco_frames_follow_the_simulation_and_leave_the_model_alone():
    model = mujoco.MjModel.from_xml_string(BALL_XML)
    data = mujoco.MjData(model)
    with MujocoFrames(model, height=48, width=64) as video:
        for _ in range(3):
            for _ in range(50):
                mujoco.mj_step(model, data)
            video.capture(data)
    assert len(video.frames) == 3
    assert all(f.shape == (48, 64, 3) and f.dtype == np.uint8 for f in video.frames)
    assert not np.array_equal(video.frames[0], video.frames[-1])  # the ball fell
    assert model.light_castshadow[0] == 1  # shadows were turned off on a copy only


def test_rollout_frames_of_a_gymnasium_env_are_repeatable():
    env = gym.make("InvertedPendulum-v5", render_mode="rgb_array", width=64, height=48)
    a = rollout_frames(env, max_steps=20, seed=3)
    b = rollout_frames(env, max_steps=20, seed=3)
    assert 2 <= len(a) <= 21 and a[0].shape == (48, 64, 3)
    assert all(np.array_equal(x, y) for x, y in zip(a, b))


def test_rollout_frames_needs_rgb_array():
    with pytest.raises(ValueError, match="render_mode='rgb_array'"):
        rollout_frames(gym.make("InvertedPendulum-v5"), max_steps=2)


def test_show_video_rejects_frames_that_are_not_images():
    with pytest.raises(ValueError, match="no frames"):
        rlcourse.show_video([])
    with pytest.raises(ValueError, match=r"\(height, width, 3\) uint8"):
        rlcourse.show_video([np.zeros((4, 4), np.float32)])


def test_a_short_clip_is_small(tmp_path):
    frames = [np.full((240, 320, 3), 40, np.uint8) for _ in range(60)]
    for i, frame in enumerate(frames):  # a moving square
        frame[100:140, 5 * i:5 * i + 40] = (200, 50, 50)
    path = save_video(frames, tmp_path / "clip.mp4", fps=30)
    assert 0 < path.stat().st_size < 150_000


def test_a_failed_save_leaves_the_good_video_in_place(tmp_path):
    good = [np.full((48, 64, 3), 10 * i, np.uint8) for i in range(20)]
    path = save_video(good, tmp_path / "clip.mp4", fps=10)
    size = path.stat().st_size
    mixed = good[:5] + [np.zeros((32, 32, 3), np.uint8)]
    with pytest.raises(ValueError, match="frame 5 has shape"):
        save_video(mixed, path)
    with pytest.raises(ValueError, match="alpha channel"):
        save_video([np.zeros((48, 64, 4), np.uint8)] * 3, path)
    assert path.stat().st_size == size
    assert [p.name for p in tmp_path.iterdir()] == ["clip.mp4"]  # no temporary file left


def test_a_save_that_fails_inside_ffmpeg_leaves_the_old_file(tmp_path, monkeypatch):
    import mediapy

    path = save_video([np.zeros((48, 64, 3), np.uint8)] * 5, tmp_path / "clip.mp4")
    before = path.read_bytes()

    def half_written(tmp, frames, fps):
        tmp.write_bytes(b"261 bytes of a broken video")
        raise RuntimeError("ffmpeg failed")

    monkeypatch.setattr(mediapy, "write_video", half_written)
    with pytest.raises(RuntimeError):
        save_video([np.zeros((48, 64, 3), np.uint8)] * 5, path)
    assert path.read_bytes() == before
    assert [p.name for p in tmp_path.iterdir()] == ["clip.mp4"]


def test_a_row_of_videos_wraps_to_the_notebooks_width(monkeypatch):
    import mediapy

    from rlcourse import video

    seen = {}
    monkeypatch.setattr(mediapy, "show_videos", lambda clips, **kwargs: seen.update(kwargs, n=len(clips)))
    clip = [np.zeros((240, 327, 3), np.uint8)] * 2  # lesson 05's four clips: 1308 px in one row
    rlcourse.show_videos({f"clip {i}": clip for i in range(4)})
    assert seen["n"] == 4 and seen["columns"] * (327 + 8) <= video.ROW_WIDTH_PX and seen["columns"] == 2
    rlcourse.show_videos({"a": clip, "b": clip})
    assert seen["columns"] == 2
    rlcourse.show_videos({"wide": [np.zeros((10, 1200, 3), np.uint8)]})
    assert seen["columns"] == 1


def test_small_frames_are_shown_enlarged_nearest_neighbour(monkeypatch):
    # Pong's 210x160 screens were shown at their own size (issue 45): twice as large, each pixel a 2x2 block
    import mediapy

    from rlcourse import video

    assert video.display_scale((210, 160, 3)) == 2 and video.display_scale((80, 80, 3)) == 6
    assert video.display_scale((240, 320, 3)) == 1 and video.display_scale((480, 640, 3)) == 1
    frame = np.random.default_rng(0).integers(0, 255, (210, 160, 3), dtype=np.uint8)
    shown = {}
    monkeypatch.setattr(mediapy, "show_video", lambda frames, **kwargs: shown.update(video=frames))
    monkeypatch.setattr(mediapy, "show_videos", lambda clips, **kwargs: shown.update(videos=clips, **kwargs))
    monkeypatch.setattr(mediapy, "show_image", lambda image, **kwargs: shown.update(image=image))
    rlcourse.show_video([frame, frame])
    big = shown["video"][0]
    assert big.shape == (420, 320, 3) and np.array_equal(big[::2, ::2], frame) and np.array_equal(big[1::2, 1::2], frame)
    rlcourse.show_videos({"before": [frame], "after": [frame]})
    assert shown["videos"]["before"][0].shape == (420, 320, 3) and shown["columns"] == 2
    video.show_image(frame)
    assert shown["image"].shape == (420, 320, 3)
    rlcourse.show_video([frame], width=160)  # a width asked for: the frames as they are
    assert shown["video"][0].shape == (210, 160, 3)
