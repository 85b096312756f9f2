"""The figures of Xu et al. (2009) for one recorded episode, and animation writing.

* :func:`fig6_attitude_and_joints` — base attitude θ0 and joint angles θ1, θ2 (deg) against time (s), Fig. 6;
* :func:`fig7_target_relative` — target position relative to the end effector (m) against time, Fig. 7;
* :func:`fig8_snapshots` — robot, target and workspaces (RWS, GWS, current CWS) at a few instants, Fig. 8;
* :func:`write_video` — frames to a GIF (or MP4 when an ffmpeg backend is installed).

The ``record`` argument is an :class:`agents.evaluate.EpisodeRecord` (from
``run_episode(..., record=True)``).  Figures are drawn on matplotlib's Agg
canvas without pyplot (no global state, no display), rendered to memory and
written with :func:`spacecapture_env.io.atomic_write_bytes`.  matplotlib and
imageio are imported inside the functions, so importing this module is cheap.
"""

from __future__ import annotations

import importlib.util
import io
import math
import os
import tempfile
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from spacecapture_env.io import atomic_write_bytes

from .exit_cleanup import STALE_TEMP_AGE_S, sweep_temp_files

DPI = 120
SNAPSHOT_COUNT = 6  # Fig. 8 draws at most this many instants (first and last included)
VIDEO_SUFFIXES = (".gif", ".mp4")

_BASE_FILL = "#bec8d7"
_BASE_EDGE = "#3c465a"
_LINK1 = "#555a69"
_LINK2 = "#737887"
_GRIPPER = "#e6961e"
_TARGET = "#d22828"
_RWS = "#969696"
_GWS = "#28a046"
_CWS = "#3264dc"
_PATH = "#d77878"
_CAPTURE = "#9628aa"


def _figure(figsize: tuple[float, float], nrows: int = 1, ncols: int = 1, **kwargs: Any) -> tuple[Any, Any]:
    """A matplotlib Figure on an Agg canvas (no pyplot) and its axes."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=figsize, dpi=DPI, layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(nrows, ncols, **kwargs)
    return fig, axes


def save_figure(fig: Any, path: str | os.PathLike) -> Path:
    """Render ``fig`` to memory in the format of ``path``'s suffix (PNG when none), then write it atomically."""
    target = Path(path)
    fmt = target.suffix.lstrip(".").lower() or "png"
    buffer = io.BytesIO()
    fig.savefig(buffer, format=fmt, dpi=DPI)
    _sweep_leftovers(target)
    atomic_write_bytes(target, buffer.getvalue())
    return target


def _sweep_leftovers(target: Path) -> None:
    # A writer killed by SIGKILL mid-write leaves ".<name>.<random>.tmp"; one that old is no writer in flight.
    sweep_temp_files(target.parent, recursive=False, min_age_s=STALE_TEMP_AGE_S, target_names=(target.name,))


def _plan_value(record: Any, key: str) -> Any:
    plan = getattr(record, "plan", None)
    if not plan:
        return None
    return plan.get(key)


def _nearest_turn(angle_deg: float, reference_deg: float) -> float:
    """``angle_deg`` shifted by whole turns to lie within 180° of ``reference_deg``."""
    return angle_deg + 360.0 * round((reference_deg - angle_deg) / 360.0)


