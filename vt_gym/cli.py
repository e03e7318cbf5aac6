"""The ``vt-gym`` command line: a thin layer over vt_gym's Python API."""

from __future__ import annotations

import argparse
import sys


def _cmd_bench(args: argparse.Namespace) -> int:
    import cv2

    cv2.setNumThreads(1)  # one core, as the targets are stated
    if args.what == "env":
        import vt_gym
        from vt_gym.bench import bench_env, format_env_bench

        ids = args.tasks or vt_gym.ENV_IDS
        rows = []
        for env_id in ids:
            for tactile in (False, True) if args.tactile == "both" else (args.tactile == "on",):
                rows.append(bench_env(env_id, tactile=tactile, seconds=args.seconds))
                print(
                    f"  {env_id} tactile={'on' if tactile else 'off'}: RTF {rows[-1].real_time_factor:.1f}",
                    file=sys.stderr,
                )
        print(format_env_bench(rows))
    else:
        from vt_gym.tactile.bench import format_bench, run_tactile_bench

        print(format_bench(run_tactile_bench(seconds=args.seconds)))
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="vt-gym", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)

    bench = sub.add_parser("bench", help="measure speed: 'env' (physics + control) or 'tactile' (DIGIT renderer)")
    bench.add_argument("what", choices=["env", "tactile"])
    bench.add_argument("--tasks", nargs="*", help="env ids (default: all registered)")
    bench.add_argument(
        "--seconds", type=float, default=20.0, help="simulated seconds per env (wall seconds for tactile)"
    )
    bench.add_argument("--tactile", choices=["on", "off", "both"], default="both", help="env bench: render the DIGITs?")
    bench.set_defaults(func=_cmd_bench)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    return int(args.func(args) or 0)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
