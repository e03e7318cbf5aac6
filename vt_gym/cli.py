"""The ``vt-gym`` command line: a thin layer over vt_gym's Python API."""

from __future__ import annotations

import argparse
import sys
import warnings
from pathlib import Path
from typing import Any

from vt_gym import cli_digit
from vt_gym.validation.assignments import parse_assignments


def _cmd_bench(args: argparse.Namespace) -> int:
    import cv2

    cv2.setNumThreads(1)  # one core, as the targets are stated
    from vt_gym.reporting.bench_record import load_average

    load_at_start = load_average()
    if args.what == "env":
        import vt_gym
        from vt_gym.bench import bench_env_repeated, bench_env_versus, format_env_bench
        from vt_gym.evaluation.selection import check_env_kwargs, normalize_env_id

        ids = [normalize_env_id(name) for name in args.tasks] if args.tasks else list(vt_gym.ENV_IDS)
        env_kwargs = parse_assignments(args.env_kwarg, "--env-kwarg")
        versus = parse_assignments(args.versus, "--versus")
        for env_id in ids:
            check_env_kwargs(env_id, {**env_kwargs, **versus})
        settings = (False, True) if args.tactile == "both" else (args.tactile == "on",)
        policies = ("explore", "baseline") if args.policy == ["auto"] else tuple(dict.fromkeys(args.policy))
        if "auto" in policies:
            raise SystemExit("vt-gym: error: --policy auto cannot be combined with named policies")
        if "baseline" in policies and True not in settings or policies == ("baseline",) and False in settings:
            raise SystemExit("vt-gym: error: --policy baseline needs --tactile on: the paper's controller detects "
                             "touch and slip in the DIGIT images")
        reference = []
        if args.panda_gym:  # before, between and after the tasks: each task's ratio is to the runs around it
            from vt_gym.bench.panda_gym_reference import add_ratios, bench_panda_gym, format_ratios

            reference.append(bench_panda_gym(args.panda_gym))
        rows = []
        for env_id in ids:
            task_rows = []
            for policy in policies:
                for tactile in settings:
                    if policy == "baseline" and not tactile:
                        continue  # the baseline needs the images; the other policies run without them too
                    if versus:
                        task_rows.extend(bench_env_versus(env_id, tactile=tactile, seconds=args.seconds,
                                                          repeat=args.repeat, policy=policy, env_kwargs=env_kwargs,
                                                          versus_kwargs=versus))
                    else:
                        task_rows.append(bench_env_repeated(env_id, tactile=tactile, seconds=args.seconds,
                                                            repeat=args.repeat, policy=policy, env_kwargs=env_kwargs))
                    print(f"  {env_id} tactile={'on' if tactile else 'off'} policy={policy}: "
                          f"RTF {task_rows[-1].real_time_factor:.1f}", file=sys.stderr)
            if args.panda_gym:
                reference.append(bench_panda_gym(args.panda_gym))
                add_ratios(task_rows, reference[-2:])
            rows.extend(task_rows)
        print(format_env_bench(rows))
        if reference:
            print("\n" + format_ratios(rows, reference))
        workload = {"policies": list(policies), "tasks": list(ids),
                    "tactile": [("on" if t else "off") for t in settings],
                    "simulated_s_per_run": args.seconds, "repeat": args.repeat, "env_kwargs": env_kwargs,
                    "versus_kwargs": versus}
        if reference:
            workload["panda_gym_reference"] = reference
    elif args.what == "vector":
        import vt_gym
        from vt_gym.bench.vector_bench import bench_vector, format_vector_bench

        settings = (False, True) if args.tactile == "both" else (args.tactile == "on",)
        rows = [row for env_id in (args.tasks or ["vt_gym/LiftGlass-v0"]) for tactile in settings
                for row in bench_vector(env_id, n_envs=args.envs, tactile=tactile, kinds=tuple(args.vector_envs),
                                        tactile_size=args.tactile_size or (320, 240))]
        print(format_vector_bench(rows))
        workload = {"policy": "explore", "tasks": args.tasks or ["vt_gym/LiftGlass-v0"], "envs": args.envs,
                    "tactile": [("on" if t else "off") for t in settings], "vector_envs": list(args.vector_envs),
                    "tactile_size": list(args.tactile_size or (320, 240))}
    elif args.what == "detector":
        from vt_gym.bench.detector_bench import bench_detector, format_detector_bench

        rows = [bench_detector()]
        print(format_detector_bench(rows[0]))
        workload = {"detector": "ChangeDetector", "frame": [rows[0].width, rows[0].height], "frames": rows[0].frames}
    elif args.what == "contact":
        from vt_gym.bench.contact_bench import bench_contact
        from vt_gym.reporting.contact_tables import contact_markdown

        rows, workload = bench_contact(args.label, args.tasks, args.seed, parse_assignments(args.env_kwarg,
                                       "--env-kwarg"), out=args.out, note=args.note)
        print(contact_markdown({"rows": rows}))
    elif args.what == "grip":
        from vt_gym.bench.grip_force import bench_grip
        from vt_gym.evaluation.selection import normalize_env_id
        from vt_gym.reporting.grip_tables import grip_markdown

        tasks = [normalize_env_id(name) for name in args.tasks or ["UnplugRoughConnector"]]
        rows, workload = bench_grip(args.label, tasks, args.seed, parse_assignments(args.env_kwarg, "--env-kwarg"),
                                    out=args.out)
        print(grip_markdown({"rows": rows}))
    elif args.what == "drift":
        from vt_gym.bench.held_drift import FRUIT_TASKS, bench_drift
        from vt_gym.evaluation.selection import normalize_env_id
        from vt_gym.reporting.drift_tables import drift_markdown

        tasks = [normalize_env_id(name) for name in args.tasks or FRUIT_TASKS]
        rows, workload = bench_drift(args.label, tasks, args.seed, parse_assignments(args.env_kwarg, "--env-kwarg"),
                                     out=args.out)
        print(drift_markdown({"rows": rows}))
    elif args.what == "fem":
        from vt_gym.bench.fem_profile import FRUIT_TASKS, bench_fem
        from vt_gym.evaluation.selection import normalize_env_id
        from vt_gym.reporting.speed_tables import fem_profile_markdown

        tasks = [normalize_env_id(name) for name in args.tasks or FRUIT_TASKS]
        rows, workload = bench_fem(args.label, tasks, args.seed, parse_assignments(args.env_kwarg, "--env-kwarg"),
                                   out=args.out)
        print(fem_profile_markdown({"rows": rows}))
    elif args.what == "optics":
        from vt_gym.bench.optics_bench import figure, measure
        from vt_gym.reporting.optics_tables import markdown

        args.out = args.out or Path("docs/digit/optics_measurements.json")
        rows = [measure()]
        cv2.imwrite(str(args.out.parent / "optics_figure.png"), figure(args.out.parent))
        print(markdown(rows[0]))
        workload = {"optics": list(rows[0]["models"]), "image": rows[0]["image"],
                    "timing": "optics alone (smoothing, shading, noise), median of 500 frames, best of 5"}
    else:
        from vt_gym.bench.tactile_bench import format_bench, run_tactile_bench

        rows = run_tactile_bench(seconds=args.seconds, repeat=args.repeat)
        print(format_bench(rows))
        workload = {"spheres_wall_s_per_size": args.seconds, "worst_case": "exploring policy, both DIGITs, 300 steps",
                    "worst_case_runs": args.repeat,
                    "tasks": sorted({r["env_id"] for r in rows if "env_id" in r})}
    if args.out is not None:
        from vt_gym.reporting.bench_record import bench_record, write_bench_json

        write_bench_json(args.out, bench_record(args.what, rows, workload, load_at_start=load_at_start,
                                                note=args.note))
        print(f"wrote {args.out}", file=sys.stderr)
    return 0


