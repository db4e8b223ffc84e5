"""The command line, end to end in a subprocess."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

SARL = str(Path(__file__).resolve().parents[1] / "models" / "sarl.zip")
METRIC = str(Path(__file__).resolve().parents[1] / "models" / "metric" / "navformer-beep.zip")


@pytest.mark.slow
def test_bench_prints_and_writes_json(tmp_path):
    out = tmp_path / "bench.json"
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "elevnav",
            "bench",
            "--repeats",
            "1",
            "--min-time",
            "0.02",
            "--json",
            str(out),
        ],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert proc.returncode == 0, proc.stderr
    assert "lookahead decisions/s" in proc.stdout
    report = json.loads(out.read_text())
    names = [r["name"] for r in report["results"]]
    assert any("B=1024" in n for n in names) and any("single env" in n for n in names)
    for r in report["results"]:
        assert r["ours"] > 0
        assert r["reference"] is None if "flood fills" in r["name"] else r["reference"] > 0


def test_bad_command_exits_nonzero():
    proc = subprocess.run(
        [sys.executable, "-m", "elevnav", "fly"], capture_output=True, text=True, timeout=60
    )
    assert proc.returncode != 0 and "invalid choice" in proc.stderr


def _cli(*args: str, cwd: Path | None = None) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "elevnav", *args],
        capture_output=True,
        text=True,
        timeout=300,
        cwd=cwd,
    )


@pytest.mark.parametrize(
    "args, message",
    [
        (["evaluate", "orca", "--num-envs", "0"], "argument --num-envs: 0 must be >= 1"),
        (["evaluate", "orca", "--episodes", "0"], "argument --episodes: 0 must be >= 1"),
        (["evaluate", "orca", "--lookahead", "2"], "is for value models, not orca"),
        (["evaluate", SARL, "--lookahead", "0"], "argument --lookahead: 0 must be >= 1"),
        (["evaluate", SARL, "--lookahead", "2000"], "argument --lookahead: 2000 must be <= 8"),
        (["evaluate", SARL, "--lookahead", "2", "--beam", "40"], "beam must be"),
        (["evaluate", SARL, "--beam", "4"], "give --lookahead 2 or more"),
        (["evaluate", "orca", "--humans", "-1"], "argument --humans: -1 must be >= 0"),
        (["evaluate", "orca", "--humans", "5", "5"], "names a crowd size twice"),
        (["evaluate", "orca", "--seed", "-1"], "argument --seed: -1 must be >= 0"),
        (["evaluate", "orca", "--seed", "x"], "argument --seed: 'x' is not an integer"),
        (["evaluate", "orca", "--json", ""], "argument --json: an output path must not be empty"),
        (["evaluate", "orca", "--json", "a.json", "--csv", "a.json"], "are the same file"),
        (["evaluate", "orca", "--shield-margin", "nan"], "'nan' is not a finite number"),
        (["bench", "--repeats", "0"], "argument --repeats: 0 must be >= 1"),
        (["bench", "--min-time", "nan"], "argument --min-time: 'nan' is not a finite number"),
        (["render", "orca", "--index", "-2"], "argument --index: -2 must be >= 0"),
        (["render", "orca", "--out", ""], "argument --out: an output path must not be empty"),
        (["demo", "--episodes", "0"], "argument --episodes: 0 must be >= 1"),
        (["ros-sim", "m.zip", "--timeout", "inf"], "'inf' is not a finite number"),
        (["evaluate", "orca", "--address", "127.0.0.1:1"], "nothing answers at the Ray address"),
        (["evaluate", "orca", "--address", "nowhere"], "is not host:port"),
        (["train", "sarl", "--set", "name=../../escaped"], "TrainConfig.name = '../../escaped'"),
        (["train", "sarl", "--set", "threads=1000"], "threads = 1000 must be in [1, 256]"),
        (["sweep", "sarl", "--seeds", "0", "--cpus-per-trial", "100"], "more than any machine"),
        (["train", "--resume", "nowhere", "--set", "seed=1"], "drop CONFIG and --set"),
        (["sweep", "sarl", "--seeds", "0,x"], "--seeds must be integers"),
        (["sweep", "sarl", "--seeds", "0", "--set", "seed=1,2"], "give seeds with --seeds"),
        (["render", "orca", METRIC], "trained for a unicycle robot whose inputs are 9"),
        (["evaluate", METRIC, "--set", "kinematics=holonomic"], "a holonomic robot with 7"),
        (["evaluate", "orca", "--set", "robot_v_pref=1e300"], "robot_v_pref = 1e+300 must not"),
        (["evaluate", "orca", "--sense", "noisy"], "--sense noisy drives a model file"),
    ],
)
def test_bad_input_is_a_named_error(args, message, tmp_path):
    proc = _cli(*args, cwd=tmp_path)
    assert proc.returncode == 2 and message in proc.stderr, proc.stderr[-2000:]
    assert "Traceback" not in proc.stderr


def test_bad_files_are_named(tmp_path):
    from elevnav.cli import main

    (tmp_path / "latin1.json").write_bytes(b"\xff\xfe{")
    (tmp_path / "deep.json").write_text("[" * 100_000 + "]" * 100_000)
    (tmp_path / "latin1.toml").write_bytes(b'name = "\xff"')
    (tmp_path / "deep.toml").write_text("a = " + "[" * 100_000 + "]" * 100_000)
    (tmp_path / "run").mkdir()
    (tmp_path / "run" / "config.json").write_bytes(b"\xff")
    (tmp_path / "two.json").write_text(json.dumps({"humans": [[0, 3]], "robot": [0, -3]}))
    cases = [
        (["evaluate", "orca", "--scenarios", "latin1.json"], "latin1.json is not UTF-8 text"),
        (["evaluate", "orca", "--scenarios", "deep.json"], "deep.json nests its JSON too deeply"),
        (["train", "latin1.toml"], "latin1.toml is not UTF-8 text"),
        (["train", "deep.toml"], "deep.toml nests its TOML too deeply"),
        (["train", "--resume", "run"], "run/config.json is not UTF-8 text"),
        (["evaluate", "orca", "--scenarios", "two.json", "--episodes", "3"], "drop --humans"),
    ]
    for args, message in cases:
        proc = _cli(*args, cwd=tmp_path)
        assert proc.returncode == 2 and message in proc.stderr, (args, proc.stderr[-2000:])
        assert "Traceback" not in proc.stderr
    assert main(["evaluate", "orca", "--scenarios", str(tmp_path / "two.json"), "--quiet"]) == 0


OPTIONS = [
    "--seed",
    "--episodes",
    "--humans",
    "--num-envs",
    "--lookahead",
    "--beam",
    "--shield-margin",
    "--set",
    "--split",
    "--sense",
    "--lookahead-model",
    "--preset",
]


@settings(max_examples=120, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(option=st.sampled_from(OPTIONS), garbage=st.text(min_size=0, max_size=12))
def test_garbage_in_any_option_is_an_error_or_an_answer_never_a_traceback(option, garbage):
    from elevnav.cli import main

    # The fixed options come last, so a garbage value that parses still runs one short case.
    argv = ["evaluate", "orca", option, garbage, "--episodes", "1", "--humans", "1", "--quiet"]
    try:
        code = main(argv)
    except SystemExit as stop:  # argparse's refusal
        code = stop.code
    assert code in (0, 2)


@pytest.mark.slow
def test_the_wheel_carries_the_shipped_models(tmp_path):
    import zipfile

    from elevnav.demo import models_dir

    assert (models_dir() / "navformer-beep.zip").is_file()
    root = Path(__file__).resolve().parents[1]
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "pip",
            "wheel",
            "-q",
            "--no-deps",
            "--no-build-isolation",
            str(root),
            "-w",
            str(tmp_path),
        ],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert proc.returncode == 0, proc.stderr[-2000:]
    (wheel,) = tmp_path.glob("elevnav-*.whl")
    names = set(zipfile.ZipFile(wheel).namelist())
    for variant in ("sarl", "sarl-beep", "navformer", "navformer-beep"):
        assert f"elevnav/shipped/{variant}.zip" in names
        assert f"elevnav/shipped/full/{variant}.zip" in names
    for variant in ("navformer", "navformer-beep"):
        assert f"elevnav/shipped/metric/{variant}.zip" in names
    assert "elevnav/shipped/navformer-beep-need.zip" in names
    assert "elevnav/configs/metric-navformer-beep-robust.toml" in names


@pytest.mark.slow
def test_bench_train_prints_and_writes_json(tmp_path):
    out = tmp_path / "train.json"
    proc = _cli(
        "bench",
        "--train",
        "--repeats",
        "1",
        "--min-time",
        "0.01",
        "--threads",
        "1",
        "--json",
        str(out),
    )
    assert proc.returncode == 0, proc.stderr[-2000:]
    report = json.loads(out.read_text())
    assert report and "wrote" in proc.stdout


SPEED_SCRIPTS = {"onnx_decision.py"}
"""Of these, the ones in benchmarks/ (speed); the others are experiments/' (results)."""


