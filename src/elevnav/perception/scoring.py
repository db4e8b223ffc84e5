"""How well a detector and tracker see people in real scans (leg_tracker's labelled bags).

The data (`../shared/data/lidar-legs`, or the folder `$ELEVNAV_LIDAR_LEGS` names) is split
as its README says: settings and the classifier are chosen on the development split (bags
1-4, the first half of each laser's empty-room scans); bags 6-7 and the second halves are
the final test. Measures, as the README defines them: recall of labelled legs (a leg within
`LEG_MATCH` of a detected leg, or inside a detected person's radius) and people detected or
confirmed tracks per scan within `NEAR` of the laser in the empty rooms (all phantoms); and,
for what a robot acts on, the recall of confirmed tracks (each bag's scans tracked in order).
"""

from __future__ import annotations

import math
import os
from collections.abc import Iterable
from pathlib import Path

import numpy as np

from elevnav.perception.bags import LaserScan, labelled_scans, read_scans, scan_topics
from elevnav.perception.detector import PeopleDetector, pair_legs
from elevnav.perception.tracker import PeopleTracker, TrackerConfig
from elevnav.world.config import WorldConfig

__all__ = [
    "data_dir",
    "SPLITS",
    "LEG_MATCH",
    "NEAR",
    "labelled",
    "empty_rooms",
    "leg_recall",
    "tracked_recall",
    "scored_people",
    "tracks_found",
    "tracks_near",
    "phantoms",
    "simulated_recall",
]

LEG_MATCH = 0.25
"""A labelled leg is found within this distance (m) of a detected leg."""
NEAR = 2.5
"""Phantoms are counted within this distance (m) of the laser."""
NEGATIVE = "negative_2.bag"
SPLITS = {"dev": ((1, 2, 3, 4), "first"), "final": ((6, 7), "second")}
"""Each split's labelled bags and which half of each laser's empty-room scans."""


def data_dir() -> Path | None:
    """The lidar-legs folder (`$ELEVNAV_LIDAR_LEGS`, else ../shared/data/lidar-legs beside
    the repository), or None where it is absent."""
    env = os.environ.get("ELEVNAV_LIDAR_LEGS")
    path = Path(env) if env else Path(__file__).resolve().parents[3] / "../shared/data/lidar-legs"
    return path if (path / NEGATIVE).exists() else None


def labelled(folder: Path, bags: Iterable[int]) -> dict[int, list[tuple[LaserScan, np.ndarray]]]:
    """Each labelled bag's scans with their (L, 2) leg labels."""
    return {k: labelled_scans(folder / f"positive_{k}_extracted.bag") for k in bags}


def empty_rooms(folder: Path, half: str) -> dict[str, list[LaserScan]]:
    """Each laser's empty-room scans, its `first` or `second` half."""
    out = {}
    for topic in scan_topics(folder / NEGATIVE):
        scans = list(read_scans(folder / NEGATIVE, topic))
        h = len(scans) // 2
        out[topic] = scans[:h] if half == "first" else scans[h:]
    return out


def _found(legs: np.ndarray, people: np.ndarray, labels: np.ndarray) -> np.ndarray:
    """(L,) whether each label is within LEG_MATCH of a leg or inside a person."""
    hit = np.zeros(len(labels), bool)
    if len(legs):
        hit |= np.linalg.norm(labels[:, None] - legs[None, :, :2], axis=2).min(1) <= LEG_MATCH
    if len(people):
        d = np.linalg.norm(labels[:, None] - people[None, :, :2], axis=2)
        hit |= (d <= people[None, :, 2]).any(1)
    return hit


def leg_recall(
    detector: PeopleDetector, bags: dict[int, list[tuple[LaserScan, np.ndarray]]]
) -> dict[str, float]:
    """Share of labelled legs the detector finds, over all bags and per bag."""
    out: dict[str, float] = {}
    total = found = 0
    for k, scans in bags.items():
        n = f = 0
        for s, labels in scans:
            if not len(labels):
                continue
            clusters = detector.clusters(s.ranges, s.angle_min, s.angle_increment)
            legs = detector.legs(clusters)
            people = pair_legs(legs, detector.config.pair_dist, detector.config.person_radius)
            f += int(_found(legs, people, labels).sum())
            n += len(labels)
        out[f"bag {k}"] = f / n
        total, found = total + n, found + f
    out["all"] = found / total
    return out


def scored_people(detector: PeopleDetector, s: LaserScan) -> np.ndarray:
    """(K, 4) the people `detector` finds in scan `s`, each with its leg score."""
    return detector.detect(s.ranges, s.angle_min, s.angle_increment, scored=True)


