"""Figures and animations."""

from __future__ import annotations

import dataclasses
import subprocess
import sys

import numpy as np
from PIL import Image

from elevnav.policies import make_policy
from elevnav.rollout import run_episodes
from elevnav.viz.frames import _pyplot
from elevnav.viz.trajectory import _draw_episode, animate, draw_cases
from elevnav.world.config import preset
from elevnav.world.dynamics import World


def _runs():
    world = World(preset("paper"))
    runs = {}
    for name in ("orca", "orca-beep"):
        (ep,) = run_episodes(world, make_policy(name), [3], 0, "test", (8, 8), 8, 1, record=True)
        runs[name] = ep
    return world.cfg, runs


def test_trajectory_png_and_gif(tmp_path):
    cfg, runs = _runs()
    assert runs["orca-beep"].beeps > 0
    png = draw_cases(tmp_path / "case.png", cfg, runs)
    img = np.asarray(Image.open(png))
    assert img.shape[1] > img.shape[0] > 100  # two panels side by side
    gif = animate(tmp_path / "case.gif", cfg, runs)
    with Image.open(gif) as im:
        assert im.n_frames == max(len(ep.positions) for ep in runs.values())


def test_animation_frames_equal_drawing_each_step_afresh():
    """An animation moves its artists from frame to frame; every frame must show what a
    panel drawn from scratch at that step shows (paths, beeps, humans, the title)."""
    cfg, runs = _runs()
    ep = runs["orca-beep"]
    plt = _pyplot(False)

    def pixels(steps, episode=ep):
        fig, ax = plt.subplots(figsize=(3.2, 5.2), dpi=40)
        show = _draw_episode(ax, cfg, episode, "orca-beep")
        for k in steps:
            show(k)
        fig.canvas.draw()
        img = np.asarray(fig.canvas.buffer_rgba()).copy()
        plt.close(fig)
        return img

    last = len(ep.positions) - 1
    first_beep = int(np.flatnonzero(ep.beeped)[0])
    for k in (0, first_beep + 1, last // 2, last):
        assert np.array_equal(pixels(range(k + 1)), pixels([k])), k
    assert np.array_equal(pixels([last, 0]), pixels([0]))  # beeps and paths go away again
    # Until the first beep's step is over, the frame is the one of an episode without beeps.
    silent = dataclasses.replace(ep, beeped=[False] * len(ep.beeped), beeps=0)
    for k in (0, first_beep):
        assert np.array_equal(pixels([k]), pixels([k], silent)), k
    assert not np.array_equal(pixels([first_beep + 1]), pixels([first_beep + 1], silent))


def test_render_cli(tmp_path):
    out = tmp_path / "fig"
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "elevnav",
            "render",
            "orca",
            "--seed",
            "1",
            "--humans",
            "5",
            "--out",
            str(out),
            "--no-animation",
        ],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert proc.returncode == 0, proc.stderr
    assert (tmp_path / "fig.png").is_file()
