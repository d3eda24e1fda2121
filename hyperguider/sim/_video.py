"""Offscreen video of a replay: MuJoCo's Renderer (it needs an EGL, OSMesa or GLFW context)
and imageio's MP4 writer. Where either is missing the replay runs on and says so in one
line."""

from __future__ import annotations

VIDEO_FPS = 30


class Video:
    """Offscreen frames to an MP4, or a note saying why there are none."""

    def __init__(self, mujoco, model, path) -> None:
        self.path, self.frames, self.renderer, self.note = path, [], None, None
        try:
            import imageio.v2 as imageio

            self.imageio = imageio
            self.renderer = mujoco.Renderer(model, height=480, width=640)
        except Exception as exc:  # no EGL/OSMesa/GLFW context, no imageio
            self.note = f"no video: no offscreen renderer here ({type(exc).__name__}: {exc})"
            self.note = self.note.splitlines()[0]
        self.camera = mujoco.MjvCamera()
        self.camera.type = mujoco.mjtCamera.mjCAMERA_TRACKING
        self.camera.distance, self.camera.elevation, self.camera.azimuth = 2.0, -20.0, 120.0

    def grab(self, data, trunk_body: int) -> None:
        if self.renderer is None:
            return
        self.camera.trackbodyid = trunk_body
        self.renderer.update_scene(data, camera=self.camera)
        self.frames.append(self.renderer.render().copy())

    def close(self) -> str | None:
        if self.renderer is None:
            return self.note
        self.renderer.close()
        try:
            self.imageio.mimwrite(self.path, self.frames, fps=VIDEO_FPS)
        except Exception as exc:  # no ffmpeg plugin
            return f"no video: cannot write {self.path} ({type(exc).__name__}: {exc})".splitlines()[
                0
            ]
        return None