def _tactile_size(text: str) -> tuple[int, int]:
    try:
        w, h = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected WIDTHxHEIGHT such as 64x48, got {text!r}") from None
    return w, h


def _positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        value = 0
    if value < 1:
        raise argparse.ArgumentTypeError(f"expected a positive whole number, got {text!r}")
    return value


def _cmd_evaluate(args: argparse.Namespace) -> int:
    from vt_gym.evaluation.runner import evaluate

    result = evaluate(
        args.policy,
        args.tasks,
        repetitions=args.repetitions,
        seed=args.seed,
        seeds=args.seeds,
        workers=args.workers,
        backend=args.backend,
        env_kwargs=parse_assignments(args.set),
        policy_kwargs=parse_assignments(args.policy_set, "--policy-set"),
        out_dir=args.out,
        force=args.force,
        make_plots=not args.no_plots,
    )
    print((result.out_dir / "summary.md").read_text())
    print(f"wall time {result.wall_time_s:.1f} s, overall real-time factor {result.real_time_factor:.2f}")
    return 0


def _cmd_sweep(args: argparse.Namespace) -> int:
    from vt_gym.evaluation.sweep import parse_points, sweep

    result = sweep(
        args.tasks,
        parse_points(args.vary or (), args.values or ()),
        seeds=args.seeds,
        repetitions=args.repetitions,
        seed=args.seed,
        policy=args.policy,
        workers=args.workers,
        env_kwargs=parse_assignments(args.set),
        policy_kwargs=parse_assignments(args.policy_set, "--policy-set"),
        out_dir=args.out,
        make_plots=not args.no_plots,
    )
    print((result.out_dir / "sweep.md").read_text())
    print(f"{len(result.ran)} runs made now, the others read back; results in {result.out_dir}")
    return 0


