"""People in real lidar scans: fit the leg classifier and measure the detector and tracker on
leg_tracker's labelled bags (`../shared/data/lidar-legs`; see elevnav.perception.scoring).

--fit (development split only: bags 1-4, the empty-room bag's first halves)
  1. Training clusters: every cluster at most leg_width wide; a leg if it lies within 0.25 m
     of a label (clusters of the labelled bags far from every label are not used: they may be
     people outside the marked area), clutter if it is in an empty room.
  2. Leave-one-bag-out cross-validation: fold i holds out labelled bag i and the i-th of
     four time blocks of each laser's empty-room scans; a random forest (50 trees, leaves of
     at least 5, classes balanced, seed 0: fixed, not tuned) fitted on the rest scores them.
  3. Decision rule: the highest threshold (of 0.05, 0.10, ..., 0.95) whose pooled
     cross-validated recall is at least 0.90 (the recall target: a missed person can be hit).
  4. The tracker's confirmation (confirm_hits 1-6, confirm_score 0-0.9 by 0.05), by the same
     folds: each fold's forest at the chosen threshold detects its held-out bag and block
     (with leg scores), the tracker follows them; TRACKER_RULE picks the setting.
  5. The forest refitted on the whole development split is written to
     src/elevnav/perception/legs.npz with the CV table and the choices.

--compare: the same CV for each of FEATURE_SETS, each refit forest also scored on simulated
people (a second lidar's shapes), and the set chosen by SET_RULE
(docs/lidar-legs-features.json); --fit --inputs NAME then fits that set.

Without --fit: recall (of detections, and of confirmed tracks: what a robot acts on), phantoms
(people detected and confirmed tracks per scan within 2.5 m)
and detector + tracker time per scan (one thread) on the development split, beside the
naive leg-sized-cluster detector; --final adds the final split (run once per shipped
classifier). Writes docs/lidar-legs.json.

Run: python experiments/lidar_legs.py [--compare | --fit [--inputs NAME]] [--final]
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

os.environ.setdefault("NUMBA_NUM_THREADS", "1")

import numpy as np

from elevnav.bench import cpu_model
from elevnav.io import write_text_atomic
from elevnav.perception import scoring
from elevnav.perception.classifier import INPUTS, SHIPPED, LegClassifier, load_leg_classifier
from elevnav.perception.detector import PeopleDetector
from elevnav.perception.tracker import PeopleTracker, TrackerConfig, scan_tracker

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "docs/lidar-legs.json"
THRESHOLDS = np.round(np.arange(0.05, 0.96, 0.05), 2)
RECALL_TARGET = 0.90
HITS = (1, 2, 3, 4, 5, 6)
SCORES = np.round(np.arange(0.0, 0.91, 0.05), 2)
TRACKER_RULE = (
    f"the fewest CV confirmed tracks per empty-room scan among the (confirm_hits, "
    f"confirm_score) whose CV tracked recall is >= {RECALL_TARGET}; ties: fewer hits, then the "
    "lower score; none: the highest tracked recall"
)
FOLDS = 4
SHAPE = (
    "width",
    "spread",
    "circle_radius",
    "circle_residual",
    "line_residual",
    "boundary_length",
    "depth",
)
"""Features of a cluster's shape alone (not where it lies, how many returns it has, or what
hides it)."""
SIM_SCENES = 200
SIM_FOUND = 0.95
SET_RULE = (
    f"the fewest CV detections per empty-room scan among the sets whose forest finds >= "
    f"{SIM_FOUND} of the simulated people it sees (metric, 4 people, {SIM_SCENES} scenes); "
    "none: the most found there"
)


def _forest():
    from sklearn.ensemble import RandomForestClassifier

    return RandomForestClassifier(
        n_estimators=50, min_samples_leaf=5, class_weight="balanced", random_state=0, n_jobs=1
    )


def _clusters(det: PeopleDetector, s):
    c = det.clusters(s.ranges, s.angle_min, s.angle_increment)
    narrow = c.features[:, 1] <= det.config.leg_width
    return c, narrow


def _block(scans: list, i: int) -> list:
    """The i-th of FOLDS contiguous time blocks of a laser's scans."""
    edges = np.linspace(0, len(scans), FOLDS + 1).astype(int)
    return scans[edges[i] : edges[i + 1]]


FEATURE_SETS = {
    "all": INPUTS,
    "shape": SHAPE,
    "shape+jitter": (*SHAPE, "boundary_jitter"),
    "shape+occluded": (*SHAPE, "occluded"),
}
"""The inputs --compare tries (`all` was the first shipped forest's)."""


