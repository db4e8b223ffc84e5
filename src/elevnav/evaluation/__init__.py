"""Evaluation: the paper's metrics per crowd size, as Tables I and II, JSON and CSV.

`metrics.py` (one `CrowdResult` per crowd size, over seeds), `cases.py` (which test and
validation cases, running them), `rule.py` (how a value model decides, as a result records
it), `distributed.py` (the cases as Ray tasks), `report.py` (Markdown, JSON, CSV) and
`run.py` (`evaluate`, which puts them together). The trainer imports only cases and metrics.
"""

from elevnav.evaluation.cases import (
    SPLITS,
    case_indices,
    case_scenarios,
    run_test_cases,
    run_validation_cases,
)
from elevnav.evaluation.metrics import SEED_METRICS, CrowdResult, over_seeds, summarize
from elevnav.evaluation.report import (
    model_sha256,
    results_csv,
    results_json,
    tables_markdown,
    write_outputs,
)
from elevnav.evaluation.rule import Rule, decision_rule
from elevnav.evaluation.run import SENSES, evaluate

__all__ = [
    "CrowdResult",
    "evaluate",
    "run_test_cases",
    "case_indices",
    "case_scenarios",
    "run_validation_cases",
    "tables_markdown",
    "model_sha256",
    "results_json",
    "decision_rule",
    "results_csv",
    "write_outputs",
    "summarize",
    "over_seeds",
    "SEED_METRICS",
    "SPLITS",
    "SENSES",
    "Rule",
]
