"""The ROS 1 node and simulator against a real roscore (Debian's ros-core), the node's input
checks, and the voice."""

from __future__ import annotations

import json
import math
import os
import shutil
import subprocess
import sys
import wave
from pathlib import Path

import numpy as np
import pytest

from elevnav.evaluation import run_test_cases
from elevnav.robot import Navigator
from elevnav.robot.sim import NavigatorPolicy
from elevnav.robot.voice import RATE, Voice
from elevnav.ros import free_port, roscore
from elevnav.ros.core import NodeCore, Stop, VelocitySmoother

ROOT = Path(__file__).resolve().parents[1]
METRIC = str(ROOT / "models/metric/navformer-beep.zip")
DOOR = ["1.3", "-2.1", "0.7"]
needs_ros = pytest.mark.skipif(
    shutil.which("roscore") is None, reason="ROS 1 (apt-get install ros-core) is absent here"
)


@pytest.fixture
def ros_env(tmp_path):
    """A real roscore on a free loopback port with its own ROS_HOME, stopped by its pid."""
    with roscore(tmp_path / "ros") as env:
        yield env


def _elevnav(env, *args, **kw) -> subprocess.Popen:
    return subprocess.Popen(
        [sys.executable, "-m", "elevnav", *args],
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        **kw,
    )


def _stop(proc: subprocess.Popen) -> str:
    proc.terminate()
    try:
        out, _ = proc.communicate(timeout=20)
    except subprocess.TimeoutExpired:
        proc.kill()
        out, _ = proc.communicate()
    return out


def _outcomes(episodes) -> list[tuple[str, int, int]]:
    """(event, steps, beeps) of in-process episodes."""
    return [(e.event, e.steps, e.beeps) for e in episodes]


def _through_ros(env, tmp_path, node_args: list[str], sim_args: list[str]):
    """The node (lockstep, muted) and ros-sim run against each other: ros-sim's JSON and its
    cases' (event, steps, beeps)."""
    node = _elevnav(env, "ros", METRIC, "--lockstep", "--mute", *node_args)
    out = tmp_path / "sim.json"
    sim = subprocess.run(
        [sys.executable, "-m", "elevnav", "ros-sim", METRIC, "--out", str(out), *sim_args],
        env=env,
        capture_output=True,
        text=True,
        timeout=600,
    )
    log = _stop(node)
    assert sim.returncode == 0, sim.stdout + sim.stderr + log
    data = json.loads(out.read_text())
    return data, [(c["event"], c["steps"], c["beeps"]) for c in data["cases"]]


@needs_ros
@pytest.mark.parametrize(
    ("rule", "episodes"),
    [({}, 50), ({"lookahead": 2, "beam": 4, "shield_margin": 0.01}, 10)],
    ids=["file's rule", "searched, margin"],
)
def test_closed_loop_through_ros_matches_in_process(ros_env, tmp_path, rule, episodes):
    """The node's commands drive ros-sim's cases as the in-process Navigator with the same
    rule drives them (the file's, or one given on the node's command line)."""
    door = ["--door", *DOOR]
    flags = [f"--{k.replace('_', '-')}={v}" for k, v in rule.items()]
    _, got = _through_ros(
        ros_env,
        tmp_path,
        ["--people", "cloud", *door, *flags],
        ["--humans", "4", "--episodes", str(episodes), *door],
    )
    nav = Navigator.load(METRIC, door=tuple(float(d) for d in DOOR), **rule)
    eps = run_test_cases(NavigatorPolicy(nav), nav.cfg, 4, episodes, 0, num_envs=1)
    assert got == _outcomes(eps)


@needs_ros
def test_lidar_loop_through_ros_matches_sense_lidar(ros_env, tmp_path):
    """LaserScans on the wire (float32 ranges), detected and tracked in the node: the same
    outcomes, case by case, as `elevnav evaluate --sense lidar` (the same noise seeds)."""
    from elevnav.policies import load_policy_or_baseline
    from elevnav.robot.sim import sensed_policy

    data, got = _through_ros(
        ros_env,
        tmp_path,
        ["--people", "scan"],
        ["--sense", "lidar", "--humans", "3", "--episodes", "12"],
    )
    assert data["sense"] == "lidar" and data["latency_ms"]["steps"] > 0
    _, cfg, _ = load_policy_or_baseline(METRIC)
    eps = run_test_cases(sensed_policy(METRIC, cfg), cfg, 3, 12, 0, num_envs=1)
    assert got == _outcomes(eps)


