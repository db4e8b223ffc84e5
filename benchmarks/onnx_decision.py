"""Decision time of a value policy run by onnxruntime, beside the fused and PyTorch ones.

For each model (the shipped paper navformer-beep, 8 humans; the shipped metric
navformer-beep, 4 humans, when present): the time of one decision (one scene, its lookahead
over every action and the values of the next states; one thread), with the value network
evaluated by the fused float32 forward (the default), by the traced PyTorch module, and by
onnxruntime from the exported file; then the fused and onnxruntime policies searching deeper
(`ValuePolicy.search`: depth 2 over every action, depth 3 over the 4 best per level, E17).
Writes docs/bench-onnx.json and prints a table. Run it on an idle machine.

Run: python benchmarks/onnx_decision.py
"""

from __future__ import annotations

import argparse
import json
import platform
import tempfile
from pathlib import Path

from elevnav.bench.train import decision_ms
from elevnav.config import from_dict
from elevnav.deploy.onnx_model import export_onnx, load_onnx_policy
from elevnav.io import write_text_atomic
from elevnav.models import load_model
from elevnav.policies import ValuePolicy
from elevnav.world.config import WorldConfig
from elevnav.world.dynamics import World

ROOT = Path(__file__).resolve().parents[1]
MODELS = {"navformer-beep": ROOT / "models", "metric/navformer-beep": ROOT / "models" / "metric"}
SEARCHES = {"depth2": (2, None), "depth3-beam4": (3, 4)}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--repeats", type=int, default=300, help="decisions per timed run")
    parser.add_argument("--json", default=str(ROOT / "docs" / "bench-onnx.json"))
    args = parser.parse_args()
    rows = []
    kinds = ["fused", "torch", "onnxruntime"]
    kinds += [f"{k} {s}" for s in SEARCHES for k in ("fused", "onnxruntime")]
    print(f"| model | humans | {' | '.join(f'{k} (ms)' for k in kinds)} |")
    print(f"|---|---:|{'---:|' * len(kinds)}")
    for name, folder in MODELS.items():
        path = folder / "navformer-beep.zip"
        if not path.is_file():
            continue
        net, meta = load_model(path)
        cfg = from_dict(WorldConfig, meta["world"])
        world = World(cfg)
        n = cfg.crowd[1]
        times = {}
        with tempfile.TemporaryDirectory() as tmp:
            export_onnx(path, Path(tmp) / "m.onnx")
            onnx_policy, _ = load_onnx_policy(Path(tmp) / "m.onnx", threads=1)
            fused = ValuePolicy(net, meta["n_actions"], cfg.discount)
            traced = ValuePolicy(net, meta["n_actions"], cfg.discount, fused=False)
            for kind, policy in (("fused", fused), ("torch", traced), ("onnxruntime", onnx_policy)):
                times[kind] = decision_ms(policy, world, n, args.repeats)
            for search, (depth, beam) in SEARCHES.items():
                for kind, policy in (("fused", fused), ("onnxruntime", onnx_policy)):
                    policy.search(depth, beam)
                    repeats = max(1, args.repeats // 30)
                    times[f"{kind} {search}"] = decision_ms(policy, world, n, repeats)
        rows.append({"model": name, "humans": n, "decision_ms": times})
        print(f"| {name} | {n} | {' | '.join(f'{times[k]:.3f}' for k in kinds)} |")
    out = {"cpu": platform.processor() or platform.machine(), "threads": 1, "results": rows}
    write_text_atomic(Path(args.json), json.dumps(out, indent=2) + "\n")
    print(f"wrote {args.json}")


if __name__ == "__main__":
    main()
