"""Figures of whole episodes, as the paper's Figs 3-4 draw them, and their animations.

A trajectory figure shows the robot's path, each human where it started (dashed outline) and
where it ended (filled), and the places the robot beeped as small red circles. `draw_cases`
puts several policies' runs of the same case side by side; `animate` writes a GIF (Pillow)
or, where ffmpeg is installed, an MP4.
"""

from __future__ import annotations

import shutil
from collections.abc import Callable, Iterator
from pathlib import Path

import numpy as np

from elevnav.rollout import Episode
from elevnav.viz.frames import _pyplot, draw_cabin, draw_robot, margin, view_bottom
from elevnav.world.config import WorldConfig
from elevnav.world.lidar import LidarConfig, scan_scenes

__all__ = ["draw_cases", "animate", "write_gif", "episode_scan"]


def _cabin(ax, cfg: WorldConfig, ymin: float) -> None:
    draw_cabin(ax, cfg)
    hx = cfg.cabin_width / 2
    ax.set_xlim(-hx - margin(cfg), hx + margin(cfg))
    ax.set_ylim(ymin, cfg.cabin_depth + 0.6 * margin(cfg))
    ax.set_aspect("equal")
    ax.set_xticks([])
    ax.set_yticks([])


def episode_scan(cfg: WorldConfig, lidar: LidarConfig, ep: Episode, k: int) -> np.ndarray:
    """(P, 2) the returns (cabin frame) a lidar on the robot gets at recorded step k of `ep`
    (people's velocities from their recorded steps; noise seeded by k)."""
    pos = np.asarray(ep.positions)
    heading = ep.headings[k] if ep.headings else np.pi / 2
    vel = (pos[k, 1:] - pos[k - 1, 1:]) / cfg.time_step if k else np.zeros_like(pos[k, 1:])
    mask = np.asarray(ep.mask[0], bool)[None]
    scan = scan_scenes(
        lidar,
        cfg,
        pos[k, :1],
        np.array([heading]),
        pos[k, 1:][None],
        vel[None],
        np.full(mask.shape, cfg.human_radius),
        mask,
        np.random.default_rng(k),
    )
    r = scan.ranges[0]
    ok = np.isfinite(r)
    x, y, yaw = scan.pose[0]
    a = yaw + lidar.angles[ok]
    return np.stack([x + r[ok] * np.cos(a), y + r[ok] * np.sin(a)], 1)


def _draw_episode(
    ax, cfg: WorldConfig, ep: Episode, title: str, lidar: LidarConfig | None = None
) -> Callable[[int | None], None]:
    """Draw what does not move (the cabin, each human where it started) and return a function
    that shows step k of the episode, or its end with the outcome for None. An animation calls
    it once a frame: it moves the artists drawn here instead of drawing them again. With
    `lidar`, each step also shows the returns of a lidar on the robot (red dots)."""
    from matplotlib.patches import Circle

    pos = np.array(ep.positions)  # (T + 1, 1 + N, 2)
    last = len(pos) - 1
    _cabin(ax, cfg, view_bottom(cfg, pos[:, 0, 1], pos[:, 1:, 1]))
    humans = np.flatnonzero(ep.mask[0].astype(bool))
    bodies, trails = [], []
    for i in humans:
        start = pos[0, 1 + i]
        ax.add_patch(Circle(start, cfg.human_radius, fc="none", ec="#3182bd", ls="--", lw=0.8))
        bodies.append(
            ax.add_patch(Circle(start, cfg.human_radius, fc="#9ecae1", ec="#3182bd", alpha=0.9))
        )
        trails.append(ax.plot([], [], color="#3182bd", lw=0.8)[0])
    path = ax.plot([], [], color="tab:orange", lw=1.5)[0]
    heading = (lambda k: ep.headings[k]) if ep.headings else (lambda k: np.pi / 2)
    robot = draw_robot(ax, cfg, pos[0, 0], heading(0))
    returns = ax.scatter([], [], s=2, c="tab:red", lw=0, zorder=5) if lidar else None
    beep_steps = np.flatnonzero(ep.beeped)
    beeps = [
        ax.add_patch(Circle(pos[t, 0], 0.12 * cfg.robot_radius, fc="none", ec="red", lw=1.2))
        for t in beep_steps
    ]

    def show(step: int | None) -> None:
        k = last if step is None else min(step, last)
        for i, body, trail in zip(humans, bodies, trails):
            body.center = tuple(pos[k, 1 + i])
            moved = np.hypot(*(pos[k, 1 + i] - pos[0, 1 + i])) > 1e-3
            trail.set_data(*(pos[: k + 1, 1 + i].T if moved else ([], [])))
        path.set_data(pos[: k + 1, 0, 0], pos[: k + 1, 0, 1])
        robot(pos[k, 0], heading(k))
        if returns is not None and lidar is not None:
            returns.set_offsets(episode_scan(cfg, lidar, ep, k))
        for t, beep in zip(beep_steps, beeps):
            beep.set_visible(bool(t < k))
        if step is None:
            outcome = f"{ep.event}, {ep.steps * cfg.time_step:.2f} s, {ep.beeps} beeps"
        else:
            outcome = ep.event if k == last else f"t = {k * cfg.time_step:.2f} s"
        ax.set_title(f"{title}\n{outcome}", fontsize=9)

    return show


