"""A saved run as an animation: the master and the slave arm side by side with the true and the
estimated force at each end effector, and the environment (`teleobs animate RUN_DIR`).

Each frame is rendered once, with matplotlib (Agg: ``fig.canvas.draw()``, then the RGBA
buffer), and every requested output is written from those frames:

- ``animation.gif``: loops forever, ``1000 / fps`` ms a frame (Pillow; a GIF stores its delays
  in hundredths of a second);
- ``animation.mp4``: H.264 through the ffmpeg that imageio-ffmpeg bundles
  (``pip install -e ".[video]"``);
- ``animation.html``: one self-contained page (the frames embedded as PNG data URIs, no
  network) with play/pause, a slider to scrub, the time and a playback-speed selector.

Frame ``k`` shows the sample nearest to the simulated time ``t_k = k · speed / fps``, for
``k = 0 … floor(t_last · fps / speed)`` with ``t_last`` the last sample's time (a diverged run
stops at its last good sample): `frame_count` frames, real time for ``speed = 1``.

A planar arm (``robot.kind = "planar2r"``) is drawn in its x–y plane; a URDF robot as a 3-D line
drawing of its chain, the task-space forces placed on the world axes ``robot.task_axes``. The
arm's points come from the model's ``skeleton(q)`` (`model.planar2r.Planar2R.skeleton`,
`model.pinocchio_arm.PinocchioArm.skeleton`).
"""

from __future__ import annotations

import base64
import html
import io
import json
import math
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..model.registry import ROBOTS
from ..scenarios import Scenario
from ..simulation import Trajectory
from . import style
from .rundir import scenario_of

#: the outputs `animate` can write, and their file names
FILES = {"gif": "animation.gif", "mp4": "animation.mp4", "html": "animation.html"}
#: the file of `animate`'s ``still``: one frame as a PNG
STILL = "still.png"
#: figure size (inches) and resolution: 640 × 320 px, a multiple of 16 for the H.264 encoder
FIGSIZE = (8.0, 4.0)
FRAME_DPI = 80
#: frames per second at most (a GIF's delay is in 1/100 s, and browsers slow delays < 0.02 s)
MAX_FPS = 50
#: frames of one animation at most (each is held in memory, about 200 kB, until written)
MAX_FRAMES = 3000
#: tolerance of the frame count's floor, for sample times such as 0.30000000000000004
_EPS = 1e-9
#: the playback speeds the page offers, as multiples of the rendered speed
_PLAYBACK = (0.25, 0.5, 1.0, 2.0, 4.0)

Progress = Callable[[int, int, str], None]


class AnimationError(ValueError):
    """A request that cannot be animated; the message is one line."""


class VideoUnavailable(ImportError):
    """MP4 asked for, but imageio-ffmpeg (its bundled ffmpeg) is not installed."""

    def __init__(self) -> None:
        super().__init__('MP4 needs ffmpeg: pip install -e ".[video]"')


def frame_count(t_last: float, speed: float = 1.0, fps: float = 20) -> int:
    """``floor(t_last · fps / speed) + 1``: the frames ``t_k = k · speed / fps`` from 0 to the
    last sample's time ``t_last`` (the floor forgives 1e-9 of rounding in the sample times)."""
    return int(math.floor(float(t_last) * fps / speed + _EPS)) + 1


def gif_durations(frames: int, fps: int) -> list[int]:
    """Each GIF frame's delay in ms, whole hundredths of a second (a GIF's unit) whose sums
    follow ``k · 1000 / fps``: real time on average for any ``fps`` (1000 / 30 ms alone would be
    stored as 30 ms and play 11% fast)."""
    ends = [10 * round(k * 100 / fps) for k in range(frames + 1)]
    return [b - a for a, b in zip(ends[:-1], ends[1:], strict=True)]


def frame_times(t_last: float, speed: float = 1.0, fps: float = 20) -> np.ndarray:
    """The simulated times of the frames, ``k · speed / fps`` (`frame_count` of them)."""
    return np.arange(frame_count(t_last, speed, fps)) * (speed / fps)




