"""An MP4 of a run, rendered after it ends so offscreen rendering never delays the control loop.

During the run only the simulator's qpos is kept (a few hundred bytes per frame); `close()` replays
them through a tracking camera. Offscreen rendering needs `MUJOCO_GL=egl` (or `osmesa`) set before
mujoco is imported; the `robot` command sets it when `--video` is given. Software EGL renders about
3 frames/s at 320x240, so a 60 s run at 25 fps takes several minutes to write.
"""

from __future__ import annotations

import logging
from pathlib import Path
from typing import Any

import numpy as np

logger = logging.getLogger(__name__)


class VideoWriter:
    """Captures qpos every `control_rate / fps` ticks; renders and writes on `close()`."""

    def __init__(
        self, path: str, env: Any, config: Any, width: int = 320, height: int = 240
    ) -> None:
        self.path = Path(path)
        self.env = env
        self.every = max(1, round(1.0 / (config.control_dt * config.video_fps)))
        self.fps = config.video_fps
        self.width, self.height = width, height
        self._frames: list[np.ndarray] = []

    def maybe_capture(self, index: int) -> None:
        if index % self.every == 0:
            self._frames.append(self.env.data.qpos.copy())

    def close(self) -> None:
        if not self._frames:
            return
        import imageio.v2 as imageio
        import mujoco

        model = self.env.model
        data = mujoco.MjData(model)
        renderer = mujoco.Renderer(model, self.height, self.width)
        camera = mujoco.MjvCamera()
        camera.type = mujoco.mjtCamera.mjCAMERA_TRACKING
        camera.trackbodyid = model.body("trunk").id
        camera.distance, camera.elevation, camera.azimuth = 1.6, -20.0, 135.0
        self.path.parent.mkdir(parents=True, exist_ok=True)
        logger.info("rendering %d frames to %s", len(self._frames), self.path)
        with imageio.get_writer(str(self.path), fps=self.fps, macro_block_size=8) as writer:
            for qpos in self._frames:
                data.qpos[:] = qpos
                mujoco.mj_forward(model, data)
                renderer.update_scene(data, camera)
                writer.append_data(renderer.render())
        renderer.close()
        self._frames.clear()