def draw_cases(
    path: str | Path, cfg: WorldConfig, runs: dict[str, Episode], lidar: LidarConfig | None = None
) -> Path:
    """A PNG with one panel per policy's run of the same case (with `lidar`: its last scan)."""
    plt = _pyplot(False)
    fig, axes = plt.subplots(1, len(runs), figsize=(3.2 * len(runs), 5.2), squeeze=False)
    for ax, (name, ep) in zip(axes[0], runs.items()):
        _draw_episode(ax, cfg, ep, name, lidar)(None)
    fig.tight_layout()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def animate(
    path: str | Path,
    cfg: WorldConfig,
    runs: dict[str, Episode],
    fps: int = 8,
    dpi: int = 80,
    lidar: LidarConfig | None = None,
    one_by_one: bool = False,
) -> Path:
    """An animation of the runs side by side: MP4 if `path` ends in .mp4 (needs ffmpeg),
    else a GIF. With `lidar`, every frame shows the robot's scan. `one_by_one`: each run plays
    after the one before it has ended (a ride's way in, then its way out), not all at once."""
    from matplotlib import animation

    plt = _pyplot(False)
    path = Path(path)
    mp4 = path.suffix == ".mp4"
    if mp4 and shutil.which("ffmpeg") is None:
        raise RuntimeError(
            "an MP4 needs ffmpeg on the PATH (apt-get install ffmpeg); write a .gif instead"
        )
    fig, axes = plt.subplots(1, len(runs), figsize=(3.2 * len(runs), 5.2), dpi=dpi, squeeze=False)
    panels = [
        _draw_episode(ax, cfg, ep, name, lidar) for ax, (name, ep) in zip(axes[0], runs.items())
    ]

    lengths = [len(ep.positions) for ep in runs.values()]

    def frames() -> Iterator[None]:
        if not one_by_one:
            for k in range(max(lengths)):
                for show in panels:
                    show(k)
                yield
            return
        for i, n in enumerate(lengths):
            for k in range(n):
                for j, show in enumerate(panels):
                    show(k if j == i else (0 if j > i else None))
                yield

    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.stem}.tmp{path.suffix}")
    if mp4:
        writer = animation.FFMpegWriter(fps=fps)
        with writer.saving(fig, str(tmp), dpi=dpi):
            for _ in frames():
                writer.grab_frame()
    else:
        images = []
        for _ in frames():
            fig.canvas.draw()
            images.append(np.asarray(fig.canvas.buffer_rgba())[..., :3].copy())
        write_gif(tmp, images, fps)
    tmp.replace(path)
    plt.close(fig)
    return path


def write_gif(path: Path, frames: list[np.ndarray], fps: int) -> None:
    """An RGB (H, W, 3) frame list as a looping GIF with one palette, made from the first and
    the last frame (between them they hold every colour an episode draws): a quarter of the
    time Pillow takes to choose a palette per frame."""
    from PIL import Image

    both = Image.fromarray(np.concatenate([frames[0], frames[-1]]))
    palette = both.quantize(255, method=Image.Quantize.MEDIANCUT)
    images = [
        Image.fromarray(f).quantize(palette=palette, dither=Image.Dither.NONE) for f in frames
    ]
    images[0].save(path, save_all=True, append_images=images[1:], duration=1000 / fps, loop=0)
