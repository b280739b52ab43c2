"""Headless pictures: a replay's MP4 decodes to the frames and size asked for, stills are PNGs of
the right size, captions name the gait's actions, and bad paths fail before any work."""

import math

import imageio_ffmpeg
import numpy as np
import pytest
from PIL import Image

from phr_sim.errors import ParameterError, RecordError
from phr_sim.gait.layout import gait_layout
from phr_sim.optimal.stages import optimise_gait
from phr_sim.params import DEFAULT
from phr_sim.twin import render, walk
from phr_sim.twin.twin import Twin


@pytest.fixture(scope="module")
def gait():
    results = optimise_gait(DEFAULT)
    return results, gait_layout(results, params=DEFAULT)


def test_video_decodes_to_the_frames_and_size(gait, tmp_path):
    """One step at 320x240, 30 fps: one frame per 1/30 s of simulated time from t = 0, all decoded,
    and the picture changes as the robot moves."""
    results, layout = gait
    path = tmp_path / "step.mp4"
    with render.VideoRecorder(path, width=320, height=240, label=render.gait_label(layout)) as video:
        walk.gait_replay(results, 1, params=DEFAULT, layout=layout, recorder=video)
    reader = imageio_ffmpeg.read_frames(str(path))
    meta = next(reader)
    frames = [np.frombuffer(f, np.uint8).reshape(240, 320, 3) for f in reader]
    assert meta["size"] == (320, 240)
    assert len(frames) == video.frames == math.floor(layout.step_s * 30 + 1e-9) + 1
    assert np.mean(np.abs(frames[0].astype(int) - frames[-1].astype(int))) > 1.0


def test_gait_label_names_the_actions(gait):
    """The caption of an instant inside the push names it and the step; the first instant is the lift."""
    _, layout = gait
    a, b = layout.windows["thigh_push"]
    label = render.gait_label(layout)
    assert "thigh_push" in label(layout.step_s + 0.5 * (a + b)) and label(layout.step_s + 0.5 * (a + b)).startswith("step 2")
    assert label(0.0) == "step 1: shank_lift"


def test_still_is_a_png_of_the_size(tmp_path):
    path = render.still(Twin(), tmp_path / "home.png", width=320, height=240, caption="home")
    with Image.open(path) as image:
        assert image.size == (320, 240)


def test_bad_paths_fail_first(tmp_path):
    """A missing folder is a RecordError, a wrong suffix a ParameterError, both before rendering."""
    with pytest.raises(RecordError, match="does not exist"):
        render.VideoRecorder(tmp_path / "missing" / "x.mp4")
    with pytest.raises(ParameterError, match="must end in .mp4"):
        render.VideoRecorder(tmp_path / "x.avi")


def test_video_frames_also_go_into_the_rerun_recording(gait, tmp_path):
    """``also``: each frame the MP4 gets is logged on ``camera/video`` of the Rerun file at the
    time it was rendered, the first 10 ms record frame at or after its video time (``--video-in-rrd``)."""
    import rerun

    from phr_sim.records import RerunLog

    results, layout = gait
    with RerunLog(tmp_path / "step.rrd") as rrd, render.VideoRecorder(tmp_path / "step.mp4", width=320, height=240) as video:
        video.also = rrd.image
        walk.gait_replay(results, 1, params=DEFAULT, layout=layout, recorder=video)
    rows = []
    for ch in rerun.chunk.RrdReader(str(tmp_path / "step.rrd")).stream():
        if ch.entity_path == "/camera/video":
            d = ch.to_record_batch().to_pydict()
            rows += [t.total_seconds() for t in d["sim_time"] if t is not None]
    assert len(rows) == video.frames
    assert all(0.0 <= t - k / video.fps < 0.01 + 1e-9 for k, t in enumerate(sorted(rows)))
