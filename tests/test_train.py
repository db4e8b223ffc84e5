"""Training: targets, resume, model files, and every shipped config end to end."""

from __future__ import annotations

import io
import json
import pickle
import shlex
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest
import torch

from elevnav.config import ConfigError, to_dict
from elevnav.evaluation import evaluate
from elevnav.models import ModelFileError, load_model, load_policy
from elevnav.rollout import Episode
from elevnav.train import load_train_config, train
from elevnav.train.config import CONFIGS, PAPER, VARIANTS
from elevnav.train.trainer import _rl_targets, _stack, _validate, minutes_to_success
from elevnav.world.config import preset
from elevnav.world.scenarios import Scenario

TINY = [
    "il_episodes=12",
    "il_epochs=2",
    "rl_episodes=16",
    "sgd_steps_per_episode=3",
    "validate_every=8",
    "val_episodes=4",
    "checkpoint_every=8",
    "target_update=4",
    "num_envs=4",
    "batch_size=16",
    "threads=1",
    "capacity=2000",
]


def test_imitation_targets_are_discounted_returns():
    ep = Episode(
        index=0,
        scenario=Scenario(np.zeros((0, 2)), np.zeros(2)),
        rewards=[-0.01, 0.0, -0.01, 10.75],
    )
    g = 0.9**0.25
    expected = [
        -0.01 + g * 0.0 + g**2 * -0.01 + g**3 * 10.75,
        0.0 + g * -0.01 + g**2 * 10.75,
        -0.01 + g * 10.75,
        10.75,
    ]
    np.testing.assert_allclose(ep.returns(g), expected, rtol=0, atol=1e-12)
    assert ep.discounted_return(g) == pytest.approx(expected[0], abs=1e-12)


def test_rl_targets_bootstrap_and_a_timeout_is_not_terminal():
    class Two(torch.nn.Module):
        def forward(self, robot, humans, mask):
            return torch.full((len(robot), 1), 2.0), mask

    ep = Episode(
        index=0,
        scenario=Scenario(np.zeros((0, 2)), np.zeros(2)),
        event="success",
        rewards=[-0.01, 0.0, 10.0],
        robot=[np.zeros(7, np.float32)] * 3,
        humans=[np.zeros((1, 7), np.float32)] * 3,
        mask=[np.ones(1, np.float32)] * 3,
    )
    np.testing.assert_allclose(_rl_targets(Two(), ep, 0.9, False), [-0.01 + 1.8, 1.8, 10.0])
    ep.event = "timeout"  # truncated: the last step has no next state to bootstrap from
    np.testing.assert_allclose(_rl_targets(Two(), ep, 0.9, False), [-0.01 + 1.8, 1.8])
    robot, _, _, target = _stack([ep], [_rl_targets(Two(), ep, 0.9, False)])
    assert robot.shape == (2, 7) and target.shape == (2,)
    ep.rewards[-1] = -2.0  # with the time left observed a timeout ends the episode
    np.testing.assert_allclose(_rl_targets(Two(), ep, 0.9, True), [-0.01 + 1.8, 1.8, -2.0])


def test_configs_load_and_validate():
    for name in VARIANTS:
        cfg = load_train_config(name)
        assert cfg.name == name and cfg.rl_episodes == 10000 and cfg.il_episodes == 3000
        assert cfg.beep == name.endswith("beep")
    cfg = load_train_config("sarl", ["world.placement=door", "seed=4"])
    assert cfg.world.placement == "door" and cfg.seed == 4
    with pytest.raises(ConfigError, match="unknown key 'lr'"):
        load_train_config("sarl", ["lr=3"])
    with pytest.raises(ConfigError, match="batch_size"):
        load_train_config("sarl", ["batch_size=0"])
    with pytest.raises(ConfigError, match="door_width"):
        load_train_config("sarl", ["world.door_width=-2"])
    assert load_train_config("cadrl").network == "cadrl"
    with pytest.raises(ConfigError, match="sgd = 'fused' has no fused step for cadrl"):
        load_train_config("cadrl", ["sgd=fused"])


