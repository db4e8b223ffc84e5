"""The `elevnav` command line (also `python -m elevnav`)."""

from __future__ import annotations

import argparse
import math
import shlex
import sys
import warnings
from collections.abc import Callable
from pathlib import Path

from elevnav.process import keep_freed_memory

__all__ = ["main"]

SEED_MAX = 2**63 - 1


def number(
    kind: type, low: float | None = None, high: float | None = None, above: bool = False
) -> Callable[[str], float | int]:
    """An argparse type: an int or a finite float of `kind` in [low, high] (`above`: > low),
    or an error naming the value and what is allowed (argparse adds the option's name)."""

    def parse(text: str) -> float | int:
        try:
            value = kind(text)
        except ValueError:
            what = "an integer" if kind is int else "a number"
            raise argparse.ArgumentTypeError(f"{text!r} is not {what}") from None
        if kind is float and not math.isfinite(value):
            raise argparse.ArgumentTypeError(f"{text!r} is not a finite number")
        if low is not None and (value < low or (above and value == low)):
            raise argparse.ArgumentTypeError(f"{value} must be {'>' if above else '>='} {low}")
        if high is not None and value > high:
            raise argparse.ArgumentTypeError(f"{value} must be <= {high}")
        return value

    parse.__name__ = "integer" if kind is int else "number"
    return parse


def out_path(text: str) -> str:
    """An argparse type: a non-empty output path."""
    if not text.strip():
        raise argparse.ArgumentTypeError("an output path must not be empty")
    return text


SEED = number(int, 0, SEED_MAX)
COUNT = number(int, 1)
SIZE = number(int, 0, 1000)


def _bench(args: argparse.Namespace) -> int:
    if args.train:
        from elevnav.bench.train import format_train_bench, run_train_bench

        report = run_train_bench(
            seed=args.seed,
            sgd_steps=max(20, 100 * args.repeats),
            episodes=max(16, int(64 * args.min_time / 0.3)),
            threads=args.threads,
        )
        print(format_train_bench(report))
    else:
        from elevnav.bench.world import format_bench, run_bench

        report = run_bench(
            repeats=args.repeats,
            min_time=args.min_time,
            reference=not args.no_reference,
            seed=args.seed,
        )
        print(format_bench(report))
    if args.json:
        from elevnav.io import json_text, write_text_atomic

        write_text_atomic(Path(args.json), json_text(report))
        print(f"wrote {args.json}")
    return 0


def _train(args: argparse.Namespace) -> int:
    from elevnav.config import from_dict, override
    from elevnav.io import read_json
    from elevnav.train import TrainConfig, load_train_config, train

    if args.resume:
        if args.config or any(not s.startswith("rl_episodes=") for s in args.set):
            raise ValueError(
                "--resume continues a run with its own config.json: drop CONFIG "
                "and --set (start a new run to change the config; only "
                "--set rl_episodes=N may extend a run)"
            )
        run = Path(args.resume)
        if not (run / "config.json").is_file():
            raise ValueError(f"{run} is not a run folder (no config.json)")
        data = read_json(run / "config.json", "run config")
        cfg = from_dict(TrainConfig, data, where="config.json")  # it holds every field
        cfg = override(cfg, args.set)
    elif args.config is None:
        raise ValueError("give a CONFIG (a .toml file or a variant name) or --resume RUN")
    else:
        cfg = load_train_config(args.config, args.set)
    given = [args.config] if args.config else ["--resume", args.resume]
    command = shlex.join(["elevnav", "train", *given, *(x for s in args.set for x in ("--set", s))])
    run_dir = train(
        cfg, runs_root=args.runs, resume=args.resume, progress=not args.quiet, command=command
    )
    print(f"run folder: {run_dir}")
    print((run_dir / "summary.json").read_text())
    return 0


