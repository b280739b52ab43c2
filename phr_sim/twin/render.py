"""Headless pictures of the twin: an MP4 of a replay (:class:`VideoRecorder`, a
:class:`phr_sim.twin.loop.Recorder`) and single stills (:func:`still`).

Frames are rendered offscreen with :class:`mujoco.Renderer` (set ``MUJOCO_GL=egl``, or ``osmesa``
without a GPU), from a camera that tracks the trunk. The simulated time and a caption (the
current stage, :func:`gait_label`) are drawn on each frame with Pillow; the frames are encoded
to H.264 by imageio-ffmpeg's bundled ffmpeg (preset ``veryfast``: half the encoding time and a
smaller file than the default at the same quality). A video samples the replay's 100 Hz frames at
``fps`` of *simulated* time, so it plays in real time.
"""

from __future__ import annotations

import functools
import math
import os
import time
from pathlib import Path
from typing import Callable

import mujoco
import numpy as np

from phr_sim.errors import ParameterError, RecordError
from phr_sim.gait.layout import GaitLayout
from phr_sim.outputs import check_writable
from phr_sim.twin.twin import Twin

#: Default picture size (pixels) and frame rate (frames per simulated second).
WIDTH, HEIGHT, FPS = 640, 480, 30.0

#: The camera: distance from the trunk (m), elevation and azimuth (degrees).
CAMERA = (2.8, -25.0, 135.0)

_GL_HINT = "set MUJOCO_GL=egl (GPU) or MUJOCO_GL=osmesa (software) for headless rendering"


