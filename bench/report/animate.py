"""``grfbench animate DIR``: a side-by-side animation of a result's runs, written as GIF (or MP4).

::

    grfbench animate reports/slippery --enforcers none,erg,qp,mpc --t0 0.4 --t1 2.4 --speed 0.5

reads the result directory's ``logs/<enforcer>.parquet`` and ``metadata.json`` (:mod:`bench.store.logs`,
:mod:`bench.store.metadata`), draws one panel per enforcer on one clock (:mod:`bench.report.animation_view`) and
writes ``DIR/animation.gif`` (or ``--out``). Frames are taken every ``speed / fps`` seconds of simulation time:
``--speed 0.5`` plays at half real time. GIF frames are reduced to an adaptive palette without dithering (flat drawings
keep their colours, the file stays small); MP4 needs ffmpeg and falls back to GIF, with a one-line note, where
ffmpeg is missing. The file is written beside its target and renamed into place.

When the animation is written into ``DIR`` itself, it is recorded in ``DIR/metadata.json`` under
``animations`` (file name -> the command, enforcers, window, speed, frames) and linked from
``DIR/report.md`` (a block between :data:`BLOCK_START` and :data:`BLOCK_END`, which
:func:`bench.report.write_report` also writes from the metadata), so that ``grfbench reproduce`` can
tell whether it is there and made by its manifest command (:mod:`bench.repro.reproduce`).

Bad input (a directory without logs, an unknown enforcer, an empty or inverted time window, a speed or
frame rate out of range, an output name that is not .gif/.mp4) raises :class:`~plant.exceptions.InputError`:
one line on stderr and exit status 2.
"""

from __future__ import annotations

import contextlib
import math
import os
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Mapping, Sequence

import numpy as np

from bench.report.scene import Scene, scene_from_metadata
from bench.store.atomic import atomic_write_json, atomic_write_text, current_umask, output_lock
from bench.store.files import METADATA_FILE
from bench.store.logs import read_log
from bench.store.metadata import read_metadata, read_result_metadata
from plant.exceptions import InputError, UnknownNameError

FORMATS = ("gif", "mp4")
DEFAULT_FPS = 20
"""Frames per second of the file."""
DEFAULT_DPI = 100
"""Pixels per inch: a panel is 290 px wide, four panels make a frame of about 1190 x 560 px."""
DEFAULT_NAME = "animation"
MAX_FRAMES = 3000
"""Refuse longer animations (a window at a slow speed): minutes of rendering and a file of tens of MB."""
GIF_COLOURS = 64
"""Palette size of the GIF (one palette for every frame: the drawing's colours and their anti-aliased edges)."""
ANIMATIONS_KEY = "animations"
"""Key of ``metadata.json`` recording the animations written into the result directory."""
BLOCK_START = "<!-- animations (grfbench animate) -->"
BLOCK_END = "<!-- /animations -->"
_LIMITATIONS_HEADING = "## Known limitations"


@dataclass(frozen=True)
class AnimationRequest:
    """What to animate, checked (:func:`make_request`).

    Attributes
    ----------
    directory : Path
        The result directory.
    enforcers : tuple of str
        Labels of the runs shown, in panel order.
    t0_s, t1_s : float
        Time window [s] (simulation time).
    speed : float
        Playback speed (1 real time, 0.5 half speed).
    fps : int
        Frames per second of the file.
    dpi : int
        Pixels per inch of the frames.
    fmt : str
        ``gif`` or ``mp4``.
    out : Path
        The file written.
    """

    directory: Path
    enforcers: tuple[str, ...]
    t0_s: float
    t1_s: float
    speed: float
    fps: int
    dpi: int
    fmt: str
    out: Path

    @property
    def frame_count(self) -> int:
        """Number of frames (:func:`frame_count`; :func:`make_request` has refused more than :data:`MAX_FRAMES`)."""
        return int(frame_count(self.t0_s, self.t1_s, self.speed, self.fps))

    @property
    def frame_times_s(self) -> np.ndarray:
        """Simulation time of every frame [s]: from ``t0_s`` every ``speed / fps`` up to ``t1_s``."""
        return self.t0_s + (self.speed / self.fps) * np.arange(self.frame_count)


