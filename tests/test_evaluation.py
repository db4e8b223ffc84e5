"""Evaluation: metrics, determinism, the JSON/CSV outputs and the CLI."""

from __future__ import annotations

import hashlib
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from elevnav.config import from_dict
from elevnav.evaluation import (
    case_scenarios,
    evaluate,
    over_seeds,
    results_csv,
    results_json,
    run_test_cases,
    tables_markdown,
)
from elevnav.policies import make_policy
from elevnav.world.config import WorldConfig, preset
from elevnav.world.scenarios import Scenario


def test_metrics_are_consistent_and_deterministic():
    cfg = preset("paper")
    a = evaluate(make_policy("orca-beep"), cfg, [5, 8], 12, seed=1, num_envs=5, progress=False)
    b = evaluate(make_policy("orca-beep"), cfg, [5, 8], 12, seed=1, num_envs=12, progress=False)
    assert a == b
    for r in a:
        assert r.episodes == 12
        assert r.success + r.collision + r.timeout == pytest.approx(1.0)
        assert r.beeps > 0 and r.path_length > 0
    c = evaluate(make_policy("orca-beep"), cfg, [5, 8], 12, seed=2, num_envs=5, progress=False)
    assert a != c


def test_test_scenarios_are_the_cases_the_test_runs():
    cfg = preset("paper", placement="door")
    ran = run_test_cases(make_policy("orca-beep"), cfg, 7, 6, seed=3)
    drawn = case_scenarios(cfg, 7, 6, seed=3)
    assert len(drawn) == 6 and all(len(s.humans) == 7 for s in drawn)
    assert all(np.array_equal(e.scenario.humans, s.humans) for e, s in zip(ran, drawn))
    assert not np.array_equal(drawn[0].humans, case_scenarios(cfg, 7, 1, seed=4)[0].humans)


def test_over_seeds_gives_the_mean_and_interval_of_each_size():
    cfg = preset("paper")
    # Three "seeds": the same policy on three disjoint sets of test cases.
    per_seed = [
        evaluate(make_policy("orca-beep"), cfg, [5, 8], 10, seed=s, progress=False)
        for s in (0, 1, 2)
    ]
    rows = over_seeds(per_seed)
    assert [r["humans"] for r in rows] == [5, 8] and rows[0]["seeds"] == 3
    for row, k in zip(rows, (0, 1)):
        values = [s[k].success for s in per_seed]
        assert row["success_by_seed"] == values
        assert row["success"] == pytest.approx(sum(values) / 3)
        lo, hi = row["success_ci95"]
        assert 0.0 <= lo <= row["success"] <= hi <= 1.0
        half = 4.303 * float(np.std(values, ddof=1)) / 3**0.5
        assert hi == pytest.approx(min(1.0, row["success"] + half))


def test_empty_cabin_scenario_row():
    cfg = preset("paper")
    import numpy as np

    sc = [Scenario(np.zeros((0, 2)), np.array([0.0, -3.0]))]
    (r,) = evaluate(make_policy("orca"), cfg, [], 1, 0, scenarios=sc, progress=False)
    assert r.success == 1.0 and r.time == pytest.approx(4.0) and r.beeps == 0
    assert r.reward == pytest.approx(
        sum(-0.01 * cfg.discount**t for t in range(15)) + 10.75 * cfg.discount**15
    )


def test_outputs():
    cfg = preset("paper")
    res = evaluate(make_policy("orca"), cfg, [6], 4, 0, progress=False)
    doc = json.loads(results_json("orca", 0, res, cfg))
    assert doc["policy"] == "orca" and doc["seed"] == 0
    assert from_dict(WorldConfig, doc["world"]) == cfg  # the whole test world, to the field
    assert "model_sha256" not in doc
    model = Path(__file__).resolve().parents[1] / "models" / "navformer-beep.zip"
    doc = json.loads(results_json("navformer-beep", 0, res, cfg, str(model)))
    assert doc["model_sha256"] == hashlib.sha256(model.read_bytes()).hexdigest()
    row = doc["results"][0]
    for key in ("humans", "episodes", "success", "collision", "timeout", "time", "reward", "beeps"):
        assert key in row
    assert results_csv("orca", 0, res).splitlines()[0].startswith("policy,seed,humans")
    md = tables_markdown({"orca": res})
    assert "Table I" in md and "| orca |" in md