def _samples(det: PeopleDetector, bags, rooms, inputs) -> tuple[list, list]:
    """Per labelled bag and per empty-room block: (inputs, is_leg) of its narrow clusters."""
    blank = LegClassifier.everything(inputs=inputs)
    pos = []
    for scans in bags.values():
        X, y = [], []
        for s, labels in scans:
            c, narrow = _clusters(det, s)
            if not len(labels) or not narrow.any():
                continue
            d = np.linalg.norm(c.centroids()[narrow][:, None] - labels[None], axis=2).min(1)
            X.append(blank.design(c.features[narrow], 1.0, None))
            y.append(d <= scoring.LEG_MATCH)
        X, y = np.concatenate(X), np.concatenate(y)
        pos.append((X[y], np.ones(int(y.sum()), bool)))
    neg = []
    for block in range(FOLDS):
        X = []
        for scans in rooms.values():
            for s in _block(scans, block):
                c, narrow = _clusters(det, s)
                X.append(blank.design(c.features[narrow], 1.0, None))
        X = np.concatenate(X)
        neg.append((X, np.zeros(len(X), bool)))
    return pos, neg


def _stack(parts: list, skip: int | None = None) -> tuple[np.ndarray, np.ndarray]:
    keep = [p for i, p in enumerate(parts) if i != skip]
    return np.concatenate([p[0] for p in keep]), np.concatenate([p[1] for p in keep])


def _dev(folder: Path):
    bag_ids, half = scoring.SPLITS["dev"]
    return bag_ids, scoring.labelled(folder, bag_ids), scoring.empty_rooms(folder, half)


def cross_validate(bag_ids, bags, rooms, inputs) -> tuple[dict, float, tuple, list]:
    """Leave-one-bag-out CV of a forest on `inputs`: per threshold the pooled recall and
    detections per empty-room scan; the scans' resolution; the (pos, neg) samples; the folds'
    forests."""
    det = PeopleDetector(classifier=LegClassifier.everything())
    resolution = next(iter(bags.values()))[0][0].angle_increment
    pos, neg = _samples(det, bags, rooms, inputs)
    cv = {float(t): [0.0, 0, 0.0, 0] for t in THRESHOLDS}  # found, labels, detections, scans
    forests = []
    for fold, k in enumerate(bag_ids):
        Xp, yp = _stack(pos, skip=fold)
        Xn, yn = _stack(neg, skip=fold)
        forest = _forest().fit(np.concatenate([Xp, Xn]), np.concatenate([yp, yn]))
        forests.append(forest)
        blocks = {topic: _block(scans, fold) for topic, scans in rooms.items()}
        n_labels = sum(len(lab) for _, lab in bags[k])
        for t in THRESHOLDS:
            clf = LegClassifier.of_forest(forest, inputs, float(t), resolution, {})
            fold_det = PeopleDetector(det.config, clf)
            r = scoring.leg_recall(fold_det, {k: bags[k]})
            ph = scoring.phantoms(fold_det, blocks, TrackerConfig())
            row = cv[float(t)]
            row[0] += r["all"] * n_labels
            row[1] += n_labels
            row[2] += ph["detections"] * ph["scans"]
            row[3] += ph["scans"]
        print(f"  fold {fold}: bag {k} held out", flush=True)
    table = {t: {"recall": r[0] / r[1], "detections": r[2] / r[3]} for t, r in cv.items()}
    return table, resolution, (pos, neg), forests


def track_cv(bag_ids, bags, rooms, clf: LegClassifier, forests: list) -> dict:
    """Per (confirm_hits, confirm_score): CV tracked recall and confirmed tracks per
    empty-room scan, each fold's forest (at `clf`'s threshold) detecting its held-out bag and
    empty-room block."""
    folds = []
    for fold, k in enumerate(bag_ids):
        fold_clf = LegClassifier.of_forest(
            forests[fold], clf.inputs, clf.threshold, clf.resolution, {}
        )
        det = PeopleDetector(classifier=fold_clf)
        scored = scoring.scored_people
        labelled = [(s.stamp, scored(det, s), labels) for s, labels in bags[k]]
        empty = [[(s.stamp, scored(det, s)) for s in _block(sc, fold)] for sc in rooms.values()]
        folds.append((labelled, sum(len(lab) for _, _, lab in labelled), empty))
    table = {}
    for hits in HITS:
        for score in SCORES:
            tracker = TrackerConfig(confirm_hits=hits, confirm_score=float(score))
            found = labels = tracks = scans = 0.0
            for labelled, n, empty in folds:
                found += scoring.tracks_found(labelled, tracker) * n
                labels += n
                ph = scoring.tracks_near(empty, tracker)
                tracks += ph["tracks"] * ph["scans"]
                scans += ph["scans"]
            table[f"{hits} {score:.2f}"] = {"recall": found / labels, "tracks": tracks / scans}
    return table


