"""Figures of whole episodes, as the paper's Figs 3-4 draw them, and their animations.

A trajectory figure shows the robot's path, each human where it started (dashed outline) and
where it ended (filled), and the places the robot beeped as small red circles. `draw_cases`
puts several policies' runs of the same case side by side; `animate` writes a GIF (Pillow)
or, where ffmpeg is installed, an MP4.
"""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np

from elevnav.rollout import Episode
from elevnav.viz.frames import _pyplot, draw_cabin, draw_robot, margin
from elevnav.world.config import WorldConfig

__all__ = ["draw_cases", "animate"]


def _cabin(ax, cfg: WorldConfig, ymin: float) -> None:
    draw_cabin(ax, cfg)
    hx = cfg.cabin_width / 2
    ax.set_xlim(-hx - margin(cfg), hx + margin(cfg))
    ax.set_ylim(ymin, cfg.cabin_depth + 0.6 * margin(cfg))
    ax.set_aspect("equal")
    ax.set_xticks([])
    ax.set_yticks([])


def _draw_episode(ax, cfg: WorldConfig, ep: Episode, title: str, upto: int | None = None):
    from matplotlib.patches import Circle

    pos = np.array(ep.positions)  # (T + 1, 1 + N, 2)
    k = len(pos) - 1 if upto is None else upto
    mask = ep.mask[0].astype(bool)
    ymin = min(-cfg.hall_depth / 1.5, float(pos[:, 0, 1].min()) - 1.5 * cfg.robot_radius)
    _cabin(ax, cfg, ymin)
    for i in np.flatnonzero(mask):
        start = pos[0, 1 + i]
        now = pos[k, 1 + i]
        ax.add_patch(Circle(start, cfg.human_radius, fc="none", ec="#3182bd", ls="--", lw=0.8))
        ax.add_patch(Circle(now, cfg.human_radius, fc="#9ecae1", ec="#3182bd", alpha=0.9))
        if np.hypot(*(now - start)) > 1e-3:
            ax.plot(pos[: k + 1, 1 + i, 0], pos[: k + 1, 1 + i, 1], color="#3182bd", lw=0.8)
    ax.plot(pos[: k + 1, 0, 0], pos[: k + 1, 0, 1], color="tab:orange", lw=1.5)
    draw_robot(ax, cfg, pos[k, 0], ep.headings[k] if ep.headings else np.pi / 2)
    for t in np.flatnonzero(ep.beeped[:k]):
        ax.add_patch(Circle(pos[t, 0], 0.12 * cfg.robot_radius, fc="none", ec="red", lw=1.2))
    t_now = k * cfg.time_step
    outcome = ep.event if upto is None or k == len(pos) - 1 else f"t = {t_now:.2f} s"
    ax.set_title(
        f"{title}\n{outcome}, {ep.steps * cfg.time_step:.2f} s, {ep.beeps} beeps"
        if upto is None
        else f"{title}\n{outcome}",
        fontsize=9,
    )


def draw_cases(path: str | Path, cfg: WorldConfig, runs: dict[str, Episode]) -> Path:
    """A PNG with one panel per policy's run of the same case."""
    plt = _pyplot(False)
    fig, axes = plt.subplots(1, len(runs), figsize=(3.2 * len(runs), 5.2), squeeze=False)
    for ax, (name, ep) in zip(axes[0], runs.items()):
        _draw_episode(ax, cfg, ep, name)
    fig.tight_layout()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def animate(path: str | Path, cfg: WorldConfig, runs: dict[str, Episode], fps: int = 8) -> Path:
    """An animation of the runs side by side: MP4 if `path` ends in .mp4 (needs ffmpeg),
    else a GIF."""
    from matplotlib import animation

    plt = _pyplot(False)
    path = Path(path)
    if path.suffix == ".mp4" and shutil.which("ffmpeg") is None:
        raise RuntimeError(
            "an MP4 needs ffmpeg on the PATH (apt-get install ffmpeg); write a .gif instead"
        )
    fig, axes = plt.subplots(1, len(runs), figsize=(3.2 * len(runs), 5.2), squeeze=False)
    frames = max(len(ep.positions) for ep in runs.values())

    def draw(k: int):
        for ax, (name, ep) in zip(axes[0], runs.items()):
            ax.clear()
            _draw_episode(ax, cfg, ep, name, upto=min(k, len(ep.positions) - 1))
        return []

    anim = animation.FuncAnimation(fig, draw, frames=frames, interval=1000 / fps)
    writer = (
        animation.FFMpegWriter(fps=fps)
        if path.suffix == ".mp4"
        else animation.PillowWriter(fps=fps)
    )
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.stem}.tmp{path.suffix}")
    anim.save(str(tmp), writer=writer)
    tmp.replace(path)
    plt.close(fig)
    return path
