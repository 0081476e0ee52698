"""Animations of a saved run with ``matplotlib.animation``: GIF through Pillow (no system
tool needed), MP4 through an ffmpeg (the one the ``imageio-ffmpeg`` package ships, else one
on ``PATH``).

    animate("results/run", "results/run/figures/animation.gif", fps=10, speed=1.0)

The scene (``Animator``): the load as its box with its tie points, its path so far and its
reference path (dashed); each rope coloured by its tension (colour bar in N), drawn grey and
dashed when slack and as two red dotted stubs when cut; the quad-rotors with trails of the
last ``trail`` seconds (a red cross once their motors are lost); and under it a time line of
the load's position error with the gust pulses shaded, the failure events as red lines and a
cursor at the current time, whose title gives the time and what is happening.
"""

from __future__ import annotations

import contextlib
import os
import shutil
from collections.abc import Iterator
from pathlib import Path

import matplotlib

matplotlib.use("Agg", force=False)
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib import animation as mpl_animation  # noqa: E402
from matplotlib.colors import Normalize  # noqa: E402

from ..errors import ScenarioError  # noqa: E402
from .recording import CUT, SLACK, Recording, RunSource, box_edges, rope_points  # noqa: E402

FORMATS = ("gif", "mp4")
CMAP = "viridis"
CUT_COLOUR = "#d62728"
SLACK_COLOUR = "0.55"