def _cmd_train(args: argparse.Namespace) -> int:
    from vt_gym.evaluation.runner import default_out_dir
    from vt_gym.evaluation.training import train

    out = args.out or default_out_dir(f"train-{args.algo}-{args.task.split('/')[-1]}")
    result = train(
        args.task,
        args.algo,
        args.timesteps,
        out_dir=out,
        n_envs=args.n_envs,
        resume=args.resume,
        force=args.force,
        seed=args.seed,
        tactile_size=args.tactile_size,
        env_kwargs=parse_assignments(args.set),
        hyperparams=parse_assignments(args.hp, "--hp"),
        checkpoint_every=args.checkpoint_every,
        hyperparams_file=args.hyperparams,
        eval_every=args.eval_every,
        eval_episodes=args.eval_episodes,
        torch_threads=args.torch_threads or None,
    )
    print(f"model: {result.model_path} ({result.num_timesteps} timesteps, {result.wall_time_s:.0f} s)")
    return 0


def _cmd_compare(args: argparse.Namespace) -> int:
    from vt_gym.evaluation.comparison import compare
    from vt_gym.evaluation.runner import default_out_dir

    result = compare(
        args.a,
        args.b,
        args.tasks,
        repetitions=args.repetitions,
        seed=args.seed,
        workers=args.workers,
        backend=args.backend,
        env_kwargs=parse_assignments(args.set),
        out_dir=args.out or default_out_dir("compare"),
        force=args.force,
    )
    print((result.out_dir / "comparison.md").read_text())
    return 0


def _cmd_detection_report(args: argparse.Namespace) -> int:
    from vt_gym.evaluation.detection_report import detection_report, parse_sweep

    result = detection_report(
        args.tasks,
        args.seeds,
        detectors=args.detector,
        sweep=parse_sweep(args.sweep),
        sweep_env_ids=args.sweep_tasks,
        sweep_seeds=args.sweep_seeds,
        env_kwargs=parse_assignments(args.set),
        out_dir=args.out,
        force=args.force,
        workers=args.workers,
        make_plots=not args.no_plots,
    )
    print((result.out_dir / "report.md").read_text())
    return 0


def _cmd_tactile_strip(args: argparse.Namespace) -> int:
    from vt_gym.evaluation.strip import record_tactile_strip

    result = record_tactile_strip(
        args.task,
        args.out,
        policy=args.policy,
        seed=args.seed,
        env_kwargs=parse_assignments(args.set),
        video=args.video,
        force=args.force,
    )
    print(f"strip: {result.png}" + (f", video: {result.video}" if result.video else ""))
    return 0


def _cmd_warmup(args: argparse.Namespace) -> int:
    from vt_gym.bench.warmup import warm_up

    print(f"compiled kernels cached ({warm_up():.1f} s of CPU)", file=sys.stderr)
    return 0


def _cmd_docs(args: argparse.Namespace) -> int:
    from vt_gym.reporting.blocks import check, default_root, update

    root = args.root or default_root()
    if args.check:
        diffs = check(root)
        for d in diffs:
            print(f"{d.path}: block '{d.name}' {d.reason}", file=sys.stderr)
        if diffs:
            print(f"{len(diffs)} generated block(s) differ: run `vt-gym docs` to regenerate", file=sys.stderr)
        return 1 if diffs else 0
    for path in update(root):
        print(f"updated {path}", file=sys.stderr)
    return 0