def test_every_run_seed_validates_on_the_same_cases():
    policy, _ = load_policy(Path(__file__).resolve().parents[1] / "models" / "sarl.zip")
    cases = ["val_episodes=8", "val_humans=5"]
    runs = [_validate(policy, load_train_config("sarl", [*cases, f"seed={s}"])) for s in (0, 7)]
    assert runs[0] == runs[1]
    other = _validate(policy, load_train_config("sarl", [*cases, "val_seed=7"]))
    assert other["reward"] != runs[0]["reward"]


def test_resume_equals_an_uninterrupted_run(tmp_path):
    cfg = load_train_config("sarl-beep", TINY)
    full = train(cfg, runs_root=tmp_path / "a", progress=False)
    part = train(cfg, runs_root=tmp_path / "b", progress=False, stop_at=8)
    assert not (part / "final.zip").exists()
    resumed = train(cfg, resume=part, progress=False)
    a, _ = load_model(full / "final.zip")
    b, _ = load_model(resumed / "final.zip")
    for (ka, va), (kb, vb) in zip(a.state_dict().items(), b.state_dict().items()):
        assert ka == kb
        torch.testing.assert_close(va, vb, rtol=0, atol=0)
    with pytest.raises(ValueError, match="another config"):
        train(load_train_config("sarl-beep", [*TINY, "seed=9"]), resume=part, progress=False)


