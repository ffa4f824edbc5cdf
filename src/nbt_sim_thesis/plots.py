"""PNG plots of a closed-loop run, equivalent to the thesis' Fig. 18.2, 18.3, 18.7, 18.8, 18.10, 18.12."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from nbt_common import LEGS  # noqa: E402
from nbt_sim_thesis.engine import SimResult  # noqa: E402

__all__ = ["write_figures"]

_AXES = "xyz"
_COLOURS = ("tab:blue", "tab:purple", "black")  # the thesis' blue / magenta / black


def _phase_lines(ax: plt.Axes, r: SimResult, t_max: float) -> None:
    """Dotted vertical lines at the phase shifts (ch. 18)."""
    shifts = np.flatnonzero(np.diff(r.f_d) != 0) + 1
    for i in shifts:
        if r.t[i] <= t_max:
            ax.axvline(r.t[i], color="grey", linestyle=":", linewidth=0.8)


def _window(r: SimResult, t_max: float) -> np.ndarray:
    return r.t <= t_max + 1e-9


def _body_angle(r: SimResult, t_max: float, theta_d: np.ndarray, title: str, path: Path) -> None:
    sel = _window(r, t_max)
    fig, ax = plt.subplots(figsize=(6, 3.2))
    for k in range(3):
        ax.plot(r.t[sel], r.theta[sel, k], color=_COLOURS[k], label=f"theta_N,m,{_AXES[k]}")
    for sign in (1, -1):
        ax.axhline(sign * theta_d[0], color="tab:red", linestyle="--", linewidth=0.8)
    _phase_lines(ax, r, t_max)
    ax.set(xlabel="t [s]", ylabel="body angle [rad]", title=title)
    ax.legend(fontsize=7, loc="best")
    fig.tight_layout()
    fig.savefig(path, dpi=80)
    plt.close(fig)


def _phase_and_feet(r: SimResult, t_max: float, leg: str, title: str, path: Path) -> None:
    sel, j = _window(r, t_max), LEGS.index(leg)
    fig, axes = plt.subplots(4, 1, figsize=(6, 6.4), sharex=True)
    axes[0].step(r.t[sel], r.f_d[sel], where="post", color="black")
    axes[0].set(ylabel="F_D", title=title)
    for k in range(3):
        ax = axes[k + 1]
        ax.plot(r.t[sel], r.p_b[sel, j, k], color="tab:blue", label="P_B")
        ax.plot(r.t[sel], r.p_m[sel, j, k], color="tab:purple", label="P_m")
        ax.set(ylabel=f"{leg.upper()} {_AXES[k]} [m]")
        _phase_lines(ax, r, t_max)
    axes[1].legend(fontsize=7, loc="best")
    axes[-1].set(xlabel="t [s]")
    fig.tight_layout()
    fig.savefig(path, dpi=80)
    plt.close(fig)


def _centre_of_mass(r: SimResult, t_max: float, path: Path) -> None:
    sel = _window(r, t_max)
    fig, axes = plt.subplots(3, 1, figsize=(6, 4.8), sharex=True)
    for k in range(3):
        axes[k].plot(r.t[sel], r.p_cm[sel, k], color=_COLOURS[k])
        axes[k].set(ylabel=f"CM {_AXES[k]} [m]")
        _phase_lines(axes[k], r, t_max)
    axes[0].set(title="Fig. 18.8: CM of the whole NBT in {1}")
    axes[-1].set(xlabel="t [s]")
    fig.tight_layout()
    fig.savefig(path, dpi=80)
    plt.close(fig)


def write_figures(reference: SimResult, noisy: SimResult, theta_d: np.ndarray, out: Path, t_window: float = 10.0) -> list[Path]:
    """Write the six figures into ``out``; 18.2-18.8 from ``reference``, 18.10 and 18.12 from ``noisy``."""
    out.mkdir(parents=True, exist_ok=True)
    paths = {name: out / f"fig_18_{name}.png" for name in ("2", "3", "7", "8", "10", "12")}
    _body_angle(reference, 0.6, theta_d, "Fig. 18.2: one period from standing", paths["2"])
    _phase_and_feet(reference, t_window, "rf", "Fig. 18.3: F_D, P_B and P_m of RF", paths["3"])
    _body_angle(reference, t_window, theta_d, "Fig. 18.7: body angle in the walk", paths["7"])
    _centre_of_mass(reference, t_window, paths["8"])
    _phase_and_feet(noisy, t_window, "rf", f"Fig. 18.10: with {noisy.summary['noise_rad']} rad noise", paths["10"])
    _body_angle(noisy, t_window, theta_d, f"Fig. 18.12: body angle with {noisy.summary['noise_rad']} rad noise", paths["12"])
    return list(paths.values())
