"""The simulated lidar, the people detector and tracker, real bags, and the loop through them."""

from __future__ import annotations

import json
import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from elevnav.config import ConfigError
from elevnav.perception import scoring
from elevnav.perception.classifier import LegClassifier, load_leg_classifier
from elevnav.perception.detector import (
    PeopleDetector,
    detector_preset,
    inside_polygon,
    pair_legs,
)
from elevnav.perception.tracker import PeopleTracker, TrackerConfig, scan_tracker
from elevnav.robot.senses import to_laser
from elevnav.world.config import preset
from elevnav.world.geometry import cabin_outline, robot_walls
from elevnav.world.lidar import HIT_WALL, LidarConfig, lidar_preset, scan_scenes

ROOT = Path(__file__).resolve().parents[1]
METRIC = preset("metric")


def _scan(lidar, people, robot=(0.0, -0.6), heading=math.pi / 2, rng=None, vel=None):
    pos = np.asarray(people, dtype=np.float64).reshape(1, -1, 2)
    n = pos.shape[1]
    v = np.zeros_like(pos) if vel is None else np.asarray(vel, dtype=np.float64).reshape(1, n, 2)
    return scan_scenes(
        lidar,
        METRIC,
        np.array([robot]),
        np.array([heading]),
        pos,
        v,
        np.full((1, n), 0.25),
        np.ones((1, n), bool),
        rng,
    )


def _beam(lidar: LidarConfig, angle: float) -> int:
    return int(np.argmin(np.abs(lidar.angles - angle)))


def test_ray_ranges_are_analytic_for_a_circle_and_a_wall():
    lidar = lidar_preset("rplidar-a3", legs=False, range_noise=0.0)
    s = _scan(lidar, [[0.0, 1.0]])
    ahead = _beam(lidar, 0.0)
    assert s.ranges[0, ahead] == pytest.approx(1.6 - 0.25, abs=1e-12)
    assert s.hit[0, ahead] == 0
    # To the right (-90 degrees in the laser frame: +x in the cabin) the ray meets the front
    # wall beside the door? No: the robot is on the landing, 0.6 before the door line, and
    # the right side is open; up and to the right at 45 degrees it hits the door frame at y=0.
    right45 = _beam(lidar, -math.pi / 4)
    a = lidar.angles[right45]
    t = 0.6 / math.cos(a)  # from (0, -0.6) along heading pi/2 + a to the line y = 0
    x = 0.6 * math.tan(-a)
    assert 0.45 <= x <= 0.75  # the door frame's span beside the 0.9 m door
    assert s.ranges[0, right45] == pytest.approx(t, abs=1e-12)
    assert s.hit[0, right45] == HIT_WALL
    behind = _beam(lidar, math.pi - 1e-9)
    assert s.ranges[0, behind] == np.inf  # the landing is open behind the robot


def test_a_person_behind_another_is_not_seen():
    lidar = lidar_preset("rplidar-a3", legs=False, range_noise=0.0)
    s = _scan(lidar, [[0.0, 0.6], [0.0, 1.5]])
    hits = np.bincount(s.hit[0][s.hit[0] >= 0], minlength=2)
    assert hits[0] > 50 and hits[1] == 0


def test_legs_face_the_way_people_walk_or_the_door():
    lidar = lidar_preset("rplidar-a3", range_noise=0.0)
    standing = _scan(lidar, [[0.0, 1.0]])
    # Standing people face the door: legs side by side across x, the gap between them ahead.
    assert standing.hit[0, _beam(lidar, 0.0)] == HIT_WALL
    walking = _scan(lidar, [[0.0, 1.0]], vel=[[0.0, -0.4]])
    assert walking.hit[0, _beam(lidar, 0.0)] == HIT_WALL
    across = _scan(lidar, [[0.0, 1.0]], vel=[[0.4, 0.0]])  # legs one behind the other
    assert across.hit[0, _beam(lidar, 0.0)] == 0
    assert across.ranges[0, _beam(lidar, 0.0)] == pytest.approx(1.6 - 0.1 - 0.06, abs=1e-9)


