"""Speed of ``sstt render`` against real time, and what limits it: drawing or encoding.

Usage: python bench/bench_render.py [--seconds S] [--size WxH] [--fps F]
                                    [--codec vp9|av1] [--quality fast|high]

Runs the paper case on the embedded motion for S simulated seconds (default 10) into a
temporary run folder, renders it as ``sstt render`` does (overlay on, progress bar off),
and prints the wall time per frame of MuJoCo's drawing (``mujoco.Renderer``: the scene,
the rasterization and reading the pixels back), the overlay, and the encoder (on its own
thread, overlapping the drawing), and the real-time factor (simulated seconds per wall
second; the goal: at least 1), and the CPU time of the process (all its threads: MuJoCo,
Mesa's rasterizer threads, the encoder) per frame, which says what a machine shared with
other work would need. Then it encodes the same number of frames it already holds
(no drawing) to time the encoder alone. Without a GPU, EGL is Mesa's llvmpipe, a software
rasterizer: the OpenGL renderer string is printed too.
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")

from sstt_mj import assemble  # noqa: E402
from sstt_mj.config import RunConfig  # noqa: E402
from sstt_mj.outputs import render  # noqa: E402
from sstt_mj.outputs.run_folder import write_run  # noqa: E402


def gl_renderer() -> str:
    """The OpenGL renderer string of the offscreen context MuJoCo opens."""
    import mujoco

    model = mujoco.MjModel.from_xml_string("<mujoco/>")
    with mujoco.Renderer(model, 16, 16):
        from OpenGL import GL

        return GL.glGetString(GL.GL_RENDERER).decode()


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--seconds", type=float, default=10.0)
    ap.add_argument("--size", default="640x480")
    ap.add_argument("--fps", type=int, default=30)
    ap.add_argument("--codec", choices=list(render.CODECS), default="vp9")
    ap.add_argument("--quality", choices=list(render.QUALITIES), default="fast")
    a = ap.parse_args()
    width, height = (int(v) for v in a.size.split("x"))
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp) / "run"
        result = assemble.run(RunConfig().replace(motion={"duration_s": a.seconds}))
        write_run(result, folder, recording=False)
        suffix = ".webm" if a.codec == "vp9" else ".mp4"
        tm: dict = {}
        cpu0 = time.process_time()
        out = render.render_run(folder, folder / f"render{suffix}", fps=a.fps,
                                width=width, height=height, codec=a.codec,
                                quality=a.quality, progress=False, timings=tm)
        cpu = time.process_time() - cpu0
        size = out.stat().st_size
        # the encoder alone, on frames already drawn (the video's own, decoded)
        import av

        with av.open(str(out)) as video:
            frames = [f.to_ndarray(format="rgb24") for f in video.decode(video=0)]
        encoder, options, _ = render.CODECS[a.codec]
        writer = render.VideoWriter(Path(tmp) / f"again{suffix}", suffix[1:], encoder,
                                    options, a.fps, width, height)
        t0 = time.perf_counter()
        for f in frames:
            writer.append(f)
        writer.close()
        t_encode_only = time.perf_counter() - t0
    n = tm["frames"]
    simulated = (n - 1) / a.fps
    print(f"OpenGL renderer: {gl_renderer()}; {os.cpu_count()} cores, load average "
          f"{os.getloadavg()[0]:.1f}")
    print(f"{n} frames, {width}x{height} at {a.fps} fps ({simulated:g} s simulated), "
          f"{a.codec} quality {a.quality}, {size / 1e6:.2f} MB")
    print(f"drawing (mujoco.Renderer):  {1e3 * tm['render_s'] / n:6.1f} ms/frame")
    print(f"overlay (FreeType text):    {1e3 * tm['overlay_s'] / n:6.1f} ms/frame")
    print(f"encoding (own thread):      {1e3 * tm['encode_s'] / n:6.1f} ms/frame "
          f"(waited for: {1e3 * tm['wait_s'] / n:.1f} ms/frame)")
    print(f"encoding alone, no drawing: {1e3 * t_encode_only / n:6.1f} ms/frame")
    print(f"total: {tm['total_s']:.2f} s wall, {1e3 * tm['total_s'] / n:.1f} ms/frame "
          f"(real time: {1e3 / a.fps:.1f}); real-time factor "
          f"{simulated / tm['total_s']:.2f} (goal >= 1)")
    print(f"CPU time of the process (every thread): {1e3 * cpu / n:.1f} ms/frame; on "
          f"{os.cpu_count()} free cores at least {1e3 * cpu / n / os.cpu_count():.1f} "
          "ms/frame of wall time")
    print(f"limited by: {'drawing' if tm['render_s'] > tm['encode_s'] else 'encoding'}")


if __name__ == "__main__":
    main()
