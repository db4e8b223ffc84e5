"""`elevnav ros MODEL`: the Navigator as a ROS 1 node.

Subscribes: `odom` (nav_msgs/Odometry: pose in the odom frame the door pose is given in,
twist in the robot's base frame, as REP 105), and people as either `scan`
(sensor_msgs/LaserScan, through elevnav's detector and tracker) or `people`
(sensor_msgs/PointCloud2 of float64 fields x, y, vx, vy, radius in the odom frame: a tracker
of your own; `people_cloud` builds one); `~reset` (std_msgs/String naming the entry) starts
a new entry, answered on `~state` by "waiting: NAME". Publishes `cmd_vel` (geometry_msgs/Twist,
base frame), `~clear_path` (std_msgs/String, the phrase, each time it beeps), `~people`
(geometry_msgs/PoseArray, whom it sees), `~state` (std_msgs/String: waiting, entering,
inside, gave_up, stopped: CAUSE) and `~decision` (std_msgs/String, JSON of the whole
Command and its stamp). It decides every model step (`--rate`, the model's 1 / time_step by
default) or, with `--lockstep`, once per odometry message that has people of the same stamp
(a simulator stepping on `~decision`). Any bad input stops the robot with a log line naming
it; good input resumes.
"""

from __future__ import annotations

import json
import threading
from typing import Any

import numpy as np

from elevnav.perception.detector import PeopleDetector, detector_preset
from elevnav.perception.tracker import PeopleTracker, scan_tracker
from elevnav.robot.navigator import Command, Navigator
from elevnav.robot.voice import Voice
from elevnav.ros import import_rospy, yaw_of
from elevnav.ros.core import NodeCore, Stop, VelocitySmoother
from elevnav.world.lidar import sensor_scale

__all__ = ["run_node", "command_json", "people_cloud", "cloud_people", "PEOPLE_FIELDS"]

PEOPLE_FIELDS = ("x", "y", "vx", "vy", "radius")
"""The float64 fields of a people PointCloud2, in order (the Navigator's people columns)."""


def people_cloud(people: np.ndarray, stamp: float, frame: str) -> Any:
    """A sensor_msgs/PointCloud2 of (N, 5) people rows at `stamp` in `frame`."""
    rospy = import_rospy()
    from sensor_msgs.msg import PointCloud2, PointField

    rows = np.ascontiguousarray(people, dtype="<f8").reshape(-1, len(PEOPLE_FIELDS))
    msg = PointCloud2()
    msg.header.stamp = rospy.Time.from_sec(stamp)
    msg.header.frame_id = frame
    msg.height, msg.width = 1, len(rows)
    msg.fields = [
        PointField(name=n, offset=8 * i, datatype=PointField.FLOAT64, count=1)
        for i, n in enumerate(PEOPLE_FIELDS)
    ]
    msg.is_bigendian, msg.point_step = False, 8 * len(PEOPLE_FIELDS)
    msg.row_step, msg.is_dense = msg.point_step * len(rows), True
    msg.data = rows.tobytes()
    return msg


def cloud_people(msg: Any) -> np.ndarray:
    """(N, 5) people rows of a PointCloud2 with PEOPLE_FIELDS as float64; ValueError if not."""
    names = tuple(f.name for f in msg.fields)
    if names != PEOPLE_FIELDS or any(
        f.datatype != 8 or f.offset != 8 * i for i, f in enumerate(msg.fields)
    ):
        raise ValueError(f"a people cloud has float64 fields {PEOPLE_FIELDS}, got {names}")
    n = msg.width * msg.height
    if msg.point_step != 40 or len(msg.data) != 40 * n:
        raise ValueError(f"a people cloud of {n} points must hold {40 * n} bytes")
    return np.frombuffer(bytes(msg.data), dtype="<f8").reshape(n, 5).copy()


def command_json(cmd: Command | Stop, stamp: float) -> str:
    """A decision as the JSON `~decision` publishes."""
    if isinstance(cmd, Stop):
        return json.dumps({"stamp": stamp, "stop": cmd.cause})
    return json.dumps({"stamp": stamp, **cmd._asdict()})