def choose_tracker(table: dict) -> dict:
    """TRACKER_RULE on `track_cv`'s table: the chosen confirm_hits and confirm_score."""
    ok = [k for k, r in table.items() if r["recall"] >= RECALL_TARGET]
    key = (
        min(ok, key=lambda k: (table[k]["tracks"], *map(float, k.split())))
        if ok
        else max(table, key=lambda k: table[k]["recall"])
    )
    hits, score = key.split()
    return {"confirm_hits": int(hits), "confirm_score": float(score)}


def choose_threshold(table: dict) -> float:
    """The decision rule: the highest threshold whose CV recall is >= RECALL_TARGET."""
    ok = [t for t, r in table.items() if r["recall"] >= RECALL_TARGET]
    return max(ok) if ok else min(table)


def fitted(inputs, bag_ids, bags, rooms, about: dict) -> tuple[LegClassifier, dict]:
    """The forest on `inputs` refitted on the whole development split at its CV threshold."""
    table, resolution, (pos, neg), forests = cross_validate(bag_ids, bags, rooms, inputs)
    threshold = choose_threshold(table)
    X, y = _stack(pos + neg)
    about = about | {
        "samples": {"legs": int(y.sum()), "clutter": int((~y).sum())},
        "cv": {str(t): r for t, r in table.items()},
    }
    clf = LegClassifier.of_forest(_forest().fit(X, y), inputs, threshold, resolution, about)
    return clf, table, forests


def _simulated(clf: LegClassifier) -> dict:
    """The forest on simulated people (it judges every cluster, in the cabin too): the metric
    world at 4, the paper world at 8."""
    from elevnav.perception.detector import detector_preset
    from elevnav.world.config import preset

    return {
        name: scoring.simulated_recall(
            PeopleDetector(detector_preset(name), clf),
            preset(name),
            n,
            SIM_SCENES,
            trust_cabin=False,
        )
        for name, n in (("metric", 4), ("paper", 8))
    }


def compare(args) -> None:
    """Each FEATURE_SETS entry: its CV table at its own threshold, and its refit forest on
    simulated people (a second lidar's shapes: 0.225 degrees, 1 cm noise, round legs)."""
    folder = scoring.data_dir()
    assert folder is not None, "no lidar-legs data"
    bag_ids, bags, rooms = _dev(folder)
    out = {}
    for name, inputs in FEATURE_SETS.items():
        print(f"{name}: {inputs}", flush=True)
        clf, table, _ = fitted(inputs, bag_ids, bags, rooms, {})
        t = clf.threshold
        out[name] = {
            "inputs": list(inputs),
            "threshold": t,
            "cv": table[t],
            "simulated": _simulated(clf),
        }
        print(f"  threshold {t}: CV {table[t]}, simulated {out[name]['simulated']}", flush=True)
    good = [n for n, r in out.items() if r["simulated"]["metric"]["found"] >= SIM_FOUND]
    best = (
        min(good, key=lambda n: out[n]["cv"]["detections"])
        if good
        else max(out, key=lambda n: out[n]["simulated"]["metric"]["found"])
    )
    print(f"chosen: {best}")
    result = {
        "cpu": cpu_model(),
        "command": "python experiments/lidar_legs.py --compare",
        "rule": SET_RULE,
        "sets": out,
        "chosen": best,
    }
    write_text_atomic(ROOT / "docs/lidar-legs-features.json", json.dumps(result, indent=1) + "\n")


