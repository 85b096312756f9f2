"""Top-down pygame rendering of the free-floating space robot and its target.

The world frame is inertial with its origin at the system centre of mass, x right
and y up (SI units).  Frames are drawn on an off-screen ``pygame.Surface`` so
``rgb_array`` rendering needs no display; only :meth:`Renderer.show` opens a window.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np
from gymnasium.error import DependencyNotInstalled

from .config import InputTypeError, short_repr

if TYPE_CHECKING:
    from .kinematics import VirtualManipulator
    from .target import TargetMotion
    from .world import RobotWorld

Point = tuple[float, float]

_MIN_PIXELS = 64
# Largest canvas side: a 4096² RGB frame is 48 MiB; pygame itself fails somewhere above 16384.
_MAX_PIXELS = 4096
RENDER_SIZE_RANGE_PX = (_MIN_PIXELS, _MAX_PIXELS)

_BACKGROUND = (246, 246, 242)
_AXIS = (224, 224, 218)
_TEXT = (30, 30, 30)
_RWS = (150, 150, 150)
_GWS = (40, 160, 70)
_CWS = (50, 100, 220)
_PATH = (215, 120, 120)
_BASE_FILL = (190, 200, 215)
_BASE_EDGE = (60, 70, 90)
_WHEEL_FILL = (110, 120, 140)
_WHEEL_SPOKE = (250, 250, 250)
_LINK1 = (85, 90, 105)
_LINK2 = (115, 120, 135)
_GRIPPER = (230, 150, 30)
_JOINT = (35, 35, 35)
_TARGET = (210, 40, 40)
_CAPTURE = (150, 40, 170)
_GAUGE_OK = (60, 150, 90)
_GAUGE_SAT = (220, 30, 30)
_GAUGE_FRAME = (90, 90, 90)

_SATURATION_WARNING = 0.9
_DASH_PX = 8.0
_GAP_PX = 6.0


@dataclass(frozen=True)
class Snapshot:
    """Everything the renderer draws for one instant (SI units, CoM-centred inertial frame, y up).

    ``wheel_angle`` is the rotor angle (rad), drawn as a spoke at that inertial angle.
    ``target_path`` is an N×2 array (m; may have shape (0, 2)); it is excluded from
    equality and hashing because arrays support neither.
    """

    t: float  # s
    case: str  # "A".."D"
    status: str  # "running", "captured", "collision", "time limit", ...
    base_position: Point  # m
    base_attitude: float  # rad
    base_half_size: float  # m; the base is a square of side 2*half
    link1: tuple[Point, Point]  # (joint 1, joint 2), m
    link2: tuple[Point, Point]  # (joint 2, end effector), m
    link_radius: float  # m
    gripper_length: float  # m, distal part of link 2
    wheel_angle: float  # rad
    wheel_momentum_fraction: float  # stored momentum / capacity, in [-1, 1]
    end_effector: Point  # m
    target_position: Point  # m
    target_radius: float  # m
    target_path: np.ndarray = field(compare=False, repr=False)  # N×2, m
    rws_radius: float  # m, reachable workspace, centred at the origin
    gws_radius: float  # m, guaranteed workspace, centred at the origin
    cws_center: Point  # m, constrained workspace of the current base attitude
    cws_radius: float  # m
    capture_point: Point | None = None  # m, planned capture point


def world_snapshot(
    world: RobotWorld,
    vm: VirtualManipulator,
    target: TargetMotion,
    target_radius: float,
    target_path: np.ndarray,
    t: float,
    case: str,
    status: str,
) -> Snapshot:
    """A :class:`Snapshot` of the true state of ``world`` and ``target`` (never steps physics), ``vm``'s workspaces."""
    w = world
    p = w.params
    th0 = w.base.angle
    j1 = w.base.local_to_world((p.base_to_joint1, 0.0))
    j2 = w.link1.local_to_world((p.com_to_next[0], 0.0))
    sensed = w.sense()
    ee = sensed[7:9]
    h_w = sensed[6]
    return Snapshot(
        t=t,
        case=case,
        status=status,
        base_position=tuple(w.base.position),
        base_attitude=th0,
        base_half_size=p.base_half_size,
        link1=(tuple(j1), tuple(j2)),
        link2=(tuple(j2), tuple(ee)),
        link_radius=p.link_radius,
        gripper_length=p.gripper_length,
        wheel_angle=w.wheel.angle,
        wheel_momentum_fraction=h_w / w.limits.wheel_momentum_max,
        end_effector=tuple(ee),
        target_position=tuple(target.position),
        target_radius=target_radius,
        target_path=target_path,
        rws_radius=vm.rws_radius,
        gws_radius=vm.gws_radius,
        cws_center=tuple(vm.cws_center(th0)),
        cws_radius=vm.cws_radius,
        capture_point=None,
    )