def run_node(args: Any, voice: Voice) -> int:
    """Run the node until shutdown (args: the `elevnav ros` command line; `voice` speaks each
    beep)."""
    rospy = import_rospy()
    from geometry_msgs.msg import Pose, PoseArray, Twist
    from nav_msgs.msg import Odometry
    from sensor_msgs.msg import LaserScan, PointCloud2
    from std_msgs.msg import String

    nav = Navigator.load(
        args.model,
        door=tuple(args.door),
        lookahead=args.lookahead,
        beam=args.beam,
        shield_margin=args.shield_margin,
        shield_hold=args.shield_hold,
        crowds=tuple(args.candidate_crowd),
    )
    scale = sensor_scale(nav.cfg)
    core = NodeCore(
        nav,
        stale=args.stale,
        detector=PeopleDetector(detector_preset(scale)) if args.people == "scan" else None,
        tracker=PeopleTracker(scan_tracker(scale)) if args.people == "scan" else None,
        mount=tuple(args.mount),
        smoother=VelocitySmoother(args.linear_accel, args.angular_accel),
    )
    rospy.init_node("elevnav", anonymous=False, disable_signals=True)
    lock = threading.Lock()
    cmd_pub = rospy.Publisher(args.cmd_vel_topic, Twist, queue_size=10)
    beep_pub = rospy.Publisher("~clear_path", String, queue_size=10)
    seen_pub = rospy.Publisher("~people", PoseArray, queue_size=10)
    state_pub = rospy.Publisher("~state", String, queue_size=10, latch=True)
    decision_pub = rospy.Publisher("~decision", String, queue_size=100)

    def refused(why: str | None) -> None:
        if why is not None:
            rospy.logwarn(f"elevnav: input refused: {why}")

    def publish(cmd: Command | Stop, stamp: float) -> None:
        twist = Twist()
        if isinstance(cmd, Stop):
            rospy.logwarn_throttle(1.0, f"elevnav: stopped: {cmd.cause}")
            state_pub.publish(String(data=f"stopped: {cmd.cause}"))
        else:
            if nav.cfg.kinematics == "unicycle":
                twist.linear.x, twist.angular.z = cmd.linear, cmd.angular
            else:
                twist.linear.x, twist.linear.y = cmd.vx, cmd.vy
            if cmd.beep:
                beep_pub.publish(String(data=voice.phrase))
                voice.say()
            state_pub.publish(String(data=cmd.status))
        cmd_pub.publish(twist)
        if core.people is not None:
            poses = PoseArray()
            poses.header.frame_id = args.frame
            poses.header.stamp = rospy.Time.from_sec(stamp)
            for x, y, *_ in core.people[0]:
                p = Pose()
                p.position.x, p.position.y, p.orientation.w = x, y, 1.0
                poses.poses.append(p)
            seen_pub.publish(poses)
        decision_pub.publish(String(data=command_json(cmd, stamp)))

    def lockstep_ready() -> None:
        if core.odom is not None and core.people is not None and core.odom[2] == core.people[1]:
            stamp = core.odom[2]
            if stamp != ready.get("stamp"):
                cmd = core.decide(stamp)
                ready.update(stamp=stamp, json=command_json(cmd, stamp))
                publish(cmd, stamp)
            else:  # the same inputs again (a lost reply): the same decision again
                decision_pub.publish(String(data=ready["json"]))

    ready: dict[str, Any] = {}

    def on_odom(msg: Any) -> None:
        p, q, t = msg.pose.pose.position, msg.pose.pose.orientation, msg.twist.twist.linear
        yaw = yaw_of(q)
        c, s = np.cos(yaw), np.sin(yaw)
        with lock:
            refused(
                core.on_odom(
                    (p.x, p.y, yaw),
                    (c * t.x - s * t.y, s * t.x + c * t.y),
                    msg.header.stamp.to_sec(),
                )
            )
            if args.lockstep:
                lockstep_ready()

    def on_people(msg: Any) -> None:
        with lock:
            try:
                rows = cloud_people(msg)
            except ValueError as e:
                refused(str(e))
                return
            refused(core.on_people(rows, msg.header.stamp.to_sec()))
            if args.lockstep:
                lockstep_ready()

    def on_scan(msg: Any) -> None:
        with lock:
            refused(
                core.on_scan(
                    np.asarray(msg.ranges, dtype=np.float64),
                    msg.angle_min,
                    msg.angle_increment,
                    msg.header.stamp.to_sec(),
                )
            )
            if args.lockstep:
                lockstep_ready()

    def on_reset(msg: Any) -> None:
        with lock:
            core.reset()
            ready.clear()
            state_pub.publish(String(data=f"waiting: {msg.data}"))

    rospy.Subscriber(args.odom_topic, Odometry, on_odom, queue_size=10)
    if args.people == "scan":
        rospy.Subscriber(args.scan_topic, LaserScan, on_scan, queue_size=10)
    else:
        rospy.Subscriber(args.people_topic, PointCloud2, on_people, queue_size=10)
    rospy.Subscriber("~reset", String, on_reset, queue_size=10)
    state_pub.publish(String(data="waiting"))
    rospy.loginfo(f"elevnav: {nav.name} at door {tuple(args.door)}, people from {args.people}")
    if not args.lockstep:
        rate = rospy.Rate(args.rate or 1.0 / nav.cfg.time_step)
        while not rospy.is_shutdown():
            with lock:
                now = rospy.get_time()
                publish(core.decide(now), now)
            rate.sleep()
    else:
        rospy.spin()
    return 0