def check_request(formats: Sequence[str], speed: float, fps: int,
                  t_last: float | None = None) -> None:
    """`AnimationError` for an unknown format, a speed or rate out of range or (given the
    last sample's time ``t_last``) more than `MAX_FRAMES` frames, and `VideoUnavailable` for
    MP4 without imageio-ffmpeg: everything that can be checked before any work."""
    unknown = [f for f in formats if f not in FILES]
    if unknown:
        raise AnimationError(f"format {unknown[0]!r}: expected one of {', '.join(FILES)}")
    if not (math.isfinite(speed) and speed > 0):
        raise AnimationError(f"speed = {speed}: must be a finite number > 0")
    if int(fps) != fps or not 1 <= fps <= MAX_FPS:
        raise AnimationError(f"fps = {fps}: must be a whole number from 1 to {MAX_FPS} (a GIF's "
                             "frame delay is in hundredths of a second)")
    if t_last is not None and (n := frame_count(t_last, speed, fps)) > MAX_FRAMES:
        raise AnimationError(f"{n} frames: more than {MAX_FRAMES}; use a larger --speed or a "
                             "smaller --fps")
    if "mp4" in formats:
        try:
            import imageio_ffmpeg  # noqa: F401
        except ImportError:
            raise VideoUnavailable() from None


def animate(traj: Trajectory, out_dir: str | Path, formats: Sequence[str] = ("gif", "html"),
            speed: float = 1.0, fps: int = 20, progress: Progress | None = None,
            still: float | None = None) -> list[Path]:
    """Render ``traj`` once and write ``formats`` (``"gif"``, ``"mp4"``, ``"html"``) into
    ``out_dir`` (made if missing) as `FILES`; the paths written, in the order of ``formats``.

    Frame ``k`` shows simulated time ``t_k = k · speed / fps`` for ``k = 0 … N − 1``,
    ``N = floor(traj.t[-1] · fps / speed) + 1`` (`frame_count`); ``speed = 1`` is real time,
    ``speed > 1`` faster. ``progress(done, total, what)``, if given, is called after each
    frame and each file (``total`` = frames + files). Raises `AnimationError` (a bad request,
    more than `MAX_FRAMES` frames) and `VideoUnavailable` (MP4 without imageio-ffmpeg) before
    rendering anything. ``still`` (s): also write `STILL`, the frame nearest that simulated
    time (the last frame if it is later), at the frames' size.
    """
    formats = list(dict.fromkeys(formats))
    traj = style.drawable(traj)
    check_request(formats, speed, fps, float(traj.t[-1]))
    times = frame_times(float(traj.t[-1]), speed, fps)
    sc = scenario_of(traj)
    scene = _Scene(traj, sc, times, speed, fps)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    total = times.size + len(formats)
    video = _Video(out / FILES["mp4"], fps) if "mp4" in formats else None
    frames: list[Any] = []  # palette images, for the GIF
    pngs: list[bytes] = []  # the same as PNG, for the page
    palette: _Palette | None = None
    k_still = None if still is None else int(np.argmin(np.abs(times - still)))
    still_rgb = None
    try:
        for k in range(times.size):
            rgb = scene.render(k)
            if k == k_still:
                still_rgb = rgb.copy()
            if video is not None:
                video.send(rgb)
            if "gif" in formats or "html" in formats:
                if palette is None:
                    palette = _Palette(rgb, (style.TRUE, style.colour(traj.observer),
                                             style.DIVERGED))
                image = palette.image(rgb)
                if "gif" in formats:
                    frames.append(image)
                if "html" in formats:
                    buf = io.BytesIO()
                    image.save(buf, format="PNG", optimize=False)
                    pngs.append(buf.getvalue())
            if progress is not None:
                progress(k + 1, total, f"frame {k + 1}/{times.size}")
    finally:
        scene.close()
        if video is not None:
            video.close()
    written: list[Path] = []
    for fmt in formats:
        path = out / FILES[fmt]
        if fmt == "gif":
            frames[0].save(path, format="GIF", save_all=True, append_images=frames[1:],
                           duration=gif_durations(len(frames), fps), loop=0, disposal=1)
        elif fmt == "html":
            path.write_text(_page(scene, pngs, speed, fps), encoding="utf-8")
        written.append(path)
        if progress is not None:
            progress(times.size + len(written), total, f"wrote {path.name}")
    if still_rgb is not None:
        from PIL import Image

        Image.fromarray(still_rgb).save(out / STILL)
        written.append(out / STILL)
    return written