def _sweep(args: argparse.Namespace) -> int:
    from elevnav.train.sweep import run_sweep

    try:
        seeds = [int(s) for s in args.seeds.split(",") if s.strip()]
    except ValueError:
        raise ValueError(
            f"--seeds must be integers separated by commas, got {args.seeds!r}"
        ) from None
    out = args.out or f"sweeps/{Path(args.config).stem}"
    doc = run_sweep(
        args.config, seeds, args.set, out, args.address, args.cpus_per_trial, quiet=args.quiet
    )
    from elevnav.train.sweep import sweep_markdown

    print(sweep_markdown(doc))
    print(
        f"wrote {out}/sweep.json, sweep.md and sweep.png (Ray started in "
        f"{doc['ray_start_s']:.1f} s; the sweep took {doc['wall_s']:.0f} s)"
    )
    return 1 if any(t["status"] != "done" for t in doc["trials"]) else 0


def _baseline_world(args: argparse.Namespace, policies: list[str]):
    """The world of `--preset` for baselines; None (each model's own) without it."""
    from elevnav.policies import BASELINES
    from elevnav.world.config import preset

    if args.preset is None:
        return None
    models = [p for p in policies if p not in BASELINES]
    if models:
        raise ValueError(
            f"--preset is for baselines: the model file {models[0]} brings its own world "
            f"(change it with --set)"
        )
    return preset(args.preset)


def _evaluate(args: argparse.Namespace) -> int:
    from elevnav.config import override
    from elevnav.evaluation import decision_rule, evaluate, tables_markdown, write_outputs
    from elevnav.policies import load_policy_or_baseline
    from elevnav.world.scenarios import load_scenarios

    policy, cfg, name = load_policy_or_baseline(
        args.policy, _baseline_world(args, [args.policy]), shield=not args.no_shield
    )
    cfg = override(cfg, args.set)
    humans = args.humans or list(range(cfg.crowd[0], cfg.crowd[1] + 1))
    scenarios = load_scenarios(args.scenarios, cfg) if args.scenarios else None
    if scenarios is not None and (args.humans is not None or args.episodes is not None):
        raise ValueError(
            "--scenarios evaluates the file's cases: drop --humans and --episodes (they "
            "choose the random test cases)"
        )
    episodes = 1000 if args.episodes is None else args.episodes
    if args.humans is not None and len(set(args.humans)) != len(args.humans):
        raise ValueError(f"--humans {args.humans} names a crowd size twice")
    if args.json and args.csv and Path(args.json).resolve() == Path(args.csv).resolve():
        raise ValueError(f"--json and --csv are the same file ({args.json})")
    distributed = args.workers is not None or args.address is not None
    if args.beam is not None and (args.lookahead or 1) == 1:
        raise ValueError("--beam prunes a deeper search: give --lookahead 2 or more with it")
    search = None if args.lookahead is None else (args.lookahead, args.beam)
    # Recorded before `evaluate`, which applies the rule to this very policy (a model_set
    # counted twice otherwise: the file's with the flags', then the flags' again).
    decision = decision_rule(
        policy,
        not args.no_shield,
        search,
        args.lookahead_model,
        args.shield_margin,
        args.model_set,
        args.sense,
        [",".join(c) for c in args.candidate_crowd],
        args.shield_hold,
    )
    results = evaluate(
        args.policy if distributed or args.sense != "truth" or args.candidate_crowd else policy,
        cfg,
        humans,
        episodes,
        args.seed,
        args.num_envs,
        scenarios,
        progress=not args.quiet,
        workers=args.workers,
        address=args.address,
        shield=not args.no_shield,
        search=search,
        lookahead_model=args.lookahead_model,
        shield_margin=args.shield_margin,
        model_set=tuple(args.model_set),
        sense=args.sense,
        split=args.split,
        crowds=tuple(args.candidate_crowd),
        shield_hold=args.shield_hold,
    )
    print(tables_markdown({name: results}))
    outputs = write_outputs(
        name, args.seed, results, cfg, args.json, args.csv, args.policy, decision, args.split
    )
    for path in outputs:
        print(f"wrote {path}")
    return 0


