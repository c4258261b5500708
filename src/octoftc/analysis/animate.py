"""Flight animation of a run folder (``octoftc animate RUN_DIR``) and single frames.

Two layers:

* :class:`FlightRenderer` / :func:`render_frame` draw one frame from plain arrays (the state
  (12,), the rotor speeds (n,), the effectiveness (n,), the rotor geometry, the path flown so
  far, the desired path and overlay text) and return an RGB ``uint8`` array (H, W, 3). One
  figure is built once; each frame only updates its artists (``set_data_3d`` / ``set_verts``
  / ``set_segments``) and, unless the view follows the vehicle, blits them onto a cached
  background. The Gymnasium environment reuses this for ``render_mode="rgb_array"``.
* :func:`animate_run` reads a folder written by ``octoftc run`` (``timeseries.nc``,
  ``scenario.toml``, ``metrics.json``) and writes an MP4 (imageio-ffmpeg) or a GIF (Pillow).

Frames: the plant state is NED (x north, y east, z down, :mod:`octoftc.plant.dynamics`);
the picture is drawn east-north-up (x_plot = y_e, y_plot = x_e, z_plot = -z_e) so that it
is a right-handed view with altitude up. A rotor at azimuth a (from body x towards body y)
and arm l sits at r_b = (l cos a, l sin a, 0); its thrust w_i b Omega_i^2 acts along body -z
(eq. 7, 28). Body to earth: p_e = p + R^T r_b with R = R_b^i(phi, theta, psi) of eq. (5).
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, NamedTuple

import numpy as np
from matplotlib import __version__ as _mpl_version

from ..errors import ConfigError, ShapeError

#: Mode channel values (``mode`` in timeseries.nc) -> text.
MODE_TEXT = {0: "full (yaw held)", 1: "no-yaw (spinning)", 2: "roll-only (spinning)", 3: "none"}

_FAILED = "#d62728"
_PARTIAL = "#ff7f0e"
_ARM = "#333333"
_FLOWN = "#1f77b4"
_DESIRED = "#7f7f7f"
_THRUST = "#2ca02c"
_DISC_POINTS = 20
#: Clip 3-D lines to the view box (matplotlib >= 3.10; older versions draw them unclipped).
_CLIP = {"axlim_clip": True} if tuple(int(p) for p in _mpl_version.split(".")[:2]) >= (3, 10) else {}
#: Largest GIF (Pillow keeps every frame in memory: about 0.3 MB each at 640x480).
GIF_MAX_FRAMES = 900
#: Largest MP4: an hour of video at 30 frames/s (about an hour of rendering). A tiny --speed
#: asked for 10^300 frames (a raw numpy "Maximum allowed size exceeded"), 1e-6 for days.
MP4_MAX_FRAMES = 108_000


class RotorGeometry(NamedTuple):
    """What the drawing needs of a vehicle (plain numbers).

    arm_m : float, arm length l [m]
    azimuth_deg : (n,) rotor azimuths from body x towards body y [deg]
    spin : (n,) +1/-1
    thrust_coeff : float, b [N/rpm^2]
    weight_N : float, m g [N] (scales the thrust arrows: weight / n = one arm length)
    """

    arm_m: float
    azimuth_deg: tuple
    spin: tuple
    thrust_coeff: float
    weight_N: float

    @classmethod
    def from_vehicle(cls, veh) -> "RotorGeometry":
        return cls(arm_m=float(veh.arm_m), azimuth_deg=tuple(float(a) for a in veh.azimuth_deg),
                   spin=tuple(int(s) for s in veh.spin), thrust_coeff=float(veh.thrust_coeff_N_per_rpm2),
                   weight_N=float(veh.weight_N))

    @property
    def n(self) -> int:
        return len(self.azimuth_deg)


def _geometry(vehicle) -> RotorGeometry:
    if isinstance(vehicle, RotorGeometry):
        return vehicle
    if isinstance(vehicle, (str, Path)):
        from ..plant.vehicle import load_vehicle

        vehicle = load_vehicle(vehicle)
    return RotorGeometry.from_vehicle(vehicle)


def body_to_earth(phi: float, theta: float, psi: float) -> np.ndarray:
    """R^T of eq. (5) (E1, 3-2-1 Euler angles): earth (NED) vector = R^T @ body vector; (3, 3)."""
    cph, sph = math.cos(phi), math.sin(phi)
    cth, sth = math.cos(theta), math.sin(theta)
    cps, sps = math.cos(psi), math.sin(psi)
    R = np.array([[cth * cps, cth * sps, -sth],
                  [sph * sth * cps - cph * sps, sph * sth * sps + cph * cps, sph * cth],
                  [cph * sth * cps + sph * sps, cph * sth * sps - sph * cps, cph * cth]])
    return R.T


def _enu(p_ned: np.ndarray) -> np.ndarray:
    """(..., 3) NED -> (..., 3) east-north-up for drawing."""
    p = np.asarray(p_ned, dtype=float)
    return np.stack([p[..., 1], p[..., 0], -p[..., 2]], axis=-1)


class FlightRenderer:
    """One reusable matplotlib figure (Agg) that draws the vehicle frame by frame.

    Parameters
    ----------
    vehicle : Vehicle, RotorGeometry or preset name
        Rotor layout (azimuths, arm, spin) and thrust coefficient.
    size : (width, height) in pixels
    speed_max_rpm : float
        Rotor speed at the top of the disc colour scale [rpm].
    bounds : ((e0, e1), (n0, n1), (u0, u1)) or None
        Fixed view box east/north/up [m]. None with ``follow=False``: a cube of
        ``half_width_m`` around the first position drawn.
    follow : bool
        The view box follows the vehicle: it is re-centred on the vehicle whenever the vehicle
        is more than ``recentre`` x ``half_width_m`` from its centre along any axis (only then
        is the static background redrawn; 0 = re-centre every frame).
    half_width_m : float or None
        Half the side of the view cube in follow mode (default 4 arm lengths).
    desired_full : (N, 3) NED array or None
        A static desired path drawn once (dashed, clipped to the view box).
    """

    def __init__(self, vehicle, size: tuple[int, int] = (640, 480), speed_max_rpm: float = 10000.0,
                 bounds=None, follow: bool = False, half_width_m: float | None = None,
                 desired_full: np.ndarray | None = None, title: str = "", recentre: float = 0.25):
        import matplotlib
        import matplotlib.ticker

        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure
        from mpl_toolkits.mplot3d.art3d import Line3DCollection, Poly3DCollection

        self.geo = _geometry(vehicle)
        n = self.geo.n
        w_px, h_px = int(size[0]), int(size[1])
        if w_px < 64 or h_px < 64:
            raise ConfigError(f"frame size {size!r}: width and height must be >= 64 px", field="size", value=size)
        self.size = (w_px, h_px)
        self.follow = bool(follow)
        self.half = float(half_width_m) if half_width_m else 4.0 * self.geo.arm_m
        self.speed_max = float(speed_max_rpm) if speed_max_rpm and speed_max_rpm > 0 else 1.0

        self._cmap = matplotlib.colormaps["plasma"]
        dpi = 100.0
        self.fig = Figure(figsize=(w_px / dpi, h_px / dpi), dpi=dpi)
        self.canvas = FigureCanvasAgg(self.fig)
        ax = self.fig.add_axes((-0.02, 0.0, 0.80, 0.88), projection="3d")
        self.ax = ax
        ax.set_box_aspect((1, 1, 1))
        ax.set_proj_type("persp", focal_length=0.5)
        ax.view_init(elev=28, azim=-60)
        fs = 7 if h_px < 600 else 9
        self._fs = fs
        ax.set_xlabel("east y_e [m]", fontsize=fs, labelpad=-4)
        ax.set_ylabel("north x_e [m]", fontsize=fs, labelpad=-4)
        ax.set_zlabel("altitude -z_e [m]", fontsize=fs, labelpad=-4)
        ax.tick_params(labelsize=fs - 1, pad=-2)
        for axis in (ax.xaxis, ax.yaxis, ax.zaxis):
            axis.set_major_locator(matplotlib.ticker.MaxNLocator(4))
        self.recentre = float(recentre)
        ani = True  # blitting: the dynamic artists are drawn over a cached background
        # static desired path (whole run), clipped to the box
        self.desired_full = None
        if desired_full is not None:
            d = _enu(np.asarray(desired_full, float))
            (self.desired_full,) = ax.plot(d[:, 0], d[:, 1], d[:, 2], "--", color=_DESIRED, lw=0.8, alpha=0.6,
                                           label="desired", **_CLIP)
        (self.l_desired,) = ax.plot([], [], [], "--", color=_DESIRED, lw=1.2, animated=ani, **_CLIP)
        (self.l_flown,) = ax.plot([], [], [], "-", color=_FLOWN, lw=1.4, animated=ani, label="flown",
                                  **_CLIP)
        (self.l_shadow,) = ax.plot([], [], [], "-", color="#bbbbbb", lw=1.0, animated=ani, **_CLIP)
        (self.p_desired,) = ax.plot([], [], [], "o", color=_DESIRED, ms=4, mfc="none", animated=ani)
        self.arms = Line3DCollection([], colors=_ARM, linewidths=2.0, animated=ani)
        ax.add_collection3d(self.arms, autolim=False)
        self.discs = Poly3DCollection([], linewidths=0.8, alpha=0.85, animated=ani)
        ax.add_collection3d(self.discs, autolim=False)
        self.marks = Line3DCollection([], colors=_FAILED, linewidths=2.2, animated=ani)  # failed: X + stopped blade
        ax.add_collection3d(self.marks, autolim=False)
        self.arrows = Line3DCollection([], colors=_THRUST, linewidths=1.6, animated=ani)
        ax.add_collection3d(self.arrows, autolim=False)
        self.nose = Line3DCollection([], colors="#000000", linewidths=1.2, animated=ani)
        ax.add_collection3d(self.nose, autolim=False)
        self.labels = [ax.text(0, 0, 0, str(i + 1), fontsize=fs, ha="center", va="center", animated=ani)
                       for i in range(n)]
        # overlays
        self.t_title = self.fig.text(0.01, 0.985, title, fontsize=fs + 2, va="top", ha="left", weight="bold")
        self.t_time = self.fig.text(0.01, 0.93, "", fontsize=fs + 1, va="top", ha="left", family="monospace",
                                    animated=ani)
        # the rotor table (w, FDI) changes rarely: it is static, and the background is redrawn
        # when its text changes; the speeds go to a bar inset, the numbers below it
        self.t_table = self.fig.text(0.765, 0.93, "", fontsize=fs - 0.5, va="top", ha="left", family="monospace")
        self._table_text = None
        self.ax_bars = self.fig.add_axes((0.80, 0.335, 0.18, 0.13))
        self.ax_bars.set_ylim(0.0, self.speed_max)
        self.ax_bars.set_xlim(0.4, n + 0.6)
        self.ax_bars.set_xticks(range(1, n + 1), [str(i + 1) for i in range(n)], fontsize=fs - 1.5)
        self.ax_bars.tick_params(axis="y", labelsize=fs - 1.5, pad=1)
        self.ax_bars.tick_params(axis="x", pad=1, length=0)
        self.ax_bars.yaxis.set_major_locator(matplotlib.ticker.MaxNLocator(2))
        self.ax_bars.set_title("rotor speed [rpm]", fontsize=fs - 1, pad=2)
        self.bars = list(self.ax_bars.bar(np.arange(1, n + 1), np.zeros(n), width=0.7, animated=ani,
                                          edgecolor="#222222", linewidth=0.5))
        self.t_side = self.fig.text(0.765, 0.27, "", fontsize=fs - 0.5, va="top", ha="left", family="monospace",
                                    animated=ani)
        self.fig.text(0.765, 0.015, "disc colour: rotor speed\n"
                      f"0 .. {self.speed_max:.0f} rpm (plasma)\n"
                      "green: thrust w b Omega^2\n(1 arm = m g / 4)\nred X: failed (stopped)\n"
                      "orange rim: partial w\nblack tick: body x", fontsize=fs - 1.5, va="bottom", ha="left")
        # static bounds
        if bounds is not None:
            self._set_box(bounds)
        self._bounds_set = bounds is not None
        self._background = None
        self._centre = None
        # unit circle of a rotor disc (radius: 0.45 arm)
        a = np.linspace(0.0, 2.0 * np.pi, _DISC_POINTS, endpoint=False)
        self._circle = np.stack([np.cos(a), np.sin(a), np.zeros_like(a)], axis=1) * (0.45 * self.geo.arm_m)
        az = np.deg2rad(np.asarray(self.geo.azimuth_deg))
        self._rotor_b = np.stack([np.cos(az), np.sin(az), np.zeros_like(az)], axis=1) * self.geo.arm_m
        self._blade = np.array([[1.0, 0.0, 0.0], [-1.0, 0.0, 0.0]]) * (0.45 * self.geo.arm_m)
        x_len = 0.28 * self.geo.arm_m
        self._cross = np.array([[[x_len, x_len, 0], [-x_len, -x_len, 0]], [[x_len, -x_len, 0], [-x_len, x_len, 0]]])
        # thrust arrow: one arm length = a quarter of the weight (an octorotor hover: half an arm
        # per rotor; a two-rotor hover: two arms per rotor)
        self._thrust_scale = self.geo.arm_m / max(0.25 * self.geo.weight_N, 1e-12)

    # -- view box ---------------------------------------------------------------------
    def _set_box(self, bounds) -> None:
        (e0, e1), (n0, n1), (u0, u1) = bounds
        self.ax.set_xlim(e0, e1)
        self.ax.set_ylim(n0, n1)
        self.ax.set_zlim(u0, u1)
        self._background = None

    def _cube(self, centre_enu) -> tuple:
        c = np.asarray(centre_enu, float)
        h = self.half
        return ((c[0] - h, c[0] + h), (c[1] - h, c[1] + h), (c[2] - h, c[2] + h))

    # -- one frame ----------------------------------------------------------------------
    def render(self, state, rotor_speed_rpm, effectiveness, path=None, desired=None, t: float | None = None,
               mode: int | str | None = None, fdi=None, text: str = "") -> np.ndarray:
        """Draw one frame and return it as an RGB ``uint8`` array of shape (H, W, 3).

        Parameters
        ----------
        state : (12,) array
            Plant state in the order of ``STATE_NAMES`` (phi, theta, psi [rad], U, V, W [m/s],
            p, q, r [rad/s], x_e, y_e, z_e [m], NED).
        rotor_speed_rpm : (n,) array
            Rotor speeds Omega_i [rpm].
        effectiveness : (n,) array
            True rotor effectiveness w_i in [0, 1] (0 = failed: drawn stopped, marked red).
        path : (k, 3) NED array or None
            Positions flown so far [m].
        desired : (k, 3) NED array or None
            Desired positions; its last row is marked as the current set point.
        t : float or None
            Time [s] for the overlay.
        mode : int (0 full, 1 no-yaw, 2 roll-only, 3 none), str or None
        fdi : (n,) array or None
            The FDI report (reported effectiveness) for the overlay.
        text : str
            Further overlay lines (right column).
        """
        geo = self.geo
        n = geo.n
        x = np.asarray(state, dtype=float).reshape(-1)
        om = np.asarray(rotor_speed_rpm, dtype=float).reshape(-1)
        w = np.asarray(effectiveness, dtype=float).reshape(-1)
        if x.shape != (12,):
            raise ShapeError(f"state must have shape (12,), got {np.shape(state)}")
        if om.shape != (n,) or w.shape != (n,):
            raise ShapeError(f"rotor_speed_rpm and effectiveness must have shape ({n},), got {om.shape} and {w.shape}")
        om = np.nan_to_num(om, nan=0.0)
        pos = x[9:12]
        Rt = body_to_earth(x[0], x[1], x[2])
        rot = pos + self._rotor_b @ Rt.T  # (n, 3) NED
        rot_e = _enu(rot)
        c_e = _enu(pos)
        if self.follow:
            # re-centre only when the vehicle leaves the middle of the box (keeps the blitted
            # background valid between re-centrings)
            if self._centre is None or np.max(np.abs(c_e - self._centre)) > self.recentre * self.half:
                self._centre = c_e.copy()
                self._set_box(self._cube(c_e))
        elif not self._bounds_set:
            self._set_box(self._cube(c_e))
            self._bounds_set = True
        failed = w <= 0.0
        # arms (and the nose tick along body x)
        self.arms.set_segments([np.stack([c_e, rot_e[i]]) for i in range(n)])
        nose_e = _enu(pos + Rt @ np.array([0.7 * geo.arm_m, 0.0, 0.0]))
        self.nose.set_segments([np.stack([c_e, nose_e])])
        # discs for working rotors (coloured by speed), a stopped blade and an X for failed ones
        verts, faces, edges, marks = [], [], [], []
        for i in range(n):
            if failed[i]:
                ang = math.radians(geo.azimuth_deg[i])  # blade stopped along its arm
                cb = np.array([[math.cos(ang), math.sin(ang), 0.0], [-math.sin(ang), math.cos(ang), 0.0],
                               [0.0, 0.0, 1.0]])
                for seg in (self._blade, *self._cross):
                    marks.append(_enu(rot[i] + (seg @ cb.T) @ Rt.T))
                continue
            verts.append(_enu(rot[i] + self._circle @ Rt.T))
            faces.append(self._cmap(min(max(om[i] / self.speed_max, 0.0), 1.0)))
            edges.append(_PARTIAL if w[i] < 1.0 else "#222222")
        self.discs.set_verts(verts)
        self.discs.set_facecolor(faces if faces else "none")
        self.discs.set_edgecolor(edges if edges else "none")
        self.marks.set_segments(marks)
        # thrust arrows along body -z: w b Omega^2 (one arm length = m g / 4)
        up_b = Rt @ np.array([0.0, 0.0, -1.0])
        arrows = []
        for i in range(n):
            f = w[i] * geo.thrust_coeff * om[i] ** 2
            if f <= 0.0:
                continue
            L = f * self._thrust_scale
            tip = rot[i] + up_b * L
            side = Rt @ np.array([-math.sin(math.radians(geo.azimuth_deg[i])),
                                  math.cos(math.radians(geo.azimuth_deg[i])), 0.0])
            h = min(0.3 * L, 0.25 * geo.arm_m)
            arrows.append(_enu(np.stack([rot[i], tip])))
            arrows.append(_enu(np.stack([tip, tip - up_b * h + side * 0.5 * h])))
            arrows.append(_enu(np.stack([tip, tip - up_b * h - side * 0.5 * h])))
        self.arrows.set_segments(arrows)
        for i, lab in enumerate(self.labels):
            p = _enu(pos + Rt @ (self._rotor_b[i] * 1.45))
            lab.set_position_3d(p)
            lab.set_color(_FAILED if failed[i] else ("#b35900" if w[i] < 1.0 else "#000000"))
        # paths
        if path is not None and len(path):
            pe = _enu(np.asarray(path, float))
            self.l_flown.set_data_3d(pe[:, 0], pe[:, 1], pe[:, 2])
            zlo = self.ax.get_zlim()[0]
            self.l_shadow.set_data_3d(pe[:, 0], pe[:, 1], np.full(len(pe), zlo))
        else:
            self.l_flown.set_data_3d([], [], [])
            self.l_shadow.set_data_3d([], [], [])
        if desired is not None and len(desired):
            de = _enu(np.asarray(desired, float))
            self.l_desired.set_data_3d(de[:, 0], de[:, 1], de[:, 2])
            self.p_desired.set_data_3d(de[-1:, 0], de[-1:, 1], de[-1:, 2])
        else:
            self.l_desired.set_data_3d([], [], [])
            self.p_desired.set_data_3d([], [], [])
        # overlays
        if isinstance(mode, (int, np.integer, float)) and mode == mode:
            mode_s = MODE_TEXT.get(int(mode), str(mode))
        else:
            mode_s = "" if mode is None else str(mode)
        top = [] if t is None else [f"t = {t:7.2f} s"]
        if mode_s:
            top.append(f"mode: {mode_s}")
        self.t_time.set_text("   ".join(top))
        table = ["rotor  w    FDI"]
        for i in range(n):
            rep = "  - " if fdi is None else f"{float(fdi[i]):4.2f}"
            table.append(f"{i + 1:>3d}   {w[i]:4.2f} {rep}")
        if text:
            table += ["", *text.splitlines()]
        table = "\n".join(table)
        if table != self._table_text:
            self._table_text = table
            self.t_table.set_text(table)
            self._background = None
        for i, bar in enumerate(self.bars):
            frac = min(max(om[i] / self.speed_max, 0.0), 1.0)
            bar.set_height(min(om[i], self.speed_max))
            bar.set_facecolor(_FAILED if failed[i] else self._cmap(frac))
        tilt = math.degrees(math.acos(max(-1.0, min(1.0, math.cos(x[0]) * math.cos(x[1])))))
        self.t_side.set_text(f"alt  {-pos[2]:6.2f} m\ntilt {tilt:6.2f} deg\nr    {math.degrees(x[8]):6.0f} deg/s")
        return self._draw()

    def _dynamic(self):
        return [self.l_shadow, self.l_desired, self.l_flown, self.p_desired, self.arms, self.discs, self.marks,
                self.arrows, self.nose, *self.labels]

    def _draw(self) -> np.ndarray:
        if self._background is None:
            self.canvas.draw()  # the static parts (the animated artists are skipped)
            self._background = self.canvas.copy_from_bbox(self.fig.bbox)
        self.canvas.restore_region(self._background)
        ax = self.ax
        ax.M = ax.get_proj()  # the projection the 3-D artists use
        for a in self._dynamic():
            if hasattr(a, "do_3d_projection"):
                a.do_3d_projection()
            ax.draw_artist(a)
        for bar in self.bars:
            self.ax_bars.draw_artist(bar)
        self.fig.draw_artist(self.t_time)
        self.fig.draw_artist(self.t_side)
        buf = np.asarray(self.canvas.buffer_rgba())
        return np.ascontiguousarray(buf[:, :, :3])

    def close(self) -> None:
        self.fig.clear()


_RENDERERS: dict = {}


def render_frame(state, rotor_speed_rpm, effectiveness, vehicle, *, path=None, desired=None, t=None, mode=None,
                 fdi=None, text: str = "", size: tuple[int, int] = (640, 480), speed_max_rpm: float | None = None,
                 half_width_m: float | None = None, renderer: FlightRenderer | None = None) -> np.ndarray:
    """One animation frame as an RGB ``uint8`` array (H, W, 3), drawn from plain arrays.

    Parameters are those of :meth:`FlightRenderer.render` plus the vehicle (a ``Vehicle``,
    a :class:`RotorGeometry` or a preset name). Without ``renderer`` a follow-view renderer
    per (geometry, size) is built on first use and reused (one figure each), so repeated
    calls cost one frame each; pass your own :class:`FlightRenderer` to control the view.
    """
    if renderer is None:
        geo = _geometry(vehicle)
        if speed_max_rpm is None:
            speed_max_rpm = 1.3 * math.sqrt(geo.weight_N / (geo.n * geo.thrust_coeff))
        key = (geo, tuple(size), float(speed_max_rpm), half_width_m)
        renderer = _RENDERERS.get(key)
        if renderer is None:
            if len(_RENDERERS) >= 4:
                _RENDERERS.pop(next(iter(_RENDERERS))).close()
            renderer = _RENDERERS[key] = FlightRenderer(geo, size=size, speed_max_rpm=speed_max_rpm, follow=True,
                                                        half_width_m=half_width_m)
    return renderer.render(state, rotor_speed_rpm, effectiveness, path=path, desired=desired, t=t, mode=mode,
                           fdi=fdi, text=text)


# ---------------------------------------------------------------------------------------
# run folders


@dataclass
class RunData:
    """The channels of a run folder that the animation needs (arrays over the log times)."""

    t: np.ndarray  # (N,) [s]
    x: np.ndarray  # (N, 12) state, STATE_NAMES order
    speed: np.ndarray  # (N, n) [rpm]
    desired: np.ndarray  # (N, 3) NED [m]
    mode: np.ndarray  # (N,)
    w_true: np.ndarray  # (N, n)
    w_fdi: np.ndarray  # (N, n)
    fdi_source: str
    vehicle: object
    scenario: object
    metrics: dict


def load_run(run_dir: str | Path) -> RunData:
    """Read ``timeseries.nc``, ``scenario.toml`` and ``metrics.json`` of an ``octoftc run`` folder.

    The FDI report is the channels ``fdi_w1..n`` when the time series has them; otherwise it
    is rebuilt from the scenario: all ones until ``faults.onset_s + fdi.delay_s``, then
    ``fdi.reported_effectiveness`` (or the true effectiveness).
    """
    from ..plant.vehicle import load_vehicle
    from ..scenarios.schema import load_scenario

    d = Path(run_dir)
    if not d.is_dir():
        raise ConfigError(f"RUN_DIR '{d}' is not a folder (give the --out folder of `octoftc run`)",
                          field="RUN_DIR", value=str(d))
    for name in ("timeseries.nc", "scenario.toml"):
        if not (d / name).is_file():
            raise ConfigError(f"RUN_DIR '{d}' has no {name} (give the --out folder of `octoftc run`; a run with "
                              "log_every = 0 has no time series to animate)", field="RUN_DIR", value=str(d))
    sc = load_scenario(d / "scenario.toml")
    veh = load_vehicle(sc.vehicle)
    n = veh.n_rotors
    try:
        metrics = json.loads((d / "metrics.json").read_text()) if (d / "metrics.json").is_file() else {}
    except (OSError, UnicodeDecodeError, ValueError) as exc:
        raise ConfigError(f"RUN_DIR '{d}': metrics.json is unreadable ({exc})", field="RUN_DIR", value=str(d)) from None
    try:
        return _load_series(d, sc, veh, n, metrics)
    except (OSError, ValueError, KeyError, TypeError, RuntimeError) as exc:
        raise ConfigError(f"RUN_DIR '{d}': timeseries.nc is unreadable or incomplete ({type(exc).__name__}: "
                          f"{str(exc)[:200]}); fly the run again (octoftc run {d}/scenario.toml)", field="RUN_DIR",
                          value=str(d)) from None


def _load_series(d: Path, sc, veh, n: int, metrics: dict) -> RunData:
    import xarray as xr

    from ..plant.dynamics import STATE_NAMES

    with xr.open_dataset(d / "timeseries.nc", engine="h5netcdf") as ds:
        t = ds["time"].to_numpy().astype(float)
        x = np.stack([ds[s].to_numpy() for s in STATE_NAMES], axis=1).astype(float)
        speed = np.stack([ds[f"rotor{i + 1}_speed"].to_numpy() for i in range(n)], axis=1).astype(float)
        desired = np.stack([ds[c].to_numpy() for c in ("x_d", "y_d", "z_d")], axis=1).astype(float)
        mode = ds["mode"].to_numpy().astype(float) if "mode" in ds else np.full(t.shape, np.nan)
        fdi_names = [f"fdi_w{i + 1}" for i in range(n)]
        w_fdi = None
        if all(c in ds for c in fdi_names):
            w_fdi = np.stack([ds[c].to_numpy() for c in fdi_names], axis=1).astype(float)
        true_names = [f"w_true{i + 1}" for i in range(n)]  # the loop logs the truth (events, ramps)
        w_true_log = np.stack([ds[c].to_numpy() for c in true_names], axis=1).astype(float) \
            if all(c in ds for c in true_names) else None
    # rows that can be drawn: a run that ended non-finite logs NaN states at its end (they
    # would make the axis limits NaN); its last finite row is the failure frame
    ok = np.isfinite(t) & np.isfinite(x).all(axis=1) & np.isfinite(desired).all(axis=1)
    t, x, speed, desired, mode = t[ok], x[ok], speed[ok], desired[ok], mode[ok]
    w_after = np.asarray(sc.faults.effectiveness, float)
    if w_true_log is not None:
        w_true = w_true_log[ok]
    else:  # an older run folder: rebuilt from the shorthand faults
        w_true = np.where((t >= sc.faults.onset_s)[:, None], w_after[None, :], 1.0)
    if w_fdi is not None:
        w_fdi = w_fdi[ok]
        src = "fdi_w channels"
    else:
        reported = getattr(sc.fdi, 'reported_effectiveness', None)
        rep = np.asarray(reported if reported is not None else w_after, float)
        w_fdi = np.where((t >= sc.faults.onset_s + getattr(sc.fdi, 'delay_s', 0.0))[:, None], rep[None, :], 1.0)
        src = "scenario: onset\n+ FDI delay"
    return RunData(t=t, x=x, speed=speed, desired=desired, mode=mode, w_true=w_true, w_fdi=w_fdi, fdi_source=src,
                   vehicle=veh, scenario=sc, metrics=metrics)


def _gif_palette(first, cmap, n_adaptive: int = 72):
    """One palette for every GIF frame: the marker colours (so that the few red, green and
    orange pixels are not merged away), a ramp of the disc colour map and the colours of the
    first frame."""
    from PIL import Image

    from matplotlib.colors import to_rgb

    keys = [to_rgb(c) for c in (_FAILED, _PARTIAL, _ARM, _FLOWN, _DESIRED, _THRUST, "#000000", "#ffffff",
                                "#bbbbbb", "#b35900")]
    keys += [cmap(v)[:3] for v in np.linspace(0.0, 1.0, 24)]
    rgb = [int(round(255 * c)) for col in keys for c in col]
    ad = first.quantize(colors=n_adaptive, method=Image.Quantize.MEDIANCUT, dither=Image.Dither.NONE)
    rgb += ad.getpalette()[: 3 * n_adaptive]
    rgb += [0] * (768 - len(rgb))
    pal = Image.new("P", (1, 1))
    pal.putpalette(rgb[:768])
    return pal


def frame_indices(t: np.ndarray, fps: float, speed: float, t_from: float, t_to: float) -> np.ndarray:
    """Log rows shown by each video frame: frame k shows the last sample at or before
    t_from + k * speed / fps, for t_from + k * speed / fps <= t_to."""
    n_frames = int(frame_count(t_from, t_to, fps, speed))
    times = t_from + np.arange(n_frames) * (speed / fps)
    idx = np.searchsorted(t, times + 1e-9, side="right") - 1
    return np.clip(idx, 0, len(t) - 1)


def frame_count(t_from: float, t_to: float, fps: float, speed: float) -> float:
    """How many frames :func:`frame_indices` draws for the window (a float: inf if huge)."""
    x = (t_to - t_from) * fps / speed
    return math.floor(x + 1e-9) + 1.0 if math.isfinite(x) else math.inf


def _check(option: str, value, ok: bool, why: str):
    if not ok:
        raise ConfigError(f"invalid animate option {option} = {value!r}: {why}", field=option, value=value)


def animate_run(run_dir: str | Path, out: str | Path = "flight.mp4", fps: float = 30, speed: float = 1.0,
                t_from: float | None = None, t_to: float | None = None, follow: bool = False,
                progress: Callable[[int, int], None] | None = None, size: tuple[int, int] = (640, 480),
                trail_s: float | None = None) -> Path:
    """Write an MP4 or GIF of a run folder written by ``octoftc run``.

    Parameters
    ----------
    run_dir : path
        Folder with ``timeseries.nc`` and ``scenario.toml``.
    out : path
        ``*.mp4`` (H.264 through imageio-ffmpeg) or ``*.gif`` (Pillow).
    fps : float
        Video frames per second (1 .. 120).
    speed : float
        Simulated seconds per video second (> 0; 2 = twice as fast).
    t_from, t_to : float or None
        Time window [s] (default: the whole run).
    follow : bool
        The view follows the vehicle (default: a fixed box around the window's path).
    progress : callable(done, total) or None
        Called after every frame.
    trail_s : float or None
        Length of the flown-path trail [s] (default: from ``t_from``).

    Returns
    -------
    Path of the written file.

    Raises
    ------
    ConfigError
        Bad folder or option (the message names it), or a missing optional dependency.
    """
    out = Path(out)
    suffix = out.suffix.lower()
    _check("--out", str(out), suffix in (".mp4", ".gif"), "the file must end in .mp4 or .gif")
    _check("--fps", fps, isinstance(fps, (int, float)) and math.isfinite(fps) and 1 <= fps <= 120,
           "frames per second must be in [1, 120]")
    _check("--speed", speed, isinstance(speed, (int, float)) and math.isfinite(speed) and 0 < speed <= 1000,
           "the playback speed must be in (0, 1000] simulated seconds per video second")
    if suffix == ".mp4":
        try:
            import imageio_ffmpeg  # noqa: F401  (checked before the work; _render uses it)
        except ImportError:
            raise ConfigError("--out *.mp4 needs imageio-ffmpeg: pip install 'octoftc[anim]' (or write a .gif)",
                              field="--out", value=str(out)) from None
    else:
        try:
            from PIL import Image  # noqa: F401  (checked before the work; _render uses it)
        except ImportError:
            raise ConfigError("--out *.gif needs Pillow: pip install 'octoftc[anim]'", field="--out",
                              value=str(out)) from None
    from .io import atomic_write, check_out_file

    run = load_run(run_dir)
    t = run.t
    if len(t) < 2:
        raise ConfigError(f"RUN_DIR '{run_dir}': the time series has {len(t)} drawable sample(s)"
                          f"{f' (t = {t[0]:g} s)' if len(t) else ''}; an animation needs at least two (fly longer, "
                          "or with a smaller log_every)", field="RUN_DIR", value=str(run_dir))
    t0, t1 = float(t[0]), float(t[-1])
    a = t0 if t_from is None else float(t_from)
    b = t1 if t_to is None else float(t_to)
    _check("--from", t_from, math.isfinite(a) and t0 - 1e-9 <= a < t1,
           f"must be a time in [{t0:g}, {t1:g}) s (the logged span of the run)")
    _check("--to", t_to, math.isfinite(b) and a < b <= t1 + 1e-9,
           f"must be a time in ({a:g}, {t1:g}] s (after --from, within the logged span)")

    def too_many(n_frames):
        if suffix == ".gif":
            raise ConfigError(f"invalid animate option --out = '{out}': a GIF of {n_frames:.6g} frames is too large "
                              f"(at most {GIF_MAX_FRAMES}); write an .mp4, or shorten it with --from/--to, --fps or "
                              "--speed", field="--out", value=str(out))
        raise ConfigError(f"invalid animate option --speed = {speed!r}: {b - a:g} s at {fps:g} frames/s and "
                          f"{speed:g} simulated s per video s is {n_frames:.6g} frames, more than the "
                          f"{MP4_MAX_FRAMES} of an MP4; give a larger --speed, a smaller --fps or a shorter "
                          "--from/--to", field="--speed", value=speed)

    n_max = GIF_MAX_FRAMES if suffix == ".gif" else MP4_MAX_FRAMES
    if frame_count(a, b, fps, speed) > n_max:  # before the frames are counted out (--speed 1e-300: 10^300)
        too_many(frame_count(a, b, fps, speed))
    idx = frame_indices(t, fps, speed, a, b)
    i_end = int(np.searchsorted(t, b + 1e-9, side="right") - 1)
    if idx[-1] != i_end:  # the last sample of the window is always the last frame (the failure frame)
        idx = np.append(idx, i_end)
    if len(idx) > n_max:
        too_many(len(idx))
    i0 = int(np.searchsorted(t, a - 1e-9))
    i1 = int(idx[-1])
    sel = slice(i0, i1 + 1)
    pos_e = _enu(run.x[sel, 9:12])
    des_e = _enu(run.desired[sel])
    geo = RotorGeometry.from_vehicle(run.vehicle)
    lo = np.minimum(pos_e.min(0), des_e.min(0)) - 1.6 * geo.arm_m
    hi = np.maximum(pos_e.max(0), des_e.max(0)) + 1.6 * geo.arm_m
    half = max(0.5 * float(np.max(hi - lo)), 3.0 * geo.arm_m)
    mid = 0.5 * (lo + hi)
    bounds = tuple((m - half, m + half) for m in mid)
    speed_max = float(np.nanmax(run.speed)) if np.isfinite(run.speed).any() else 1.0
    if run.vehicle.rotor_speed_max_rpm is not None:
        speed_max = float(run.vehicle.rotor_speed_max_rpm)
    speed_max = max(speed_max, 1.0)
    sc = run.scenario
    title = f"octoftc  {sc.name}: {sc.description}"[:90]
    stride = max(1, int(round(0.02 / max(float(np.median(np.diff(t))) if len(t) > 1 else 0.02, 1e-9))))
    ren = FlightRenderer(run.vehicle, size=size, speed_max_rpm=speed_max, bounds=None if follow else bounds,
                         follow=follow, half_width_m=max(4.0 * geo.arm_m, 0.6) if follow else None,
                         desired_full=run.desired[::stride], title=title)
    extra = "FDI from\n" + run.fdi_source
    fail = run.metrics.get("failure") if run.metrics else None
    check_out_file(out)  # before rendering: an unwritable --out is exit 4 naming it
    total = len(idx)

    def render_into(tmp: Path) -> None:
        _render(tmp, suffix, ren, run, idx, i0, trail_s, stride, extra, fail, fps, progress, total)

    try:
        return atomic_write(out, render_into)
    finally:
        ren.close()


def _render(out: Path, suffix: str, ren, run, idx, i0, trail_s, stride, extra, fail, fps, progress, total) -> None:
    """Every frame into the file ``out`` (a temporary file that animate_run renames)."""
    t = run.t
    last = len(t) - 1
    writer = None
    gif_frames = []
    palette = None
    if suffix == ".mp4":
        import imageio_ffmpeg

        writer = imageio_ffmpeg.write_frames(str(out), ren.size, fps=float(fps), codec="libx264", quality=7,
                                             pix_fmt_out="yuv420p", macro_block_size=1,
                                             ffmpeg_log_level="error")
        writer.send(None)
    try:
        for k, i in enumerate(idx):
            i = int(i)
            tr0 = i0 if trail_s is None else max(i0, int(np.searchsorted(t, t[i] - trail_s)))
            path = run.x[tr0:i + 1:stride, 9:12]
            path = np.vstack([path, run.x[i, 9:12]])
            desired = run.desired[i0:i + 1:stride]
            desired = np.vstack([desired, run.desired[i]])
            txt = extra
            if fail and i == last:
                txt += f"\nSTOPPED: {fail.get('reason', '')}"
            frame = ren.render(run.x[i], run.speed[i], run.w_true[i], path=path, desired=desired, t=float(t[i]),
                               mode=run.mode[i], fdi=run.w_fdi[i], text=txt)
            if writer is not None:
                writer.send(frame.tobytes())
            else:
                from PIL import Image

                im = Image.fromarray(frame)
                if palette is None:
                    palette = _gif_palette(im, ren._cmap)
                gif_frames.append(im.quantize(palette=palette, dither=Image.Dither.NONE))
            if progress is not None:
                progress(k + 1, total)
    finally:
        if writer is not None:
            writer.close()
    if gif_frames:
        # GIF delays are whole centiseconds: alternate them so that the average rate is fps
        edges = np.round(np.arange(len(gif_frames) + 1) * (100.0 / fps)) * 10
        durations = [int(max(d, 10)) for d in np.diff(edges)]
        gif_frames[0].save(out, format="GIF", save_all=True, append_images=gif_frames[1:], duration=durations,
                           loop=0, optimize=True, disposal=1)