# -- frames ---------------------------------------------------------------------------------


class _Palette:
    """One palette of 256 colours for every frame of a run, so that the GIF has one colour
    table (and stores only what changes from frame to frame) and the PNGs are small.

    The palette holds white, the colours of the arrows and of the words "diverged" (and their
    blends with white, where room is left) and the first frame's colours, the most frequent
    first; every pixel keeps its colour if the palette has it, else takes the nearest one
    (rare anti-aliasing shades of later frames)."""

    def __init__(self, first: np.ndarray, keys: Sequence[str]):
        from matplotlib.colors import to_rgb

        pure = np.array([to_rgb(c) for c in ("white", *keys)]) * 255
        blends = np.array([(1 - a) * c + a * 255 for c in pure[1:]
                           for a in np.linspace(0.2, 0.8, 4)]).reshape(-1, 3)
        colours, counts = np.unique(_pack(first), return_counts=True)
        frequent = colours[np.argsort(-counts, kind="stable")]
        chosen = list(dict.fromkeys([*_pack(pure.round().astype(np.uint8)).tolist(),
                                     *frequent.tolist(),
                                     *_pack(blends.round().astype(np.uint8)).tolist()]))[:256]
        self.packed = np.array(chosen, dtype=np.int64)
        self.rgb = np.stack([(self.packed >> 16) & 255, (self.packed >> 8) & 255,
                             self.packed & 255], axis=1).astype(np.uint8)
        self.lut = np.full(1 << 24, -1, dtype=np.int16)
        self.lut[self.packed] = np.arange(self.packed.size)
        self.bytes = self.rgb.tobytes().ljust(768, b"\0")

    def image(self, rgb: np.ndarray) -> Any:
        """``rgb`` (h, w, 3) as a palette ("P") image."""
        from PIL import Image

        packed = _pack(rgb)
        index = self.lut[packed]
        missing = index < 0
        if missing.any():
            new = np.unique(packed[missing])
            new_rgb = np.stack([(new >> 16) & 255, (new >> 8) & 255, new & 255], axis=1)
            d = ((new_rgb[:, None, :] - self.rgb[None, :, :].astype(np.int64)) ** 2).sum(axis=2)
            self.lut[new] = d.argmin(axis=1)
            index = self.lut[packed]
        im = Image.fromarray(index.astype(np.uint8))  # mode "L", "P" with the palette
        im.putpalette(self.bytes)
        return im


def _pack(rgb: np.ndarray) -> np.ndarray:
    """(..., 3) uint8 -> (...) int64 ``0xRRGGBB``."""
    c = rgb.astype(np.int64)
    return (c[..., 0] << 16) | (c[..., 1] << 8) | c[..., 2]


class _Video:
    """An MP4 written frame by frame (imageio-ffmpeg's ``write_frames`` generator)."""

    def __init__(self, path: Path, fps: int):
        import imageio_ffmpeg

        self.path, self.fps = path, fps
        self.gen: Any = None
        self._imageio_ffmpeg = imageio_ffmpeg

    def send(self, rgb: np.ndarray) -> None:
        if self.gen is None:
            h, w = rgb.shape[:2]
            self.gen = self._imageio_ffmpeg.write_frames(
                str(self.path), (w, h), fps=self.fps, codec="libx264", pix_fmt_in="rgb24",
                pix_fmt_out="yuv420p", quality=7, macro_block_size=16,
                ffmpeg_log_level="error")
            self.gen.send(None)
        self.gen.send(np.ascontiguousarray(rgb))

    def close(self) -> None:
        if self.gen is not None:
            self.gen.close()
            self.gen = None


def _time_format(step: float) -> str:
    """Decimals that tell every frame's time apart (``t = 1.23 s``), so that no two
    consecutive frames are identical (the GIF writer would merge them)."""
    d = max(2, math.ceil(-math.log10(step) - _EPS))
    if abs(step * 10**d - round(step * 10**d)) > 1e-6:
        d += 1
    return f"{{:.{d}f}}"


