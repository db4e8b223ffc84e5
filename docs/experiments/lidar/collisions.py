"""Why the robot collides through the lidar: each collision of the lidar loop, and what the
robot saw of the person it hit at its last decisions (README, "A lidar and the people in
it": how the move-out was found; run on the commit before it to see the overlaps).

For MODEL at HUMANS people on CASES test cases of SEED (1: a throwaway look), drives the
shipped detector and tracker through a Navigator (`--sense lidar`) and prints, per
collision, the person nearest the robot at the last decision: their true state, the beams
that hit them, the true gap, the nearest track and its error, and the smallest gap the robot
saw to anyone (negative: it saw itself overlapping someone); then, over the last 8 decisions,
beams:track error for that person.

Run: python docs/experiments/lidar/collisions.py models/metric/navformer-beep.zip 4 200 1
"""

from __future__ import annotations

import sys

import numpy as np

from elevnav.evaluation import run_test_cases, summarize
from elevnav.robot import Navigator
from elevnav.robot.senses import LidarSenses
from elevnav.robot.sim import NavigatorPolicy


class Recorder(NavigatorPolicy):
    """A lidar NavigatorPolicy that keeps, per decision, the truth and what it saw."""

    def __init__(self, nav: Navigator):
        super().__init__(nav, LidarSenses(nav.cfg, nav.door))
        self.log: list[dict] = []
        self._seen = np.zeros((0, 5))  # the people the Navigator was last given

    def act(self, world, state, rngs=None):
        if state.step[0] == 0:
            self.log = []
        decision = super().act(world, state, rngs)
        assert isinstance(self.senses, LidarSenses)
        m = state.mask[0]
        self.log.append(
            dict(
                robot=state.robot_pos[0].copy(),
                true=np.c_[state.human_pos[0][m], state.human_vel[0][m], state.human_radius[0][m]],
                seen=self._seen.copy(),
                beams=self.senses.seen(len(m))[m],
            )
        )
        return decision


def main() -> None:
    model, humans, cases, seed = sys.argv[1], int(sys.argv[2]), int(sys.argv[3]), int(sys.argv[4])
    nav = Navigator.load(model)
    policy = Recorder(nav)
    senses = policy.senses
    assert isinstance(senses, LidarSenses)
    people = senses.people

    def seen(state, b, stamp):  # keep what the Navigator is given
        policy._seen = people(state, b, stamp)
        return policy._seen

    senses.people = seen  # type: ignore[method-assign]
    logs: dict[int, tuple] = {}
    eps = run_test_cases(
        policy,
        nav.cfg,
        humans,
        cases,
        seed,
        num_envs=1,
        on_episode=lambda ep: logs.__setitem__(ep.index, (ep, policy.log)),
    )
    r = summarize(humans, eps, nav.cfg)
    print(f"success {r.success:.3f}, collision {r.collision:.3f}")
    rr = nav.cfg.robot_radius
    for index, (ep, log) in logs.items():
        if ep.event != "collision":
            continue
        last = log[-1]
        true, seen_ = last["true"], last["seen"]
        gaps = np.hypot(*(true[:, :2] - last["robot"]).T) - true[:, 4] - rr
        h = int(np.argmin(gaps))
        err = np.hypot(*(seen_[:, :2] - true[h, :2]).T) if len(seen_) else np.array([np.inf])
        saw = np.hypot(*(seen_[:, :2] - last["robot"]).T) - seen_[:, 4] - rr
        print(
            f"case {index}: {ep.steps} steps, {ep.beeps} beeps, cause {ep.cause}; person {h} "
            f"{np.round(true[h], 3).tolist()}, {last['beams'][h]} beams, gap {gaps[h]:.3f}; "
            f"nearest track {err.min():.3f} off; least gap seen {saw.min(initial=np.inf):.3f}"
        )
        history = []
        for step in log[-8:]:
            s = step["seen"]
            e = np.hypot(*(s[:, :2] - step["true"][h, :2]).T).min(initial=np.inf)
            history.append(f"{step['beams'][h]}:{e:.2f}")
        print("   beams:track error, last decisions:", " ".join(history))


if __name__ == "__main__":
    main()