def _add_run_options(p: argparse.ArgumentParser) -> None:
    """Options shared by evaluate and compare."""
    p.add_argument("--tasks", nargs="+",
                   help="env ids or short names (default: the seven Table I tasks and PickGrapeFromBunch)")
    p.add_argument("--repetitions", type=int, default=3, help="episodes per task (seeds seed, seed+1, ...)")
    p.add_argument("--seed", type=int, default=0, help="first episode seed")
    p.add_argument("--workers", type=int, help="worker processes (default: all cores; 0 = this process)")
    p.add_argument("--backend", choices=["local", "ray"], default="local", help="local process pool or Ray tasks")
    p.add_argument("--force", action="store_true", help="reuse an existing, non-empty results folder")
    _add_set(p)


def _add_set(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--set",
        action="append",
        metavar="KEY=VALUE",
        help="env parameter for every gym.make (repeatable), e.g. tactile_width=64 or max_episode_steps=600",
    )


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="vt-gym", description=__doc__)
    parser.add_argument("--debug", action="store_true", help="show the full traceback of an input error")
    sub = parser.add_subparsers(dest="command", required=True)

    bench = sub.add_parser("bench", help="measure speed: 'env' (physics + control), 'tactile' (DIGIT renderer), "
                                         "'detector' (the paper's change detector), 'vector' (parallel envs); "
                                         "'contact': force against image on every object (issue 25); "
                                         "'grip': how hard the gripper squeezes; 'drift': how a held fruit creeps; "
                                         "'fem': where an FEM task's physics step goes (Bullet's own timers); "
                                         "'optics': saturation, ridge contrast and ms per frame of each optics model, "
                                         "and the figure beside TACTO's frames")
    bench.add_argument("what", choices=["env", "tactile", "detector", "vector", "contact", "grip", "drift", "fem",
                                          "optics"])
    bench.add_argument("--tasks", nargs="*", help="env ids or short names (default: all registered; grip bench: the "
                       "rough connector; drift and fem bench: the three fruits)")
    bench.add_argument(
        "--seconds", type=float, default=20.0, help="simulated seconds per env (wall seconds for tactile)"
    )
    bench.add_argument("--tactile", choices=["on", "off", "both"], default="both", help="env bench: render the DIGITs?")
    bench.add_argument("--repeat", type=_positive_int, default=1,
                       help="env and tactile bench: runs per task; the median is reported with the spread")
    bench.add_argument("--policy", nargs="+", choices=["auto", "explore", "baseline", "scripted"], default=["auto"],
                       help="env bench: who drives the episodes (one or more); auto = the exploring policy with the "
                            "DIGITs on and off and the paper's baseline with them on (it needs their images)")
    bench.add_argument("--panda-gym", metavar="PYTHON",
                       help="env bench: also time panda-gym's PandaPickAndPlace-v3 under random actions (before, "
                            "between and after the tasks) in this interpreter, which has panda-gym installed, and "
                            "report each row's steps/s as a ratio to the runs just before and after its task (issue "
                            "25's speed target)")
    bench.add_argument("--envs", type=_positive_int, default=2, help="vector bench: envs in parallel (>= 2)")
    kinds = ["AsyncVectorEnv", "SubprocVecEnv", "HybridVecEnv"]  # vt_gym.bench.vector_bench.VECTOR_KINDS
    bench.add_argument("--vector-envs", nargs="+", choices=kinds, default=kinds,
                       help="vector bench: which vector envs to compare with one env")
    bench.add_argument("--tactile-size", type=_tactile_size, metavar="WxH",
                       help="vector bench: DIGIT image size (default 320x240; training's default is 64x48)")
    bench.add_argument("--out", type=Path, metavar="FILE.json",
                       help="also write the rows with the machine, workload, command line and date as JSON")
    bench.add_argument("--seed", type=int, default=0, help="contact, grip, drift and fem bench: the episodes' seed")
    bench.add_argument("--env-kwarg", action="append", metavar="KEY=VALUE", help="env, contact, grip, "
                       "drift and fem bench: an env kwarg of the configuration measured (repeatable)")
    bench.add_argument("--versus", action="append", metavar="KEY=VALUE", help="env bench: also time each row "
                       "with this kwarg added, in turn with the row's own configuration run by run (repeatable)")
    bench.add_argument("--label", default="shipped", help="contact, grip, drift and fem bench: "
                       "the configuration's name in --out (replaces a configuration of that name, else is appended)")
    bench.add_argument("--note", help="with --out: what else ran on the machine, e.g. 'other processes running'")
    bench.set_defaults(func=_cmd_bench)

    ev = sub.add_parser("evaluate",
                        help="run a policy on the Table I tasks and the grape bunch; write results next to the paper's")
    ev.add_argument("--policy", default="baseline", help="baseline | scripted | PATH.zip (SB3) | module:attr")
    _add_run_options(ev)
    ev.add_argument("--seeds", type=int, nargs="+", help="explicit episode seeds (overrides --seed/--repetitions)")
    ev.add_argument("--out", type=Path, help="results folder (default results/evaluate-<timestamp>)")
    ev.add_argument("--policy-set", action="append", metavar="KEY=VALUE", help="policy parameter, e.g. tau_d_ini=0.02")
    ev.add_argument("--no-plots", action="store_true", help="skip the PNG plots and tactile strips")
    ev.set_defaults(func=_cmd_evaluate)

    sw = sub.add_parser("sweep", help="robustness study: vary one task parameter at a time, evaluate at each value "
                                      "(resumable: rerun the same command to finish it)")
    sw.add_argument("--vary", nargs="+", metavar="NAME=F1,F2,...",
                    help="factors on each task's own value, e.g. friction=0.7,1.0,1.3")
    sw.add_argument("--values", nargs="+", metavar="NAME=V1,V2,...",
                    help="absolute values, e.g. tactile_noise_std=3,7,12")
    sw.add_argument("--policy", default="baseline", help="baseline | scripted | PATH.zip (SB3) | module:attr")
    sw.add_argument("--tasks", nargs="+", help="env ids or short names (default: the Table I tasks and the bunch)")
    sw.add_argument("--repetitions", type=int, default=2, help="episodes per task and value (seeds seed, seed+1)")
    sw.add_argument("--seed", type=int, default=100, help="first seed (default 100: seeds no test uses)")
    sw.add_argument("--seeds", type=int, nargs="+", help="explicit seeds (overrides --seed/--repetitions)")
    sw.add_argument("--workers", type=int, help="worker processes (default: all cores; 0 = this process)")
    sw.add_argument("--out", type=Path, help="sweep folder (default results/sweep-<timestamp>); the same folder "
                                             "resumes the same sweep")
    sw.add_argument("--policy-set", action="append", metavar="KEY=VALUE", help="policy parameter")
    sw.add_argument("--no-plots", action="store_true", help="skip sweep.png")
    _add_set(sw)
    sw.set_defaults(func=_cmd_sweep)

    tr = sub.add_parser("train", help="train an SB3 agent (MultiInputPolicy) on one task")
    tr.add_argument("--task", required=True, help="env id or short name, e.g. LiftGlass")
    tr.add_argument("--algo", choices=["ppo", "sac"], default="ppo")
    tr.add_argument("--timesteps", type=int, help="total timesteps (default: n_timesteps of baselines/sb3/<algo>.yml)")
    tr.add_argument("--out", type=Path, help="output folder (default results/train-<algo>-<task>-<timestamp>)")
    tr.add_argument("--resume", action="store_true", help="continue from the latest checkpoint in --out")
    tr.add_argument("--force", action="store_true", help="overwrite an existing training folder")
    tr.add_argument("--n-envs", type=int, help="parallel envs (default from the yml; 1 = DummyVecEnv)")
    tr.add_argument("--seed", type=int, default=0)
    tr.add_argument("--tactile-size", type=_tactile_size, default=(64, 48), metavar="WxH", help="default 64x48")
    tr.add_argument("--hp", action="append", metavar="KEY=VALUE", help="hyperparameter override, e.g. n_steps=256")
    tr.add_argument("--checkpoint-every", type=int, help="timesteps between checkpoints (default: a tenth)")
    tr.add_argument("--hyperparams", type=Path, metavar="FILE",
                    help="RL Zoo hyperparameter file (default baselines/sb3/<algo>.yml)")
    tr.add_argument("--eval-every", type=int, help="timesteps between learning-curve evaluations on held-out seeds "
                                                   "(default: a tenth of the run; 0: none)")
    tr.add_argument("--eval-episodes", type=int, default=10, help="episodes per evaluation (default 10)")
    tr.add_argument("--torch-threads", type=int, default=1,
                    help="torch threads in the training process (default 1; 0: torch's default, one per core)")
    _add_set(tr)
    tr.set_defaults(func=_cmd_train)

    cmp = sub.add_parser("compare", help="two policies on identical tasks and seeds, with 95%% intervals")
    cmp.add_argument("--a", default="baseline", help="policy A (baseline | scripted | PATH.zip | module:attr)")
    cmp.add_argument("--b", required=True, help="policy B")
    cmp.add_argument("--out", type=Path, help="output folder (default results/compare-<timestamp>)")
    _add_run_options(cmp)
    cmp.set_defaults(func=_cmd_compare)

    dr = sub.add_parser("detection-report",
                        help="the paper's touch/slip detector (and plug-ins) against the simulator's slip ground truth")
    dr.add_argument("--tasks", nargs="+", help="env ids or short names (default: the seven Table I tasks)")
    dr.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2], help="episode seeds per task (default 0 1 2)")
    dr.add_argument("--detector", nargs="+", default=["flow"], metavar="NAME",
                    help="plug-in detectors run alongside: flow | module:attr | none (default: flow); the paper's own "
                         "is always scored")
    dr.add_argument("--sweep", nargs="+", metavar="AXIS=V1,V2",
                    help="one axis at a time around the defaults: tau_d_ini=0.005,0.02 noise=3.5,14 "
                         "resolution=160x120 (default: tau_d_ini=0.005,0.01,0.02,0.04 noise=3.5,7,14 "
                         "resolution=160x120,320x240); 'none' for no sweep")
    dr.add_argument("--sweep-tasks", nargs="+", metavar="TASK",
                    help="the sweep's tasks (default: rough and smooth connector, egg, black grape)")
    dr.add_argument("--sweep-seeds", type=int, nargs="+", metavar="SEED", help="the sweep's seeds (default: the first)")
    dr.add_argument("--out", type=Path, help="report folder (default results/detection-report-<timestamp>)")
    dr.add_argument("--workers", type=int, help="worker processes (default: all cores; 0 = this process)")
    dr.add_argument("--force", action="store_true", help="reuse an existing, non-empty report folder")
    dr.add_argument("--no-plots", action="store_true", help="skip the PNG plots")
    _add_set(dr)
    dr.set_defaults(func=_cmd_detection_report)

    st = sub.add_parser("tactile-strip", help="one baseline episode: left-sensor key frames as a PNG (and a video)")
    st.add_argument("--task", required=True, help="env id or short name")
    st.add_argument("--out", type=Path, required=True, help="PNG path")
    st.add_argument("--video", type=Path, help="also stream every frame to this .mp4/.avi")
    st.add_argument("--policy", default="baseline")
    st.add_argument("--seed", type=int, default=0)
    st.add_argument("--force", action="store_true", help="overwrite existing files")
    _add_set(st)
    st.set_defaults(func=_cmd_tactile_strip)

    dc = sub.add_parser("docs", help="regenerate the docs' tables from the committed data (README.md, docs/)")
    dc.add_argument("--check", action="store_true", help="only list the generated blocks that differ (exit 1 if any)")
    dc.add_argument("--root", type=Path, help="the checkout (default: the one vt_gym is imported from)")
    dc.set_defaults(func=_cmd_docs)
    wu = sub.add_parser("warmup", help="compile the numba kernels into their on-disk cache (about 20 s once; make "
                                       "runs it after installing), so that no episode pays for it")
    wu.set_defaults(func=_cmd_warmup)
    cli_digit.add_parser(sub)
    return parser


def _one_line_warning(message: Warning | str, *_: Any, **__: Any) -> str:
    return f"warning: {message}\n"


def main(argv: list[str] | None = None) -> int:
    previous, warnings.formatwarning = warnings.formatwarning, _one_line_warning  # the message, not our source line
    try:
        return _main(argv)
    finally:
        warnings.formatwarning = previous


def _main(argv: list[str] | None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except (ValueError, FileExistsError, FileNotFoundError, ImportError) as exc:  # bad input: message, no trace
        if args.debug:
            raise
        parser.exit(2, f"vt-gym {args.command}: error: {exc}\n")


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