@needs_ros
def test_roslaunch_runs_the_node_and_the_simulator(tmp_path):
    from elevnav.ros import PACKAGE

    port = free_port()
    out = tmp_path / "launch.json"
    env = dict(
        os.environ,
        ROS_HOME=str(tmp_path / "ros"),
        ROS_IP="127.0.0.1",
        ROS_MASTER_URI=f"http://127.0.0.1:{port}",
        ELEVNAV_PYTHON=sys.executable,
        ROS_PACKAGE_PATH=f"{PACKAGE}:/usr/share",
    )
    run = subprocess.run(
        [
            "roslaunch",
            "-p",
            str(port),
            "elevnav",
            "elevnav.launch",
            f"model:={METRIC}",
            f"door:={' '.join(DOOR)}",
            "sim:=true",
            "humans:=2",
            "episodes:=3",
            f"out:={out}",
            "extra:=--mute",
        ],
        env=env,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert out.exists(), run.stdout[-3000:] + run.stderr[-3000:]
    assert len(json.loads(out.read_text())["cases"]) == 3


FEEDER = """
import json, math, sys, time
import numpy as np
from elevnav.ros import import_rospy, quaternion_of
from elevnav.ros.node import people_cloud
rospy = import_rospy()
from nav_msgs.msg import Odometry
from sensor_msgs.msg import PointCloud2
from std_msgs.msg import String
rospy.init_node("feeder", disable_signals=True)
states = []
rospy.Subscriber("/elevnav/state", String, lambda m: states.append(m.data))
odom_pub = rospy.Publisher("/odom", Odometry, queue_size=10)
people_pub = rospy.Publisher("/people", PointCloud2, queue_size=10)
while odom_pub.get_num_connections() == 0 or people_pub.get_num_connections() == 0:
    time.sleep(0.1)
def odom(x=0.0, y=-0.6, stamp=None):
    m = Odometry()
    m.header.stamp = rospy.Time.from_sec(stamp if stamp is not None else rospy.get_time())
    m.pose.pose.position.x, m.pose.pose.position.y = x, y
    q = m.pose.pose.orientation
    q.x, q.y, q.z, q.w = quaternion_of(math.pi / 2)
    odom_pub.publish(m)
def people(rows):
    people_pub.publish(people_cloud(np.array(rows).reshape(-1, 5), rospy.get_time(), "odom"))
def phase(name, seconds, *send):
    states.append("--" + name)
    end = time.time() + seconds
    while time.time() < end:
        for f in send:
            f()
        time.sleep(0.1)
phase("nothing", 1.5)
phase("nan odometry", 0.6, lambda: odom(x=float("nan")))
phase("good", 4.0, odom, lambda: people([[0.2, 1.2, 0.0, 0.0, 0.25]]))
phase("people lost", 1.5, odom)
phase("back", 1.5, odom, lambda: people([]))
phase("out of order", 0.6, lambda: odom(stamp=rospy.get_time() - 5.0))
print(json.dumps(states))
"""


@needs_ros
def test_node_stops_on_bad_input_names_it_and_recovers(ros_env):
    node = _elevnav(
        ros_env, "ros", METRIC, "--people", "cloud", "--mute", "--stale", "0.4", "--rate", "10"
    )
    feed = subprocess.run(
        [sys.executable, "-c", FEEDER], env=ros_env, capture_output=True, text=True, timeout=120
    )
    log = _stop(node)
    assert feed.returncode == 0, feed.stderr[-3000:] + log[-3000:]
    states = json.loads(feed.stdout.strip().splitlines()[-1])
    phases: dict[str, list[str]] = {}
    current = "start"
    for s in states:
        if s.startswith("--"):
            current = s[2:]
        else:
            phases.setdefault(current, []).append(s)
    assert "stopped: no odometry yet" in phases["nothing"] + phases.get("start", [])
    assert "input refused: odometry is not finite" in log
    assert "entering" in phases["good"]
    assert any(s.startswith("stopped: people are stale") for s in phases["people lost"])
    assert phases["back"][-1] == "entering"
    assert "is older than the last" in log
    assert "Traceback" not in log


def _core() -> NodeCore:
    return NodeCore(Navigator.load(METRIC), stale=0.5)


def test_core_refuses_bad_input_and_recovers():
    core = _core()
    assert core.decide(0.0) == Stop("no odometry yet")
    assert "not finite" in core.on_odom((0.0, math.nan, 1.57), (0.0, 0.0), 0.0)
    assert core.on_odom((0.0, -0.6, math.pi / 2), (0.0, 0.0), 1.0) is None
    assert core.decide(1.0) == Stop("no people yet (a scan or a people message)")
    assert "not finite" in core.on_people(np.array([[0.0, 1.0, 0.0, np.inf, 0.25]]), 1.0)
    assert "(N, 5)" in core.on_people(np.zeros((2, 3)), 1.0)
    assert core.on_people(np.array([[0.2, 1.2, 0.0, 0.0, 0.25]]), 1.0) is None
    cmd = core.decide(1.0)
    assert not isinstance(cmd, Stop) and cmd.status == "entering"
    assert "older" in core.on_odom((0.0, -0.6, math.pi / 2), (0.0, 0.0), 0.5)
    stale = core.decide(2.0)
    assert isinstance(stale, Stop) and "odometry is stale" in stale.cause
    assert core.on_odom((0.0, -0.6, math.pi / 2), (0.0, 0.0), 2.0) is None
    stale = core.decide(2.0)
    assert isinstance(stale, Stop) and "people are stale" in stale.cause
    assert core.on_people(np.zeros((0, 5)), 2.0) is None  # nobody in sight is fine
    assert not isinstance(core.decide(2.0), Stop)


def test_core_stops_where_the_door_pose_does_not_fit():
    core = NodeCore(Navigator.load(METRIC, door=(10.0, 0.0, math.pi / 2)))
    core.on_odom((0.0, -0.6, math.pi / 2), (0.0, 0.0), 0.0)
    core.on_people(np.zeros((0, 5)), 0.0)
    stop = core.decide(0.0)
    assert isinstance(stop, Stop) and "is the door pose right" in stop.cause


def test_core_scan_checks():
    from elevnav.perception.detector import PeopleDetector
    from elevnav.perception.tracker import PeopleTracker

    core = NodeCore(Navigator.load(METRIC), detector=PeopleDetector(), tracker=PeopleTracker())
    assert core.on_scan(np.zeros(0), 0.0, 0.01, 0.0) == "the scan is empty"
    assert core.on_scan(np.full(100, np.inf), -math.pi, 0.02, 0.0) is None  # waits for odom
    assert core.people is None and core.decide(0.0) == Stop("no odometry yet")
    core.on_odom((0.0, -0.6, math.pi / 2), (0.0, 0.0), 0.0)
    assert core.people is not None  # placed once odometry of its time came
    assert "angles" in core.on_scan(np.ones(100), math.nan, 0.01, 0.0)
    assert core.on_scan(np.full(100, np.nan), 0.0, 0.01, 0.0) == "the scan holds no valid range"
    assert core.on_scan(np.full(100, np.inf), -math.pi, 0.02, 0.0) is None
    assert core.people is not None and core.people[0].shape == (0, 5)
    assert "older" in core.on_scan(np.full(100, np.inf), -math.pi, 0.02, -1.0)
    core.on_odom((0.0, -0.4, math.pi / 2), (0.0, 0.0), 1.0)
    np.testing.assert_allclose(core.pose_at(0.5), [0.0, -0.5, math.pi / 2])


def test_velocity_smoother_limits_changes():
    smooth = VelocitySmoother(linear_accel=0.5, angular_accel=2.0)
    assert smooth(0.26, 1.82, 0.0) == (0.26, 1.82)  # the first command is taken as it is
    lin, ang = smooth(0.0, -1.82, 0.25)
    assert lin == pytest.approx(0.26 - 0.125) and ang == pytest.approx(1.82 - 0.5)


@pytest.mark.skipif(shutil.which("espeak-ng") is None, reason="espeak-ng is absent here")
def test_voice_renders_a_wav_with_the_tone_first(tmp_path):
    voice = Voice(tone_s=0.3)
    path = voice.render(tmp_path / "beep.wav")
    with wave.open(str(path)) as w:
        assert w.getframerate() == RATE and w.getnchannels() == 1
        x = np.frombuffer(w.readframes(w.getnframes()), dtype=np.int16).astype(float)
    tone = x[: int(0.3 * RATE)]
    spectrum = np.abs(np.fft.rfft(tone))
    assert np.fft.rfftfreq(len(tone), 1 / RATE)[np.argmax(spectrum)] == pytest.approx(880, abs=5)
    speech = x[int(0.35 * RATE) :]
    assert 1.0 < len(speech) / RATE < 4.0 and np.abs(speech).max() > 1000
    with pytest.raises(ValueError, match="volume"):
        Voice(volume=300)