def frame_count(t0_s: float, t1_s: float, speed: float, fps: int) -> float:
    """Frames of the window ``t0_s`` to ``t1_s`` [s] taken every ``speed / fps`` s, by arithmetic alone (no array).

    A float, ``inf`` when the window over the step overflows or the step underflows (a speed near the smallest
    float): the count is checked against :data:`MAX_FRAMES` before any frame time is allocated (``--speed 1e-10``
    would ask for 1.8 TiB).
    """
    step_s = speed / fps
    steps = (t1_s - t0_s) / step_s if step_s > 0.0 else math.inf  # the step underflows to 0 below ~1e-322
    return math.floor(steps + 1e-9) + 1.0 if math.isfinite(steps) else math.inf


@dataclass(frozen=True)
class AnimationInfo:
    """What was written: file, format, frames, frame size [px], file size [bytes], rendering time [s], a note."""

    path: Path
    fmt: str
    frames: int
    width_px: int
    height_px: int
    bytes: int
    render_s: float
    note: str = ""


# ------------------------------------------------------------------ inputs
def log_labels(directory: Path, metadata: Mapping[str, Any]) -> list[str]:
    """Labels of the runs with a log in ``directory/logs``, in the metadata's enforcer order."""
    logs = directory / "logs"
    found = {p.stem for p in logs.glob("*.parquet")} if logs.is_dir() else set()
    order = [str(label) for label in (metadata.get("enforcers") or {}) if str(label) in found]
    return order + sorted(found - set(order))


def make_request(directory: str | os.PathLike, *, enforcers: str | None = None, t0_s: float | None = None,
                 t1_s: float | None = None, speed: float = 1.0, fps: int = DEFAULT_FPS, dpi: int = DEFAULT_DPI,
                 fmt: str | None = None, out: str | os.PathLike | None = None) -> tuple[AnimationRequest, dict, dict]:
    """Check every input and read the logs: ``(request, metadata, logs by label)``.

    Raises
    ------
    InputError
        Naming the argument: ``DIR`` (not a result directory, or one without logs), ``--enforcers`` (an
        unknown label: :class:`~plant.exceptions.UnknownNameError` listing the logged ones), ``--t0`` /
        ``--t1`` (a window that is inverted or holds no logged control step), ``--speed``, ``--fps``,
        ``--dpi`` (out of range), ``--format`` / ``--out`` (not gif/mp4, disagreeing, an unwritable place).
    """
    where = Path(directory)
    metadata = read_result_metadata(directory)
    available = log_labels(where, metadata)
    if not available:
        raise InputError("DIR", str(directory), "a result directory with logs/*.parquet (written by `grfbench compare` "
                         "or `run` without --no-logs; a sweep keeps none)")
    if enforcers is None:
        chosen = available
    else:
        chosen = [item.strip() for item in enforcers.split(",") if item.strip()]
        if not chosen:
            raise InputError("--enforcers", enforcers, "a comma-separated list of logged enforcers")
        for label in chosen:
            if label not in available:
                raise UnknownNameError("--enforcers", label, available)
        if len(set(chosen)) != len(chosen):
            raise InputError("--enforcers", enforcers, "each enforcer once")
    _check_number("--speed", speed, "a playback speed > 0 (1 real time, 0.5 half speed)", positive=True)
    if speed > 100:
        raise InputError("--speed", speed, "a playback speed in (0, 100]")
    for name, value, top in (("--fps", fps, 60), ("--dpi", dpi, 300)):
        if isinstance(value, bool) or not isinstance(value, int) or not 1 <= value <= top:
            raise InputError(name, value, f"an integer from 1 to {top}")
    logs = {label: read_log(where / "logs" / f"{label}.parquet") for label in chosen}
    first = min(float(log["time_s"].iloc[0]) for log in logs.values() if len(log))
    last = max(float(log["time_s"].iloc[-1]) for log in logs.values() if len(log))
    t0 = first if t0_s is None else _check_number("--t0", t0_s, "a time in seconds")
    t1 = last if t1_s is None else _check_number("--t1", t1_s, "a time in seconds")
    if not (t0 < t1 and t0 <= last and t1 >= first):
        raise InputError("--t0/--t1", f"{t0:g} to {t1:g} s",
                         f"a window with t0 < t1 overlapping the logged time {first:.4g} to {last:.4g} s")
    t0, t1 = max(t0, first), min(t1, last)
    fmt, target = _output(where, fmt, out)
    frames = frame_count(t0, t1, float(speed), int(fps))
    if frames > MAX_FRAMES:
        asked = f"{frames:.0f}" if frames < 1e12 else f"{frames:.3g}"
        raise InputError("--t0/--t1", f"{t0:g} to {t1:g} s at speed {speed:g} and {fps} fps",
                         f"at most {MAX_FRAMES} frames ({asked} asked): "
                         "a shorter window, a higher --speed or a lower --fps")
    request = AnimationRequest(where, tuple(chosen), t0, t1, float(speed), int(fps), int(dpi), fmt, target)
    return request, metadata, logs


