"""Figures and animations."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
from PIL import Image

from elevnav.policies import make_policy
from elevnav.rollout import run_episodes
from elevnav.viz.trajectory import animate, draw_cases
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