def test_noise_and_dropouts_follow_their_settings_and_seed():
    lidar = lidar_preset("rplidar-a3", legs=False, range_noise=0.02, dropout=0.1)
    clean = _scan(replace_noise(lidar), [[0.0, 1.0]])
    a = _scan(lidar, [[0.0, 1.0]], rng=np.random.default_rng(3))
    b = _scan(lidar, [[0.0, 1.0]], rng=np.random.default_rng(3))
    np.testing.assert_array_equal(a.ranges, b.ranges)
    returned = np.isfinite(clean.ranges[0])
    dropped = returned & ~np.isfinite(a.ranges[0])
    assert abs(dropped.sum() / returned.sum() - 0.1) < 0.03
    kept = returned & ~dropped
    err = a.ranges[0][kept] - clean.ranges[0][kept]
    assert abs(err.std() - 0.02) < 0.003 and abs(err.mean()) < 0.003


def replace_noise(lidar: LidarConfig) -> LidarConfig:
    from elevnav.config import replace

    return replace(lidar, range_noise=0.0, dropout=0.0)


def test_bad_sensor_settings_are_named():
    with pytest.raises(ConfigError, match="LidarConfig.dropout"):
        LidarConfig(dropout=1.0)
    with pytest.raises(ConfigError, match="LidarConfig.range_max"):
        LidarConfig(range_min=2.0, range_max=1.0)
    with pytest.raises(ConfigError, match="unknown lidar preset"):
        lidar_preset("velodyne")
    with pytest.raises(ConfigError, match="DetectorConfig.cluster_dist"):
        detector_preset("metric", cluster_dist=float("nan"))
    with pytest.raises(ConfigError, match="TrackerConfig.confirm_hits"):
        TrackerConfig(confirm_hits=0)


def test_detector_inputs_are_checked():
    det = PeopleDetector()
    with pytest.raises(ValueError, match="one scan"):
        det.detect(np.zeros((2, 5)), 0.0, 0.01)
    with pytest.raises(ValueError, match="angle_increment"):
        det.detect(np.ones(5), 0.0, float("nan"))
    with pytest.raises(ValueError, match="walls"):
        det.detect(np.ones(50), 0.0, 0.01, walls=np.zeros((2, 3)))
    assert det.detect(np.full(100, np.inf), 0.0, 0.01).shape == (0, 3)
    assert det.detect(np.full(100, np.nan), 0.0, 0.01).shape == (0, 3)


def test_pairing_legs_into_people():
    legs = np.array([[1.0, 0.0, 0.06], [1.0, 0.2, 0.06], [3.0, 0.0, 0.06]])
    people = pair_legs(legs, 0.45, 0.25)
    np.testing.assert_allclose(people, [[1.0, 0.1, 0.25], [3.0, 0.0, 0.25]])
    scored = pair_legs(np.concatenate([legs, [[0.2], [0.6], [0.9]]], 1), 0.45, 0.25)
    np.testing.assert_allclose(scored, [[1.0, 0.1, 0.25, 0.4], [3.0, 0.0, 0.25, 0.9]])
    assert pair_legs(np.zeros((0, 4)), 0.45, 0.25).shape == (0, 4)


def test_a_standing_person_is_found_at_their_centre():
    """Legs side by side facing the laser make one cluster of their near halves: the person is
    found at the legs' centre line (leg_radius x pi / 4 behind the returns), within 1 cm."""
    lidar = lidar_preset("rplidar-a3", range_noise=0.0)
    s = _scan(lidar, [[0.0, 1.0]])
    people = PeopleDetector(classifier=LegClassifier.everything()).detect(
        s.ranges[0],
        lidar.angle_min,
        lidar.angle_increment,
        walls=to_laser(robot_walls(METRIC), s.pose[0]),
    )
    assert people.shape == (1, 3)
    np.testing.assert_allclose(people[0, :2], [1.6, 0.0], atol=0.01)


def test_inside_polygon():
    square = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]])
    turned = square @ np.array([[0.6, 0.8], [-0.8, 0.6]]).T + [2.0, -1.0]
    points = np.array([[0.5, 0.5], [1.5, 0.5], [-0.1, 0.2], [0.99, 0.01], [0.5, 1.2]])
    expected = [True, False, False, True, False]
    np.testing.assert_array_equal(inside_polygon(points, square), expected)
    moved = points @ np.array([[0.6, 0.8], [-0.8, 0.6]]).T + [2.0, -1.0]
    np.testing.assert_array_equal(inside_polygon(moved, turned), expected)


