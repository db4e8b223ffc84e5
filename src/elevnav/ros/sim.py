"""`elevnav ros-sim MODEL`: elevnav's world as a ROS 1 robot, one step per decision.

For each test case (the same cases as `elevnav evaluate`: seed, crowd size, index) it resets
the node (`/elevnav/reset`, a String naming the case, answered by `/elevnav/state`
"waiting: NAME"), then every step publishes the people (`people`, a PointCloud2 of the true
x, y, vx, vy, radius, or `scan`, the simulated lidar's LaserScan) and then `odom`, all in the
map frame of `--door`, stamped with the case's clock, with tf (`odom` -> `base_link` ->
`laser`) and the true people (`/elevnav_sim/people`, PoseArray) for rviz; it waits for the node's
`/elevnav/decision` of that stamp, turns its command (cmd_vel's linear / angular, or vx / vy,
and the beep) into the world's move (with `--continuous`, drives the command as it is: a
smoothed one too), and steps. It writes each case's outcome as JSON, and
the time from publishing a step's inputs to receiving its decision (`latency_ms`).
"""

from __future__ import annotations

import json
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np

from elevnav.evaluation import case_indices
from elevnav.io import json_text, write_text_atomic
from elevnav.policies import load_policy_or_baseline
from elevnav.robot.frames import DoorPose, rotate
from elevnav.robot.senses import watch_stamps
from elevnav.robot.sim import robot_inputs
from elevnav.rollout import episode_rng, episode_scenario
from elevnav.ros import import_rospy, quaternion_of
from elevnav.world.dynamics import EVENTS, RUNNING, World
from elevnav.world.geometry import N_MOVES
from elevnav.world.lidar import lidar_for, scan_scenes

__all__ = ["run_sim", "action_of", "smoothness"]


def action_of(world: World, cmd: dict, yaw_map: float, door: DoorPose) -> int:
    """The world's action nearest a decision's command (+ N_MOVES if it beeps)."""
    moves = world.moves
    if world.cfg.kinematics == "unicycle":
        want = np.array([cmd["linear"], cmd["angular"]])
    else:
        v_map = rotate(np.array([cmd["vx"], cmd["vy"]]), yaw_map)
        want = door.vectors_to_cabin(v_map)
    move = int(np.argmin(np.linalg.norm(moves - want, axis=1)))
    return move + N_MOVES * bool(cmd["beep"])


def _transform(parent: str, child: str, x: float, y: float, yaw: float, when: Any) -> Any:
    """A geometry_msgs/TransformStamped of `child` in `parent` (planar)."""
    from geometry_msgs.msg import TransformStamped

    t = TransformStamped()
    t.header.stamp, t.header.frame_id, t.child_frame_id = when, parent, child
    t.transform.translation.x, t.transform.translation.y = x, y
    q = t.transform.rotation
    q.x, q.y, q.z, q.w = quaternion_of(yaw)
    return t


def smoothness(path: list[tuple[np.ndarray, float]], dt: float) -> dict[str, float]:
    """How smooth a path of (position, heading) per step is: the RMS jerk of its speed
    (third difference of position along the path / dt^3) and its mean turn rate (rad/s)."""
    if len(path) < 2:
        return {"jerk_rms": 0.0, "turn_rate": 0.0}
    pos = np.array([p for p, _ in path])
    heading = np.array([h for _, h in path])
    speed = np.hypot(*np.diff(pos, axis=0).T) / dt
    jerk = np.diff(speed, 2) / dt**2 if len(speed) > 2 else np.zeros(1)
    turns = np.abs(np.remainder(np.diff(heading) + np.pi, 2 * np.pi) - np.pi) / dt
    return {"jerk_rms": float(np.sqrt(np.mean(jerk**2))), "turn_rate": float(turns.mean())}


def _percentiles(seconds: list[float]) -> dict[str, float]:
    ms = np.asarray(seconds) * 1e3
    if not len(ms):
        return {"steps": 0}
    p50, p99 = np.percentile(ms, [50, 99])
    return {"steps": len(ms), "p50": float(p50), "p99": float(p99), "max": float(ms.max())}