def fig6_attitude_and_joints(record: Any, path: str | os.PathLike) -> Path:
    """Fig. 6: base attitude θ0 and joint angles θ1, θ2 (deg) against time (s), written to ``path`` (PNG).

    The plan's rendezvous attitude θ0_bst and capture configuration Θ_bst, when
    the policy had them, are dashed horizontal lines in the matching colours
    (shifted by whole turns next to the trace's final value).
    """
    fig, ax = _figure((7.0, 4.2))
    t = np.asarray(record.t)
    traces = {
        "θ0 (base)": np.degrees(np.asarray(record.base_attitude)),
        "θ1 (joint 1)": np.degrees(np.unwrap(np.asarray(record.joint_angles)[:, 0])),
        "θ2 (joint 2)": np.degrees(np.unwrap(np.asarray(record.joint_angles)[:, 1])),
    }
    colours = ("#1f77b4", "#d62728", "#2ca02c")
    for (label, values), colour in zip(traces.items(), colours, strict=True):
        ax.plot(t, values, color=colour, lw=1.6, label=label)
    planned: list[tuple[float | None, str, str]] = []
    attitude = _plan_value(record, "rendezvous_attitude")
    planned.append((attitude, colours[0], "θ0 planned (rendezvous attitude)"))
    config = _plan_value(record, "capture_configuration")
    if config is not None:
        planned.append((config[0], colours[1], "θ1 planned (capture configuration)"))
        planned.append((config[1], colours[2], "θ2 planned (capture configuration)"))
    for (value, colour, label), values in zip(planned, traces.values(), strict=False):
        if value is None or not math.isfinite(float(value)):
            continue
        level = _nearest_turn(math.degrees(float(value)), float(values[-1]))
        ax.axhline(level, color=colour, ls="--", lw=1.0, alpha=0.8, label=label)
    ax.set_xlabel("time t (s)")
    ax.set_ylabel("angle (deg)")
    ax.set_title(f"Base attitude and joint angles — {_episode_label(record)}")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="best", fontsize=8)
    return save_figure(fig, path)


def fig7_target_relative(record: Any, path: str | os.PathLike) -> Path:
    """Fig. 7: target position relative to the end effector, x and y (m), against time (s), to ``path`` (PNG).

    Top: the whole episode.  Bottom: the same in mm, zoomed on the capture
    tolerance band ±ε_p (the env's ``capture_tolerance_m``, 10 mm by default), shaded in both.
    """
    fig, (top, bottom) = _figure((7.0, 5.6), 2, 1, sharex=True)
    t = np.asarray(record.t)
    rel = np.asarray(record.target_relative)
    tol = float(record.capture_tolerance)
    for ax, scale, unit in ((top, 1.0, "m"), (bottom, 1000.0, "mm")):
        ax.axhspan(-tol * scale, tol * scale, color="#2ca02c", alpha=0.15, lw=0, label=f"±{tol * 1000:g} mm tolerance")
        ax.axhline(0.0, color="0.4", lw=0.8)
        ax.plot(t, rel[:, 0] * scale, color="#1f77b4", lw=1.5, label="x_target − x_e")
        ax.plot(t, rel[:, 1] * scale, color="#d62728", lw=1.5, label="y_target − y_e")
        ax.set_ylabel(f"relative position ({unit})")
        ax.grid(True, alpha=0.3)
    bottom.set_ylim(-6.0 * tol * 1000.0, 6.0 * tol * 1000.0)
    bottom.set_xlabel("time t (s)")
    top.set_title(f"Target relative to the end effector — {_episode_label(record)}")
    top.legend(loc="best", fontsize=8)
    return save_figure(fig, path)


def _episode_label(record: Any) -> str:
    parts = [p for p in (getattr(record, "policy", None), getattr(record, "env_id", None)) if p]
    parts.append(str(getattr(record, "termination_reason", "")))
    return ", ".join(parts)


def pick_snapshots(snapshots: Sequence[Any], count: int = SNAPSHOT_COUNT) -> list[int]:
    """Indices of at most ``count`` evenly spread snapshots, always the first and the last."""
    n = len(snapshots)
    if n == 0:
        return []
    picks = np.unique(np.round(np.linspace(0, n - 1, min(count, n))).astype(int))
    return [int(i) for i in picks]


