"""Figures of one run in the manner of the paper's Figs. 3-8 (matplotlib, Agg backend)."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

MAX_POINTS = 6000


def _thin(res):
    step = max(1, res.log.shape[0] // MAX_POINTS)
    return step


def _save(fig, title: str, path: Path) -> Path:
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def run_figures(res, fig_dir: Path) -> list[Path]:
    """position.png (desired vs actual x, y, z and the 3-D path), attitude.png (Euler angles
    desired vs measured and the body rates), switching.png (inner and outer s),
    rotors.png (rotor speeds) and wind.png (gusts in body axes); returns the paths."""
    fig_dir = Path(fig_dir)
    fig_dir.mkdir(parents=True, exist_ok=True)
    k = _thin(res)
    c = lambda name: res.channel(name)[::k]  # noqa: E731
    t = c("t")
    title = res.scenario.name + _ending(res)
    paths = []

    fig = plt.figure(figsize=(12, 7))
    for i, (a, lab) in enumerate([("x", "x_e [m]"), ("y", "y_e [m]"), ("z", "z_e [m] (down)")]):
        ax = fig.add_subplot(3, 2, 2 * i + 1)
        ax.plot(t, c(f"{a}_d"), "r-", lw=1.2, label="desired")
        ax.plot(t, c(f"{a}_e"), "b-", lw=0.8, label="actual")
        ax.set_ylabel(lab)
        ax.grid(alpha=0.3)
        if i == 0:
            ax.legend(loc="upper right", fontsize=8)
    ax.set_xlabel("t [s]")
    ax3 = fig.add_subplot(1, 2, 2, projection="3d")
    ax3.plot(c("x_d"), c("y_d"), -c("z_d"), "r-", lw=1.2, label="desired")
    ax3.plot(c("x_e"), c("y_e"), -c("z_e"), "b-", lw=0.8, label="actual")
    ax3.set_xlabel("x [m]")
    ax3.set_ylabel("y [m]")
    ax3.set_zlabel("altitude [m]")
    ax3.legend(fontsize=8)
    paths.append(_save(fig, f"{title}: desired and actual position", fig_dir / "position.png"))

    fig, axs = plt.subplots(3, 2, figsize=(12, 7), sharex=True)
    deg = np.degrees
    for i, a in enumerate(["phi", "theta", "psi"]):
        ax = axs[i, 0]
        meas, des = c(f"{a}_meas"), c(f"{a}_d")
        if a == "psi":
            # both wrapped to (-180, 180] deg (a yaw-free controller's psi_d is the unwrapped heading); a
            # spinning vehicle wraps many times per plotted sample: dots, not lines
            ax.plot(t, deg(np.angle(np.exp(1j * des))), "r.", ms=1.6, label="desired")
            ax.plot(t, deg(np.angle(np.exp(1j * meas))), "b.", ms=0.8, label="measured")
        else:
            ax.plot(t, deg(des), "r-", lw=1.6, label="desired")
            ax.plot(t, deg(meas), "b-", lw=0.5, label="measured")
        ax.set_ylabel(f"{a} [deg]")
        ax.grid(alpha=0.3)
    axs[0, 0].legend(loc="upper right", fontsize=8)
    for i, a in enumerate(["p", "q", "r"]):
        axs[i, 1].plot(t, deg(c(f"{a}_meas")), "b-", lw=0.6)
        axs[i, 1].set_ylabel(f"{a} [deg/s]")
        axs[i, 1].grid(alpha=0.3)
    axs[2, 0].set_xlabel("t [s]")
    axs[2, 1].set_xlabel("t [s]")
    paths.append(_save(fig, f"{title}: desired and measured Euler angles, body rates", fig_dir / "attitude.png"))

    # the controller's two diagnostics (log channels s_phi, s_theta and s_x, s_y, s_z), named by its
    # kind (DIAG_NAMES): the SMC's switching functions, the others' own errors
    from ..sim.registry import diag_names

    (n_in, u_in), (n_out, u_out) = diag_names(res.scenario.controller.kind)
    fig, axs = plt.subplots(2, 1, figsize=(10, 6), sharex=True)
    for i, a in enumerate(["x", "y", "z"]):
        axs[0].plot(t, c(f"s_{a}"), lw=0.7, label=f"s_{a}" if n_out == "outer s" else f"diag[{2 + i}] ({a})")
    axs[0].set_ylabel(f"{n_out} [{u_out or '-'}]")
    axs[0].legend(fontsize=8, loc="upper right")
    for i, a in enumerate(["phi", "theta"]):
        axs[1].plot(t, c(f"s_{a}"), lw=0.5, label=f"s_{a}" if n_in == "inner s" else f"diag[{i}]")
    axs[1].set_ylabel(f"{n_in} [{u_in or '-'}]")
    axs[1].legend(fontsize=8, loc="upper right")
    axs[1].set_xlabel("t [s]")
    for ax in axs:
        ax.grid(alpha=0.3)
    what = ("switching functions" if n_in == "inner s"
            else f"{n_in}, {n_out} (controller {res.scenario.controller.kind})")
    paths.append(_save(fig, f"{title}: {what}", fig_dir / "switching.png"))

    n = res.vehicle.n_rotors
    fig, axs = plt.subplots((n + 1) // 2, 2, figsize=(11, 1.6 * ((n + 1) // 2) + 1), sharex=True, squeeze=False)
    for i in range(n):
        ax = axs[i // 2, i % 2]
        ax.plot(t, c(f"rotor{i + 1}_speed"), "b-", lw=0.6)
        ax.set_ylabel(f"rotor {i + 1} [rpm]", fontsize=8)
        ax.grid(alpha=0.3)
    for ax in axs[-1]:
        ax.set_xlabel("t [s]")
    paths.append(_save(fig, f"{title}: rotor speeds", fig_dir / "rotors.png"))

    fig, axs = plt.subplots(3, 2, figsize=(11, 6), sharex=True)
    for i, a in enumerate(["u", "v", "w"]):
        axs[i, 0].plot(t, c(f"wind_{a}"), lw=0.6)
        axs[i, 0].set_ylabel(f"{a}_wind [m/s]")
    for i, a in enumerate(["p", "q", "r"]):
        axs[i, 1].plot(t, np.degrees(c(f"gust_{a}")), lw=0.6)
        axs[i, 1].set_ylabel(f"{a}_gust [deg/s]")
    for ax in axs.ravel():
        ax.grid(alpha=0.3)
    for ax in axs[-1]:
        ax.set_xlabel("t [s]")
    paths.append(_save(fig, f"{title}: wind and gusts in body axes", fig_dir / "wind.png"))
    return paths


def _ending(res) -> str:
    """How the run ended, for the figure titles: '' (completed), stopped by a failure (its
    reason and time), or partial (a Simulator.result() before the end, an interrupted run)."""
    if res.completed:
        return ""
    if res.failure:
        return f" (stopped: {res.failure['reason']} at {res.failure['time_s']:.2f} s)"
    return f" (partial: {res.steps * res.scenario.dt_s:.2f} s of {res.scenario.duration_s:g} s flown)"