def tracked_recall(
    detector: PeopleDetector,
    bags: dict[int, list[tuple[LaserScan, np.ndarray]]],
    tracker: TrackerConfig,
) -> dict[str, float]:
    """Share of labelled legs within a confirmed track's radius (or LEG_MATCH) of its centre,
    each bag's scans detected with leg scores and tracked in order: over all bags and per bag."""
    out: dict[str, float] = {}
    found, total = 0.0, 0
    for k, scans in bags.items():
        made = [(s.stamp, scored_people(detector, s), labels) for s, labels in scans]
        n = sum(len(labels) for _, _, labels in made)
        out[f"bag {k}"] = tracks_found(made, tracker)
        found, total = found + out[f"bag {k}"] * n, total + n
    out["all"] = found / total
    return out


def tracks_found(
    scans: list[tuple[float, np.ndarray, np.ndarray]], tracker: TrackerConfig
) -> float:
    """`tracked_recall` of one bag's detections already made: (stamp, (K, 4) people, labels)."""
    found = total = 0
    track = PeopleTracker(tracker)
    for stamp, people, labels in scans:
        tracks = track.update(people, stamp)
        found += int(_found(np.zeros((0, 3)), tracks[:, [1, 2, 5]], labels).sum())
        total += len(labels)
    return found / max(total, 1)


def phantoms(
    detector: PeopleDetector, rooms: dict[str, list[LaserScan]], tracker: TrackerConfig
) -> dict[str, float]:
    """Per scan, within NEAR of the laser: people detected and confirmed tracks (each laser's
    scans detected with leg scores and tracked in order, in the laser's frame)."""
    return tracks_near(
        [[(s.stamp, scored_people(detector, s)) for s in scans] for scans in rooms.values()],
        tracker,
    )


def tracks_near(
    rooms: list[list[tuple[float, np.ndarray]]], tracker: TrackerConfig
) -> dict[str, float]:
    """`phantoms` of detections already made: per laser, (stamp, (K, 4) people) in order."""
    scans = detected = confirmed = 0
    for laser in rooms:
        track = PeopleTracker(tracker)
        for stamp, people in laser:
            tracks = track.update(people, stamp)
            detected += int((np.hypot(people[:, 0], people[:, 1]) <= NEAR).sum())
            confirmed += int((np.hypot(tracks[:, 1], tracks[:, 2]) <= NEAR).sum())
            scans += 1
    return {"scans": scans, "detections": detected / scans, "tracks": confirmed / scans}


def simulated_recall(
    detector: PeopleDetector,
    cfg: WorldConfig,
    humans: int,
    scenes: int,
    seed: int = 0,
    min_beams: int = 5,
    trust_cabin: bool = True,
) -> dict[str, float]:
    """The detector on simulated scans of `scenes` validation scenes of `cfg` with `humans`
    people, the robot at its start (the lidar preset of cfg's units, noise seeded per scene,
    the known cabin removed and, with `trust_cabin`, every leg-sized cluster in it a leg;
    without it the detector's classifier judges them): the share of people hit by fewer
    than `min_beams` beams (`hidden`), the share of the others found (a detection within a
    person's radius of them: `found`), the share of those found whose nearest detection is
    more than a fifth of their radius from their centre (`off`: 5 cm in the metric world),
    the mean distance of those found from their nearest detection, in radii (`error`), and
    detections near nobody per scan (`phantoms`)."""
    from elevnav.robot.frames import DoorPose
    from elevnav.robot.senses import LidarSenses
    from elevnav.rollout import episode_rng, episode_scenario
    from elevnav.world.dynamics import World

    world = World(cfg)
    door = DoorPose(0.0, 0.0, math.pi / 2)
    senses = LidarSenses(cfg, door, detector=detector, trust_cabin=trust_cabin)
    seen = found = off = phantoms = 0
    error = 0.0
    for k in range(scenes):
        scenario = episode_scenario(seed, "validation", k, cfg, humans)
        st = world.initial_state([scenario], humans, [episode_rng(seed, "validation", k)])
        senses.reset(np.random.default_rng([seed, k]))
        senses.people(st, 0, 0.0)
        visible = senses.seen(humans) >= min_beams
        d = np.linalg.norm(senses.detections[:, None, :2] - st.human_pos[0][None], axis=2)
        near = d <= st.human_radius[0][None]
        seen += int(visible.sum())
        hit = near.any(0) & visible
        nearest = d.min(0, initial=np.inf)
        found += int(hit.sum())
        off += int((hit & (nearest > 0.2 * st.human_radius[0])).sum())
        error += float((nearest[hit] / st.human_radius[0][hit]).sum())
        phantoms += int((~near.any(1)).sum())
    total = scenes * humans
    return {
        "hidden": 1 - seen / total,
        "found": found / max(seen, 1),
        "off": off / max(found, 1),
        "error": error / max(found, 1),
        "phantoms": phantoms / scenes,
    }
