"""The paper's published Tables I and II (6, 7, 8 humans, uniform placement), for tables that
set our figures beside them."""

from __future__ import annotations

PAPER_HUMANS = (6, 7, 8)
PAPER_COLUMNS = {"success": 0, "timeout": 1, "time": 2, "collision": 3, "reward": 4}
"""Where each metric sits in a row of `PAPER`."""

PAPER: dict[str, list[tuple[float, float, float, float, float]]] = {
    "ORCA": [
        (0.58, 0.42, 6.24, 0.00, 2.9195),
        (0.37, 0.63, 6.78, 0.00, 1.4607),
        (0.26, 0.74, 6.98, 0.00, 0.7264),
    ],
    "SARL": [
        (0.84, 0.14, 4.78, 0.02, 5.5359),
        (0.66, 0.30, 4.95, 0.04, 4.6234),
        (0.69, 0.26, 4.93, 0.05, 4.3443),
    ],
    "NavFormer (w/ beep)": [
        (0.99, 0.00, 4.64, 0.01, 6.7040),
        (1.00, 0.00, 4.63, 0.00, 6.6787),
        (0.84, 0.14, 5.30, 0.02, 4.9035),
    ],
}
"""Method -> (success, timeout, time, collision, reward) at each of `PAPER_HUMANS`."""
