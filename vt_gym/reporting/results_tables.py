"""Markdown tables of the baseline's committed results: Table I, the fidelity figures, the robustness sweep, the
detection report and the learned policies' comparison. Each function reads files under ``root`` (the checkout)."""

from __future__ import annotations

from collections import defaultdict
from pathlib import Path

from vt_gym.evaluation.paper import METRICS, load_table1
from vt_gym.reporting.data import number, read_csv, read_json, short_task
from vt_gym.reporting.fidelity import COMPRESSION_FACTOR, DURATION_TOLERANCE, fidelity

TABLE1_SIM = "baselines/results/table1_sim.csv"
TABLE1_EPISODES = "baselines/results/episodes.csv"
# The bunch on more seeds than Table I's three, with the shipped defaults (issue 26: none unstable in >= 20 episodes)
BUNCH_SEEDS = "baselines/robustness/bunch_seeds/episodes.csv"
# the same seeds at the detach tasks' 1/720 s step, before the bunch stepped at 1/1440 s
BUNCH_SEEDS_COARSE_STEP = "baselines/robustness/bunch_seeds_1_720s/episodes.csv"
BUNCH = "vt_gym/PickGrapeFromBunch-v0"
TABLE1_PAPER = "baselines/table1_paper.csv"
ROBUSTNESS = "baselines/robustness"
DETECTION_SCORES = "baselines/detection_report/scores.csv"
DETECTION_RATIOS = "baselines/detection_report/ratios.csv"
LEARNED = "baselines/learned"
MODELS = "baselines/models"
# Table I on the earlier default gel, per point springs (`vt-gym evaluate --set gel_model=per_point_spring` gives it)
TABLE1_PER_POINT = "baselines/earlier/per_point_spring/table1_sim.csv"
# Table I when the detach tasks' fruits were the coarse 27-node meshes at 1/720 s (the grapes turned 22.5 deg), before
# they were ringed around the grip poles at 1/1440 s; the opt-in variants below were measured against this run
TABLE1_COARSE_FRUITS = "baselines/earlier/coarse_fruit_meshes/table1_sim.csv"
# The Franka Hand's grasp with the converged contact solve, opt-in (docs/robot.md): Table I and the rigid sweep.
FRANKA_GRASP = "baselines/variants/franka_grasp"
TABLE1_FRANKA_GRASP = f"{FRANKA_GRASP}/summary.csv"
# the detach tasks ringed at the coarse meshes' 1/720 s step
TABLE1_GRIP_POLE_RINGS = "baselines/variants/grip_pole_rings/summary.csv"
# the Franka Hand's grasp on the detach tasks' shipped (ringed) fruits
TABLE1_FRANKA_GRASP_RINGED = "baselines/variants/franka_grasp_ringed_fruits/summary.csv"
# the grasp with each narrower command's force from the measured width (grasp_force_from="width"), every Table I
# object on today's defaults otherwise (the bunch's ringed berries are in vt_gym.reporting.bunch_tables)
FRANKA_GRASP_WIDTH = "baselines/variants/franka_grasp_width"
TABLE1_FRANKA_GRASP_WIDTH = f"{FRANKA_GRASP_WIDTH}/summary.csv"
# the shipped move with the converged contact solve (solver_iterations=200): the rigid objects
MOVE_CONVERGED = "baselines/variants/move_converged_solve"
TABLE1_MOVE_CONVERGED = f"{MOVE_CONVERGED}/summary.csv"


def _fixed(value: float, digits: int = 1) -> str:
    """``value`` with ``digits`` decimals, never "-0.0"."""
    text = f"{value:.{digits}f}"
    return text[1:] if text.startswith("-") and float(text) == 0 else text


def _pm(mean: str | float, std: str | float) -> str:
    return f"{_fixed(float(mean))} +- {_fixed(float(std))}"


def experiment_label(experiment: str) -> str:
    return experiment.replace("_", " ").capitalize()