def test_a_finished_run_extended_equals_a_longer_run(tmp_path):
    short = train(load_train_config("sarl-beep", TINY), runs_root=tmp_path / "a", progress=False)
    longer = load_train_config("sarl-beep", [*TINY, "rl_episodes=24"])
    full = train(longer, runs_root=tmp_path / "b", progress=False)
    more = [sys.executable, "-m", "elevnav", "train", "--resume", str(short), "--quiet"]
    proc = subprocess.run([*more, "--set", "rl_episodes=24"], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr[-2000:]
    a, _ = load_model(full / "final.zip")
    b, meta = load_model(short / "final.zip")
    # The file records the command lines of its run (none given to `train` itself).
    resumed = ["elevnav", "train", "--resume", str(short), "--set", "rl_episodes=24"]
    assert meta["train"]["commands"] == [shlex.join(resumed)]
    for (ka, va), (kb, vb) in zip(a.state_dict().items(), b.state_dict().items()):
        assert ka == kb
        torch.testing.assert_close(va, vb, rtol=0, atol=0)
    runs = [json.loads((run / "summary.json").read_text()) for run in (full, short)]
    for summary in runs:  # the same validations at episodes 8, 16 and 24
        for row in summary["validation"]:
            del row["minutes"]
    assert runs[0]["validation"] == runs[1]["validation"] and len(runs[0]["validation"]) == 3
    assert json.loads((short / "config.json").read_text())["rl_episodes"] == 24
    fewer = subprocess.run([*more, "--set", "rl_episodes=16"], capture_output=True, text=True)
    assert fewer.returncode != 0 and "below the 24 RL episodes" in fewer.stderr
    other = subprocess.run([*more, "--set", "seed=3"], capture_output=True, text=True)
    assert other.returncode != 0 and "only --set rl_episodes=N" in other.stderr


def test_a_price_started_later_trains_as_the_paper_until_then(tmp_path):
    # A beep that pays makes every policy beep; priced where the way is free, it beeps less.
    paper = [*TINY, "world.reward_beep=0.5"]
    later = [*paper, "world.reward_beep_free=-1.0", "free_beep_price_from=8"]
    runs = []
    for overrides in (paper, later):
        run = train(load_train_config("sarl-beep", overrides), tmp_path, progress=False)
        runs.append(json.loads((run / "summary.json").read_text()))
    for summary in runs:
        for row in summary["validation"]:
            del row["minutes"]
    assert runs[0]["validation"][0] == runs[1]["validation"][0]  # episode 8: the paper's
    assert runs[1]["validation"][1]["beeps"] < runs[0]["validation"][1]["beeps"]
    assert runs[1]["best"]["episode"] == 16  # chosen among the priced validations only
    for bad, why in (
        (["free_beep_price_from=8"], "needs world.reward_beep_free"),
        ([*later, "rl_episodes=8"], "must be below rl_episodes = 8"),
    ):
        with pytest.raises(ConfigError, match=why):
            load_train_config("sarl-beep", [*TINY, *bad])


def test_minutes_to_success_count_the_final_rewards_validations():
    history = [
        {"episode": e, "minutes": m, "success": x}
        for e, m, x in ((8, 1.0, 0.96), (16, 2.0, 0.8), (24, 3.0, 0.91), (32, 4.0, 0.97))
    ]
    assert minutes_to_success(history) == {"0.9": 1.0, "0.95": 1.0, "0.97": 4.0}
    assert minutes_to_success(history, after=8) == {"0.9": 3.0, "0.95": 4.0, "0.97": 4.0}
    assert minutes_to_success(history, after=32) == dict.fromkeys(("0.9", "0.95", "0.97"))


def test_malicious_model_file_is_refused(tmp_path):
    class Evil:
        def __reduce__(self):
            return (print, ("this ran",))

    import hashlib

    path = tmp_path / "evil.zip"
    evil = pickle.dumps(Evil())
    meta = {"format": "elevnav-model", "version": 1, "network": "sarl", "n_actions": 17}
    for digest, message in ((hashlib.sha256(evil).hexdigest(), "refused"), (None, "no weights")):
        with zipfile.ZipFile(path, "w") as zf:
            zf.writestr("meta.json", json.dumps({**meta, "weights_sha256": digest}))
            zf.writestr("weights.pt", evil)
        with pytest.raises(ModelFileError, match=message):
            load_model(path)
    (tmp_path / "junk.zip").write_bytes(b"not a zip")
    with pytest.raises(ModelFileError, match="not a zip"):
        load_model(tmp_path / "junk.zip")
    with pytest.raises(ModelFileError, match="does not exist"):
        load_model(tmp_path / "missing.zip")
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w") as zf:
        zf.writestr("other.txt", "hi")
    (tmp_path / "other.zip").write_bytes(buf.getvalue())
    with pytest.raises(ModelFileError, match="not an elevnav model file"):
        load_model(tmp_path / "other.zip")


def test_a_model_file_keeps_the_world_it_was_trained_in():
    models = Path(__file__).resolve().parents[1] / "models"
    # models/full/ predate `yield_time_horizon_obst`: their worlds lack it and mean the
    # paper's crowd, whatever the default has become since
    old = load_model(models / "full" / "navformer-beep.zip")[1]["world"]
    assert "yield_time_horizon_obst" not in old
    assert load_policy(models / "full" / "navformer-beep.zip")[1].yield_time_horizon_obst is None
    # the shipped beep model was trained with people who step aside, today's default
    new = load_policy(models / "navformer-beep.zip")[1]
    assert new.yield_time_horizon_obst == preset("paper").yield_time_horizon_obst == 0.5
    assert preset("metric").yield_time_horizon_obst is None  # its models (E2) still creep
    # the need-priced beep model decides with the price it was trained with, not the default
    assert new.reward_beep_free is preset("paper").reward_beep_free is None
    assert load_policy(models / "navformer-beep-need.zip")[1].reward_beep_free == -1.0


def test_the_paper_configs_differ_from_the_recipes_in_the_schedule_only():
    """paper-VARIANT runs what VARIANT runs but for the paper's schedule (so the end-to-end
    run below covers it through VARIANT)."""
    schedule = {"sgd", "sgd_steps_per_episode", "threads", "epsilon_switch", "seed", "name"}
    for variant, paper in zip(VARIANTS, PAPER, strict=True):
        a, b = to_dict(load_train_config(variant)), to_dict(load_train_config(paper))
        assert {k for k in a if a[k] != b[k]} <= schedule, variant
        assert (b["sgd_steps_per_episode"], b["epsilon_switch"]) == (100, 5000)


@pytest.mark.slow
@pytest.mark.parametrize("variant", [c for c in CONFIGS if c not in PAPER])
def test_train_each_config_end_to_end(tmp_path, variant):
    args = [a for kv in TINY for a in ("--set", kv)]
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "elevnav",
            "train",
            variant,
            "--runs",
            str(tmp_path),
            "--quiet",
            *args,
        ],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert proc.returncode == 0, proc.stderr[-2000:]
    (run,) = list(tmp_path.iterdir())
    for name in ("config.json", "checkpoint.pt", "best.zip", "final.zip", "summary.json"):
        assert (run / name).is_file()
    assert any(p.name.startswith("events.out.tfevents") for p in run.iterdir())
    policy, world = load_policy(run / "final.zip")
    assert policy.n_actions == (34 if "beep" in variant else 17)
    summary = json.loads((run / "summary.json").read_text())
    assert summary["sgd_steps"] > 0 and len(summary["validation"]) == 2