def _draw_robot(ax: Any, s: Any, alpha: float, z: float) -> None:
    from matplotlib.patches import Circle, Polygon

    bx, by = s.base_position
    c, sn = math.cos(s.base_attitude), math.sin(s.base_attitude)
    h = s.base_half_size
    corners = [(bx + c * u - sn * v, by + sn * u + c * v) for u, v in ((h, h), (-h, h), (-h, -h), (h, -h))]
    ax.add_patch(Polygon(corners, closed=True, fc=_BASE_FILL, ec=_BASE_EDGE, lw=1.2, alpha=alpha, zorder=z))
    width = 4.5
    (j1, j2), (_, ee) = s.link1, s.link2
    ax.plot([j1[0], j2[0]], [j1[1], j2[1]], color=_LINK1, lw=width, alpha=alpha, solid_capstyle="round", zorder=z + 1)
    length = math.hypot(ee[0] - j2[0], ee[1] - j2[1])
    g = min(max(float(s.gripper_length), 0.0), length)
    frac = 1.0 - g / length if length > 1e-12 else 1.0
    wrist = (j2[0] + frac * (ee[0] - j2[0]), j2[1] + frac * (ee[1] - j2[1]))
    ax.plot(
        [j2[0], wrist[0]], [j2[1], wrist[1]], color=_LINK2, lw=width, alpha=alpha, solid_capstyle="round", zorder=z + 1
    )
    ax.plot([wrist[0], ee[0]], [wrist[1], ee[1]], color=_GRIPPER, lw=2.5, alpha=alpha, zorder=z + 1)
    for joint in (j1, j2):
        ax.add_patch(Circle(joint, 0.04, fc="#232323", alpha=alpha, zorder=z + 2))
    radius = max(s.target_radius, 0.03)
    ax.add_patch(Circle(s.target_position, radius, fc=_TARGET, ec="k", lw=0.5, alpha=alpha, zorder=z + 3))


def fig8_snapshots(record: Any, path: str | os.PathLike, count: int = SNAPSHOT_COUNT) -> Path:
    """Fig. 8: the robot, target and target path at up to ``count`` instants, with the RWS, GWS and CWS circles.

    One axes in the inertial frame centred on the system CoM (m); earlier
    instants fade (lower alpha), each is labelled with its time (s).  The RWS
    and GWS are fixed circles about the CoM; the CWS of each instant's base
    attitude is drawn in its instant's alpha; the plan's capture point, if any, is a cross.
    """
    from matplotlib.lines import Line2D
    from matplotlib.patches import Circle

    snapshots = list(record.snapshots)
    if not snapshots:
        raise ValueError("record has no snapshots: run the episode with record=True")
    picks = pick_snapshots(snapshots, count)
    fig, ax = _figure((7.0, 7.0))
    first, last = snapshots[0], snapshots[-1]
    ax.add_patch(Circle((0.0, 0.0), first.rws_radius, fill=False, ec=_RWS, lw=1.2, ls="-", zorder=1))
    ax.add_patch(Circle((0.0, 0.0), first.gws_radius, fill=False, ec=_GWS, lw=1.6, zorder=1))
    path_points = np.asarray(first.target_path, dtype=float).reshape(-1, 2)
    if len(path_points) >= 2:
        ax.plot(path_points[:, 0], path_points[:, 1], color=_PATH, ls="--", lw=1.0, zorder=1)
    track = np.asarray(record.target_position, dtype=float).reshape(-1, 2)
    if len(track) >= 2:
        ax.plot(track[:, 0], track[:, 1], color=_TARGET, lw=1.0, alpha=0.6, zorder=2)
    ee_track = np.asarray(record.ee_position, dtype=float).reshape(-1, 2)
    if len(ee_track) >= 2:
        ax.plot(ee_track[:, 0], ee_track[:, 1], color=_GRIPPER, lw=1.0, alpha=0.6, zorder=2)

    extent = [first.rws_radius + 0.3]
    m = len(picks)
    for rank, index in enumerate(picks):
        s = snapshots[index]
        alpha = 0.25 + 0.75 * (rank / (m - 1) if m > 1 else 1.0)
        z = 3 + 4 * rank
        ax.add_patch(Circle(s.cws_center, s.cws_radius, fill=False, ec=_CWS, lw=1.0, alpha=alpha * 0.8, zorder=2))
        _draw_robot(ax, s, alpha, z)
        tx, ty = s.target_position
        ax.annotate(
            f"{s.t:.0f} s",
            (tx, ty),
            xytext=(6, 6),
            textcoords="offset points",
            fontsize=8,
            alpha=alpha,
            zorder=z + 3,
        )
        extent.append(max(abs(tx), abs(ty)) + 0.3)
    if last.capture_point is not None:
        ax.plot(*last.capture_point, marker="x", color=_CAPTURE, ms=9, mew=2, zorder=40)
    half = min(max(extent), 6.0)
    ax.set_xlim(-half, half)
    ax.set_ylim(-half, half)
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.grid(True, alpha=0.25)
    ax.set_title(f"Snapshots — {_episode_label(record)}")
    handles = [
        Line2D([], [], color=_RWS, lw=1.2, label=f"RWS (r = {first.rws_radius:.2f} m)"),
        Line2D([], [], color=_GWS, lw=1.6, label=f"GWS (r = {first.gws_radius:.2f} m)"),
        Line2D([], [], color=_CWS, lw=1.0, label=f"CWS of the current attitude (r = {first.cws_radius:.2f} m)"),
        Line2D([], [], color=_PATH, ls="--", lw=1.0, label="nominal target path"),
        Line2D([], [], color=_TARGET, marker="o", ls="", label="target"),
        Line2D([], [], color=_GRIPPER, lw=1.0, label="end-effector track"),
    ]
    if last.capture_point is not None:
        handles.append(Line2D([], [], color=_CAPTURE, marker="x", ls="", mew=2, label="planned capture point"))
    ax.legend(handles=handles, loc="best", fontsize=7, framealpha=0.85)
    return save_figure(fig, path)


