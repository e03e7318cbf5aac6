"""Benchmarks behind ``vt-gym bench``: whole env steps under a policy (env_bench) and DIGIT frames (tactile_bench)."""

from vt_gym.bench.env_bench import EnvBenchRow, bench_env, bench_env_repeated, bench_env_versus, format_env_bench
from vt_gym.bench.tactile_bench import format_bench, run_tactile_bench

__all__ = ["EnvBenchRow", "bench_env", "bench_env_repeated", "bench_env_versus", "format_bench", "format_env_bench",
           "run_tactile_bench"]