def run_sim(args: Any) -> int:
    """Run the cases, then write `args.out` (args: the `elevnav ros-sim` command line)."""
    rospy = import_rospy()
    from geometry_msgs.msg import Pose, PoseArray
    from nav_msgs.msg import Odometry
    from sensor_msgs.msg import LaserScan, PointCloud2
    from std_msgs.msg import String

    from elevnav.ros.node import people_cloud

    _, cfg, _ = load_policy_or_baseline(args.model)
    world = World(cfg)
    door = DoorPose.of(args.door)
    lidar = lidar_for(cfg)
    rospy.init_node("elevnav_sim", anonymous=False, disable_signals=True)
    odom_pub = rospy.Publisher(args.odom_topic, Odometry, queue_size=10)
    if args.sense == "lidar":
        people_pub = rospy.Publisher(args.scan_topic, LaserScan, queue_size=10)
    else:
        people_pub = rospy.Publisher(args.people_topic, PointCloud2, queue_size=10)
    reset_pub = rospy.Publisher("/elevnav/reset", String, queue_size=10, latch=True)
    truth_pub = rospy.Publisher("~people", PoseArray, queue_size=10)
    import tf2_ros

    tf = tf2_ros.TransformBroadcaster()
    mx, my, myaw = lidar.mount
    tf2_ros.StaticTransformBroadcaster().sendTransform(
        _transform("base_link", "laser", mx, my, myaw, rospy.Time(0))
    )
    cond = threading.Condition()
    seen: dict[str, Any] = {"state": None, "decisions": {}}

    def on_state(msg: Any) -> None:
        with cond:
            seen["state"] = msg.data
            cond.notify_all()

    def on_decision(msg: Any) -> None:
        d = json.loads(msg.data)
        with cond:
            seen["decisions"][round(d["stamp"], 6)] = d
            cond.notify_all()

    rospy.Subscriber("/elevnav/state", String, on_state, queue_size=10)
    rospy.Subscriber("/elevnav/decision", String, on_decision, queue_size=100)

    def scan_msg(state: Any, when: Any) -> Any:
        """The simulated lidar's LaserScan of scene 0 of `state` (noise from `rng`)."""
        scan = scan_scenes(
            lidar,
            cfg,
            state.robot_pos,
            state.robot_heading,
            state.human_pos,
            state.human_vel,
            state.human_radius,
            state.mask,
            rng,
        )
        msg = LaserScan()
        msg.header.stamp, msg.header.frame_id = when, "laser"
        msg.angle_min, msg.angle_increment = lidar.angle_min, lidar.angle_increment
        msg.angle_max = lidar.angle_min + lidar.angle_increment * (lidar.beams - 1)
        msg.range_min, msg.range_max = lidar.range_min, lidar.range_max
        msg.ranges = scan.ranges[0].tolist()
        return msg

    def wait(test, what: str, again=None) -> Any:
        """Wait for test() to hold, calling again() (a re-publish) each second meanwhile."""
        for _ in range(max(int(args.timeout), 1)):
            with cond:
                if cond.wait_for(test, timeout=1.0):
                    return test()
            if again is not None:
                again()
        raise RuntimeError(f"no {what} from the node within {args.timeout} s")

    for pub in (odom_pub, people_pub):
        wait(lambda p=pub: p.get_num_connections() > 0, f"subscriber on {pub.resolved_name}")

    results = []
    latency: list[float] = []
    for k, index in enumerate(case_indices(args.humans, args.episodes)):
        name = f"case {index}"
        scenario = episode_scenario(args.seed, "test", index, cfg, args.humans)
        state = world.initial_state(
            [scenario], max(args.humans, 1), [episode_rng(args.seed, "test", index)]
        )
        # The lidar's noise as `evaluate --sense lidar` draws it: from the case's own seed.
        rng = episode_rng(args.seed, "test", index).spawn(1)[0]
        reset_pub.publish(String(data=name))
        wait(lambda n=name: seen["state"] == f"waiting: {n}", f"reset answer for {name}")
        base = 1000.0 + k * (cfg.time_limit + 10.0)
        beeps = 0
        path: list[tuple[np.ndarray, float]] = []
        while True:
            inputs = robot_inputs(state, 0, door, cfg.time_step)
            stamp = base + inputs["stamp"]
            when = rospy.Time.from_sec(stamp)
            if args.sense == "lidar":
                if state.step[0] == 0:  # the robot has watched the open door (as in-process)
                    for earlier in watch_stamps(stamp):
                        people_pub.publish(scan_msg(state, rospy.Time.from_sec(earlier)))
                msg = scan_msg(state, when)
            x, y, yaw = inputs["pose"]
            people_msg = (
                msg if args.sense == "lidar" else people_cloud(inputs["people"], stamp, args.frame)
            )
            odom = Odometry()
            odom.header.stamp, odom.header.frame_id = when, args.frame
            odom.child_frame_id = "base_link"
            odom.pose.pose.position.x, odom.pose.pose.position.y = x, y
            q = odom.pose.pose.orientation
            q.x, q.y, q.z, q.w = quaternion_of(yaw)
            vx, vy = rotate(np.asarray(inputs["velocity"]), -yaw)
            odom.twist.twist.linear.x, odom.twist.twist.linear.y = float(vx), float(vy)

            truth = PoseArray()
            truth.header = odom.header
            for px, py, *_ in inputs["people"]:
                pose = Pose()
                pose.position.x, pose.position.y, pose.orientation.w = px, py, 1.0
                truth.poses.append(pose)
            moved = _transform(args.frame, "base_link", x, y, yaw, when)

            def send(people_msg=people_msg, odom=odom, truth=truth, moved=moved) -> None:
                tf.sendTransform(moved)
                truth_pub.publish(truth)
                people_pub.publish(people_msg)
                odom_pub.publish(odom)

            sent = time.perf_counter()
            send()
            key = round(stamp, 6)
            d = wait(lambda key=key: seen["decisions"].get(key), f"decision at {stamp}", send)
            latency.append(time.perf_counter() - sent)
            if "stop" in d:
                raise RuntimeError(f"the node stopped in {name}: {d['stop']}")
            before = state
            if args.continuous and cfg.kinematics == "unicycle":
                command = np.array([[d["linear"], d["angular"]]])
                state, out = world.step_unicycle(state, command, np.array([bool(d["beep"])]))
            elif args.continuous:
                v_cabin = door.vectors_to_cabin(rotate(np.array([d["vx"], d["vy"]]), yaw))
                state, out = world.step_velocity(state, v_cabin[None], np.array([bool(d["beep"])]))
            else:
                state, out = world.step(state, np.array([action_of(world, d, yaw, door)]))
            path.append((before.robot_pos[0].copy(), float(before.robot_heading[0])))
            beeps += int(out.beeped[0])
            if out.event[0] != RUNNING:
                break
        path.append((state.robot_pos[0].copy(), float(state.robot_heading[0])))
        outcome = {"event": EVENTS[int(out.event[0])], "steps": int(state.step[0]), "beeps": beeps}
        results.append({"index": index, **outcome, **smoothness(path, cfg.time_step)})
        rospy.loginfo(f"elevnav_sim: {name}: {results[-1]['event']}")
    success = sum(r["event"] == "success" for r in results) / max(len(results), 1)
    data = {
        "model": str(args.model),
        "sense": args.sense,
        "seed": args.seed,
        "humans": args.humans,
        "door": list(door),
        "success": success,
        "latency_ms": _percentiles(latency),
        "smoothness": {
            key: float(np.mean([r[key] for r in results])) for key in ("jerk_rms", "turn_rate")
        },
        "cases": results,
    }
    write_text_atomic(Path(args.out), json_text(data, indent=1))
    print(f"{len(results)} cases: success {success:.3f}; wrote {args.out}")
    return 0