def test_inside_a_known_cabin_every_leg_sized_cluster_is_a_leg():
    """A classifier that calls nothing a leg finds nobody, but inside the cabin's outline
    every leg-sized cluster is one; a bad outline is named."""
    lidar = lidar_preset("rplidar-a3", range_noise=0.0)
    s = _scan(lidar, [[0.0, 1.0]])
    det = PeopleDetector(classifier=replace(LegClassifier.everything(), threshold=2.0))
    args = (s.ranges[0], lidar.angle_min, lidar.angle_increment)
    walls = to_laser(robot_walls(METRIC), s.pose[0])
    assert det.detect(*args, walls=walls).shape == (0, 3)
    cabin = to_laser(cabin_outline(METRIC), s.pose[0])
    found = det.detect(*args, walls=walls, cabin=cabin)
    np.testing.assert_allclose(found[:, :2], [[1.6, 0.0]], atol=0.01)
    scored = det.detect(*args, walls=walls, cabin=cabin, scored=True)
    np.testing.assert_array_equal(scored, np.concatenate([found, [[1.0]]], 1))  # trusted: 1
    assert det.detect(*args, walls=walls, scored=True).shape == (0, 4)
    with pytest.raises(ValueError, match="cabin"):
        det.detect(*args, cabin=np.zeros((2, 2)))


def test_simulated_crowds_are_found():
    """The robot at its start: of the people the lidar sees with at least 5 beams, the shipped
    detector (known cabin removed, its leg-sized clusters legs) finds nearly all, with few
    phantoms, in the metric cabin at 4 and the paper's at 8 (seeds no setting was chosen on)."""
    for name, n in (("metric", 4), ("paper", 8)):
        det = PeopleDetector(detector_preset(name))
        seen = scoring.simulated_recall(det, preset(name), n, 60, seed=5)
        assert seen["found"] >= 0.95, name
        assert seen["phantoms"] < 0.4, name


def test_tracker_keeps_ids_through_a_crossing_and_an_occlusion():
    track = PeopleTracker(TrackerConfig())
    dt = 0.1
    out = None
    ids = {}
    for k in range(40):
        t = k * dt
        a = [-1.0 + 0.5 * t, 0.0, 0.25]  # walking +x at 0.5 m/s
        b = [1.0 - 0.5 * t, 0.6, 0.25]  # walking -x, passing 0.6 m beside it
        dets = [a] if 20 <= k < 23 else [a, b]  # b hidden for three scans
        out = track.update(np.array(dets), t)
        for row in out:
            side = "a" if abs(row[2]) < 0.3 else "b"
            ids.setdefault(side, set()).add(int(row[0]))
    assert ids == {"a": {0}, "b": {1}}
    assert out is not None and len(out) == 2


def test_tracked_velocity_of_a_walking_person():
    rng = np.random.default_rng(0)
    track = PeopleTracker(TrackerConfig())
    for k in range(11):  # one second at 10 Hz
        t = k * 0.1
        det = np.array([[0.5 + 0.4 * t, -0.2 + 0.3 * t, 0.25]])
        det[:, :2] += rng.normal(0, 0.01, (1, 2))
        out = track.update(det, t)
    assert np.hypot(out[0, 3] - 0.4, out[0, 4] - 0.3) <= 0.05


def test_a_track_of_low_leg_scores_stays_hidden():
    """With confirm_score, a confirmed track is shown only while its detections' mean leg score
    reaches it: clutter scoring 0.3 scan after scan stays hidden beside a person scoring 0.8;
    detections without scores count as 1."""
    track = PeopleTracker(TrackerConfig(confirm_hits=2, confirm_score=0.5))
    for k in range(5):
        out = track.update(np.array([[1.0, 0.0, 0.25, 0.3], [0.0, 1.0, 0.25, 0.8]]), 0.1 * k)
    np.testing.assert_array_equal(out[:, :3], [[1.0, 0.0, 1.0]])
    plain = PeopleTracker(TrackerConfig(confirm_hits=2, confirm_score=0.5))
    for k in range(2):
        out = plain.update(np.array([[1.0, 0.0, 0.25]]), 0.1 * k)
    assert len(out) == 1
    with pytest.raises(ConfigError, match="TrackerConfig.confirm_score"):
        TrackerConfig(confirm_score=1.5)


