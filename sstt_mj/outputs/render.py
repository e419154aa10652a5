"""Offscreen video of a run folder on the MuJoCo rig (``sstt render``).

What is drawn
    The experimental floors ``1..i`` and the controlled mass of the run's configuration
    (the model of :func:`sstt_mj.experimental.mujoco_rig.build_spec` in ``assets/mjcf/scene.xml``'s lab:
    floor plane, light, camera ``side``). The computational floors ``i+1..n`` are not in
    the MuJoCo model and are not drawn.
Scales
    Story drifts (``diff`` of the recorded floor displacements ``u``) are multiplied by
    ``magnification``; the stroke of the mass is drawn at true scale (it is already tens of
    centimetres in a typical run). The table is drawn fixed (``table="fixed"``, the default)
    or at its true displacement integrated twice from the recorded table acceleration
    (``table="integrated"``, :func:`sstt_mj.motion.records.integrate_from_rest`; a record's
    metres of drift may leave the picture). The scales are printed and written to ``render_info.txt``.
Rendering backend
    ``MUJOCO_GL`` is set to ``egl`` (unless already set) before MuJoCo is imported here;
    MuJoCo picks its OpenGL backend at its first import, so a program that imported
    mujoco earlier must set ``MUJOCO_GL=egl`` itself.
Output
    An MP4 (PyAV, FFmpeg's LGPL ``mpeg4`` encoder) and ``render_info.txt`` beside it, each
    written atomically.
"""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")

from pathlib import Path  # noqa: E402

import av  # noqa: E402
import mujoco  # noqa: E402
import numpy as np  # noqa: E402

from sstt_mj.assemble import building_from, mujoco_rig_arguments  # noqa: E402
from sstt_mj.config import RunConfig  # noqa: E402
from sstt_mj.experimental.assets import mjcf_dir  # noqa: E402
from sstt_mj.experimental.mujoco_rig import build_spec  # noqa: E402
from sstt_mj.motion.records import integrate_from_rest  # noqa: E402
from sstt_mj.outputs import files  # noqa: E402

_PREFIX = "rig/"


def scene_model(cfg: RunConfig) -> mujoco.MjModel:
    """``scene.xml`` with its rig replaced by the run's (MjSpec attach, names ``rig/...``)."""
    rig = build_spec(building_from(cfg), **mujoco_rig_arguments(cfg))
    rig.delete(rig.key("home"))
    scene = mujoco.MjSpec.from_file(str(mjcf_dir() / "scene.xml"))
    scene.delete(scene.key("home"))
    scene.delete(scene.body("table"))
    scene.worldbody.add_frame().attach_body(rig.body("table"), _PREFIX, "")
    return scene.compile()


def render_run(run_folder, out=None, fps: int = 30, magnification: float = 20.0,
               width: int = 640, height: int = 480, table: str = "fixed") -> Path:
    """Render a run folder (``config.toml`` + ``histories.npz``) to an MP4.

    Parameters
    ----------
    run_folder : path
    out : path, optional
        Video file (default ``run_folder/render.mp4``).
    fps : int
        Frames per second of simulated time (real-time playback).
    magnification : float
        Factor on the story drifts (the stroke is at true scale).
    width, height : int
        Pixels (at most the scene's offscreen buffer, 1280 x 960).
    table : {"fixed", "integrated"}

    Returns
    -------
    Path of the video.
    """
    folder = Path(run_folder)
    cfg = RunConfig.load(folder / files.CONFIG)
    h = files.load_histories(folder)
    t, u, stroke, a_table = h["t"], h["u"], h["stroke"], h["table_accel"]
    if table not in ("fixed", "integrated"):
        raise ValueError(f"table must be 'fixed' or 'integrated', got {table!r}")
    n = cfg.structure.split_floor
    model = scene_model(cfg)
    data = mujoco.MjData(model)
    q_story = [model.joint(f"{_PREFIX}story{j}").qposadr[0] for j in range(1, n + 1)]
    q_table = model.joint(f"{_PREFIX}table_x").qposadr[0]
    q_piston = model.joint(f"{_PREFIX}piston").qposadr[0]

    times = np.arange(0.0, t[-1] + 1e-12, 1.0 / fps)
    drift = np.diff(np.column_stack([np.zeros(len(t)), u[:, :n]]), axis=1)
    x_table = (integrate_from_rest(a_table, cfg.integration.dt_s)[1]
               if table == "integrated" else np.zeros(len(t)))
    target = Path(out) if out else folder / "render.mp4"
    info = (f"magnification of story drifts: {magnification:g}x; stroke: 1x (true scale); "
            f"table: {table}; floors drawn: 1..{n} (experimental only); "
            f"{len(times)} frames at {fps} fps")
    print(f"sstt render: {info}")
    with files.atomic_path(target) as tmp, \
            mujoco.Renderer(model, height=height, width=width) as renderer:
        writer = _Mp4Writer(tmp, fps)
        for tk in times:
            for j, adr in enumerate(q_story):
                data.qpos[adr] = magnification * np.interp(tk, t, drift[:, j])
            data.qpos[q_table] = np.interp(tk, t, x_table)
            data.qpos[q_piston] = np.interp(tk, t, stroke)
            mujoco.mj_kinematics(model, data)
            mujoco.mj_camlight(model, data)
            renderer.update_scene(data, camera="side")
            writer.append_data(renderer.render())
        writer.close()
    files.write_text(target.parent / "render_info.txt", info + "\n")
    return target


class _Mp4Writer:
    """MP4 through PyAV with FFmpeg's own (LGPL) ``mpeg4`` encoder."""

    def __init__(self, path: Path, fps: int):
        self.fps = fps
        self.container = av.open(str(path), mode="w", format="mp4")
        self.stream = None

    def append_data(self, image: np.ndarray) -> None:
        if self.stream is None:
            self.stream = self.container.add_stream("mpeg4", rate=self.fps)
            self.stream.height, self.stream.width = image.shape[:2]
            self.stream.pix_fmt = "yuv420p"
            self.stream.bit_rate = 4_000_000
        frame = av.VideoFrame.from_ndarray(np.ascontiguousarray(image), format="rgb24")
        for packet in self.stream.encode(frame):
            self.container.mux(packet)

    def close(self) -> None:
        if self.stream is not None:
            for packet in self.stream.encode():
                self.container.mux(packet)
        self.container.close()