def _check_number(name: str, value: Any, allowed: str, positive: bool = False) -> float:
    if (isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value)
            or (positive and value <= 0)):
        raise InputError(name, value, allowed)
    return float(value)


def _output(directory: Path, fmt: str | None, out: str | os.PathLike | None) -> tuple[str, Path]:
    if fmt is not None and fmt not in FORMATS:
        raise InputError("--format", fmt, " or ".join(FORMATS))
    if out is None:
        fmt = fmt or FORMATS[0]
        target = directory / f"{DEFAULT_NAME}.{fmt}"
    else:
        target = Path(out)
        suffix = target.suffix.lower().lstrip(".")
        if suffix not in FORMATS:
            raise InputError("--out", str(out), "a file name ending in .gif or .mp4")
        if fmt is not None and fmt != suffix:
            raise InputError("--out", str(out), f"a .{fmt} file (--format {fmt})")
        fmt = suffix
    if target.is_dir():
        raise InputError("--out", str(target), "a file name, not a directory")
    parent = target.parent
    if not parent.is_dir() or not os.access(parent, os.W_OK):
        raise InputError("--out", str(target), "a file in an existing, writable directory")
    return fmt, target


def ffmpeg_available() -> bool:
    """matplotlib's ffmpeg writer can run here (an ``ffmpeg`` binary it can find)."""
    from matplotlib import animation

    return animation.writers.is_available("ffmpeg")