def _check_size(name: str, value: Any) -> int:
    if (
        isinstance(value, (bool, np.bool_))
        or not isinstance(value, (int, np.integer))
        or not _MIN_PIXELS <= value <= _MAX_PIXELS
    ):
        raise ValueError(f"{name} must be an int in [{_MIN_PIXELS}, {_MAX_PIXELS}] (pixels), got {value!r}")
    return int(value)


def check_render_size(render_size: Any) -> tuple[int, int]:
    """``render_size`` as ``(width, height)`` ints in ``RENDER_SIZE_RANGE_PX``, or an error naming it.

    Checked when the env is made, not at the first ``render()``, where pygame
    would fail on a huge canvas with its own ``pygame.error``.
    """
    expected = f"a (width, height) pair of ints in [{_MIN_PIXELS}, {_MAX_PIXELS}] pixels"
    if not isinstance(render_size, (tuple, list, np.ndarray)) or len(render_size) != 2:
        raise InputTypeError(f"SpaceCaptureEnv.render_size must be {expected}, got {short_repr(render_size)}")
    for v in render_size:
        if isinstance(v, (bool, np.bool_)) or not isinstance(v, (int, np.integer)):
            raise InputTypeError(f"SpaceCaptureEnv.render_size must be {expected}, got {short_repr(render_size)}")
        if not _MIN_PIXELS <= v <= _MAX_PIXELS:
            raise ValueError(f"SpaceCaptureEnv.render_size must be {expected}, got {short_repr(render_size)}")
    return int(render_size[0]), int(render_size[1])