def gait_label(layout: GaitLayout) -> Callable[[float], str]:
    """A caption for time ``t`` of :func:`phr_sim.gait.layout.gait_program`: the step and the
    actions under way (``step 2: thigh_swing + thigh_push``), or ``hold`` between them."""

    def label(t: float) -> str:
        k = int(t // layout.step_s)
        tau = t - k * layout.step_s
        active = [name for name, (a, b) in layout.windows.items() if a - 1e-9 <= tau < b - 1e-9]
        return f"step {k + 1}: " + (" + ".join(active) if active else "hold")

    return label


def _check_path(path: str | os.PathLike, suffix: str) -> Path:
    """``path`` ends in ``suffix`` and can be written (:func:`phr_sim.outputs.check_writable`)."""
    p = Path(path)
    if p.suffix.lower() != suffix:
        raise ParameterError(f"{p} must end in {suffix}", value=p.suffix or "no suffix", allowed=suffix)
    return check_writable(p)


def make_renderer(model: mujoco.MjModel, width: int, height: int, *, fast: bool = False) -> mujoco.Renderer:
    """An offscreen renderer for ``model`` (its offscreen buffer grown to the picture if needed;
    ``fast``: no multisampling); :class:`RecordError` when no OpenGL context can be made."""
    vis = model.vis.global_
    vis.offwidth, vis.offheight = max(int(vis.offwidth), width), max(int(vis.offheight), height)
    if fast:
        model.vis.quality.offsamples = 0
    try:
        return mujoco.Renderer(model, height=height, width=width)
    except Exception as exc:  # mujoco raises several kinds (RuntimeError, FatalError, ImportError in PyOpenGL)
        raise RecordError(f"cannot render headless: {exc}", value=os.environ.get("MUJOCO_GL", "unset"),
                          hint=_GL_HINT) from None


def check_gl() -> None:
    """:class:`RecordError` now, before any work, when this process cannot render offscreen."""
    make_renderer(mujoco.MjModel.from_xml_string("<mujoco/>"), 64, 48).close()


def tracking_camera(twin: Twin) -> mujoco.MjvCamera:
    cam = mujoco.MjvCamera()
    cam.type = mujoco.mjtCamera.mjCAMERA_TRACKING
    cam.trackbodyid = mujoco.mj_name2id(twin.model, mujoco.mjtObj.mjOBJ_BODY, "trunk")
    cam.distance, cam.elevation, cam.azimuth = CAMERA
    return cam


@functools.lru_cache(maxsize=4)
def _font(size: int):
    """Pillow's default font at ``size`` pixels, loaded once."""
    from PIL import ImageFont

    try:
        return ImageFont.load_default(size=size)
    except TypeError:  # Pillow < 10.1 has one bitmap size
        return ImageFont.load_default()


def _caption(image: np.ndarray, lines: list[str]) -> np.ndarray:
    """``image`` with ``lines`` written top left, white on a dark band (drawn on the band alone:
    a tenth of the picture's conversions)."""
    from PIL import Image, ImageDraw

    size = max(12, image.shape[0] // 30)
    font = _font(size)
    band_h = min(image.shape[0], int(1.4 * size * len(lines)) + 9)
    band = Image.new("RGB", (image.shape[1], band_h), (20, 20, 20))
    draw = ImageDraw.Draw(band)
    for i, text in enumerate(lines):
        draw.text((8, 4 + int(1.4 * size * i)), text, fill=(255, 255, 255), font=font)
    out = image.copy()
    out[:band_h] = np.asarray(band)
    return out


def render_state(renderer: mujoco.Renderer, twin: Twin, cam: mujoco.MjvCamera, *, fast: bool) -> np.ndarray:
    """The picture of ``twin``'s current state; ``fast`` leaves out shadows and reflections (a
    software renderer spends most of a frame on them: 200 ms against 21 ms at 640x480)."""
    twin.forward()
    renderer.update_scene(twin.data, camera=cam)
    if fast:
        renderer.scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = False
        renderer.scene.flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = False
    return renderer.render()


class VideoRecorder:
    """Renders a replay to an MP4 file, ``fps`` frames per simulated second (without shadows,
    reflections and multisampling, which cost a software renderer ten times the frame).

    ``label(t)`` captions each frame (e.g. :func:`gait_label`; it may be set until the first
    frame, when the layout is known only after the checks); the time is always shown. The
    path and the OpenGL context are checked on construction (:class:`RecordError`), so a bad
    ``--video`` fails before the work. Call :meth:`close` (or use ``with``) to finish the file;
    ``frames`` counts what was written, ``render_s`` the wall time spent rendering and encoding.
    ``also(t, image)``, when set, receives every frame too (e.g. ``RerunLog.image``: the video's
    frames in the Rerun recording).
    """

    def __init__(self, path: str | os.PathLike, *, width: int = WIDTH, height: int = HEIGHT, fps: float = FPS,
                 label: Callable[[float], str] | None = None):
        if not (16 <= width <= 4096 and 16 <= height <= 4096 and width % 16 == 0 and height % 16 == 0):
            raise ParameterError("video size out of range", value=(width, height), allowed="multiples of 16, 16 to 4096")
        if not (math.isfinite(fps) and 1.0 <= fps <= 100.0):
            raise ParameterError("video frame rate out of range", value=fps, allowed="1 to 100 frames per simulated second")
        self.path = _check_path(path, ".mp4")
        check_gl()
        self.width, self.height, self.fps, self.label = width, height, float(fps), label
        self.also: Callable[[float, np.ndarray], None] | None = None
        self.frames = 0
        self.render_s = 0.0
        self._renderer = None
        self._camera = None
        self._writer = None
        self._next_t = 0.0

    def frame(self, t, twin, pneumatics, prediction) -> None:
        """Render ``twin`` when ``t`` reaches the next video frame's time."""
        if t < self._next_t - 1e-9:
            return
        t0 = time.perf_counter()
        if self._renderer is None:
            self._renderer = make_renderer(twin.model, self.width, self.height, fast=True)
            self._camera = tracking_camera(twin)
            self._writer = self._open()
        lines = [f"t = {t:6.2f} s"] + ([self.label(t)] if self.label is not None else [])
        image = _caption(render_state(self._renderer, twin, self._camera, fast=True), lines)
        try:
            self._writer.send(np.ascontiguousarray(image))
        except (OSError, RuntimeError) as exc:
            raise RecordError(f"cannot write {self.path}: {exc}") from None
        if self.also is not None:
            self.also(t, image)
        self.frames += 1
        self._next_t = self.frames / self.fps
        self.render_s += time.perf_counter() - t0

    def _open(self):
        import imageio_ffmpeg

        writer = imageio_ffmpeg.write_frames(str(self.path), (self.width, self.height), fps=self.fps, codec="libx264",
                                             pix_fmt_out="yuv420p", quality=5, macro_block_size=16,
                                             ffmpeg_log_level="error", output_params=["-preset", "veryfast"])
        writer.send(None)  # start ffmpeg
        return writer

    def close(self) -> None:
        """Finish the file (ffmpeg writes its index) and free the renderer."""
        if self._writer is not None:
            self._writer.close()
            self._writer = None
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None

    def __enter__(self) -> "VideoRecorder":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def still(twin: Twin, path: str | os.PathLike, *, width: int = WIDTH, height: int = HEIGHT,
          caption: str = "") -> Path:
    """Write a PNG (256 colours, a third of the size) of ``twin``'s current state from the
    trunk-tracking camera, shadows and reflections on; returns the path."""
    from PIL import Image

    p = _check_path(path, ".png")
    renderer = make_renderer(twin.model, width, height)
    try:
        image = render_state(renderer, twin, tracking_camera(twin), fast=False)
    finally:
        renderer.close()
    if caption:
        image = _caption(image, [caption])
    try:
        Image.fromarray(image).quantize(256, method=Image.Quantize.FASTOCTREE).save(p, optimize=True)
    except OSError as exc:
        raise RecordError(f"cannot write {p}", hint=exc.strerror or str(exc)) from None
    return p