@pytest.mark.slow
def test_demo_draws_a_beep_case(tmp_path):
    proc = subprocess.run(  # the shipped model: among 12 cases with 8 humans one needs a beep
        [
            sys.executable,
            "-m",
            "elevnav",
            "demo",
            "--episodes",
            "12",
            "--out",
            str(tmp_path / "demo"),
            "--quiet",
        ],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert "Table I" in proc.stdout and "| orca |" in proc.stdout
    assert "wrote the figure" in proc.stdout and "wrote the animation" in proc.stdout
    for name in ("beep-case.png", "beep-case.gif"):
        assert (tmp_path / "demo" / name).stat().st_size > 10_000


@pytest.mark.slow
def test_demo_of_the_metric_world(tmp_path):
    out = tmp_path / "demo"
    args = ["demo", "--preset", "metric", "--episodes", "40", "--out", str(out), "--quiet"]
    proc = subprocess.run(
        [sys.executable, "-m", "elevnav", *args], capture_output=True, text=True, timeout=600
    )
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert "40 test cases with 4 humans" in proc.stdout
    assert (out / "beep-case.png").stat().st_size > 10_000


def test_damaged_checkpoints_and_models_are_refused(tmp_path):
    from elevnav.io import DamagedFileError

    cfg = load_train_config("sarl", TINY)
    run = train(cfg, runs_root=tmp_path, progress=False, stop_at=8)
    ckpt = run / "checkpoint.pt"
    good = ckpt.read_bytes()
    flipped = bytearray(good)
    flipped[len(good) // 2] ^= 0x10
    for damaged, why in (
        (b"", "not an elevnav file"),
        (good[: len(good) // 2], "damaged"),
        (bytes(flipped), "damaged"),
    ):
        ckpt.write_bytes(damaged)
        with pytest.raises(DamagedFileError, match=why):
            train(cfg, resume=run, progress=False)
    # Sealed as ours but with a training state that lacks its counters.
    from elevnav.io import seal, unseal

    content = torch.load(io.BytesIO(unseal(good, ckpt)), weights_only=True)
    buf = io.BytesIO()
    torch.save({**content, "state": json.dumps({"phase": "rl"})}, buf)
    ckpt.write_bytes(seal(buf.getvalue()))
    with pytest.raises(DamagedFileError, match="training state lacks best, elapsed, episode"):
        train(cfg, resume=run, progress=False)
    model = run / "best.zip"
    raw = bytearray(model.read_bytes())
    raw[len(raw) // 2] ^= 0x10
    model.write_bytes(bytes(raw))
    with pytest.raises(ModelFileError, match="damaged"):
        load_model(model)


def test_a_run_folder_is_locked_while_training(tmp_path):
    from elevnav.io import FolderLockedError, lock_folder

    cfg = load_train_config("sarl", TINY)
    run = train(cfg, runs_root=tmp_path, progress=False, stop_at=8)
    code = (
        "import sys, time; from pathlib import Path; from elevnav.io import lock_folder\n"
        "with lock_folder(Path(sys.argv[1])):\n    print('held', flush=True); "
        "time.sleep(60)\n"
    )
    holder = subprocess.Popen(
        [sys.executable, "-c", code, str(run)], stdout=subprocess.PIPE, text=True
    )
    try:
        assert holder.stdout.readline().strip() == "held"
        with pytest.raises(FolderLockedError, match=f"process {holder.pid}"):
            train(cfg, resume=run, progress=False)
    finally:
        holder.kill()
        holder.wait()
    with lock_folder(run):  # the kernel dropped the killed holder's lock
        pass


def test_training_with_the_time_left_observed_keeps_timeouts(tmp_path):
    cfg = load_train_config("sarl", [*TINY, "world.observe_time=true", "store_timeouts=true"])
    run = train(cfg, tmp_path, progress=False)
    policy, world = load_policy(run / "final.zip")
    assert world.observe_time and policy.net.robot_in == 8
    result = evaluate(policy, world, [5], 4, 0, progress=False)[0]
    assert result.success + result.collision + result.timeout == pytest.approx(1.0)


def test_training_computes_subnormal_floats_as_zero_and_then_restores_ieee():
    from elevnav.train.trainer import _flush_subnormals

    tiny = np.array([1e-38], np.float32)
    assert (tiny * np.float32(0.01))[0] > 0  # IEEE: a subnormal number
    with _flush_subnormals():
        assert (tiny * np.float32(0.01))[0] == 0
    assert (tiny * np.float32(0.01))[0] > 0


ROBUST_TINY = [
    "rl_episodes=16",
    "sgd_steps_per_episode=3",
    "validate_every=8",
    "val_episodes=10",
    "checkpoint_every=8",
    "target_update=4",
    "num_envs=4",
    "batch_size=16",
    "capacity=2000",
]


def test_a_fine_tuning_starts_from_its_model_and_randomised_crowds_resume_exactly(tmp_path):
    from elevnav.train.trainer import _batch_world, init_path

    start = train(
        load_train_config("navformer-beep-robust", ["rl_episodes=0"]),
        runs_root=tmp_path / "z",
        progress=False,
    )
    shipped, _ = load_model(init_path(load_train_config("navformer-beep-robust")))
    same, meta = load_model(start / "final.zip")
    for va, vb in zip(shipped.state_dict().values(), same.state_dict().values()):
        torch.testing.assert_close(va, vb, rtol=0, atol=0)
    assert meta["train"]["config"]["randomise"][3] == "human_motion=social-force;robot_visible=true"
    cfg = load_train_config("navformer-beep-robust", ROBUST_TINY)
    assert len(cfg.variants(0)) == 5 and cfg.variants(0)[4].human_motion == "social-force"
    assert {_batch_world(cfg, first) for first in range(0, 400, 4)} == set(range(5))
    full = train(cfg, runs_root=tmp_path / "a", progress=False)
    part = train(cfg, runs_root=tmp_path / "b", progress=False, stop_at=8)
    resumed = train(cfg, resume=part, progress=False)
    a, _ = load_model(full / "final.zip")
    b, _ = load_model(resumed / "final.zip")
    for va, vb in zip(a.state_dict().values(), b.state_dict().values()):
        torch.testing.assert_close(va, vb, rtol=0, atol=0)


def test_validation_cases_are_shared_out_among_the_randomised_crowds():
    from elevnav.evaluation import run_validation_cases

    policy, cfg = load_policy(Path(__file__).resolve().parents[1] / "models" / "navformer-beep.zip")
    parts = [run_validation_cases(policy, cfg, 5, 10, 0, 4, 8, first=k, every=3) for k in range(3)]
    assert sorted(ep.index for part in parts for ep in part) == list(range(10))
    whole = run_validation_cases(policy, cfg, 5, 10, 0, 4, 8)
    by_index = {ep.index: ep.rewards for part in parts for ep in part}
    assert all(by_index[ep.index] == ep.rewards for ep in whole)


@pytest.mark.parametrize(
    "overrides, message",
    [
        (['randomise=["compliance=2"]'], r"randomise\[0\] = 'compliance=2'.*compliance"),
        (['randomise=["x=1"]'], r"randomise\[0\] = 'x=1'.*unknown key 'x'"),
        (['randomise=["kinematics=unicycle"]'], r"changes world.kinematics"),
        (["lookahead_model=psychic"], "lookahead_model"),
    ],
)
def test_bad_randomised_crowds_are_refused_naming_them(overrides, message):
    with pytest.raises(ConfigError, match=message):
        load_train_config("navformer-beep-robust", overrides)


def test_a_fine_tuning_from_a_model_of_another_world_is_refused(tmp_path):
    cfg = load_train_config("navformer-beep-robust", ["rl_episodes=0", "world.door_width=6"])
    with pytest.raises(ValueError, match="another world .*door_width"):
        train(cfg, runs_root=tmp_path, progress=False)
    cfg = load_train_config("navformer-beep-robust", ["init_from=sarl.zip"])
    with pytest.raises(ValueError, match="init_from = sarl.zip: its network"):
        train(cfg, runs_root=tmp_path, progress=False)
