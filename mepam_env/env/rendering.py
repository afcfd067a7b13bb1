"""Render modes of MEPaM-Haptic (Gymnasium's conventions, as its MuJoCo envs have them).

=================  ================================================================
``render_mode``    ``render()`` returns
=================  ================================================================
``None``           nothing (``render()`` returns None)
``"rgb_array"``    the current frame, uint8 (H, W, 3), of ``camera_name``
``"depth_array"``  the current depth, float32 (H, W) in m
``"rgb_array_list"`` the frames taken since the last ``render()``/``reset()``: one
                   every ``render_every`` control steps (and one at reset), so a
                   video at ``metadata["render_fps"] = control_hz / render_every``
                   (50 by default) plays in real time. This is the mode for
                   ``gymnasium.wrappers.RecordVideo``: it records without rendering
                   every 1 ms step.
``"human"``        a MuJoCo viewer window, synced every ``render_every`` steps;
                   needs a display (``DISPLAY`` or ``WAYLAND_DISPLAY``), else the
                   constructor raises one clear ``ValueError``
=================  ================================================================

``camera_name``: ``"overview"`` (default, the whole device and the hand) or
``"leg_camera"`` (the camera under the device that the estimator uses; the hand
hidden).
"""

from __future__ import annotations

import os

import numpy as np

def has_display() -> bool:
    """True when a window can be opened (``DISPLAY`` or ``WAYLAND_DISPLAY`` set)."""
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


RENDER_MODES = ("rgb_array", "depth_array", "rgb_array_list", "human")
"""Every mode the env implements; ``metadata["render_modes"]`` lists ``"human"`` only where a display
exists (so checkers that try each listed mode run headless)."""
AVAILABLE_RENDER_MODES = RENDER_MODES if has_display() else RENDER_MODES[:-1]
CAMERA_NAMES = ("overview", "leg_camera")


def check_render_args(render_mode, camera_name: str, render_every: int, render_size) -> None:
    """Validate the render arguments (ValueError naming the argument)."""
    if render_mode is not None and render_mode not in RENDER_MODES:
        raise ValueError(f"render_mode must be None or one of {RENDER_MODES}, got {render_mode!r}")
    if camera_name not in CAMERA_NAMES:
        raise ValueError(f"camera_name must be one of {CAMERA_NAMES}, got {camera_name!r}")
    if isinstance(render_every, bool) or not isinstance(render_every, (int, np.integer)) or render_every < 1:
        raise ValueError(f"render_every must be an integer >= 1 (control steps per frame), got {render_every!r}")
    if render_mode == "human" and not has_display():
        raise ValueError("render_mode='human' needs a display (DISPLAY is not set); use 'rgb_array' or "
                         "'rgb_array_list' to get frames headless")


class Renderer:
    """Frames of one env's simulator for its render mode (see the module table)."""

    def __init__(self, sim, render_mode, camera_name: str, render_every: int, size: tuple[int, int]) -> None:
        self.sim, self.mode, self.camera_name = sim, render_mode, camera_name
        self.every, self.size = int(render_every), size
        self.frames: list[np.ndarray] = []
        self._viewer = None

    def frame(self, camera: str | None = None, depth: bool = False) -> np.ndarray:
        cam = camera or self.camera_name
        return self.sim.render(cam, *self.size, show_hand=cam != "leg_camera", depth=depth)

    def on_reset(self) -> None:
        if self.mode == "rgb_array_list":
            self.frames = [self.frame()]

    def on_step(self, step_index: int) -> None:
        if step_index % self.every:
            return
        if self.mode == "rgb_array_list":
            self.frames.append(self.frame())
        elif self.mode == "human":
            self._sync_viewer()

    def render(self, camera: str | None = None):
        if self.mode == "rgb_array_list":
            out, self.frames = self.frames, []
            return out
        if self.mode == "depth_array":
            return self.frame(camera, depth=True)
        if self.mode == "human":
            self._sync_viewer()
            return None
        if self.mode == "rgb_array" or camera is not None:
            return self.frame(camera)
        return None

    def _sync_viewer(self) -> None:
        if self._viewer is None:
            import mujoco.viewer  # only with a display: the viewer module loads GLFW

            self._viewer = mujoco.viewer.launch_passive(self.sim.model, self.sim.data)
        self._viewer.sync()

    def close(self) -> None:
        if self._viewer is not None:
            self._viewer.close()
            self._viewer = None