class Animator:
    """The figure of one run and how it changes from sample to sample.

    Parameters
    ----------
    recording : Recording
        The run's scene (``Recording.read(folder)``).
    trail : float
        Seconds of quad-rotor trail.
    size : tuple of int
        Pixels ``(width, height)`` of each frame (even, for MP4).
    dpi : int
        Dots per inch (scales text and lines for a given pixel size).

    Attributes
    ----------
    figure : matplotlib.figure.Figure
    ropes : list of mpl_toolkits.mplot3d.art3d.Line3D
        One line per rope, restyled by ``draw``: its colour (tension), line style
        (``"-"`` taut, ``"--"`` slack, ``":"`` cut).
    """

    def __init__(self, recording: Recording, trail: float = 3.0,
                 size: tuple[int, int] = (640, 560), dpi: int = 80):
        self.rec = rec = recording
        self.trail = float(trail)
        width, height = size
        self.figure = fig = plt.figure(figsize=(width / dpi, height / dpi), dpi=dpi)
        grid = fig.add_gridspec(2, 1, height_ratios=(4.2, 1.0), hspace=0.12,
                                left=0.08, right=0.9, top=0.97, bottom=0.08)
        self.ax = ax = fig.add_subplot(grid[0], projection="3d")
        self.timeline = tl = fig.add_subplot(grid[1])
        taut = rec.tension[rec.rope_state == 0]
        top = float(np.quantile(taut, 0.995)) if taut.size else 1.0
        self.norm = Normalize(0.0, max(top, 1e-6))
        self.cmap = plt.get_cmap(CMAP)

        points = np.concatenate([rec.load, rec.reference, rec.quads.reshape(-1, 3)])
        lo, hi = np.nanmin(points, axis=0), np.nanmax(points, axis=0)
        mid, half = (lo + hi) / 2, np.maximum((hi - lo) / 2, 1.0) * 1.05
        ax.set_xlim(mid[0] - half[0], mid[0] + half[0])
        ax.set_ylim(mid[1] - half[1], mid[1] + half[1])
        ax.set_zlim(mid[2] - half[2], mid[2] + half[2])
        ax.set_box_aspect(tuple(half), zoom=1.1)
        ax.set_xlabel("x (m)", labelpad=-8)
        ax.set_ylabel("y (m)", labelpad=-8)
        ax.set_zlabel("z (m)", labelpad=-8)
        ax.tick_params(labelsize=7, pad=-3)
        ax.view_init(elev=22, azim=-60)

        ax.plot(*rec.reference.T, color="k", lw=0.6, ls="--", label="load reference")
        self.path, = ax.plot([], [], [], color="k", lw=1.0, label="load")
        self.box, = ax.plot([], [], [], color="k", lw=1.0)
        self.tie_marks, = ax.plot([], [], [], ls="none", marker="o", ms=3, color="k")
        self.ropes = [ax.plot([], [], [], lw=1.6)[0] for _ in range(rec.n)]
        self.trails = [ax.plot([], [], [], lw=0.8, color=f"C{i}", alpha=0.8)[0]
                       for i in range(rec.n)]
        self.quads, = ax.plot([], [], [], ls="none", marker="o", ms=5, color="C3",
                              label="quad-rotors")
        self.lost, = ax.plot([], [], [], ls="none", marker="x", ms=8, mew=2,
                             color=CUT_COLOUR,
                             label="motors lost" if rec.motor_lost.any() else None)
        ax.legend(loc="upper left", fontsize=7, frameon=False)
        bar = fig.colorbar(plt.cm.ScalarMappable(self.norm, self.cmap), ax=ax, shrink=0.6,
                           pad=0.1)
        bar.set_label("rope tension (N)", fontsize=8)
        bar.ax.tick_params(labelsize=7)

        tl.plot(rec.t, rec.pos_err, color="k", lw=0.9)
        for g in rec.gusts:
            tl.axvspan(g.centre - g.width, g.centre + g.width, color="C0", alpha=0.15, lw=0)
        for e in rec.events:
            tl.axvline(e.time, color=CUT_COLOUR, lw=1.2)
        self.cursor = tl.axvline(rec.t[0], color="C1", lw=1.5)
        tl.set_xlim(rec.t[0], rec.t[-1])
        tl.set_ylabel("load |e| (m)", fontsize=8)
        tl.tick_params(labelsize=7)
        tl.grid(alpha=0.3)
        self.title = tl.set_title("", fontsize=9, loc="left")
        self._dynamic = [self.path, self.box, self.tie_marks, *self.ropes, *self.trails,
                         self.quads, self.lost, self.cursor, self.title]
        for artist in self._dynamic:
            artist.set_animated(True)
        self._background = None

    def draw(self, k: int) -> list:
        """Show sample ``k``; returns the artists changed."""
        rec = self.rec
        ax_set = _set_line
        ax_set(self.path, rec.load[: k + 1])
        ax_set(self.box, box_edges(rec.corners[k]))
        ax_set(self.tie_marks, rec.ties[k])
        for i, line in enumerate(self.ropes):
            state = int(rec.rope_state[k, i])
            ax_set(line, rope_points(rec.ties[k, i], rec.quads[k, i], state))
            if state == CUT:
                line.set_color(CUT_COLOUR)
                line.set_linestyle(":")
            elif state == SLACK:
                line.set_color(SLACK_COLOUR)
                line.set_linestyle("--")
            else:
                line.set_color(self.cmap(self.norm(rec.tension[k, i])))
                line.set_linestyle("-")
        first = int(rec.index_at(rec.t[k] - self.trail)[0])
        for i, line in enumerate(self.trails):
            ax_set(line, rec.quads[first: k + 1, i])
        lost = rec.motor_lost[k]
        ax_set(self.quads, rec.quads[k, ~lost])
        ax_set(self.lost, rec.quads[k, lost])
        self.cursor.set_xdata([rec.t[k], rec.t[k]])
        happening = rec.events_at(float(rec.t[k]))
        self.title.set_text(f"{rec.label}   t = {rec.t[k]:5.1f} s"
                            + (f"   {', '.join(happening)}" if happening else ""))
        return self._dynamic

    def render(self, k: int) -> memoryview:
        """Draw sample ``k`` into the canvas and return its RGBA buffer ``(h, w, 4)``: the
        static parts (axes, panes, ticks, reference, colour bar) are drawn once and kept,
        only what moves is drawn again over them."""
        canvas = self.figure.canvas
        if self._background is None:
            canvas.draw()
            self._background = canvas.copy_from_bbox(self.figure.bbox)
        self.draw(k)
        canvas.restore_region(self._background)
        for artist in self._dynamic:
            self.figure.draw_artist(artist)
        return canvas.buffer_rgba()

    def close(self) -> None:
        plt.close(self.figure)


def _set_line(line, points: np.ndarray) -> None:
    points = np.asarray(points, dtype=float).reshape(-1, 3)
    line.set_data_3d(points[:, 0], points[:, 1], points[:, 2])