def test_cli(tmp_path):
    out = tmp_path / "r.json"
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "elevnav",
            "evaluate",
            "orca",
            "--humans",
            "5",
            "--episodes",
            "3",
            "--json",
            str(out),
            "--csv",
            str(tmp_path / "r.csv"),
            "--quiet",
        ],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert proc.returncode == 0, proc.stderr
    doc = json.loads(out.read_text())
    assert doc["results"][0]["episodes"] == 3 and doc["decision"] == {"shield": True}
    bad = subprocess.run(
        [sys.executable, "-m", "elevnav", "evaluate", "nope.zip"],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert bad.returncode == 2 and "does not exist" in bad.stderr


def test_a_result_file_says_how_the_model_decided(tmp_path):
    from elevnav.cli import main

    model = str(Path(__file__).resolve().parents[1] / "models" / "navformer-beep.zip")
    base = ["evaluate", model, "--humans", "5", "--episodes", "4", "--quiet", "--json"]
    for extra, decision in (
        ([], {"shield": True, "lookahead": 1, "beam": None, "beep_gate": False}),
        (["--lookahead", "2", "--beam", "3", "--no-shield"], {"shield": False, "lookahead": 2}),
    ):
        assert main([*base, str(tmp_path / "r.json"), *extra]) == 0
        doc = json.loads((tmp_path / "r.json").read_text())
        assert doc["decision"].items() >= decision.items()
    assert doc["decision"]["beam"] == 3
    # A file that records a search decides by it unless told otherwise, `--lookahead 1` too.
    searched = str(Path(model).parent / "metric" / "exit-navformer-beep.zip")
    base = ["evaluate", searched, "--humans", "1", "--episodes", "2", "--quiet", "--json"]
    for extra, depth in (([], 3), (["--lookahead", "1"], 1)):
        assert main([*base, str(tmp_path / "r.json"), *extra]) == 0
        assert json.loads((tmp_path / "r.json").read_text())["decision"]["lookahead"] == depth


def test_results_json_is_strict_json_where_a_mean_has_no_episodes(tmp_path):
    """No success at all: the mean time is undefined, written null (JSON has no NaN), and
    the table prints '-'."""
    import json

    from elevnav.cli import main

    out = tmp_path / "r.json"
    assert (
        main(
            ["evaluate", "orca", "--humans", "8", "--episodes", "2", "--json", str(out), "--quiet"]
        )
        == 0
    )
    text = out.read_text()
    assert "NaN" not in text
    assert json.loads(text)["results"][0]["time"] is None


def test_the_final_split_is_its_own_case_stream_and_recorded(tmp_path):
    import json

    from elevnav.cli import main
    from elevnav.rollout import episode_scenario
    from elevnav.world.config import preset

    cfg = preset("paper")
    test = episode_scenario(0, "test", 5_000_000, cfg, 5)
    final = episode_scenario(0, "final", 5_000_000, cfg, 5)
    assert not np.array_equal(test.humans, final.humans)
    out = tmp_path / "f.json"
    args = ["evaluate", "orca", "--humans", "5", "--episodes", "2", "--split", "final"]
    assert main([*args, "--json", str(out), "--quiet"]) == 0
    assert json.loads(out.read_text())["split"] == "final"


def test_the_readme_final_figures_are_the_stored_final_results():
    """Each shipped model's final-split result file (experiments/final.py) and the README's
    final table say the same."""
    import json
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]
    readme = root.joinpath("README.md").read_text()
    files = sorted(root.joinpath("docs/final").glob("*.json"))
    assert files, "no final results stored"
    for f in files:
        data = json.loads(f.read_text())
        assert data["split"] == "final"
        cells = ", ".join(
            f"{r['humans']}: {r['success']:.3f} / {r['collision']:.3f}" for r in data["results"]
        )
        assert f"| {f.stem} | {cells} |" in readme, f.stem


def test_evaluate_names_bad_crowd_sizes():
    from elevnav.evaluation import evaluate
    from elevnav.world.config import preset

    for humans in ([], [-1], [True]):
        with pytest.raises(ValueError, match="humans must be one or more crowd sizes"):
            evaluate("orca", preset("paper"), humans, 1, 0, progress=False)
    (row,) = evaluate("orca", preset("paper"), [np.int64(5)], 1, 0, progress=False)
    assert row.humans == 5


def test_seed_cells_over_result_files(tmp_path: Path) -> None:
    """The experiments' tables read result files by crowd size; a cell is the seeds' mean
    success with its interval (cut at 1) and their mean collision; a paired cell subtracts by
    seed and is not cut."""
    from elevnav.evaluation.report import paired_cell, results_by_size, seeds_cell

    def run(success: float, collision: float) -> dict[int, dict]:
        path = tmp_path / f"{len(list(tmp_path.iterdir()))}.json"
        rows = [{"humans": 8, "success": success, "collision": collision}]
        path.write_text(json.dumps({"results": rows}))
        return results_by_size(path)

    a = [run(0.9, 0.02), run(1.0, 0.0), run(0.95, 0.01)]
    assert seeds_cell(a, 8) == "0.950 [0.826, 1.000] / 0.010"
    assert seeds_cell(a[:1], 8) == "0.900 / 0.020"
    b = [run(0.8, 0.0), run(0.9, 0.0), run(0.85, 0.0)]
    assert paired_cell(a, b, 8) == "+0.100 [+0.100, +0.100]"
    c = [run(0.9 - 1e-9, 0.0), run(1.0, 0.0), run(0.95, 0.0)]
    assert paired_cell(c, a, 8) == "+0.000 [+0.000, +0.000]"  # never "-0.000"
    with pytest.raises(ValueError):
        paired_cell(a, b[:2], 8)
