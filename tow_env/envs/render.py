"""Side view of the towing system for ``render_mode="rgb_array"``: plain numpy drawing, no display.

The layout (heights, sizes) is schematic; positions along x follow ``TowingParams``. Vertical
displacements, pitch angles and road heights are exaggerated ``EXAGGERATION`` times so that
millimetre motions show. A caption across the top gives what a viewer of a video needs to read
the motion: the episode time, the towing speed, and the tractor CG and nose-gear accelerations
of the last control step (RMS over its physics steps, the quantities the reward penalises) with
their running RMS over the episode. The caption is drawn with Pillow (matplotlib's own image
library), whose built-in font needs no font file.
"""

from __future__ import annotations

import numpy as np
from PIL import Image, ImageDraw, ImageFont

from ..road import fade_window
from .core import TowingCore
from .step import INFO_KEYS, OUT_INFO

HEIGHT, WIDTH = 240, 720  # pixels
EXAGGERATION = 30.0
X_RANGE = (-19.5, 2.0)  # m, relative to the tractor CG (forward to the right)
Y_RANGE = (-0.5, 5.5)  # m
SKY, GROUND, TRACTOR, WHEEL, AIRCRAFT, ROD, STRUT = (
    (235, 242, 250),
    (120, 110, 100),
    (230, 160, 20),
    (40, 40, 40),
    (200, 205, 215),
    (200, 30, 30),
    (90, 90, 110),
)
TEXT = (20, 20, 30)
_OUT = {key: OUT_INFO + j for j, key in enumerate(INFO_KEYS)}  # caption values in the core's out columns


def caption(core: TowingCore, i: int) -> str:
    """The frame's caption for env ``i``: time, speed, and both accelerations (step and episode RMS)."""
    out = core.out[:, i]
    step_t, step_n = np.sqrt(np.maximum(out[[_OUT["tractor_acc_ms"], _OUT["nose_gear_acc_ms"]]], 0.0))
    return (
        f"t {out[_OUT['time']]:6.2f} s   {out[_OUT['speed_kmh']]:4.1f} km/h   "
        f"tractor CG {step_t:5.3f} m/s^2 (RMS {out[_OUT['tractor_acc_rms']]:5.3f})   "
        f"nose gear {step_n:5.3f} m/s^2 (RMS {out[_OUT['nose_gear_acc_rms']]:5.3f})"
    )


def _write(img: np.ndarray, text: str) -> np.ndarray:
    image = Image.fromarray(img)
    ImageDraw.Draw(image).text((6, 4), text, fill=TEXT, font=ImageFont.load_default())
    return np.array(image)  # writable, as the drawing was


class _Canvas:
    """An RGB image with metre coordinates (x forward, y up)."""

    def __init__(self) -> None:
        self.img = np.empty((HEIGHT, WIDTH, 3), dtype=np.uint8)
        self.img[:] = SKY
        self.scale = min(WIDTH / (X_RANGE[1] - X_RANGE[0]), HEIGHT / (Y_RANGE[1] - Y_RANGE[0]))
        cols, rows = np.arange(WIDTH) + 0.5, np.arange(HEIGHT) + 0.5
        self.xs = X_RANGE[0] + cols / self.scale  # metre coordinate of each pixel column
        self.ys = Y_RANGE[0] + (HEIGHT - rows) / self.scale  # and of each row
        self.X, self.Y = np.meshgrid(self.xs, self.ys)

    def paint(self, mask: np.ndarray, color: tuple[int, int, int]) -> None:
        self.img[mask] = color

    def quad(
        self, centre: tuple[float, float], half: tuple[float, float], angle: float, color: tuple[int, int, int]
    ) -> None:
        """Filled rectangle of half sizes ``half`` rotated by ``angle`` (rad, nose-up positive)."""
        c, s = np.cos(angle), np.sin(angle)
        dx, dy = self.X - centre[0], self.Y - centre[1]
        along, across = c * dx + s * dy, -s * dx + c * dy
        self.paint((np.abs(along) <= half[0]) & (np.abs(across) <= half[1]), color)

    def disc(self, centre: tuple[float, float], radius: float, color: tuple[int, int, int]) -> None:
        self.paint((self.X - centre[0]) ** 2 + (self.Y - centre[1]) ** 2 <= radius**2, color)

    def line(self, a: tuple[float, float], b: tuple[float, float], width: float, color: tuple[int, int, int]) -> None:
        """Segment from ``a`` to ``b`` of ``width`` metres."""
        ab = np.subtract(b, a)
        t = np.clip(((self.X - a[0]) * ab[0] + (self.Y - a[1]) * ab[1]) / max(ab @ ab, 1e-12), 0.0, 1.0)
        d2 = (self.X - a[0] - t * ab[0]) ** 2 + (self.Y - a[1] - t * ab[1]) ** 2
        self.paint(d2 <= (0.5 * width) ** 2, color)


def render_frame(core: TowingCore, i: int) -> np.ndarray:
    """Side view (HEIGHT, WIDTH, 3) uint8 of env ``i`` of ``core``, at its current state."""
    p = core.params[i]
    a, b, c = p.tractor_cg_to_front_axle, p.tractor_cg_to_rear_axle, p.tractor_cg_to_clamp
    ln, lm = p.nose_wheel_to_aircraft_cg, p.main_gear_to_aircraft_cg
    e = EXAGGERATION
    z_t, th_t, z_n, z_a, th_a, z_r = np.nan_to_num(core.x[i, :6]) * e
    cv = _Canvas()
    # road surface under the scene (same profile, same fade as the wheels feel)
    front = core.front_position(i)
    dist = front + cv.xs - a
    dx = core.task.road.road_dx
    prof = core.profile[i]
    q = np.interp(np.mod(dist, core.task.road.period), np.arange(len(prof)) * dx, prof)
    q = q * fade_window(dist - core.x0, core.task.road.fade_distance) * e
    cv.paint(cv.Y <= q[None, :], GROUND)
    r_t = 0.45  # tractor wheels
    for x_w in (a, -b):
        cv.disc((x_w, r_t + z_t + x_w * th_t), r_t, WHEEL)
    cv.quad(((a - b) / 2, 0.85 + z_t + (a - b) / 2 * th_t), ((a + b) / 2 + 0.6, 0.3), th_t, TRACTOR)
    # nose wheel on the platform, rods at their current angles
    r_n = 0.4
    centre = (-c, 1.15 + r_n + z_n)
    fuselage_y = 3.9
    cv.line(centre, (-c, fuselage_y - 0.9 + z_a + ln * th_a), 0.18, STRUT)  # nose-gear strut
    cv.disc(centre, r_n, WHEEL)
    if core.rods:
        for sign, ang in ((1.0, core.state[i, 2]), (-1.0, core.state[i, 3])):
            al = np.deg2rad(ang)
            tip = (centre[0] + sign * r_n * np.cos(al), centre[1] + r_n * np.sin(al))
            cv.line(tip, (tip[0] + sign * 0.5 * np.cos(al), tip[1] + 0.5 * np.sin(al)), 0.1, ROD)
    # aircraft: fuselage pitching about its CG, main gear
    x_cg = -c - ln
    cv.quad((x_cg + 8.0, fuselage_y + z_a + 8.0 * th_a), (14.0, 0.9), th_a, AIRCRAFT)
    x_m = x_cg - lm
    r_m = 0.55
    cv.line((x_m, r_m + z_r), (x_m, fuselage_y - 0.9 + z_a - lm * th_a), 0.22, STRUT)
    cv.disc((x_m, r_m + z_r), r_m, WHEEL)
    return _write(cv.img, caption(core, i))