def animate(source: RunSource | Recording, out: str | os.PathLike[str], *, fps: float = 10.0,
            speed: float = 1.0, start: float | None = None, end: float | None = None,
            format: str | None = None, trail: float = 3.0,
            size: tuple[int, int] = (640, 560)) -> Path:
    """Animate a saved run into ``out`` (GIF or MP4); returns the path written.

    Parameters
    ----------
    source : SimulationResult, path or Recording
        The run (a folder holding its time series, Parquet or CSV, and ``scenario.toml``).
    out : path
        The file to write (atomically: a partial file is renamed into place when done).
    fps : float
        Frames per second of video.
    speed : float
        Simulated seconds per second of video (2 plays the run twice as fast).
    start, end : float, optional
        Simulated interval (s) to animate; default the whole run.
    format : {"gif", "mp4"}, optional
        Default: from ``out``'s suffix, else GIF.
    trail : float
        Seconds of quad-rotor trail.
    size : tuple of int
        Frame size in pixels ``(width, height)``.

    Returns
    -------
    Path

    Raises
    ------
    ScenarioError
        A bad option, a folder that is not a run, or MP4 without an ffmpeg.
    """
    out = Path(out)
    fmt = (format or out.suffix.lstrip(".") or "gif").lower()
    if fmt not in FORMATS:
        raise ScenarioError("format", format or out.suffix, f"must be one of {FORMATS}")
    if size[0] % 2 or size[1] % 2 or min(size) < 64:
        raise ScenarioError("size", size, "must be even and at least 64 pixels")
    rec = source if isinstance(source, Recording) else Recording.read(source)
    times = rec.frame_times(fps, speed, start, end)
    frames = rec.index_at(times)
    writer_context = _gif_writer(fps) if fmt == "gif" else _mp4_writer(fps)
    out.parent.mkdir(parents=True, exist_ok=True)
    partial = out.with_name(f".{out.stem}.partial.{fmt}")
    animator = Animator(rec, trail=trail, size=size)
    try:
        with writer_context as writer:
            with writer.saving(animator.figure, str(partial), animator.figure.dpi):
                for k in frames:
                    writer.add(animator.render(int(k)))
        os.replace(partial, out)
    finally:
        partial.unlink(missing_ok=True)
        animator.close()
    return out


class _GifWriter(mpl_animation.PillowWriter):
    """Pillow's GIF writer fed the canvas buffer of each frame (``add``), kept as a
    256-colour palette image (a quarter of the memory of RGBA) until ``finish``."""

    def add(self, rgba: memoryview) -> None:
        from PIL import Image

        image = Image.frombuffer("RGBA", self.frame_size, rgba, "raw", "RGBA", 0, 1)
        self._frames.append(image.convert("RGB").quantize(
            256, method=Image.Quantize.FASTOCTREE, dither=Image.Dither.NONE))

    def finish(self):
        self._frames[0].save(self.outfile, format="GIF", save_all=True,
                             append_images=self._frames[1:], duration=int(1000 / self.fps),
                             loop=0, optimize=False, disposal=1)


class _Mp4Writer(mpl_animation.FFMpegWriter):
    """matplotlib's ffmpeg pipe writer fed the canvas buffer of each frame (``add``)."""

    def add(self, rgba: memoryview) -> None:
        self._proc.stdin.write(rgba)


@contextlib.contextmanager
def _gif_writer(fps: float) -> Iterator[_GifWriter]:
    yield _GifWriter(fps=fps)


def ffmpeg_executable() -> str | None:
    """The ffmpeg to write MP4 with: ``imageio-ffmpeg``'s, else one on ``PATH``, else
    ``None``."""
    try:
        import imageio_ffmpeg
    except ImportError:
        imageio_ffmpeg = None
    if imageio_ffmpeg is not None:
        try:
            return imageio_ffmpeg.get_ffmpeg_exe()
        except RuntimeError:
            pass
    return shutil.which("ffmpeg")


@contextlib.contextmanager
def _mp4_writer(fps: float) -> Iterator[_Mp4Writer]:
    exe = ffmpeg_executable()
    if exe is None:
        raise ScenarioError("format", "mp4", "needs ffmpeg, and none was found: pip install "
                            "imageio-ffmpeg (it ships one) or put ffmpeg on PATH; "
                            "--format gif needs nothing")
    with matplotlib.rc_context({"animation.ffmpeg_path": exe, "savefig.transparent": False}):
        yield _Mp4Writer(fps=fps, codec="libx264", extra_args=["-pix_fmt", "yuv420p"])