class Renderer:
    """Draws :class:`Snapshot` objects to RGB arrays and, on request, to a pygame window."""

    def __init__(self, width: int = 600, height: int = 600, view_half_extent_m: float = 4.5) -> None:
        """Set up an off-screen canvas of ``width``×``height`` pixels.

        ``view_half_extent_m`` (m) is the half-width of the square world region that
        fits the shorter side of the canvas, centred on the system CoM.
        """
        self.width = _check_size("width", width)
        self.height = _check_size("height", height)
        try:
            extent = float(view_half_extent_m)
        except (TypeError, ValueError):
            extent = math.nan
        if isinstance(view_half_extent_m, bool) or not math.isfinite(extent) or extent <= 0.0:
            raise ValueError(f"view_half_extent_m must be a finite float > 0 (m), got {view_half_extent_m!r}")
        self.view_half_extent_m = extent

        os.environ.setdefault("PYGAME_HIDE_SUPPORT_PROMPT", "1")
        try:
            import pygame
        except ImportError as exc:
            raise DependencyNotInstalled('pygame is not installed; run `pip install "spacecapture[render]"`') from exc
        self._pg = pygame

        self._scale = min(self.width, self.height) / (2.0 * extent)  # px per m
        self._cx = self.width / 2.0
        self._cy = self.height / 2.0
        self._surface = pygame.Surface((self.width, self.height))
        self._font: Any = None
        self._legend: list[tuple[Any, tuple[int, int, int]]] = []
        try:
            pygame.font.init()
            self._font = pygame.font.Font(None, max(14, round(self.height / 32)))
            self._legend = [
                (self._font.render(label, True, colour), colour)
                for label, colour in (("RWS", _RWS), ("CWS", _CWS), ("GWS", _GWS))
            ]
            self._gauge_label = self._font.render("wheel h", True, _TEXT)
        except Exception:  # text is optional: any font failure just drops it
            self._font = None
        self._window: Any = None
        self._clock: Any = None

    # ------------------------------------------------------------------ helpers
    def _px(self, p: Point) -> tuple[float, float]:
        return self._cx + p[0] * self._scale, self._cy - p[1] * self._scale

    def _len(self, metres: float, minimum: int = 1) -> int:
        return max(minimum, round(metres * self._scale))

    def _bar(self, a: Point, b: Point, radius_px: float, colour: tuple[int, int, int]) -> None:
        """Rounded bar between world points ``a`` and ``b`` (m) with half-width ``radius_px``."""
        draw = self._pg.draw
        ax, ay = self._px(a)
        bx, by = self._px(b)
        dx, dy = bx - ax, by - ay
        n = math.hypot(dx, dy)
        if n > 1e-9:
            ox, oy = -dy / n * radius_px, dx / n * radius_px
            draw.polygon(
                self._surface, colour, [(ax + ox, ay + oy), (bx + ox, by + oy), (bx - ox, by - oy), (ax - ox, ay - oy)]
            )
        r = max(1, round(radius_px))
        draw.circle(self._surface, colour, (ax, ay), r)
        draw.circle(self._surface, colour, (bx, by), r)

    def _dashed_path(self, path: Any) -> None:
        pts = np.asarray(path, dtype=float).reshape(-1, 2)
        if len(pts) < 2:
            return
        pts = pts[np.all(np.isfinite(pts), axis=1)]
        if len(pts) < 2:
            return
        xs = self._cx + pts[:, 0] * self._scale
        ys = self._cy - pts[:, 1] * self._scale
        s = np.concatenate(([0.0], np.cumsum(np.hypot(np.diff(xs), np.diff(ys)))))
        if s[-1] < 1.0:
            return
        starts = np.arange(0.0, s[-1], _DASH_PX + _GAP_PX)
        ends = np.minimum(starts + _DASH_PX, s[-1])
        x0, y0 = np.interp(starts, s, xs), np.interp(starts, s, ys)
        x1, y1 = np.interp(ends, s, xs), np.interp(ends, s, ys)
        line = self._pg.draw.line
        for seg in zip(x0.tolist(), y0.tolist(), x1.tolist(), y1.tolist(), strict=True):
            line(self._surface, _PATH, seg[0:2], seg[2:4], 1)

    def _circle_outline(self, centre: Point, radius_m: float, colour: tuple[int, int, int], width: int) -> None:
        if radius_m > 0.0 and math.isfinite(radius_m):
            self._pg.draw.circle(self._surface, colour, self._px(centre), self._len(radius_m), width)

    # ------------------------------------------------------------------ drawing
    def render(self, snapshot: Snapshot) -> np.ndarray:
        """Draw ``snapshot`` and return it as a uint8 array of shape (height, width, 3); never steps physics."""
        pg = self._pg
        draw = pg.draw
        surf = self._surface
        s = snapshot
        surf.fill(_BACKGROUND)

        # Faint axes through the system CoM (the inertial origin).
        ox, oy = self._px((0.0, 0.0))
        draw.line(surf, _AXIS, (0, oy), (self.width, oy), 1)
        draw.line(surf, _AXIS, (ox, 0), (ox, self.height), 1)

        self._circle_outline((0.0, 0.0), s.rws_radius, _RWS, 1)
        self._circle_outline(s.cws_center, s.cws_radius, _CWS, 2)
        self._circle_outline((0.0, 0.0), s.gws_radius, _GWS, 2)
        draw.circle(surf, _CWS, self._px(s.cws_center), 2)
        self._dashed_path(s.target_path)

        # Base: a square of side 2*half rotated by the attitude.
        bx, by = s.base_position
        c, sn = math.cos(s.base_attitude), math.sin(s.base_attitude)
        h = s.base_half_size
        corners = [
            self._px((bx + c * u - sn * v, by + sn * u + c * v)) for u, v in ((h, h), (-h, h), (-h, -h), (h, -h))
        ]
        draw.polygon(surf, _BASE_FILL, corners)
        draw.polygon(surf, _BASE_EDGE, corners, 2)

        # Reaction-wheel rotor with a spoke, so its spin is visible.
        centre = self._px(s.base_position)
        r_wheel = max(4, round(0.45 * h * self._scale))
        draw.circle(surf, _WHEEL_FILL, centre, r_wheel)
        draw.circle(surf, _BASE_EDGE, centre, r_wheel, 1)
        spoke = (centre[0] + r_wheel * math.cos(s.wheel_angle), centre[1] - r_wheel * math.sin(s.wheel_angle))
        draw.line(surf, _WHEEL_SPOKE, centre, spoke, 2)

        # Arm: link 1, link 2 proper, then the gripper as the distal part of link 2.
        r_link = max(2.0, s.link_radius * self._scale)
        self._bar(s.link1[0], s.link1[1], r_link, _LINK1)
        (jx, jy), (ex, ey) = s.link2
        dx, dy = ex - jx, ey - jy
        length = math.hypot(dx, dy)
        if length > 1e-12:
            ux, uy = dx / length, dy / length
        else:
            ux, uy = 1.0, 0.0
        g = min(max(s.gripper_length, 0.0), length)
        wrist = (ex - ux * g, ey - uy * g)
        self._bar((jx, jy), wrist, r_link, _LINK2)
        self._draw_gripper(wrist, (ex, ey), (ux, uy), g, r_link)
        for joint in (s.link1[0], s.link1[1]):
            jp = self._px(joint)
            draw.circle(surf, _JOINT, jp, max(3, round(r_link * 0.8)))
            draw.circle(surf, _BASE_FILL, jp, max(1, round(r_link * 0.35)))

        # Target and planned capture point.
        tp = self._px(s.target_position)
        draw.circle(surf, _TARGET, tp, self._len(s.target_radius, minimum=4))
        draw.circle(surf, _JOINT, tp, self._len(s.target_radius, minimum=4), 1)
        if s.capture_point is not None:
            cx, cy = self._px(s.capture_point)
            arm = 6
            draw.line(surf, _CAPTURE, (cx - arm, cy - arm), (cx + arm, cy + arm), 2)
            draw.line(surf, _CAPTURE, (cx - arm, cy + arm), (cx + arm, cy - arm), 2)
        draw.circle(surf, _JOINT, self._px(s.end_effector), 2)

        self._draw_gauge(s.wheel_momentum_fraction)
        if self._font is not None:
            self._draw_text(s)

        # tobytes is row-major (H, W, 3) already, avoiding surfarray's (W, H) transpose.
        raw = pg.image.tobytes(surf, "RGB")
        return np.frombuffer(raw, dtype=np.uint8).reshape(self.height, self.width, 3).copy()

    def _draw_gripper(self, wrist: Point, tip: Point, u: Point, g: float, r_link: float) -> None:
        """Gripper from ``wrist`` to ``tip`` (m): a thinner shaft ending in an open two-finger jaw."""
        draw = self._pg.draw
        surf = self._surface
        wp, tp = self._px(wrist), self._px(tip)
        draw.line(surf, _GRIPPER, wp, tp, max(2, round(r_link)))
        # Pixel-space unit vectors along and across the gripper (y flipped).
        ax, ay = u[0], -u[1]
        nx, ny = -ay, ax
        jaw_len = max(6.0, 0.5 * g * self._scale)
        spread = max(4.0, 1.2 * r_link)
        palm_a = (tp[0] + nx * spread, tp[1] + ny * spread)
        palm_b = (tp[0] - nx * spread, tp[1] - ny * spread)
        draw.line(surf, _GRIPPER, palm_a, palm_b, 3)
        for side in (1.0, -1.0):
            base = (tp[0] + side * nx * spread, tp[1] + side * ny * spread)
            finger = (
                base[0] + ax * jaw_len + side * nx * 0.4 * spread,
                base[1] + ay * jaw_len + side * ny * 0.4 * spread,
            )
            draw.line(surf, _GRIPPER, base, finger, 3)

    def _draw_gauge(self, fraction: float) -> None:
        """Horizontal momentum bar, zero in the middle; red near saturation."""
        draw = self._pg.draw
        f = float(fraction)
        f = 0.0 if not math.isfinite(f) else min(1.0, max(-1.0, f))
        w = max(40, round(self.width * 0.25))
        hgt = max(6, round(self.height * 0.018))
        x0 = self.width - w - 10
        y0 = 10
        mid = x0 + w / 2.0
        colour = _GAUGE_SAT if abs(f) > _SATURATION_WARNING else _GAUGE_OK
        fill_w = abs(f) * w / 2.0
        if fill_w >= 0.5:
            left = mid if f >= 0 else mid - fill_w
            draw.rect(self._surface, colour, (round(left), y0, max(1, round(fill_w)), hgt))
        draw.rect(self._surface, _GAUGE_FRAME, (x0, y0, w, hgt), 1)
        draw.line(self._surface, _GAUGE_FRAME, (mid, y0 - 2), (mid, y0 + hgt + 1), 1)
        if self._font is not None:
            label = self._gauge_label
            self._surface.blit(label, (x0 - label.get_width() - 6, y0 + (hgt - label.get_height()) // 2))

    def _draw_text(self, s: Snapshot) -> None:
        font = self._font
        line = font.render(f"t = {s.t:7.2f} s   case {s.case}   {s.status}", True, _TEXT)
        self._surface.blit(line, (10, 8))
        x = 10
        y = self.height - line.get_height() - 8
        for text, colour in self._legend:
            self._pg.draw.line(
                self._surface, colour, (x, y + text.get_height() // 2), (x + 14, y + text.get_height() // 2), 2
            )
            self._surface.blit(text, (x + 18, y))
            x += 18 + text.get_width() + 12

    # ------------------------------------------------------------------ window
    def show(self, frame: np.ndarray, fps: float) -> None:
        """Display ``frame`` (uint8, (H, W, 3)) in a pygame window, pump events and limit to ``fps`` (Hz)."""
        arr = np.asarray(frame)
        if arr.ndim != 3 or arr.shape[2] != 3 or arr.dtype != np.uint8:
            raise ValueError(f"frame must be a uint8 array of shape (H, W, 3), got {arr.dtype} {arr.shape}")
        rate = float(fps)
        if not math.isfinite(rate) or rate <= 0.0:
            raise ValueError(f"fps must be a finite float > 0 (Hz), got {fps!r}")
        pg = self._pg
        height, width = arr.shape[:2]
        if self._window is None or self._window.get_size() != (width, height):
            pg.display.init()
            self._window = pg.display.set_mode((width, height))
            pg.display.set_caption("spacecapture")
            self._clock = pg.time.Clock()
        image = pg.image.frombuffer(np.ascontiguousarray(arr).tobytes(), (width, height), "RGB")
        self._window.blit(image, (0, 0))
        pg.event.pump()
        pg.display.flip()
        self._clock.tick(rate)

    def close(self) -> None:
        """Close the window if one is open; safe to call more than once."""
        if self._window is not None:
            self._pg.display.quit()
            self._window = None
            self._clock = None
