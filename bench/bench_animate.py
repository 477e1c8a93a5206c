"""Animation writing, before and after blitting (issue 8, suite time): CPU per frame.

    python -m bench.bench_animate [--frames N] [--dpi D] [--repeat R]

Side by side in one process, alternating, median of ``--repeat`` writes of the paper
plan's animation (``examples/paper.json``), N frames over its 8 s, as GIF and as MP4:

* ``baseline``: how :func:`controller.animate.render` wrote before: a matplotlib
  ``FuncAnimation`` of the same :class:`controller.animate.Drawing` saved with
  ``PillowWriter`` / ``FFMpegWriter`` (libx264, yuv420p), a full figure draw per frame;
* ``blit``: :func:`controller.animate.render` today: :meth:`Drawing.frames` draws the
  still parts once and the moving artists per frame.

CPU is this process's plus its finished children's (ffmpeg). It prints the CPU per
frame of each, the ratio, and whether the two files are byte for byte the same. No
asserts on time.
"""

from __future__ import annotations

import argparse
import json
import resource
import statistics
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def cpu() -> float:
    """CPU seconds of this process and its finished children."""
    ch = resource.getrusage(resource.RUSAGE_CHILDREN)
    return time.process_time() + ch.ru_utime + ch.ru_stime


def baseline(scene, out: Path, fps: float, dpi: int) -> None:
    """The writer of :func:`controller.animate.render` before blitting (same frames)."""
    import imageio_ffmpeg
    import matplotlib
    from matplotlib.animation import FFMpegWriter, FuncAnimation, PillowWriter

    from controller.animate import Drawing, frame_times

    times = frame_times(float(scene.t[0]), float(scene.t[-1]), fps, 1.0)
    drawing = Drawing(scene, dpi=dpi)
    if out.suffix == ".mp4":
        matplotlib.rcParams["animation.ffmpeg_path"] = imageio_ffmpeg.get_ffmpeg_exe()
        writer = FFMpegWriter(fps=fps, codec="libx264", extra_args=["-pix_fmt", "yuv420p"])
    else:
        writer = PillowWriter(fps=fps)
    anim = FuncAnimation(drawing.fig, lambda k: drawing.show(times[k]), frames=len(times),
                         blit=False, repeat=False)
    anim.save(out, writer=writer, dpi=dpi)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--frames", type=int, default=33, help="frames over the plan's 8 s")
    ap.add_argument("--dpi", type=int, default=80)
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args(argv)

    import planner
    from controller.animate import render, scene_from_plan

    scene = scene_from_plan(planner.plan(json.loads((ROOT / "examples" / "paper.json")
                                                    .read_text())))
    span = float(scene.t[-1] - scene.t[0])
    fps = (args.frames - 1) / span  # frame_times: floor(span fps) + 1 frames
    tmp = Path(tempfile.mkdtemp(prefix="rc-bench-animate-"))
    print(f"paper plan, {args.frames} frames at {args.dpi} dpi, median of {args.repeat}")
    for suffix in (".gif", ".mp4"):
        times: dict[str, list[float]] = {"baseline": [], "blit": []}
        for _ in range(args.repeat):
            for name, spent in times.items():
                out = tmp / f"{name}{suffix}"
                c0 = cpu()
                if name == "baseline":
                    baseline(scene, out, fps, args.dpi)
                else:
                    render(scene, out, fps=fps, dpi=args.dpi, progress=False)
                spent.append(cpu() - c0)
        b, n = (statistics.median(times[k]) for k in ("baseline", "blit"))
        same = (tmp / f"baseline{suffix}").read_bytes() == (tmp / f"blit{suffix}").read_bytes()
        print(f"{suffix[1:]}: baseline {1e3 * b / args.frames:6.1f} ms/frame, "
              f"blit {1e3 * n / args.frames:6.1f} ms/frame, ratio {b / n:4.2f}x, "
              f"files {'identical' if same else 'DIFFER'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