def _nice_floor(x: float) -> float:
    """The largest of 1, 2, 5 × 10^k not above ``x`` (> 0)."""
    e = math.floor(math.log10(x))
    for m in (5.0, 2.0, 1.0):
        if m * 10.0**e <= x * (1 + 1e-12):
            return m * 10.0**e
    return 10.0**e  # pragma: no cover  (1 × 10^e <= x always)


def _unit(v: np.ndarray) -> np.ndarray:
    n = float(np.linalg.norm(v))
    return v / n if n > 0 else v


@dataclass
class _Side:
    """What one panel shows: the arm's points per frame and its two forces."""

    name: str  # "master", "slave"
    points: np.ndarray  # (frames, k, 3), world
    f_true: np.ndarray  # (frames, 3), world
    f_hat: np.ndarray  # (frames, 3), world
    labels: tuple[str, str]


class _Scene:
    """The figure, its artists and the data of every frame; `render` draws one frame."""

    def __init__(self, traj: Trajectory, sc: Scenario, times: np.ndarray, speed: float,
                 fps: int):
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure

        self.traj, self.sc, self.times, self.speed, self.fps = traj, sc, times, speed, fps
        model = ROBOTS[sc.robot.kind](sc.robot, sc.model.backend)
        skeleton = getattr(model, "skeleton", None)
        if skeleton is None:
            raise AnimationError(f"robot.kind = {sc.robot.kind!r}: its model has no "
                                 "skeleton(q) to draw (see teleobs.model.base)")
        self.planar = sc.robot.kind == "planar2r"
        self.axes = (0, 1) if self.planar else tuple(int(a) for a in sc.robot.task_axes)
        self.index = _nearest(traj.t, times)
        self.t_sample = traj.t[self.index]
        idx = self.index
        est = style.name(traj.observer)
        self.sides = [
            _Side("master", np.stack([skeleton(q) for q in traj.q_m[idx]]),
                  self._world(traj.f_h[idx]), self._world(traj.f_h_hat[idx]),
                  ("$f_h$ (true)", f"$\\hat f_h$ ({est})")),
            _Side("slave", np.stack([skeleton(q) for q in traj.q_s[idx]]),
                  self._world(traj.f_e[idx]), self._world(traj.f_e_hat[idx]),
                  ("$f_e$ (true)", f"$\\hat f_e$ ({est})")),
        ]
        self.env = sc.environment
        self.env_rest = self._world(np.asarray(self.env.rest, float)[None])[0]
        normal = np.asarray(self.env.normal, float)
        self.env_normal = _unit(self._world(normal[None])[0]) if normal.size else None
        self._limits()
        self._arrow_scale(traj)
        self.time_fmt = _time_format(speed / fps)
        self.fig = Figure(figsize=FIGSIZE, dpi=FRAME_DPI)
        FigureCanvasAgg(self.fig)
        self._draw_static()

    # -- data -------------------------------------------------------------------------------

    def _world(self, f: np.ndarray) -> np.ndarray:
        """Task-space vectors (frames, m) on the world axes (frames, 3)."""
        out = np.zeros((f.shape[0], 3))
        for i, a in enumerate(self.axes[:f.shape[1]]):
            out[:, a] = f[:, i]
        return out

    def _limits(self) -> None:
        """Fixed axis limits: every frame's points of both arms and the environment's point,
        padded; a cube (equal aspect) in 3-D."""
        pts = np.concatenate([s.points.reshape(-1, 3) for s in self.sides])
        if self.planar:
            pts = np.vstack([pts, self.env_rest])
        else:
            pts = np.vstack([pts, [0.0, 0.0, 0.0]])  # the base, on the floor
        lo, hi = pts.min(axis=0), pts.max(axis=0)
        span = float(max(np.max(hi - lo), 1e-3))
        pad = 0.15 * span
        if self.planar:
            self.lo, self.hi = lo - pad, hi + pad
            self.span = float(np.max(self.hi - self.lo))
        else:
            centre, half = (lo + hi) / 2, span / 2 + pad
            self.lo, self.hi = centre - half, centre + half
            self.span = 2 * half

    def _arrow_scale(self, traj: Trajectory) -> None:
        """One scale (m per N, 1, 2 or 5 × 10^k) for the whole run: the largest true force as
        about 30% of the view, so that the runs of one scenario with either observer share it
        (an estimate far off leaves the view); the calm part of the estimates (before a
        divergence's blow-up) if the true forces are all zero."""
        biggest = max(float(np.max(np.linalg.norm(s.f_true, axis=1))) for s in self.sides)
        if biggest == 0:
            calm = style.calm(self.t_sample, np.arange(self.times.size), traj.t_diverged)
            sel = calm if calm.size else np.arange(self.times.size)
            biggest = max(float(np.max(np.linalg.norm(s.f_hat[sel], axis=1), initial=0.0))
                          for s in self.sides)
        self.scale = _nice_floor(0.3 * self.span / biggest) if biggest > 0 else 0.1

    # -- artists ----------------------------------------------------------------------------

    def _draw_static(self) -> None:
        from matplotlib.lines import Line2D
        from matplotlib.patches import FancyArrowPatch

        fig, traj, sc = self.fig, self.traj, self.sc
        fig.subplots_adjust(left=0.07, right=0.98, bottom=0.1, top=0.86, wspace=0.25)
        fig.text(0.01, 0.965, f"{sc.name or 'run'} · {style.name(traj.observer)}",
                 fontsize=9, ha="left", va="top")
        self.time_text = fig.text(0.99, 0.965, "", fontsize=9, ha="right", va="top",
                                  family="monospace")
        self.diverged_text = fig.text(0.5, 0.965, "", fontsize=9, ha="center", va="top",
                                      color=style.DIVERGED)
        est = style.colour(traj.observer)
        self.panels: list[dict[str, Any]] = []
        for i, side in enumerate(self.sides):
            shadow = None  # 3-D: the arm's shadow on the floor
            if self.planar:
                ax = fig.add_subplot(1, 2, i + 1)
                ax.set_xlim(self.lo[0], self.hi[0])
                ax.set_ylim(self.lo[1], self.hi[1])
                ax.set_aspect("equal", adjustable="box")
                ax.set_xlabel("$x$ (m)", fontsize=7, labelpad=1)
                ax.set_ylabel("$y$ (m)", fontsize=7, labelpad=1)
                ax.grid(alpha=0.3)
                arm = ax.plot([], [], "-o", color="0.35", lw=2.5, ms=4, mfc="white",
                              zorder=3)[0]
                tip = ax.plot([], [], "o", color="0.1", ms=4, zorder=4)[0]
                arrows = [ax.add_patch(FancyArrowPatch((0, 0), (0, 0), arrowstyle="-|>",
                                                       color=c, lw=lw, shrinkA=0, shrinkB=0,
                                                       mutation_scale=9, zorder=5))
                          for c, lw in ((style.TRUE, 2.4), (est, 1.3))]
            else:
                ax = fig.add_subplot(1, 2, i + 1, projection="3d")
                ax.set_xlim(self.lo[0], self.hi[0])
                ax.set_ylim(self.lo[1], self.hi[1])
                ax.set_zlim(self.lo[2], self.hi[2])
                ax.set_box_aspect((1, 1, 1))
                ax.view_init(elev=20, azim=-60)
                for name, setter in (("x", ax.set_xlabel), ("y", ax.set_ylabel),
                                     ("z", ax.set_zlabel)):
                    setter(f"${name}$ (m)", fontsize=7, labelpad=-6)
                ax.tick_params(labelsize=5, pad=-2)
                ax.grid(False)  # the panes give the depth; grid lines would triple the PNGs
                shadow = ax.plot([], [], [], "-", color="0.8", lw=2.0)[0]
                arm = ax.plot([], [], [], "-o", color="0.35", lw=2.0, ms=3, mfc="white")[0]
                tip = ax.plot([], [], [], "o", color="0.1", ms=4)[0]
                arrows = [ax.plot([], [], [], "-", color=c, lw=lw)[0]
                          for c, lw in ((style.TRUE, 2.4), (est, 1.3))]
                base = side.points[0, 0]
                ax.plot([0, base[0]], [0, base[1]], [0, base[2]], "-", color="0.6", lw=3)
            ax.tick_params(labelsize=6)
            ax.set_title(side.name, fontsize=8, loc="left")
            handles = [Line2D([], [], color=style.TRUE, lw=1.6, label=side.labels[0]),
                       Line2D([], [], color=est, lw=1.6, label=side.labels[1]),
                       Line2D([], [], color="none", label=f"arrows: 1 N = {self.scale:g} m")]
            ax.legend(handles=handles, fontsize=6, loc="upper left", frameon=True,
                      framealpha=0.7, handlelength=1.5, borderpad=0.3, labelspacing=0.2)
            panel: dict[str, Any] = {"ax": ax, "arm": arm, "tip": tip, "arrows": arrows,
                                     "spring": None, "shadow": shadow}
            if side.name == "slave":
                panel["spring"] = self._draw_environment(ax)
            self.panels.append(panel)

    def _draw_environment(self, ax: Any) -> Any:
        """The wall (static) or the spring's anchor; the spring's line (updated per frame)."""
        from matplotlib.patches import Polygon

        rest, n = self.env_rest, self.env_normal
        big = 3 * self.span
        grey = "0.45"
        if self.env.kind == "wall" and n is not None:
            if self.planar:
                d = np.array([-n[1], n[0], 0.0])
                a, b = rest - big * d, rest + big * d
                ax.plot([a[0], b[0]], [a[1], b[1]], "-", color=grey, lw=1.5, zorder=2)
                corners = [a[:2], b[:2], (b + big * n)[:2], (a + big * n)[:2]]
                ax.add_patch(Polygon(corners, closed=True, facecolor="0.92", edgecolor="0.6",
                                     hatch="////", lw=0, zorder=1))
                ax.text(*(rest + 0.06 * self.span * n)[:2], "wall", fontsize=6, color=grey)
            else:
                from mpl_toolkits.mplot3d.art3d import Poly3DCollection

                tip = self.sides[1].points[0, -1]
                centre = tip + float(np.dot(rest - tip, n)) * n  # the tip's foot on the wall
                u = _unit(np.cross(n, [0.0, 0.0, 1.0]) if abs(n[2]) < 0.9
                          else np.cross(n, [1.0, 0.0, 0.0]))
                w = np.cross(n, u)
                h = 0.35 * self.span
                quad = [centre + h * (su * u + sw * w)
                        for su, sw in ((-1, -1), (1, -1), (1, 1), (-1, 1))]
                ax.add_collection3d(Poly3DCollection([quad], facecolor="0.5", alpha=0.25,
                                                     edgecolor="0.4", lw=0.8))
                for s in (-0.5, 0.0, 0.5):  # a few lines on the wall, offset into it
                    a, b = centre + s * h * w - h * u, centre + s * h * w + h * u
                    a, b = a + 0.03 * self.span * n, b + 0.03 * self.span * n
                    ax.plot(*zip(a, b, strict=True), "-", color="0.6", lw=0.6)
            return None
        # a spring: its anchor, and a thin line to the end effector
        if self.planar:
            ax.plot([rest[0]], [rest[1]], "x", color=grey, ms=6, mew=1.5, zorder=2)
            ax.text(rest[0], rest[1], "  spring anchor", fontsize=6, color=grey, va="center")
            return ax.plot([], [], "-", color=grey, lw=0.8, zorder=2)[0]
        return ax.plot([], [], [], "-x", color=grey, lw=0.8, ms=6, mew=1.5, markevery=[1])[0]

    # -- one frame --------------------------------------------------------------------------

    def render(self, k: int) -> np.ndarray:
        """Draw frame ``k`` and return it as RGB, (height, width, 3) uint8."""
        t = float(self.times[k])
        self.time_text.set_text(f"t = {self.time_fmt.format(t)} s")
        td = self.traj.t_diverged
        step = self.speed / self.fps
        # the frame whose interval [t_k, t_k + step) reaches the divergence, and any later
        shown = td is not None and t + step > td - _EPS
        self.diverged_text.set_text(f"diverged at {td:.4g} s" if shown else "")
        for side, panel in zip(self.sides, self.panels, strict=True):
            pts = side.points[k]
            tip = pts[-1]
            if self.planar:
                panel["arm"].set_data(pts[:, 0], pts[:, 1])
                panel["tip"].set_data([tip[0]], [tip[1]])
                for arrow, f in zip(panel["arrows"], (side.f_true[k], side.f_hat[k]),
                                    strict=True):
                    end = tip + self.scale * f
                    arrow.set_positions((tip[0], tip[1]), (end[0], end[1]))
                    arrow.set_visible(bool(np.any(f)))
            else:
                panel["arm"].set_data_3d(pts[:, 0], pts[:, 1], pts[:, 2])
                panel["shadow"].set_data_3d(pts[:, 0], pts[:, 1],
                                            np.full(len(pts), self.lo[2]))
                panel["tip"].set_data_3d([tip[0]], [tip[1]], [tip[2]])
                for arrow, f in zip(panel["arrows"], (side.f_true[k], side.f_hat[k]),
                                    strict=True):
                    line = _arrow_3d(tip, self.scale * f)
                    arrow.set_data_3d(line[:, 0], line[:, 1], line[:, 2])
            if panel["spring"] is not None:
                anchor = self.env_rest.copy()
                if not self.planar:  # the axes off the task keep the end effector's
                    off = [a for a in range(3) if a not in self.axes]
                    anchor[off] = tip[off]
                    panel["spring"].set_data_3d([tip[0], anchor[0]], [tip[1], anchor[1]],
                                                [tip[2], anchor[2]])
                else:
                    panel["spring"].set_data([tip[0], anchor[0]], [tip[1], anchor[1]])
        self.fig.canvas.draw()
        rgba = np.asarray(self.fig.canvas.buffer_rgba())  # type: ignore[attr-defined]
        return np.ascontiguousarray(rgba[..., :3])

    def close(self) -> None:
        self.fig.clear()

    # -- the page ---------------------------------------------------------------------------

    def describe(self) -> str:
        """One line about the run: scenario, observer, robot, environment, outcome."""
        traj, sc = self.traj, self.sc
        robot = "planar 2R arm" if self.planar else (sc.robot.name or "URDF arm")
        env = (f"a wall, {self.env.stiffness:g} N/m" if self.env.kind == "wall"
               else f"a spring, {self.env.stiffness:g} N/m")
        outcome = (f"diverged at {traj.t_diverged:.4g} s" if traj.t_diverged is not None
                   else traj.status)
        return (f"{sc.name or 'run'} with the {style.name(traj.observer)} observer: {robot}, "
                f"{env}; {traj.duration:g} s simulated, {outcome}")


