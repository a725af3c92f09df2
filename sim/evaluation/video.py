"""Offscreen video of a trial (MuJoCo renderer; needs EGL or OSMesa, chosen by MUJOCO_GL)."""

from __future__ import annotations

import os
import sys
from pathlib import Path


class VideoUnavailable(RuntimeError):
    """Offscreen rendering cannot start on this machine."""


def prepare_gl() -> None:
    """Pick a headless GL backend (osmesa unless the user chose). MuJoCo reads MUJOCO_GL once, when
    it is first imported, so a command must call this before anything imports mujoco."""
    if "mujoco" in sys.modules and "MUJOCO_GL" not in os.environ:
        raise VideoUnavailable(
            "mujoco was imported before a GL backend was chosen; call prepare_gl() first "
            "or set MUJOCO_GL=osmesa (or egl) in the environment"
        )
    os.environ.setdefault("MUJOCO_GL", "osmesa")
    if os.environ["MUJOCO_GL"] == "osmesa":
        os.environ.setdefault("PYOPENGL_PLATFORM", "osmesa")


class VideoRecorder:
    """Collect frames every `every` ticks from an env's tracking camera; `save(path)` writes an mp4."""

    def __init__(self, env, width: int = 640, height: int = 360, every: int = 2) -> None:
        import mujoco

        try:
            self._renderer = mujoco.Renderer(env.model, height=height, width=width)
        except Exception as exc:  # GL context errors come as several exception types
            raise VideoUnavailable(
                f"offscreen rendering failed with MUJOCO_GL={os.environ.get('MUJOCO_GL')!r}: {exc}. "
                "Install libosmesa6 (MUJOCO_GL=osmesa) or libegl1 (MUJOCO_GL=egl)."
            ) from exc
        self._every = every
        self._frames: list = []
        self.fps = round(1.0 / (env.config.control_dt * every))

    def __call__(self, env, obs) -> None:
        if obs.tick % self._every == 0:
            self._renderer.update_scene(env.data, camera="tracking")
            self._frames.append(self._renderer.render().copy())

    def save(self, path: str | Path) -> Path:
        import imageio.v2 as imageio

        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        imageio.mimwrite(path, self._frames, fps=self.fps, macro_block_size=1)
        self._renderer.close()
        return path