def table1(root: Path) -> str:
    """Table I in simulation next to the paper's: mean +- population std per task, as the paper's."""
    paper = load_table1(root / TABLE1_PAPER)
    lines = ["| task | success | duration [s] sim / paper | % compression sim / paper | # slips sim / paper |",
             "|---|---|---|---|---|"]
    for s in read_csv(root / TABLE1_SIM):
        p = paper[s["env_id"]]
        episodes = int(s["episodes"])
        success = f"{round(float(s['success_rate']) * episodes)}/{episodes}"
        label = experiment_label(s["experiment"])
        subtasks = int(s["subtasks"])
        if subtasks != episodes:
            per = subtasks // episodes
            label += f" (per berry, {episodes} episodes x {per} berries)"
            success += f" ({round(float(s['subtask_success_rate']) * subtasks)}/{subtasks} berries)"
        cells = [f"{_pm(s[f'{k}_mean'], s[f'{k}_std'])} / {_pm(p.mean[k], p.std[k])}" for k in METRICS]
        lines.append(f"| {label} | {success} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def table1_fidelity(root: Path) -> str:
    """The three fidelity figures over the seven objects, with the objects that meet each."""
    f = fidelity(root / TABLE1_SIM, root / TABLE1_PAPER)
    names = {o.experiment: experiment_label(o.experiment).lower() for o in f.objects}

    def which(selected: list[str]) -> str:
        return ", ".join(names[e] for e in selected) or "none"

    missed_durations = [o.experiment for o in f.objects if o.experiment not in f.durations_within]
    return "\n".join([
        "| figure (the seven objects, bunch excluded) | value | objects |",
        "|---|---|---|",
        f"| slips, Spearman rank correlation with the paper | {f.slips_spearman:.2f} | all {f.n} |",
        f"| durations within {DURATION_TOLERANCE:.0%} of the paper's | {len(f.durations_within)}/{f.n} "
        f"| outside: {which(missed_durations)} |",
        f"| compressions within x{COMPRESSION_FACTOR:g} of the paper's | {len(f.compressions_within)}/{f.n} "
        f"| within: {which(f.compressions_within)} |",
    ])


def table1_beside(root: Path, other_path: str, labels: tuple[str, str, str], runs: tuple[str, str] | None,
                  base_path: str = TABLE1_SIM) -> str:
    """Table I of another run beside a base run (the shipped one unless ``base_path``) and the paper: the means per
    task, then each run's three fidelity figures. ``labels``: the columns' short names (other, base, paper);
    ``runs``: the runs' names for the fidelity figures (over the objects both ran), or None for none. Only the tasks
    both runs ran have rows."""
    paper = load_table1(root / TABLE1_PAPER)
    other_rows = {r["env_id"]: r for r in read_csv(root / other_path)}
    names = {"duration_s": "duration [s]", "compression_pct": "% compression", "slips": "# slips"}
    header = " | ".join(f"{n} {' / '.join(labels)}" for n in names.values())
    lines = [f"| task | success {' / '.join(labels[:2])} | {header} |", "|---|---|" + "---|" * len(names)]
    for e in read_csv(root / base_path):
        if e["env_id"] not in other_rows:
            continue
        s, ref = other_rows[e["env_id"]], paper[e["env_id"]]
        success = " / ".join(f"{round(float(r['subtask_success_rate']) * int(r['subtasks']))}/{r['subtasks']}"
                             for r in (s, e))
        cells = [f"{_fixed(float(s[f'{k}_mean']))} / {_fixed(float(e[f'{k}_mean']))} / {_fixed(ref.mean[k])}"
                 for k in names]
        lines.append(f"| {experiment_label(e['experiment'])} | {success} | " + " | ".join(cells) + " |")
    if runs is None:
        return "\n".join(lines)
    lines += ["", "| run | slips' Spearman | durations within 25 % | compressions within x1.5 |", "|---|---|---|---|"]
    for label, path in zip(runs, (other_path, base_path)):
        f = fidelity(root / path, root / TABLE1_PAPER)
        lines.append(f"| {label} | {f.slips_spearman:.2f} | {len(f.durations_within)}/{f.n} "
                     f"| {len(f.compressions_within)}/{f.n} |")
    return "\n".join(lines)


def table1_gel_models(root: Path) -> str:
    """Table I on the earlier per-point gel beside the shipped run (the elastic layer) and the paper."""
    return table1_beside(root, TABLE1_PER_POINT, ("per-point", "elastic", "paper"),
                         ("per_point_spring (earlier)", "elastic_layer (shipped)"))


def table1_franka_grasp(root: Path) -> str:
    """Table I with the Franka Hand's grasp and the converged contact solve (opt-in) beside the run it was measured
    against (the move, on the coarse fruit meshes of the time)."""
    return table1_beside(root, TABLE1_FRANKA_GRASP, ("grasp", "move", "paper"),
                         ("grasp, 200 solver iterations (opt-in)",
                          "move, 30 solver iterations (shipped gripper; coarse fruits)"), TABLE1_COARSE_FRUITS)


def table1_franka_grasp_ringed(root: Path) -> str:
    """The Franka Hand's grasp (opt-in) on the detach tasks' shipped ringed fruits beside the shipped run."""
    return table1_beside(root, TABLE1_FRANKA_GRASP_RINGED, ("grasp", "move", "paper"), None)


def table1_franka_grasp_width(root: Path) -> str:
    """The grasp with its force from the measured width (opt-in) on the seven objects beside the shipped run."""
    return table1_beside(root, TABLE1_FRANKA_GRASP_WIDTH, ("width", "move", "paper"),
                         ("grasp from the width, 200 solver iterations (opt-in)", "move (shipped)"))


def table1_move_converged_solve(root: Path) -> str:
    """The shipped move with the converged contact solve on the rigid objects beside the shipped run: what of the
    grasp's rigid rows the solve changes, not the command."""
    return table1_beside(root, TABLE1_MOVE_CONVERGED, ("200 it.", "30 it.", "paper"), None)


def robustness_franka_grasp_width(root: Path) -> str:
    """The rigid sweep under the grasp with its force from the measured width (opt-in)."""
    return _robustness_table(_robustness_rows(root, ("rigid", "connectors"), FRANKA_GRASP_WIDTH))


def robustness_move_converged_solve(root: Path) -> str:
    """The rigid sweep under the shipped move with the converged contact solve."""
    return _robustness_table(_robustness_rows(root, ("rigid", "connectors"), MOVE_CONVERGED))


def table1_fruit_meshes(root: Path) -> str:
    """The shipped run (the detach tasks' meshes ringed around the grip poles, at 1/1440 s) beside the earlier one on
    the coarse meshes at 1/720 s, and the paper."""
    return table1_beside(root, TABLE1_COARSE_FRUITS, ("coarse at 1/720 s", "ringed at 1/1440 s", "paper"),
                         ("coarse meshes at 1/720 s (earlier)", "ringed at 1/1440 s (shipped)"))


def table1_grip_pole_rings(root: Path) -> str:
    """The detach tasks ringed around the grip poles at the coarse meshes' 1/720 s step beside the coarse run."""
    return table1_beside(root, TABLE1_GRIP_POLE_RINGS, ("ringed at 1/720 s", "coarse at 1/720 s", "paper"), None,
                         TABLE1_COARSE_FRUITS)


def learned_franka_grasp(root: Path) -> str:
    """The shipped models and the paper's controller under the Franka Hand's grasp profile (opt-in)."""
    return learned(root, f"{FRANKA_GRASP}/learned")


def detection_franka_grasp(root: Path) -> str:
    """The detection report's scores on the rigid tasks under the Franka Hand's grasp profile (opt-in)."""
    return detection(root, f"{FRANKA_GRASP}/detection/scores.csv")


def detection_ratios_franka_grasp(root: Path) -> str:
    return detection_ratios(root, f"{FRANKA_GRASP}/detection/ratios.csv")


def robustness_franka_grasp(root: Path) -> str:
    """The rigid sweep under the Franka Hand's grasp and the converged contact solve (opt-in)."""
    return _robustness_table(_robustness_rows(root, ("rigid", "connectors"), FRANKA_GRASP))


def _robustness_rows(root: Path, names: tuple[str, ...], folder: str = ROBUSTNESS) -> list[dict[str, str]]:
    return [r for name in names for r in read_csv(root / folder / f"sweep_{name}.csv")]


def _robustness_table(rows: list[dict[str, str]]) -> str:
    tasks = list(dict.fromkeys(r["env_id"] for r in rows))
    cells: dict[str, dict[str, str]] = defaultdict(dict)
    for r in rows:
        n = int(r["episodes"])
        ok = round(float(r["success_rate"]) * n)
        damaged = round(float(r["damage_rate"]) * n)
        cells[f"{r['parameter']} {r['setting']}"][r["env_id"]] = (
            f"{ok}/{n}" + (f" ({damaged} dmg)" if damaged else "") + f", {float(r['slips_mean']):.1f}")
    lines = ["| variant | " + " | ".join(short_task(t) for t in tasks) + " |", "|---" * (len(tasks) + 1) + "|"]
    for variant, by_task in cells.items():
        lines.append(f"| {variant} | " + " | ".join(by_task.get(t, "-") for t in tasks) + " |")
    return "\n".join(lines)


def robustness_rigid(root: Path) -> str:
    """The rigid objects' sweep (and the connectors' holding force): successes without damage / episodes, slips."""
    return _robustness_table(_robustness_rows(root, ("rigid", "connectors")))


def robustness_fruits(root: Path) -> str:
    return _robustness_table(_robustness_rows(root, ("fruits",)))


def robustness_summary(root: Path) -> str:
    """How many (variant, task) pairs succeed without damage in every episode, and which do not."""
    rows = _robustness_rows(root, ("rigid", "connectors", "fruits"))
    failing = [r for r in rows if float(r["success_rate"]) < 1 or float(r["damage_rate"]) > 0]
    lines = [f"{len(rows) - len(failing)} of the {len(rows)} (variant, task) pairs succeed without damage in every "
             "episode. Not:", ""]
    lines += [f"- {short_task(r['env_id'])}, {r['parameter']} {r['setting']}: "
              f"{round(float(r['success_rate']) * int(r['episodes']))}/{r['episodes']} success, "
              f"{round(float(r['damage_rate']) * int(r['episodes']))} damaged" for r in failing]
    return "\n".join(lines)


def _bunch_end(row: dict[str, str]) -> str:
    """Why a bunch episode ended without picking every berry, as far as its episodes.csv row says."""
    if row["damage_cause"]:
        return row["damage_cause"]
    if row["unstable"] == "True":
        return "unstable"
    if row["truncated"] == "True":
        return "the horizon"
    return (f"ended after {float(row['duration_s']):.0f} s without damage or instability: the task's pipeline "
            "gave up (`info['pipeline_failure']` names the move)")


def _bunch_counts(rows: list[dict[str, str]]) -> dict[str, int]:
    """How many of the bunch's episodes ended each way (episodes.csv's boolean columns)."""
    return {key: sum(r[key] == "True" for r in rows) for key in ("success", "unstable", "damaged", "truncated")}


def bunch_stability(root: Path) -> str:
    """The bunch's episodes of Table I and of the extra seeds: how many picked every berry, went unstable, damaged."""
    rows = [r for r in read_csv(root / TABLE1_EPISODES) if r["env_id"] == BUNCH] + read_csv(root / BUNCH_SEEDS)
    seeds = sorted(int(r["seed"]) for r in rows)
    count = _bunch_counts(rows)
    lines = [f"{len(rows)} episodes (seeds {seeds[0]}-{seeds[-1]}): {count['success']} picked every berry without "
             f"damage, {count['unstable']} went unstable, {count['damaged']} damaged a berry, {count['truncated']} "
             "reached the horizon."]
    failed = [r for r in rows if r["success"] != "True"]
    lines += [f"- seed {r['seed']}: {_bunch_end(r)}" for r in failed]
    return "\n".join(lines)


def _bunch_step(root: Path, episodes_csv: str) -> str:
    """The physics step a bunch run recorded in its config.json (next to its episodes.csv), as "1/N s"."""
    config = read_json(root / Path(episodes_csv).with_name("config.json"))
    step_s = config["tasks"][BUNCH]["physics"]["time_step_s"]
    return f"1/{round(1.0 / step_s)} s"


def bunch_time_step(root: Path) -> str:
    """The extra bunch seeds at the shipped physics step and at the coarser one they ran at before: how each ended."""
    coarse_step, fine_step = _bunch_step(root, BUNCH_SEEDS_COARSE_STEP), _bunch_step(root, BUNCH_SEEDS)
    steps = ((coarse_step, read_csv(root / BUNCH_SEEDS_COARSE_STEP)),
             (f"{fine_step} (default)", read_csv(root / BUNCH_SEEDS)))
    lines = ["| physics step | episodes | picked every berry | unstable | damaged | horizon | simulated s (mean) |",
             "|---|---|---|---|---|---|---|"]
    for name, rows in steps:
        count = _bunch_counts(rows)
        mean_s = sum(float(r["simulated_s"]) for r in rows) / len(rows)
        lines.append(f"| {name} | {len(rows)} | {count['success']} | {count['unstable']} | {count['damaged']} "
                     f"| {count['truncated']} | {mean_s:.1f} |")
    coarse, fine = ({r["seed"]: r for r in rows} for _, rows in steps)
    changed = [seed for seed in sorted(coarse, key=int)
               if seed in fine and _outcome(coarse[seed]) != _outcome(fine[seed])]
    lines += ["", "Seeds whose outcome differs: " + (", ".join(
        f"{seed} ({_outcome(coarse[seed])} at {coarse_step}, {_outcome(fine[seed])} at {fine_step})"
        for seed in changed)
        if changed else "none") + "."]
    return "\n".join(lines)


def _outcome(row: dict[str, str]) -> str:
    return "every berry" if row["success"] == "True" else _bunch_end(row)


def _ratio(text: str) -> str:
    value = number(text)
    return "-" if value is None else f"{value:.2f}"


def _ms_pair(median: str, p90: str) -> str:
    a, b = number(median), number(p90)
    return "-" if a is None or b is None else f"{a:.0f} / {b:.0f}"


def detection(root: Path, scores: str = DETECTION_SCORES) -> str:
    """Per task and detector at the default point: the grasp-level scores against the slip ground truth."""
    lines = ["| task | detector | true slips | TP | FP | missed | precision | recall | F1 "
             "| latency median / p90 [ms] | touch latency median / p90 [ms] | false / missed touches |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in read_csv(root / scores):
        if r["point"] != "default" or "/" not in r["env_id"]:
            continue  # sweep points and pooled rows are in the sweep table
        touches = (f"{r['false_touches']} / {r['missed_touches']} of {r['touch_fingers']}"
                   if r["false_touches"] not in ("", None) else "-")
        lines.append(
            f"| {short_task(r['env_id'])} | {r['detector']} | {r['true_slips']} | {r['tp']} | {r['fp']} "
            f"| {r['misses']} | {_ratio(r['precision'])} | {_ratio(r['recall'])} | {_ratio(r['f1'])} "
            f"| {_ms_pair(r['latency_median_ms'], r['latency_p90_ms'])} "
            f"| {_ms_pair(r['touch_latency_median_ms'], r['touch_latency_p90_ms'])} | {touches} |")
    return "\n".join(lines)


def detection_ratios(root: Path, ratios: str = DETECTION_RATIOS) -> str:
    """Per task: the paper's change ratio while a finger truly slips and while the grasp holds (MANIPULATE frames)."""
    def pair(high: str, p99: str) -> str:
        a, b = number(high), number(p99)
        return "-" if a is None or b is None else f"{a:.3f} / {b:.3f}"

    lines = ["| task | slipping frames | change ratio max / p99, slipping | holding frames "
             "| change ratio max / p99, holding |", "|---|---|---|---|---|"]
    for r in read_csv(root / ratios):
        lines.append(f"| {short_task(r['env_id'])} | {r['slipping_frames']} "
                     f"| {pair(r['slipping_max'], r['slipping_p99'])} | {r['holding_frames']} "
                     f"| {pair(r['holding_max'], r['holding_p99'])} |")
    return "\n".join(lines)


def detection_sweep(root: Path) -> str:
    """The sweep's pooled rows (its tasks together): one axis at a time around the defaults."""
    lines = ["| sweep point | detector | episodes | success | true slips | precision | recall "
             "| latency median / p90 [ms] |", "|---|---|---|---|---|---|---|---|"]
    for r in read_csv(root / DETECTION_SCORES):
        if "/" in r["env_id"]:
            continue
        lines.append(f"| {r['point']} | {r['detector']} | {r['episodes']} | {float(r['success_rate']):.2f} "
                     f"| {r['true_slips']} | {_ratio(r['precision'])} | {_ratio(r['recall'])} "
                     f"| {_ms_pair(r['latency_median_ms'], r['latency_p90_ms'])} |")
    return "\n".join(lines)


def _interval(value: str, low: str, high: str, *, rate: bool) -> str:
    v, lo, hi = float(value), float(low), float(high)
    if rate:
        return f"{100 * v:.0f} % [{100 * lo:.0f}, {100 * hi:.0f}]"
    return f"{v:.2f} [{lo:.2f}, {hi:.2f}]"


LEARNED_METRICS = (("success_rate", True), ("damage_rate", True), ("duration_s", False),
                   ("compression_pct", False), ("slips", False))


def learned(root: Path, folders: str = LEARNED) -> str:
    """Each shipped model next to the paper's controller on the same unseen seeds (baselines/learned/*/)."""
    lines = ["| task | policy | success | damage | duration [s] | % compression | tightenings |",
             "|---|---|---|---|---|---|---|"]
    baseline_rows: dict[str, str] = {}
    model_rows: dict[str, list[str]] = defaultdict(list)
    for folder in sorted((root / folders).iterdir()):
        path = folder / "comparison.csv"
        if not path.is_file():
            continue
        by_task: dict[str, dict[str, dict[str, str]]] = defaultdict(dict)
        for r in read_csv(path):
            by_task[r["task"]][r["metric"]] = r
        for task, metrics in by_task.items():
            for side in ("a", "b"):
                cells = [_interval(metrics[m][f"{side}_value"], metrics[m][f"{side}_ci_low"],
                                   metrics[m][f"{side}_ci_high"], rate=rate) for m, rate in LEARNED_METRICS]
                n = metrics["success_rate"][f"{side}_n"]
                model = f"`ppo_{folder.name}`"
                name = "paper's controller" if side == "a" else model
                row = f"| {short_task(task)} | {name} ({n} seeds) | " + " | ".join(cells) + " |"
                if side == "a":
                    previous = baseline_rows.setdefault(task, row)
                    if previous != row:  # this comparison's baseline run differs from the first one's
                        model_rows[task].append(row.replace("paper's controller", f"paper's controller, vs {model}"))
                else:
                    model_rows[task].append(row)
    for task, row in baseline_rows.items():
        lines.append(row)
        lines += model_rows[task]
    return "\n".join(lines)


def shipped_models(root: Path) -> str:
    """The models in baselines/models/ from their sidecars: what each was trained on and how long it took."""
    lines = ["| model | task | observation | seed | timesteps | wall time [s] | held-out success |",
             "|---|---|---|---|---|---|---|"]
    for path in sorted((root / MODELS).glob("*.json")):
        meta = read_json(path)
        held = meta.get("heldout_evaluation") or {}
        success = (f"{100 * held['success_rate']:.0f} % of {held['episodes']}"
                   if "success_rate" in held and "episodes" in held else "-")
        lines.append(f"| `{path.stem}` | {short_task(meta['env_id'])} | {meta.get('observation', '-')} "
                     f"| {meta['seed']} | {meta['num_timesteps']:,} | {meta['wall_time_s']:.0f} | {success} |")
    return "\n".join(lines)