def _nearest(t: np.ndarray, times: np.ndarray) -> np.ndarray:
    """Index of the sample nearest to each of ``times`` (``t`` increasing)."""
    i = np.clip(np.searchsorted(t, times), 1, max(t.size - 1, 1))
    if t.size == 1:
        return np.zeros(times.size, dtype=np.int64)
    left = times - t[i - 1] <= t[i] - times
    return np.where(left, i - 1, i).astype(np.int64)


def _arrow_3d(start: np.ndarray, v: np.ndarray) -> np.ndarray:
    """A 3-D arrow as one polyline: shaft, then two barbs at the head."""
    length = float(np.linalg.norm(v))
    end = start + v
    if length == 0:
        return np.array([start, end])
    d = v / length
    side = np.cross(d, [0.0, 0.0, 1.0])
    if np.linalg.norm(side) < 1e-6:
        side = np.cross(d, [1.0, 0.0, 0.0])
    side = _unit(side)
    head = 0.25 * length
    return np.array([start, end, end - head * (d + 0.45 * side), end,
                     end - head * (d - 0.45 * side)])


# -- the page -------------------------------------------------------------------------------

_STYLE = """
body { font-family: system-ui, sans-serif; max-width: 900px; margin: 1.5em auto; padding: 0 1em;
       color: #222; }
h1 { font-size: 1.2em; } p { font-size: 0.9em; color: #444; }
img#frame { display: block; max-width: 100%; height: auto; border: 1px solid #ddd; }
.controls { display: flex; gap: 0.8em; align-items: center; margin: 0.6em 0; font-size: 0.9em; }
.controls input[type=range] { flex: 1; }
#time { font-family: monospace; min-width: 10em; }
.diverged { color: crimson; }
"""

