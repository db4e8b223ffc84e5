"""Sweeps and distributed evaluation on real Ray: in this process and on a local cluster."""

from __future__ import annotations

import json
import os
import secrets
import signal
import socket
import subprocess
import sys
import tempfile
import time
from dataclasses import asdict
from pathlib import Path

import numpy as np
import pytest
import torch

pytest.importorskip("ray")

from test_train import TINY  # noqa: E402

from elevnav.evaluation import evaluate  # noqa: E402
from elevnav.evaluation.metrics import METRICS, RATE  # noqa: E402
from elevnav.models import load_model  # noqa: E402
from elevnav.stats import mean_ci95, wilson  # noqa: E402
from elevnav.train.sweep import (  # noqa: E402
    make_trials,
    parse_grid,
    parse_trial_name,
    run_sweep,
)
from elevnav.world.config import preset  # noqa: E402

SETS = [
    *(kv for kv in TINY if not kv.startswith(("rl_episodes", "threads", "sgd_steps_per_episode"))),
    "rl_episodes=32",
    "sgd_steps_per_episode=3,5",
]
SEEDS = [0, 1]
ROOT = Path(__file__).resolve().parents[1]


def test_grid_parsing():
    fixed, settings = parse_grid(["a=1", "b=2,3", "world.robot_start=[0,-3],[1,-3]"])
    assert fixed == ["a=1"]
    assert settings == [
        {"b": 2, "world.robot_start": [0, -3]},
        {"b": 2, "world.robot_start": [1, -3]},
        {"b": 3, "world.robot_start": [0, -3]},
        {"b": 3, "world.robot_start": [1, -3]},
    ]
    mean, (lo, hi) = mean_ci95([0.5, 0.7, 0.6])
    assert mean == pytest.approx(0.6) and hi - mean == pytest.approx(4.303 * 0.1 / 3**0.5)
    assert mean_ci95([0.9, 1.0, 0.95], RATE)[1][1] == 1.0  # a rate stops at 1
    assert mean_ci95([0.0, 0.0, 0.3], METRICS["beeps"]["bounds"])[1][0] == 0.0  # a count stops at 0
    assert mean_ci95([0.9, 1.0, 0.95])[1][1] > 1.0
    # Wilson's interval over cases: symmetric about one half, never below 0
    assert wilson(0.5, 100) == pytest.approx((0.40383, 0.59617), abs=1e-5)
    assert wilson(0.0, 10)[0] == pytest.approx(0.0, abs=1e-12) and wilson(0.0, 10)[1] > 0.25


@pytest.fixture(scope="module")
def local_sweep(tmp_path_factory):
    out = tmp_path_factory.mktemp("sweep-local")
    return out, run_sweep("sarl", SEEDS, SETS, out, quiet=True)


@pytest.mark.slow
def test_sweep_in_process_aggregates_its_trials_and_reruns_nothing(local_sweep):
    out, doc = local_sweep
    assert len(doc["trials"]) == 4 and all(t["status"] == "done" for t in doc["trials"])
    assert doc == {
        **json.loads((out / "sweep.json").read_text()),
        "ray_start_s": doc["ray_start_s"],
        "wall_s": doc["wall_s"],
    }
    assert (out / "sweep.md").is_file() and (out / "sweep.png").stat().st_size > 0
    for group in doc["groups"]:
        runs = [Path(t["run"]) for t in doc["trials"] if t["overrides"] == group["overrides"]]
        best = [json.loads((r / "summary.json").read_text())["best"] for r in runs]
        assert group["n"] == 2
        assert group["success_mean"] == pytest.approx(np.mean([b["success"] for b in best]))
        assert group["reward_mean"] == pytest.approx(np.mean([b["reward"] for b in best]))
        config = json.loads((runs[0] / "config.json").read_text())
        assert config["sgd_steps_per_episode"] == group["overrides"]["sgd_steps_per_episode"]
        assert config["threads"] == 1
    stamps = {t["run"]: os.stat(Path(t["run"]) / "summary.json").st_mtime_ns for t in doc["trials"]}
    again = run_sweep("sarl", SEEDS, SETS, out, quiet=True)
    assert again["ray_start_s"] == 0.0  # nothing to run: Ray is not even started
    assert again["groups"] == doc["groups"]
    assert stamps == {
        t["run"]: os.stat(Path(t["run"]) / "summary.json").st_mtime_ns for t in again["trials"]
    }


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture
def cluster(tmp_path, monkeypatch):
    """A real Ray head started by `ray start --head --block` on a free port; stopped through
    its own process (SIGTERM makes it stop every process it started). Ray's token
    authentication gets a token of its own, through the environment, so the head and its
    clients need no ~/.ray/auth_token (and leave none)."""
    monkeypatch.setenv("RAY_AUTH_TOKEN", secrets.token_hex(32))
    port = _free_port()
    ray_bin = Path(sys.executable).with_name("ray")
    head = subprocess.Popen(
        [
            str(ray_bin),
            "start",
            "--head",
            f"--port={port}",
            "--num-cpus=2",
            "--include-dashboard=false",
            "--block",
        ],
        stdout=open(tmp_path / "ray-head.log", "w"),
        stderr=subprocess.STDOUT,
    )
    address = f"127.0.0.1:{port}"
    deadline = time.time() + 120
    while (
        subprocess.run(
            [str(ray_bin), "status", f"--address={address}"], capture_output=True
        ).returncode
        != 0
    ):
        assert head.poll() is None and time.time() < deadline, (
            tmp_path / "ray-head.log"
        ).read_text()[-2000:]
        time.sleep(1)
    yield address
    head.send_signal(signal.SIGTERM)
    head.wait(timeout=120)