@pytest.mark.slow
@pytest.mark.parametrize(
    "script, args",
    [
        ("validation.py", ["--episodes", "4"]),
        ("shield.py", ["--episodes", "4", "--humans", "5"]),
        ("metric_world.py", ["--cases", "3", "--episodes", "2"]),
        ("free_door_beeps.py", ["--cases", "2"]),
        ("onnx_decision.py", ["--repeats", "2"]),
        ("hover_beep.py", ["--cases", "2"]),
        ("value_bias.py", ["--cases", "3"]),
        ("free_door_beeps.py", ["--cases", "2", "--humans", "8", "--set", "placement=door"]),
        ("ensemble.py", ["--episodes", "2", "--placements", "door"]),
        ("tight_ways.py", ["--free", "3", "--workers", "1"]),
    ],
)
def test_benchmark_scripts_run(tmp_path, script, args):
    root = Path(__file__).resolve().parents[1]
    path = root / ("benchmarks" if script in SPEED_SCRIPTS else "experiments") / script
    out = tmp_path / "out.json"
    proc = subprocess.run(
        [sys.executable, str(path), *args, "--json", str(out)],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert proc.returncode == 0, proc.stderr[-2000:]
    report = json.loads(out.read_text())
    assert report.get("results") or report.get("rows") or report.get("placement")


@pytest.mark.slow
def test_placement_script_writes_each_model_once(tmp_path):
    path = Path(__file__).resolve().parents[1] / "experiments" / "placement.py"
    cmd = [
        sys.executable,
        str(path),
        "--episodes",
        "2",
        "--only",
        "uniform",
        "--out",
        str(tmp_path),
    ]
    first = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
    assert first.returncode == 0, first.stderr[-2000:]
    files = sorted(tmp_path.glob("uniform-0-*.json"))
    assert [f.name for f in files] == ["uniform-0-door.json", "uniform-0-uniform.json"]
    doc = json.loads(files[0].read_text())
    assert [r["humans"] for r in doc["results"]] == [5, 6, 7, 8]
    assert all(r["episodes"] == 2 for r in doc["results"])
    stamps = [f.stat().st_mtime_ns for f in files]
    again = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
    assert again.returncode == 0 and "evaluated" not in again.stdout  # nothing left to run
    assert [f.stat().st_mtime_ns for f in files] == stamps


@pytest.mark.slow
def test_step_aside_training_script_summarises_every_group(tmp_path):
    root = Path(__file__).resolve().parents[1]
    shared = sorted((root / "docs" / "seeds").glob("*.json"))
    stamps = [f.stat().st_mtime_ns for f in shared]
    cmd = [sys.executable, str(root / "experiments" / "step_aside_training.py")]
    proc = subprocess.run(
        [*cmd, "--episodes", "2", "--out", str(tmp_path)],
        capture_output=True,
        text=True,
        timeout=900,
    )
    assert proc.returncode == 0, proc.stderr[-2000:]
    doc = json.loads((tmp_path / "summary.json").read_text())
    groups = {(r["group"], r["policy"], r["world"], r["placement"]) for r in doc["rows"]}
    assert ("e8", "navformer-beep", "yield", "door") in groups
    assert ("paper", "sarl-beep", "creep", "uniform") in groups
    assert all(r["seeds"] == 3 for r in doc["rows"] if r["group"] != "baseline")
    assert {d["comparison"] for d in doc["paired"]} == {
        "own world (E8 in yield minus paper-world in creep)",
        "both in the yield world",
        "both in the creep world",
    }
    assert len(doc["e8_validation"]) == 6
    # 2 cases per size match no shared result: all were evaluated into tmp_path, none written
    # beside experiments/seeds.py's
    assert len(list(tmp_path.glob("e8-navformer-beep-yield-*-uniform.json"))) == 3
    assert [f.stat().st_mtime_ns for f in shared] == stamps


@pytest.mark.slow
def test_recipe_test_pairs_an_arm_with_e8(tmp_path):
    root = Path(__file__).resolve().parents[1]
    arm = tmp_path / "same"  # E8's own files as an arm: every difference is 0
    e8 = [root / "docs" / "experiments" / "e8" / f"navformer-beep-seed{k}.zip" for k in (2, 0, 1)]
    cmd = [sys.executable, str(root / "experiments" / "recipe_test.py"), str(arm)]
    args = ["--episodes", "2", "--reference-results", str(tmp_path / "e8")]
    proc = subprocess.run(
        [*cmd, "--models", ",".join(map(str, e8)), *args],
        capture_output=True,
        text=True,
        timeout=900,
    )
    assert proc.returncode == 0, proc.stderr[-2000:]
    doc = json.loads((arm / "test.json").read_text())
    assert {(r["group"], r["placement"]) for r in doc["rows"]} == {
        (g, p) for g in ("same", "E8's recipe") for p in ("uniform", "door")
    }
    assert len(doc["paired"]) == 8 and all(d["by_seed"] == [0.0] * 3 for d in doc["paired"])
    assert len(doc["validation"]) == 6 and "| door | 8 | 0,1,2 |" in proc.stdout
    assert len(list((tmp_path / "e8").glob("e8-navformer-beep-yield-*.json"))) == 6
    proc = subprocess.run([*cmd, *args], capture_output=True, text=True, timeout=900)
    assert (
        proc.returncode == 1 and "no model file" in proc.stderr and "Traceback" not in proc.stderr
    )
    one = subprocess.run([*cmd, "--models", str(e8[0]), *args], capture_output=True, text=True)
    assert (
        one.returncode == 1 and "the arm's seeds [2] are not E8's recipe's [0, 1, 2]" in one.stderr
    )
    paper = [str(root / "docs" / "experiments" / "e8" / "paper" / m.name) for m in e8]
    other = subprocess.run(
        [*cmd, "--models", ",".join(paper), *args], capture_output=True, text=True
    )
    assert other.returncode == 1 and "was trained in another world" in other.stderr


def test_recipe_test_pairs_variants_without_the_beep_on_one_placement(tmp_path):
    root = Path(__file__).resolve().parents[1]
    e15, e5 = root / "docs" / "experiments" / "e15", root / "docs" / "experiments" / "e5"
    arm = tmp_path / "navformer"  # E15 (people who step aside) against E5 (the paper's crowd)
    ref = ",".join(str(e5 / f"navformer-seed{k}.zip") for k in (0, 1, 2))
    files = [e15 / "navformer" / f"navformer-seed{k}.zip" for k in (0, 1, 2)]
    cmd = [sys.executable, str(root / "experiments" / "recipe_test.py"), str(arm)]
    args = ["--episodes", "2", "--placements", "uniform", "--reference", f"e5={ref}"]
    args += ["--reference-results", str(tmp_path / "e5"), "--out", "vs-e5"]
    proc = subprocess.run(
        [*cmd, "--models", ",".join(map(str, files)), *args],
        capture_output=True,
        text=True,
        timeout=900,
    )
    assert proc.returncode == 0, proc.stderr[-2000:]
    doc = json.loads((arm / "vs-e5.json").read_text())
    assert doc["variants"] == {"e5": "navformer", "navformer": "navformer"}
    assert {r["placement"] for r in doc["rows"]} == {"uniform"} and len(doc["paired"]) == 4
    mixed = [files[0], *(e15 / "sarl" / f"sarl-seed{k}.zip" for k in (1, 2))]
    bad = subprocess.run(
        [*cmd, "--models", ",".join(map(str, mixed)), *args], capture_output=True, text=True
    )
    assert bad.returncode == 1 and "must be of one variant, got navformer, sarl" in bad.stderr
    door = subprocess.run(
        [*cmd, "--models", ",".join(map(str, files)), *args, "--placements", "lift"],
        capture_output=True,
        text=True,
    )
    assert door.returncode == 1 and "unknown placement lift" in door.stderr


def test_paired_arms_pairs_by_seed(tmp_path):
    def trial(sweep: str, name: str, curve: list[float]) -> None:
        folder = tmp_path / sweep / "trials" / name
        folder.mkdir(parents=True)
        history = [{"episode": 500 * (i + 1), "success": s} for i, s in enumerate(curve)]
        summary = {"validation": history, "best": {"success": max(curve)}, "minutes": 1.0}
        summary["minutes_to_success"] = {"0.95": 0.5 if max(curve) >= 0.95 else None}
        (folder / "summary.json").write_text(json.dumps(summary))

    for seed, (a, b) in enumerate([(0.5, 0.4), (0.7, 0.6), (0.2, 0.3)]):
        trial("s", f"nb__seed{seed}__k=10", [a, a])
        trial("s", f"nb__seed{seed}__k=100", [b, b - 0.05])
    trial("other", "nb__seed1", [0.96])  # a sweep without a grid: its arm is "base"
    path = Path(__file__).resolve().parents[1] / "experiments" / "paired_arms.py"
    out = tmp_path / "out.json"
    cmd = [sys.executable, str(path), str(tmp_path / "s"), str(tmp_path / "other")]
    proc = subprocess.run(
        [*cmd, "--reference", "s/k=10", "--json", str(out)], capture_output=True, text=True
    )
    assert proc.returncode == 0, proc.stderr[-2000:]
    rows = {r["arm"]: r for r in json.loads(out.read_text())["rows"]}
    assert sorted(rows) == ["other/base", "s/k=10", "s/k=100"]
    assert rows["s/k=10"]["vs_reference"] is None
    assert rows["s/k=100"]["best"]["values"] == [0.4, 0.6, 0.3]
    assert rows["s/k=100"]["success_by_episode"]["1000"]["values"] == pytest.approx(
        [0.35, 0.55, 0.25]
    )
    diff = rows["s/k=100"]["vs_reference"]
    assert diff["seeds"] == [0, 1, 2] and diff["best"]["values"] == pytest.approx([-0.1, -0.1, 0.1])
    assert diff["last"]["values"] == pytest.approx([-0.15, -0.15, 0.05])
    assert rows["other/base"]["vs_reference"]["last"]["values"] == pytest.approx([0.26])
    assert rows["other/base"]["minutes_to_095"] == [0.5] and "| 0.5 |" in proc.stdout
    assert rows["s/k=10"]["minutes_to_095"] == [None] * 3 and "never / never" in proc.stdout
    files = []  # an arm given as run summaries (kept models'), each naming its seed
    for seed, v in [(2, 0.1), (0, 0.6)]:
        files.append(tmp_path / f"run{seed}.summary.json")
        history = [{"episode": 1000, "success": v}]
        summary = {"seed": seed, "validation": history, "best": {"success": v}, "minutes": 2.0}
        summary["minutes_to_success"] = {"0.95": None}
        files[-1].write_text(json.dumps(summary))
    arm = "kept=" + ",".join(map(str, files))
    proc = subprocess.run(
        [*cmd, "--arm", arm, "--reference", "s/k=10", "--json", str(out)],
        capture_output=True,
        text=True,
    )
    assert proc.returncode == 0, proc.stderr[-2000:]
    kept = {r["arm"]: r for r in json.loads(out.read_text())["rows"]}["kept"]
    assert kept["seeds"] == [0, 2] and kept["vs_reference"]["best"]["values"] == pytest.approx(
        [0.1, -0.1]
    )
    bad = subprocess.run([*cmd, "--arm", "kept", "--reference", "kept"], capture_output=True)
    assert bad.returncode == 2 and b"must look like NAME=FILE" in bad.stderr
    bad = subprocess.run([*cmd, "--reference", "s/k=30"], capture_output=True, text=True)
    assert bad.returncode == 2 and "no arm 's/k=30'" in bad.stderr and "Traceback" not in bad.stderr


def test_paired_rules_pairs_two_recipes_by_seed(tmp_path):
    def rows(path, model_success_beeps):
        out = [
            {"model": m, "rule": rule, "set": "free", "success": s, "beeps": b}
            for m, rule, s, b in model_success_beeps
        ]
        path.write_text(json.dumps({"rows": out}))
        return str(path)

    a = rows(tmp_path / "a.json", [("a0", "plain", 0.9, 1.0), ("a1", "plain", 0.8, 1.2)])
    b = rows(
        tmp_path / "b.json",
        [("b0", "plain", 0.95, 0.5), ("b1", "plain", 0.8, 0.4), ("b1", "depth2", 1.0, 0.0)],
    )
    script = Path(__file__).resolve().parents[1] / "experiments" / "paired_rules.py"
    args = [sys.executable, str(script), "--a", f"A={a}", "--a-models", "a0,a1", "--b", f"B={b}"]
    out = tmp_path / "paired.json"
    proc = subprocess.run(
        [*args, "--b-models", "b0,b1", "--json", str(out)], capture_output=True, text=True
    )
    assert proc.returncode == 0, proc.stderr
    (row,) = json.loads(out.read_text())["rows"]  # depth2: only in B, and not for every seed
    assert (row["rule"], row["set"]) == ("plain", "free")
    assert row["b_minus_a_success_by_seed"] == pytest.approx([0.05, 0.0])
    assert row["b_minus_a_beeps_by_seed"] == pytest.approx([-0.5, -0.8])
    assert row["b_minus_a_beeps"][0] == pytest.approx(-0.65)
    bad = subprocess.run([*args, "--b-models", "b0"], capture_output=True, text=True)
    assert bad.returncode == 1 and "as many models each" in bad.stderr


@pytest.mark.slow
def test_decision_rules_pair_each_rule_with_the_plain_model(tmp_path):
    from dataclasses import replace

    from elevnav.evaluation import evaluate
    from elevnav.world.config import preset

    root = Path(__file__).resolve().parents[1]
    out = tmp_path / "rules.json"
    script = root / "experiments" / "decision_rules.py"
    args = ["--cases", "3", "--free", "1", "--workers", "1", "--json", str(out)]
    proc = subprocess.run(
        [sys.executable, str(script), *args], capture_output=True, text=True, timeout=900
    )
    assert proc.returncode == 0, proc.stderr[-2000:]
    doc = json.loads(out.read_text())
    rows = {(r["rule"], r["set"]): r for r in doc["rows"]}
    assert sorted(rows) == sorted(
        (r, s) for r in ("plain", "gate", "depth2") for s in ("door", "uniform", "free", "blocked")
    )
    model = str(root / "models" / "navformer-beep.zip")
    for placement in ("door", "uniform"):  # the plain rows are the test's own cases
        want = evaluate(model, preset("paper", placement=placement), [8], 3, 0, progress=False)
        assert rows["plain", placement]["success"] == want[0].success
        assert rows["plain", placement]["beeps"] == want[0].beeps
    for (_, name), r in rows.items():
        plain = rows["plain", name]["success"]
        assert r["minus_plain"] == pytest.approx(r["success"] - plain)
    from elevnav.models import load_policy

    deeper, world = load_policy(model)  # the rule is the policy's own two-step lookahead
    deeper.search(2)
    want = evaluate(deeper, replace(world, placement="door"), [8], 3, 0, progress=False)[0]
    assert (rows["depth2", "door"]["success"], rows["depth2", "door"]["beeps"]) == (
        want.success,
        want.beeps,
    )
    assert proc.stdout.count("/12] ") == 12  # a progress line per model, rule and set
    again = subprocess.run(  # every row is in the JSON: nothing runs, the same document
        [sys.executable, str(script), *args, "--workers", "1"], capture_output=True, text=True
    )
    assert again.returncode == 0 and json.loads(out.read_text()) == doc
    assert "/12] " not in again.stdout
    cut = doc | {"rows": [r for r in doc["rows"] if r["set"] == "door"]}  # as if interrupted
    out.write_text(json.dumps(cut))
    resumed = subprocess.run([sys.executable, str(script), *args], capture_output=True, text=True)
    assert resumed.returncode == 0 and json.loads(out.read_text()) == doc
    assert resumed.stdout.count("/9] ") == 9  # the three other sets, each plain and two rules
    beam = subprocess.run(  # a beam over all 34 actions is the full search; plain is kept
        [sys.executable, str(script), *args, "--rules", "depth2-beam34,gate+depth2-beam2"]
        + ["--sets", "door"],
        capture_output=True,
        text=True,
    )
    assert beam.returncode == 0, beam.stderr[-2000:]
    wide = {r["rule"]: r for r in json.loads(out.read_text())["rows"]}
    assert sorted(wide) == ["depth2-beam34", "gate+depth2-beam2", "plain"]
    assert wide["plain"] == rows["plain", "door"]
    for key in ("success", "beeps", "collision"):
        assert wide["depth2-beam34"][key] == rows["depth2", "door"][key]
    for flag, value, message in (
        ("--rules", "gate,deeper", "unknown rule deeper"),
        ("--rules", "depth2-beam", "unknown rule depth2-beam"),
        ("--sets", "door,lift", "unknown set lift"),
        ("--set", "reward_beep=x", "--set: "),
        ("--models", "orca", "orca is no value model"),
    ):
        bad = subprocess.run(
            [sys.executable, str(script), flag, value], capture_output=True, text=True
        )
        assert bad.returncode == 1 and message in bad.stderr and "Traceback" not in bad.stderr


def test_door_ceiling_counts_what_any_policy_or_the_search_solves(tmp_path):
    from elevnav.evaluation import evaluate
    from elevnav.world.config import preset

    root = Path(__file__).resolve().parents[1]
    model = root / "models" / "navformer-beep.zip"
    out = tmp_path / "ceiling.json"
    script = root / "experiments" / "door_ceiling.py"
    args = ["--cases", "80", "--restarts", "2", "--policies", f"orca-beep,{model}"]
    proc = subprocess.run(
        [sys.executable, str(script), *args, "--workers", "1", "--json", str(out)],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert proc.returncode == 0, proc.stderr[-2000:]
    doc = json.loads(out.read_text())
    cfg = preset("paper", placement="door")
    for row, name in zip(doc["policies"], ("orca-beep", str(model))):
        assert row["success"] == evaluate(name, cfg, [8], 80, 0, progress=False)[0].success
    best = max(r["success"] for r in doc["policies"])
    assert best <= doc["solved_by_a_policy"] <= doc["solved"] < 1
    assert doc["solved"] == pytest.approx(doc["solved_by_a_policy"] + doc["search"]["solved"] / 80)
    assert len(doc["unsolved_cases"]) == round((1 - doc["solved"]) * 80)
    bad = subprocess.run(
        [sys.executable, str(script), "--search", "orca-beep", "--cases", "40"],
        capture_output=True,
        text=True,
    )
    assert bad.returncode == 1 and "only value models (.zip files) can search" in bad.stderr
    assert "Traceback" not in bad.stderr