def ffmpeg_available() -> bool:
    """Whether imageio can write MP4 here (the ``imageio-ffmpeg`` or ``av`` package is installed)."""
    return any(importlib.util.find_spec(name) is not None for name in ("imageio_ffmpeg", "av"))


def _check_frames(frames: Sequence[np.ndarray]) -> np.ndarray:
    if len(frames) == 0:
        raise ValueError("frames must hold at least one frame")
    stack = np.asarray(frames)
    if stack.ndim != 4 or stack.shape[-1] != 3 or stack.dtype != np.uint8:
        raise ValueError(f"frames must be uint8 arrays of shape (H, W, 3), got {stack.dtype} {stack.shape[1:]}")
    return stack


def write_video(frames: Sequence[np.ndarray], path: str | os.PathLike, fps: float) -> Path:
    """Write ``frames`` (uint8 (H, W, 3) arrays) as an animation at ``fps`` frames per second; returns the path.

    ``.gif``: via imageio's Pillow plugin, looping.  ``.mp4``: via an ffmpeg
    backend (``imageio-ffmpeg`` or ``av``); without one, ``ValueError`` (no
    GIF is written in its place).
    The file is encoded in memory (or a private temporary folder) and then
    written atomically.
    """
    import imageio.v3 as iio

    target = Path(path)
    suffix = target.suffix.lower()
    if suffix not in VIDEO_SUFFIXES:
        raise ValueError(f"video path must end in one of {VIDEO_SUFFIXES}, got {str(target)!r}")
    rate = float(fps)
    if not math.isfinite(rate) or rate <= 0.0:
        raise ValueError(f"fps must be a finite number > 0 (frames per second), got {fps!r}")
    stack = _check_frames(frames)
    _sweep_leftovers(target)
    if suffix == ".mp4":
        if not ffmpeg_available():
            # Refused, not replaced by a GIF: a file named .mp4 must be one (callers check this up front too).
            raise ValueError(
                f"writing {str(target)!r} needs an ffmpeg backend for imageio: pip install imageio-ffmpeg "
                '(part of the render extra: pip install -e ".[render]"), or write a .gif'
            )
        with tempfile.TemporaryDirectory() as folder:
            tmp = Path(folder) / "video.mp4"
            iio.imwrite(tmp, stack, fps=rate)
            atomic_write_bytes(target, tmp.read_bytes())
        return target
    data = iio.imwrite("<bytes>", stack, extension=".gif", duration=1000.0 / rate, loop=0)
    atomic_write_bytes(target, data)
    return target


__all__ = [
    "fig6_attitude_and_joints",
    "fig7_target_relative",
    "fig8_snapshots",
    "pick_snapshots",
    "save_figure",
    "write_video",
]