@pytest.mark.slow
def test_sweep_on_a_cluster_survives_a_killed_worker(local_sweep, cluster, tmp_path):
    out = tmp_path / "sweep-cluster"
    sweep = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "elevnav",
            "sweep",
            "sarl",
            "--seeds",
            "0,1",
            *(a for kv in SETS for a in ("--set", kv)),
            "--out",
            str(out),
            "--address",
            cluster,
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    victim = out / "trials" / "sarl__seed0__sgd_steps_per_episode=3"
    deadline = time.time() + 600
    while not (victim / "checkpoint.pt").is_file():
        assert sweep.poll() is None and time.time() < deadline
        time.sleep(0.05)
    assert not (victim / "summary.json").exists()
    pid = int((victim / "lock").read_text())
    os.kill(pid, signal.SIGKILL)  # the Ray worker that trains this trial
    stdout, stderr = sweep.communicate(timeout=900)
    assert sweep.returncode == 0, stderr[-3000:]
    assert "retrying from its last checkpoint" in stderr
    doc = json.loads((out / "sweep.json").read_text())
    assert all(t["status"] == "done" for t in doc["trials"])
    local_out, _ = local_sweep
    a, _ = load_model(local_out / "trials" / victim.name / "final.zip")
    b, _ = load_model(victim / "final.zip")
    for (ka, va), (kb, vb) in zip(a.state_dict().items(), b.state_dict().items()):
        assert ka == kb
        torch.testing.assert_close(va, vb, rtol=0, atol=0)


@pytest.mark.slow
def test_distributed_evaluation_equals_local():
    cfg = preset("paper")
    model = str(ROOT / "models" / "sarl-beep.zip")
    local = evaluate(model, cfg, [7, 8], 24, seed=3, num_envs=8, progress=False)
    remote = evaluate(model, cfg, [7, 8], 24, seed=3, num_envs=8, progress=False, workers=2)
    assert [asdict(r) for r in remote] == [asdict(r) for r in local]
    greedy, deep, deep_remote = (  # a deeper search goes to the workers too
        evaluate(model, cfg, [8], 6, 3, 8, progress=False, workers=w, search=search)[0]
        for w, search in ((None, None), (None, (2, 3)), (2, (2, 3)))
    )
    assert asdict(deep_remote) == asdict(deep) != asdict(greedy)


def test_without_ray_the_sweep_says_what_to_install():
    code = (
        "import sys; sys.modules['ray'] = None\n"
        "from elevnav.cli import main\n"
        "sys.exit(main(['sweep', 'sarl', '--seeds', '0', '--out', sys.argv[1]]))\n"
    )
    with tempfile.TemporaryDirectory() as out:
        proc = subprocess.run(
            [sys.executable, "-c", code, out], capture_output=True, text=True, timeout=300
        )
    assert proc.returncode == 2
    assert 'pip install "elevnav[ray]"' in proc.stderr and "Traceback" not in proc.stderr


def test_trial_folder_names_parse_back(tmp_path):
    _, trials = make_trials("sarl", [0, 3], ["sgd_steps_per_episode=10,100"], tmp_path)
    got = [parse_trial_name(t.run.name) for t in trials]
    assert got == [("sarl", s, f"sgd_steps_per_episode={k}") for k in (10, 100) for s in (0, 3)]
    _, (plain,) = make_trials("navformer-beep", [2], [], tmp_path)
    assert parse_trial_name(plain.run.name) == ("navformer-beep", 2, "")
    with pytest.raises(ValueError, match="not a sweep trial"):
        parse_trial_name("navformer-beep")