def _detect(args: argparse.Namespace) -> int:
    from elevnav.perception.tracker import scan_tracker
    from elevnav.viz.scans import watch_bag, write_detections

    seen = watch_bag(args.bag, args.topic, tracker=scan_tracker("metric"))
    people = sum(len(s.people) for s in seen) / len(seen)
    tracks = sum(len(s.tracks) for s in seen) / len(seen)
    print(
        f"{len(seen)} scans: {people:.2f} people found and {tracks:.2f} confirmed tracks per scan"
    )
    for path in write_detections(seen, args.out, args.reach, args.frames):
        print(f"wrote {path}")
    return 0


def _ros(args: argparse.Namespace) -> int:
    from elevnav.ros.node import run_node

    return run_node(args, _voice(args, mute=args.mute))


def _ros_sim(args: argparse.Namespace) -> int:
    from elevnav.ros.sim import run_sim

    return run_sim(args)


def _voice(args: argparse.Namespace, mute: bool = False):
    """The clear-path voice of the voice options (`voice_args`)."""
    from elevnav.robot.voice import Voice

    return Voice(
        phrase=args.phrase,
        language=args.language,
        volume=args.volume,
        tone_hz=args.tone,
        mute=mute,
    )


def _say(args: argparse.Namespace) -> int:
    voice = _voice(args)
    if args.wav:
        print(f"wrote {voice.render(args.wav)}")
    else:
        voice.say()
    return 0


def _render(args: argparse.Namespace) -> int:
    from elevnav.config import override
    from elevnav.policies import load_policy_or_baseline
    from elevnav.rollout import run_episodes
    from elevnav.viz.trajectory import animate, draw_cases
    from elevnav.world.dynamics import World
    from elevnav.world.scenarios import load_scenarios

    if len(args.policy) > 2:
        raise ValueError("render draws one policy, or two side by side")
    world = _baseline_world(args, args.policy)
    loaded = [load_policy_or_baseline(p, world) for p in args.policy]
    cfg = override(loaded[0][1], args.set)
    world = World(cfg)
    scenarios = None
    if args.scenario:
        scenarios = load_scenarios(args.scenario, cfg)[args.index : args.index + 1]
        if not scenarios:
            raise ValueError(f"{args.scenario} has no scenario number {args.index}")
    runs = {}
    humans = cfg.crowd[1] if args.humans is None else args.humans
    for policy, _, name in loaded:
        (ep,) = run_episodes(
            world,
            policy,
            [args.seed],
            0,
            "test",
            (humans, humans),
            max(humans, 1),
            1,
            record=True,
            scenarios=scenarios,
        )
        runs[name if name not in runs else f"{name} (2)"] = ep
    out = Path(args.out)
    from elevnav.world.lidar import lidar_for

    lidar = lidar_for(cfg) if args.lidar else None
    print(f"wrote {draw_cases(out.with_suffix('.png'), cfg, runs, lidar)}")
    if not args.no_animation:
        anim = out.with_suffix(".mp4" if args.mp4 else ".gif")
        print(f"wrote {animate(anim, cfg, runs, lidar=lidar)}")
    return 0


def _export(args: argparse.Namespace) -> int:
    from elevnav.deploy.onnx_model import export_onnx

    info = export_onnx(args.model, args.onnx)
    print(
        f"wrote {args.onnx}: {info['network']}, {info['n_actions']} actions, "
        f"{info['kinematics']} robot, inputs robot (B, {len(info['robot_features'])}), "
        f"humans (B, N, {len(info['human_features'])}), mask (B, N)"
    )
    return 0


def _demo(args: argparse.Namespace) -> int:
    from elevnav.demo import run_demo, run_ride

    if args.task == "ride":
        run_ride(args.preset, args.humans, args.seed, args.out, progress=not args.quiet)
        return 0
    run_demo(
        args.model,
        args.against,
        args.episodes,
        args.humans,
        args.seed,
        args.out,
        progress=not args.quiet,
        preset=args.preset,
        lidar=args.lidar,
    )
    return 0