def test_tracker_inputs_are_checked():
    track = PeopleTracker()
    with pytest.raises(ValueError, match=r"\(K, 3\)"):
        track.update(np.zeros((2, 2)), 0.0)
    with pytest.raises(ValueError, match="finite"):
        track.update(np.array([[np.nan, 0.0, 0.2]]), 0.0)
    with pytest.raises(ValueError, match="leg scores"):
        track.update(np.array([[0.0, 0.0, 0.2, 1.5]]), 0.0)
    track.update(np.zeros((0, 3)), 1.0)
    with pytest.raises(ValueError, match="earlier"):
        track.update(np.zeros((0, 3)), 0.5)


def test_classifier_files_are_checked(tmp_path):
    clf = load_leg_classifier()
    assert 0 < clf.threshold < 1 and clf.left.shape == clf.leaf.shape
    bad = tmp_path / "bad.npz"
    bad.write_bytes(b"not a zip")
    with pytest.raises(ValueError, match="not a readable leg classifier"):
        load_leg_classifier(bad)
    looped = LegClassifier(**{**clf.__dict__, "left": np.zeros_like(clf.left)})
    looped.save(tmp_path / "loop.npz")
    with pytest.raises(ValueError, match="damaged"):
        load_leg_classifier(tmp_path / "loop.npz")
    assert LegClassifier.everything().score(np.ones((3, 11))).tolist() == [1.0, 1.0, 1.0]


REAL = scoring.data_dir()
needs_bags = pytest.mark.skipif(
    REAL is None, reason="the real lidar bags (../shared/data/lidar-legs) are absent here"
)


@needs_bags
def test_real_bags_dev_figures_match_the_recorded_ones():
    """Bags 1-4 and the empty room's first halves (development), as experiments/lidar_legs.py
    recorded them in docs/lidar-legs.json for the shipped classifier."""
    assert REAL is not None
    recorded = json.loads((ROOT / "docs/lidar-legs.json").read_text())["dev"]
    clf = load_leg_classifier()
    det = PeopleDetector(classifier=clf)
    bags = scoring.labelled(REAL, (1,))
    r = scoring.leg_recall(det, bags)
    assert r["bag 1"] == pytest.approx(recorded["detector"]["recall"]["bag 1"], abs=1e-12)
    rooms = {t: s[:100] for t, s in scoring.empty_rooms(REAL, "first").items()}
    tracker = scan_tracker("metric")
    assert recorded["tracker"] == {
        "confirm_hits": tracker.confirm_hits,
        "confirm_score": tracker.confirm_score,
    }
    tracked = scoring.tracked_recall(det, bags, tracker)["bag 1"]
    assert tracked == pytest.approx(recorded["detector"]["tracked recall"]["bag 1"], abs=1e-12)
    ph = scoring.phantoms(det, rooms, tracker)
    naive = scoring.phantoms(PeopleDetector(classifier=LegClassifier.everything()), rooms, tracker)
    assert ph["detections"] < naive["detections"] / 2
    assert ph["tracks"] < naive["tracks"] / 2


@needs_bags
def test_detect_cli_draws_a_bag(tmp_path):
    from elevnav.cli import main

    assert REAL is not None
    out = tmp_path / "seen.png"
    bag = REAL / "positive_2_extracted.bag"
    assert main(["detect", str(bag), "--out", str(out), "--frames", "5"]) == 0
    assert out.stat().st_size > 10_000 and out.with_suffix(".gif").stat().st_size > 10_000
    assert main(["detect", str(REAL / "negative_2.bag"), "--out", str(out)]) == 2


def test_evaluate_through_the_lidar(tmp_path):
    from elevnav.cli import main

    out = tmp_path / "r.json"
    model = str(ROOT / "models/metric/navformer-beep.zip")
    args = ["evaluate", model, "--sense", "lidar", "--humans", "2", "--episodes", "3"]
    assert main([*args, "--json", str(out), "--quiet"]) == 0
    data = json.loads(out.read_text())
    assert data["decision"]["sense"] == "lidar"
    assert data["decision"]["lookahead_model"] == "observed"
    again = tmp_path / "again.json"
    assert main([*args, "--json", str(again), "--quiet"]) == 0
    assert json.loads(again.read_text())["results"] == data["results"]
    assert main(["evaluate", "orca", "--sense", "lidar", "--episodes", "2", "--quiet"]) == 2