def fit(args) -> None:
    folder = scoring.data_dir()
    assert folder is not None, "no lidar-legs data"
    bag_ids, bags, rooms = _dev(folder)
    inputs = FEATURE_SETS[args.inputs]
    import sklearn

    about = {
        "data": "leg_tracker bags 1-4 (legs) and the first half of negative_2.bag (clutter)",
        "command": f"python experiments/lidar_legs.py --fit --inputs {args.inputs}",
        "forest": "sklearn RandomForestClassifier(n_estimators=50, min_samples_leaf=5, "
        "class_weight='balanced', random_state=0)",
        "sklearn": sklearn.__version__,
        "rule": f"the highest threshold with leave-one-bag-out recall >= {RECALL_TARGET}",
    }
    clf, table, forests = fitted(inputs, bag_ids, bags, rooms, about)
    for t, r in table.items():
        print(
            f"  threshold {t:.2f}: CV recall {r['recall']:.3f}, detections/scan "
            f"{r['detections']:.3f}"
        )
    print(f"threshold {clf.threshold} (the highest with CV recall >= {RECALL_TARGET})")
    tracking = track_cv(bag_ids, bags, rooms, clf, forests)
    chosen = choose_tracker(tracking)
    for key, r in tracking.items():
        print(
            f"  confirm_hits, score {key}: CV tracked recall {r['recall']:.3f}, tracks/scan "
            f"{r['tracks']:.3f}"
        )
    clf.about["tracker"] = {"rule": TRACKER_RULE, "cv": tracking, "chosen": chosen}
    clf.save(SHIPPED)
    print(f"wrote {SHIPPED} (tracker {chosen})")


def _timing(det: PeopleDetector, scans, tracker: TrackerConfig) -> dict[str, float]:
    track = PeopleTracker(tracker)
    times = []
    for s in scans:
        start = time.perf_counter()
        track.update(det.detect(s.ranges, s.angle_min, s.angle_increment), s.stamp)
        times.append(time.perf_counter() - start)
    t = np.array(times[10:]) * 1e3
    return {
        "scans": len(t),
        "p50_ms": float(np.median(t)),
        "p99_ms": float(np.percentile(t, 99)),
        "max_ms": float(t.max()),
    }


def measure(split: str, folder: Path) -> dict:
    bag_ids, half = scoring.SPLITS[split]
    bags, rooms = scoring.labelled(folder, bag_ids), scoring.empty_rooms(folder, half)
    clf = load_leg_classifier()
    tracker = scan_tracker("metric")
    out = {}
    for name, det in (
        ("detector", PeopleDetector(classifier=clf)),
        ("naive clusters", PeopleDetector(classifier=LegClassifier.everything())),
    ):
        out[name] = {
            "recall": scoring.leg_recall(det, bags),
            "tracked recall": scoring.tracked_recall(det, bags, tracker),
            "empty rooms": scoring.phantoms(det, rooms, tracker),
        }
        print(
            f"{split} {name}: recall {out[name]['recall']['all']:.3f} (tracked "
            f"{out[name]['tracked recall']['all']:.3f}), per empty-room scan "
            f"{out[name]['empty rooms']['detections']:.2f} detections, "
            f"{out[name]['empty rooms']['tracks']:.3f} confirmed tracks",
            flush=True,
        )
    scans = [s for s in next(iter(rooms.values()))]
    out["time per 768-beam scan"] = _timing(PeopleDetector(classifier=clf), scans, tracker)
    print(f"{split} detector + tracker: {out['time per 768-beam scan']}")
    out["tracker"] = {"confirm_hits": tracker.confirm_hits, "confirm_score": tracker.confirm_score}
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--fit", action="store_true", help="fit the classifier on the dev split")
    ap.add_argument("--final", action="store_true", help="also measure the final split")
    ap.add_argument("--compare", action="store_true", help="compare FEATURE_SETS on dev")
    chosen = ROOT / "docs/lidar-legs-features.json"
    ap.add_argument(
        "--inputs",
        choices=sorted(FEATURE_SETS),
        default=json.loads(chosen.read_text())["chosen"] if chosen.exists() else "all",
        help="--fit's feature set (default: the one --compare chose)",
    )
    args = ap.parse_args()
    folder = scoring.data_dir()
    if folder is None:
        sys.exit("no lidar-legs data: set ELEVNAV_LIDAR_LEGS or put it at ../shared/data")
    if args.compare:
        compare(args)
        return
    if args.fit:
        fit(args)
    result = json.loads(OUT.read_text()) if OUT.exists() else {}
    result.update({"cpu": cpu_model(), "command": "python experiments/lidar_legs.py"})
    result["dev"] = measure("dev", folder)
    if args.final:
        result["final"] = measure("final", folder)
    write_text_atomic(OUT, json.dumps(result, indent=1) + "\n")
    print(f"wrote {OUT}")


if __name__ == "__main__":
    main()