# ------------------------------------------------------------------ writing
def _gif_writer(fps: int, key_colours: Sequence[tuple[int, int, int]] = (), colours: int = GIF_COLOURS):
    """A matplotlib ``PillowWriter`` whose frames share one palette of ``colours`` entries, no dithering.

    The palette is ``key_colours`` (kept exact: the margin colour map, the marks) completed by an adaptive
    (median-cut) palette of the first frame for the drawing's other colours and their anti-aliased edges.
    """
    from io import BytesIO

    from matplotlib.animation import PillowWriter
    from PIL import Image

    class PaletteGifWriter(PillowWriter):
        palette: Any = None

        def grab_frame(self, **savefig_kwargs):
            buffer = BytesIO()
            self.fig.savefig(buffer, **{**savefig_kwargs, "format": "rgba", "dpi": self.dpi})
            image = Image.frombuffer("RGBA", self.frame_size, buffer.getbuffer(), "raw", "RGBA", 0, 1).convert("RGB")
            if self.palette is None:
                keys = list(dict.fromkeys(tuple(int(v) for v in c) for c in key_colours))[: colours - 8]
                rest = image.quantize(colors=colours - len(keys), method=Image.Quantize.MEDIANCUT).getpalette()
                entries = [v for c in keys for v in c] + list(rest[: 3 * (colours - len(keys))])
                self.palette = Image.new("P", (1, 1))
                self.palette.putpalette(entries + entries[-3:] * (256 - len(entries) // 3))
            self._frames.append(image.quantize(palette=self.palette, dither=Image.Dither.NONE))

        def finish(self):
            self._frames[0].save(self.outfile, format="GIF", save_all=True, append_images=self._frames[1:],
                                 duration=int(round(1000 / self.fps)), loop=0)

    return PaletteGifWriter(fps=fps)


def render(request: AnimationRequest, metadata: Mapping[str, Any], logs: Mapping[str, Any], *,
           progress: bool = False, say: Callable[[str], None] | None = None) -> AnimationInfo:
    """Draw every frame and write the file (atomically); returns what was written.

    ``say`` receives the one-line note of an MP4 that fell back to GIF (default: stderr).
    """
    from bench.report.animation_view import AnimationFigure, Track

    scene: Scene = scene_from_metadata(metadata)
    fmt, out, note = request.fmt, request.out, ""
    if fmt == "mp4" and not ffmpeg_available():
        fmt, out = "gif", request.out.with_suffix(".gif")
        note = f"ffmpeg not found: wrote a GIF instead ({out})"
        (say or (lambda text: print(f"grfbench: note: {text}", file=sys.stderr)))(note)
    tracks = {label: Track.from_log(label, logs[label], scene.u_min_N) for label in request.enforcers}
    times = request.frame_times_s
    start = time.perf_counter()
    figure = AnimationFigure(tracks, scene, (request.t0_s, request.t1_s), request.speed)
    figure.fig.set_dpi(request.dpi)
    width, height = figure.pixel_size
    if fmt == "gif":
        writer = _gif_writer(request.fps, figure.key_colours())
    else:
        from matplotlib.animation import FFMpegWriter

        writer = FFMpegWriter(fps=request.fps, codec="h264", extra_args=["-pix_fmt", "yuv420p", "-f", "mp4"])
    frames = _frames(times, progress)
    try:
        with _beside(out) as tmp:
            with writer.saving(figure.fig, tmp, request.dpi):
                previous = times[0] - request.speed / request.fps
                for t in frames:
                    figure.update(float(t), float(previous))
                    writer.grab_frame()
                    previous = t
    finally:
        figure.close()
        if hasattr(frames, "close"):
            frames.close()
    seconds = time.perf_counter() - start
    return AnimationInfo(out, fmt, len(times), width, height, out.stat().st_size, seconds, note)


def _frames(times: np.ndarray, progress: bool):
    if not progress:
        return times
    from tqdm import tqdm

    return tqdm(times, desc="frames", unit="frame", leave=False)


@contextlib.contextmanager
def _beside(target: Path):
    """A temporary file name beside ``target``, renamed onto it when the body returns, removed when it raises."""
    fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".tmp", dir=target.parent)
    os.close(fd)
    try:
        yield tmp
        os.chmod(tmp, 0o666 & ~current_umask())
        os.replace(tmp, target)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise


# ------------------------------------------------------- record and link
def record(directory: Path, info: AnimationInfo, request: AnimationRequest, command: str) -> None:
    """Record the animation in ``directory/metadata.json`` and link it from ``directory/report.md``."""
    metadata = read_metadata(directory)
    entries = dict(metadata.get(ANIMATIONS_KEY) or {})
    entries[info.path.name] = {
        "command": command,
        "enforcers": list(request.enforcers),
        "t0_s": request.t0_s,
        "t1_s": request.t1_s,
        "speed": request.speed,
        "fps": request.fps,
        "frames": info.frames,
        "format": info.fmt,
    }
    metadata[ANIMATIONS_KEY] = entries
    atomic_write_json(directory / METADATA_FILE, metadata)
    link_in_report(directory, metadata)


def report_block(metadata: Mapping[str, Any], directory: Path) -> list[str]:
    """The report's lines linking the recorded animations whose file is in ``directory`` ([] if none)."""
    entries = metadata.get(ANIMATIONS_KEY) or {}
    lines: list[str] = []
    for name, entry in entries.items() if isinstance(entries, Mapping) else ():
        if not (directory / name).is_file() or not isinstance(entry, Mapping):
            continue
        enforcers = ", ".join(f"`{e}`" for e in entry.get("enforcers", []))
        speed = float(entry.get("speed", 1.0))
        caption = (f"The runs of {enforcers} side by side, t = {float(entry.get('t0_s', 0)):.2f} to "
                   f"{float(entry.get('t1_s', 0)):.2f} s" + (f", played at {speed:g}x" if speed != 1.0 else "")
                   + ": side and top view, each foot's GRF as an arrow coloured by its friction margin, the pyramid's "
                   "edges (side) and cross-section (top) at each stance foot, red rings on sliding feet; the timeline "
                   "marks where the target violates the model constraint and where a loaded stance foot slides. "
                   f"Made by `{entry.get('command', 'grfbench animate')}`.")
        lines += [f"![animation]({name})", "", caption, ""]
    if not lines:
        return []
    return [BLOCK_START, "### Animation", ""] + lines + [BLOCK_END, ""]


def link_in_report(directory: Path, metadata: Mapping[str, Any]) -> None:
    """Replace the animation block of ``directory/report.md`` (or insert it before the known limitations)."""
    path = directory / "report.md"
    if not path.is_file():
        return
    text = path.read_text(encoding="utf-8")
    lines = report_block(metadata, directory)
    block = "\n".join(lines) + "\n" if lines else ""
    if BLOCK_START in text and BLOCK_END in text:
        head, rest = text.split(BLOCK_START, 1)
        tail = rest.split(BLOCK_END, 1)[1].lstrip("\n")
        text = head + block + tail
    elif _LIMITATIONS_HEADING in text:
        head, tail = text.split(_LIMITATIONS_HEADING, 1)
        text = head + block + _LIMITATIONS_HEADING + tail
    else:
        text = text.rstrip("\n") + "\n\n" + block
    atomic_write_text(path, text)


# ------------------------------------------------------------------ the command
def animate_result(directory: str | os.PathLike, *, enforcers: str | None = None, t0_s: float | None = None,
                   t1_s: float | None = None, speed: float = 1.0, fps: int = DEFAULT_FPS, dpi: int = DEFAULT_DPI,
                   fmt: str | None = None, out: str | os.PathLike | None = None, command: str = "grfbench animate",
                   progress: bool = False) -> AnimationInfo:
    """``grfbench animate DIR``: check the inputs (:func:`make_request`), render, and when the file is written
    into ``directory`` itself, record it there (:func:`record`, under the directory's output lock).

    ``command`` is the command line recorded with the animation (what ``grfbench reproduce`` compares with
    a manifest's ``then``). Bad input raises :class:`~plant.exceptions.InputError` (exit status 2).
    """
    request, metadata, logs = make_request(directory, enforcers=enforcers, t0_s=t0_s, t1_s=t1_s, speed=speed,
                                           fps=fps, dpi=dpi, fmt=fmt, out=out)
    inside = request.out.resolve().parent == request.directory.resolve()
    lock = output_lock(request.directory, field="DIR") if inside else contextlib.nullcontext()
    with lock:
        info = render(request, metadata, logs, progress=progress)
        if inside:
            record(request.directory, info, request, command)
    return info