def rule_args(p: argparse.ArgumentParser) -> None:
    """The decision-rule options (`--lookahead`, `--beam`, `--shield-margin`, `--shield-hold`:
    what a model file records, each the file's own where not given; `--candidate-crowd`)."""
    p.add_argument(
        "--lookahead",
        type=number(int, 1, 8),
        metavar="D",
        help="steps a value model searches ahead: 1 (the paper's), 2 (34 times the network "
        "calls; E16 in docs/experiments.md) or more (default: the model file's rule, 1 "
        "where it has none)",
    )
    p.add_argument(
        "--beam",
        type=number(int, 1, 10**6),
        metavar="K",
        help="with --lookahead > 1, search only the K best actions by the one-step score at "
        "each level (E17 in docs/experiments.md; default: every action)",
    )
    p.add_argument(
        "--shield-margin",
        type=number(float, 0),
        metavar="M",
        help="the shield keeps a value model's predicted gap to every person and wall at "
        "least M where any action does (the world's units: metres in the metric world; "
        "default: the model file's rule, 0 where it has none)",
    )
    p.add_argument(
        "--shield-hold",
        action="store_const",
        const=True,
        help="where no action keeps the shield's margin, keep the widest gap any action keeps "
        "(default: the model file's rule; without it, any action predicted not to collide)",
    )
    p.add_argument(
        "--candidate-crowd",
        action="append",
        default=[],
        type=lambda text: tuple(text.split(",")),
        metavar="KEY=VALUE[,KEY=VALUE]",
        help="a further model of the crowd (changes to the model's world, e.g. "
        "human_motion=social-force,robot_visible=true) that a Navigator may predict with: "
        "it predicts with whichever of its own world and these predicted the people's last "
        "steps best (elevnav.robot.Navigator; evaluate then drives one robot at a time)",
    )


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of every subcommand."""
    parser = argparse.ArgumentParser(prog="elevnav", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)
    bench = sub.add_parser("bench", help="measure ORCA, env and lookahead speed against pyrvo")
    bench.add_argument("--json", metavar="OUT", help="also write the figures as JSON")
    bench.add_argument(
        "--repeats", type=number(int, 1, 1000), default=3, help="timed runs per figure (best kept)"
    )
    bench.add_argument(
        "--min-time",
        type=number(float, 0, 600, above=True),
        default=0.3,
        help="seconds per timed run",
    )
    bench.add_argument("--seed", type=SEED, default=0, help="seed of the benchmark scenes")
    bench.add_argument(
        "--no-reference",
        action="store_true",
        help="skip the pyrvo reference loops (pyrvo not installed)",
    )
    bench.add_argument(
        "--train",
        action="store_true",
        help="measure training instead: RL episodes/s, SGD steps/s and GFLOP/s, "
        "decision latency, projected schedule",
    )
    bench.add_argument(
        "--threads",
        type=number(int, 1, 256),
        default=2,
        help="PyTorch/MKL threads of the --train figures (a training run's `threads`)",
    )
    bench.set_defaults(run=_bench)
    tr = sub.add_parser("train", help="train a value policy (imitation from ORCA, then RL)")
    tr.add_argument(
        "config",
        nargs="?",
        help="a .toml config or a shipped one: sarl, sarl-beep, navformer, navformer-beep "
        "(the shipped models' recipes), paper-sarl ... paper-navformer-beep (the paper's "
        "schedule), metric-navformer[-beep], navformer-beep-need, the -robust fine-tunings, cadrl, "
        "the exit task's [metric-]exit-navformer[-beep] and exit-landing-navformer-beep",
    )
    tr.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override a config field (world.FIELD for the world); repeatable",
    )
    tr.add_argument("--runs", default="runs", help="folder that receives the run folder")
    tr.add_argument(
        "--resume",
        metavar="RUN",
        help="continue an interrupted run folder (with --set rl_episodes=N, a finished one)",
    )
    tr.add_argument("--quiet", action="store_true", help="no progress bar")
    tr.set_defaults(run=_train)
    sw = sub.add_parser(
        "sweep", help="train a grid of seeds x settings on Ray (this machine or a cluster)"
    )
    sw.add_argument("config", help="a .toml config or a shipped one, as for train")
    sw.add_argument("--seeds", default="0,1,2", help="training seeds, e.g. 0,1,2 (default)")
    sw.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=V1,V2",
        help="a setting and its values, e.g. sgd_steps_per_episode=10,100; "
        "repeatable (the grid is every combination)",
    )
    sw.add_argument("--out", help="sweep folder (default sweeps/CONFIG)")
    sw.add_argument(
        "--address",
        help="join this Ray cluster (auto or host:port) instead of starting Ray in this process",
    )
    sw.add_argument(
        "--cpus-per-trial",
        type=number(int, 1, 4096),
        default=1,
        help="cores per trial (and its `threads`); default 1: a trial per core",
    )
    sw.add_argument("--quiet", action="store_true", help="no progress lines")
    sw.set_defaults(run=_sweep)
    ev = sub.add_parser("evaluate", help="the paper's metrics of a model file or a baseline")
    ev.add_argument(
        "policy", help="a model file (.zip or exported .onnx) or a baseline: orca, orca-beep"
    )
    ev.add_argument(
        "--humans",
        type=SIZE,
        nargs="+",
        help="crowd sizes (default: each of the world's crowd, 5 6 7 8 in the paper's)",
    )
    ev.add_argument(
        "--episodes",
        type=number(int, 1, 10**7),
        help="test cases per crowd size (default: 1000)",
    )
    ev.add_argument(
        "--preset", choices=["paper", "metric"], help="a baseline's world (default: paper)"
    )
    ev.add_argument("--seed", type=SEED, default=0, help="seed of the test cases")
    ev.add_argument(
        "--split",
        choices=["test", "final"],
        default="test",
        help="the case stream: test (development, where every choice is made) or final "
        "(untouched; experiments/final.py scores each shipped model on it once)",
    )
    ev.add_argument("--scenarios", metavar="FILE", help="evaluate on these scenarios instead")
    ev.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override a world field, e.g. placement=door; repeatable",
    )
    ev.add_argument(
        "--num-envs", type=number(int, 1, 4096), default=32, help="episodes run in parallel"
    )
    ev.add_argument(
        "--no-shield",
        action="store_true",
        help="a model without the safety shield (the paper's policy: it may take "
        "an action its lookahead sees collide)",
    )
    rule_args(ev)
    ev.add_argument(
        "--lookahead-model",
        choices=["exact", "observed", "standing"],
        help="what a value model's lookahead knows of the crowd (default: the model file's "
        "rule, exact where it has none): exact (the simulator's hidden "
        "goals and beep responses, as trained) or observed (only what a robot sees: positions, "
        "velocities, radii; people predicted at their velocity for a step; standing: where "
        "they stand), in the model's own world while --set changes only the simulator",
    )
    ev.add_argument(
        "--model-set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="with --lookahead-model observed, change the world the lookahead predicts (not "
        "the simulator's), e.g. unicycle_step=arc for a robot that predicts its own arcs",
    )
    ev.add_argument(
        "--sense",
        choices=["truth", "lidar", "noisy", "noisy-tracked"],
        default="truth",
        help="how a model knows the people: truth (the simulator's), lidar (a simulated "
        "lidar -> people detector -> tracker -> Navigator with the observed lookahead, one "
        "robot at a time) or noisy (the true people seen with 0.05 m of position noise, "
        "velocities from noisy differences: elevnav.robot.senses)",
    )
    ev.add_argument(
        "--workers",
        type=number(int, 1, 4096),
        metavar="N",
        help="spread the cases over N Ray workers on this machine (the same numbers, bit for bit)",
    )
    ev.add_argument("--address", help="spread the cases over this Ray cluster (auto or host:port)")
    ev.add_argument("--json", type=out_path, metavar="OUT", help="write the results as JSON")
    ev.add_argument("--csv", type=out_path, metavar="OUT", help="write the results as CSV")
    ev.add_argument("--quiet", action="store_true", help="no progress")
    ev.set_defaults(run=_evaluate)
    dt = sub.add_parser("detect", help="find the people in a bag's laser scans (PNG and GIF)")
    dt.add_argument("bag", help="a ROS 1 or ROS 2 bag with sensor_msgs/LaserScan messages")
    dt.add_argument("--topic", help="the LaserScan topic (needed when the bag has several)")
    dt.add_argument(
        "--out", type=out_path, default="detect.png", help="the PNG (a GIF is written beside it)"
    )
    dt.add_argument(
        "--reach",
        type=number(float, 0, above=True),
        default=4.0,
        help="metres drawn around the laser",
    )
    dt.add_argument(
        "--frames", type=number(int, 1, 10000), default=120, help="the GIF's frames at most"
    )
    dt.set_defaults(run=_detect)

    def topics(p: argparse.ArgumentParser) -> None:
        p.add_argument(
            "--door",
            type=number(float),
            nargs=3,
            default=[0.0, 0.0, 1.5707963267948966],
            metavar=("X", "Y", "YAW"),
            help="the door pose in the odom/map frame",
        )
        p.add_argument("--frame", default="odom", help="the frame of odometry and people")
        p.add_argument("--odom-topic", default="/odom")
        p.add_argument("--scan-topic", default="/scan")
        p.add_argument("--people-topic", default="/people")

    def voice_args(p: argparse.ArgumentParser) -> None:
        p.add_argument("--phrase", default="Excuse me, may I come in?")
        p.add_argument("--language", default="en", help="an espeak-ng voice (en, de, en-us+f3)")
        p.add_argument(
            "--volume", type=number(int, 0, 200), default=100, help="espeak-ng amplitude, 0-200"
        )
        p.add_argument(
            "--tone", type=number(float, 20, 20000), default=880.0, help="the tone's pitch (Hz)"
        )

    ro = sub.add_parser(
        "ros", help="run the Navigator as a ROS 1 node (odom + people in, cmd_vel out)"
    )
    ro.add_argument("model", help="a model file (.zip or .onnx)")
    topics(ro)
    ro.add_argument(
        "--people",
        choices=["scan", "cloud"],
        default="scan",
        help="people from a LaserScan (detector + tracker) or a PointCloud2 (x, y, vx, vy, radius)",
    )
    ro.add_argument("--cmd-vel-topic", default="/cmd_vel")
    ro.add_argument(
        "--lockstep",
        action="store_true",
        help="decide once per odometry message with people of the same stamp",
    )
    ro.add_argument(
        "--rate",
        type=number(float, 0, 1000, above=True),
        help="decisions per second (the model's by default)",
    )
    ro.add_argument(
        "--stale",
        type=number(float, 0, above=True),
        default=0.5,
        help="inputs older than this stop it",
    )
    ro.add_argument(
        "--mount",
        type=number(float),
        nargs=3,
        default=[0.0, 0.0, 0.0],
        metavar=("X", "Y", "YAW"),
        help="the laser's pose on the robot",
    )
    ro.add_argument(
        "--linear-accel", type=number(float, 0), default=0.0, help="smoother limit (0: off)"
    )
    ro.add_argument(
        "--angular-accel", type=number(float, 0), default=0.0, help="smoother limit (0: off)"
    )
    rule_args(ro)
    voice_args(ro)
    ro.add_argument("--mute", action="store_true", help="no tone or phrase on a beep")
    ro.set_defaults(run=_ros)
    rs = sub.add_parser("ros-sim", help="elevnav's world as a ROS 1 robot for `elevnav ros`")
    rs.add_argument("model", help="the model file whose world to simulate")
    topics(rs)
    rs.add_argument(
        "--sense",
        choices=["truth", "lidar"],
        default="truth",
        help="publish the true people (PointCloud2) or a simulated LaserScan",
    )
    rs.add_argument(
        "--continuous",
        action="store_true",
        help="drive each command as it comes (a smoothed one too), not the nearest move",
    )
    rs.add_argument("--humans", type=SIZE, default=4)
    rs.add_argument("--episodes", type=COUNT, default=10)
    rs.add_argument("--seed", type=SEED, default=0)
    rs.add_argument(
        "--timeout",
        type=number(float, 0, above=True),
        default=30.0,
        help="seconds to wait for the node",
    )
    rs.add_argument(
        "--out", type=out_path, default="ros-sim.json", help="the cases' outcomes (JSON)"
    )
    rs.set_defaults(run=_ros_sim)
    sy = sub.add_parser("say", help="the clear-path voice: play it, or --wav FILE")
    voice_args(sy)
    sy.add_argument("--wav", help="render to this WAV file instead of playing")
    sy.set_defaults(run=_say)
    rd = sub.add_parser("render", help="draw an episode (PNG) and animate it (GIF or MP4)")
    rd.add_argument("policy", nargs="+", help="one or two model files or baselines")
    rd.add_argument("--seed", type=SEED, default=0, help="the test case to draw")
    rd.add_argument(
        "--preset", choices=["paper", "metric"], help="a baseline's world (default: paper)"
    )
    rd.add_argument(
        "--humans", type=SIZE, help="crowd size of a random case (default: the world's largest)"
    )
    rd.add_argument("--scenario", metavar="FILE", help="draw this scenario file's case instead")
    rd.add_argument("--index", type=number(int, 0), default=0, help="which scenario of the file")
    rd.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override a world field; repeatable",
    )
    rd.add_argument("--out", type=out_path, default="episode", help="output path without suffix")
    rd.add_argument("--mp4", action="store_true", help="animate to MP4 (needs ffmpeg)")
    rd.add_argument("--no-animation", action="store_true", help="only the PNG")
    rd.add_argument(
        "--lidar", action="store_true", help="draw the scan of a lidar on the robot (red dots)"
    )
    rd.set_defaults(run=_render)
    ex = sub.add_parser("export", help="write a model's value network as ONNX (onnxruntime)")
    ex.add_argument("model", help="a model file (.zip)")
    ex.add_argument("--onnx", required=True, metavar="OUT", help="the .onnx file to write")
    ex.set_defaults(run=_export)
    dm = sub.add_parser("demo", help="the shipped navformer-beep beside ORCA, and a beep case")
    dm.add_argument("--model", help="model file (default: the shipped navformer-beep)")
    dm.add_argument(
        "--preset",
        default="paper",
        choices=["paper", "metric"],
        help="whose shipped model: the paper's world, or the metric one's unicycle TurtleBot",
    )
    dm.add_argument(
        "--task",
        default="entry",
        choices=["entry", "ride"],
        help="entry: the model beside --against on test cases, and a beep case; ride: the "
        "shipped models get in, the crowd changes at the floor, they get out",
    )
    dm.add_argument("--against", default="orca", help="policy to compare with")
    dm.add_argument("--episodes", type=COUNT, help="test cases (default: 100)")
    dm.add_argument("--humans", type=SIZE, help="crowd size (default: the world's largest)")
    dm.add_argument("--seed", type=SEED, default=0, help="seed of the test cases")
    dm.add_argument(
        "--out", type=out_path, default="elevnav-demo", help="folder for the figure and animation"
    )
    dm.add_argument("--quiet", action="store_true", help="no progress")
    dm.add_argument("--lidar", action="store_true", help="draw the robot's lidar scan too")
    dm.set_defaults(run=_demo)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Run the command line; returns the exit code."""
    args = build_parser().parse_args(argv)
    keep_freed_memory()
    # Warnings read as the errors do: one line, no source line.
    warnings.formatwarning = lambda message, *_args, **_kw: (
        f"elevnav {args.command}: warning: {message}\n"
    )
    try:
        return args.run(args)
    except (ValueError, ImportError, OSError, RuntimeError) as err:
        print(f"elevnav {args.command}: error: {err}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"\nelevnav {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