# recorded before anything else runs: a test reads the errors from the DOM
_ERRORS = """<script>
window.onerror = function (message, source, line) {
  var el = document.body || document.documentElement;
  var before = el.dataset.errors ? el.dataset.errors + " | " : "";
  el.dataset.errors = before + message + " (line " + line + ")";
};
</script>"""

_PLAYER = """<script>
(function () {
  var img = document.getElementById("frame"), play = document.getElementById("play");
  var scrub = document.getElementById("scrub"), time = document.getElementById("time");
  var speed = document.getElementById("speed");
  var k = 0, timer = null;
  function show(i) {
    k = i;
    img.src = FRAMES[k];
    scrub.value = String(k);
    time.textContent = "t = " + TIMES[k] + " s / " + TIMES[TIMES.length - 1] + " s";
  }
  function stop() {
    if (timer !== null) { clearInterval(timer); timer = null; }
    play.textContent = "Play";
  }
  function start() {
    stop();
    timer = setInterval(function () { show((k + 1) % FRAMES.length); },
                        1000 / (FPS * Number(speed.value)));
    play.textContent = "Pause";
  }
  play.addEventListener("click", function () { if (timer === null) start(); else stop(); });
  scrub.addEventListener("input", function () { stop(); show(Number(scrub.value)); });
  speed.addEventListener("change", function () { if (timer !== null) start(); });
  window.addEventListener("load", function () {
    document.body.dataset.frames = String(FRAMES.length);
    show(0);
    if (FRAMES.length > 1) start();
  });
})();
</script>"""


def _page(scene: _Scene, pngs: Iterable[bytes], speed: float, fps: int) -> str:
    """The player page: every frame as a PNG data URI, no network."""
    frames = ["data:image/png;base64," + base64.b64encode(p).decode("ascii") for p in pngs]
    times = [scene.time_fmt.format(t) for t in scene.times]
    title = f"teleobs animation: {scene.sc.name or 'run'} ({style.name(scene.traj.observer)})"
    options = "".join(
        f'<option value="{m:g}"{" selected" if m == 1.0 else ""}>{speed * m:g}× real time'
        f"</option>" for m in _PLAYBACK)
    outcome = ""
    if scene.traj.t_diverged is not None:
        outcome = (f' <span class="diverged">The run diverged at {scene.traj.t_diverged:.4g} '
                   "s; the animation stops at its last good sample.</span>")
    legend = (f"Grey: the true force; {html.escape(style.name(scene.traj.observer))}'s colour: "
              f"its estimate; arrows 1 N = {scene.scale:g} m. {len(frames)} frames at {fps} "
              f"per second, {speed:g}× real time as rendered.")
    w, h = int(FIGSIZE[0] * FRAME_DPI), int(FIGSIZE[1] * FRAME_DPI)
    data = (f"<script>const FRAMES = {json.dumps(frames)};\nconst TIMES = {json.dumps(times)};"
            f"\nconst FPS = {int(fps)};</script>")
    body = (f"<h1>{html.escape(title)}</h1><p>{html.escape(scene.describe())}.{outcome}</p>"
            f'<img id="frame" width="{w}" height="{h}" alt="frame of the animation">'
            f'<div class="controls"><button id="play" type="button">Play</button>'
            f'<input id="scrub" type="range" min="0" max="{len(frames) - 1}" value="0" '
            f'step="1" aria-label="time"><span id="time"></span>'
            f'<label>speed <select id="speed">{options}</select></label></div>'
            f"<p>{legend}</p>")
    return (f'<!DOCTYPE html><html lang="en"><head><meta charset="utf-8">'
            f'<meta name="viewport" content="width=device-width, initial-scale=1">'
            f"<meta http-equiv=\"Content-Security-Policy\" content=\"default-src 'none'; "
            f"img-src data:; style-src 'unsafe-inline'; script-src 'unsafe-inline'\">"
            f"<title>{html.escape(title)}</title><style>{_STYLE}</style>{_ERRORS}</head>"
            f"<body>{body}{data}{_PLAYER}</body></html>\n")


__all__ = ["FILES", "MAX_FPS", "MAX_FRAMES", "AnimationError", "VideoUnavailable", "animate",
           "check_request", "frame_count", "frame_times", "gif_durations"]
