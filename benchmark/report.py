"""Report of a grid (benchmark/grids/<name>.py): tables and curves in the paper's layout, from the runs' logs.

    python benchmark/report.py cpu                  # after `python benchmark/run.py cpu` (which calls it)
    python benchmark/report.py cpu --update-readme  # also rewrite the README's block for this study

Writes benchmark/results/<study>/:
  runs/<run_id>/{final.json, eval.csv, sps.csv}   the compact logs of every finished run (committed; the raw
                                                   runs/ folders are not), so the report can be rebuilt anywhere
  table.md       final performance, mean ± std over seeds, per method × task, the paper's number beside ours,
                 the step budgets stated
  normalized.md  expert-normalised scores (random policy = 0, the demonstrations' expert = 1) per task, and the
                 interquartile mean over all runs and tasks with a 95 % stratified-bootstrap confidence interval
  ranking.md     per task, the paper's methods ranked here and in the paper, the best's 95 % interval and who
                 reaches it
  improvement.md the probability that a run of fa-opd ends above a run of each other method (rliable's), with a
                 95 % stratified-bootstrap confidence interval
  runs.md        every run: final score, median SPS, wall-clock
  curves_<task>.png   evaluation return or success vs env steps, mean over seeds with a ± std band
  report.md      all of the above tables, with the command that made them
"""

import argparse
import csv
import json
import os
import sys

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
REPO = os.path.dirname(HERE)
sys.path.insert(0, HERE)
sys.path.insert(0, REPO)  # faopd_envs, for the random-policy scores of its tasks
from grid import expand, load_grid, run_state, write_file  # noqa: E402

# Paper's main table: final success rate or return, and the reference step budgets.
PAPER = {
    "DRAIL": {"Ant-goal": 0.7142, "Maze2d": 0.7780, "Hand-rotate": 0.7775, "Fetch-pick": 0.7052, "Hopper": 3182.60, "Walker2d": 3122.69},
    "GAIL": {"Ant-goal": 0.6465, "Maze2d": 0.6902, "Hand-rotate": 0.9317, "Fetch-pick": 0.2798, "Hopper": 2921.73, "Walker2d": 1698.25},
    "WAIL": {"Ant-goal": 0.6127, "Maze2d": 0.2978, "Hand-rotate": 0.2370, "Fetch-pick": 0.0000, "Hopper": 2609.28, "Walker2d": 1729.20},
    "VAIL": {"Ant-goal": 0.7662, "Maze2d": 0.6360, "Hand-rotate": 0.5694, "Fetch-pick": 0.8539, "Hopper": 2878.04, "Walker2d": 1156.52},
    "AIRL": {"Ant-goal": 0.5467, "Maze2d": 0.8239, "Hand-rotate": 0.4595, "Fetch-pick": 0.0000, "Hopper": 7.86, "Walker2d": -5.27},
    "DP": {"Ant-goal": 0.8212, "Maze2d": 0.5618, "Hand-rotate": 0.9068, "Fetch-pick": 0.8298, "Hopper": 1433.21, "Walker2d": 2204.41},
    "FP": {"Ant-goal": 0.8334, "Maze2d": 0.5420, "Hand-rotate": 0.9032, "Fetch-pick": 0.5460, "Hopper": 1950.41, "Walker2d": 2384.81},
    "FA-OPD": {"Ant-goal": 0.8225, "Maze2d": 0.8731, "Hand-rotate": 0.9794, "Fetch-pick": 0.9984, "Hopper": 3358.95, "Walker2d": 4164.24},
}
# The flow-matching policy heads (fm_heads): the paper's controlled policy-head comparison on Maze2d, every head on
# FA-OPD's learned reward (its Table "irlreward"); the true-reward runs have no number there (only curves).
FM_HEADS = {"FM-A2C": 0.0950, "FM-PPO": 0.1250, "FPO": 0.0533, "FM-PPO-AD": 0.1611}
PAPER.update({head: {"Maze2d": value} for head, value in FM_HEADS.items()})
PAPER_BUDGET = {"Ant-goal": 5e6, "Maze2d": 5e6, "Hand-rotate": 3e6, "Fetch-pick": 10e6, "Hopper": 25e6, "Walker2d": 8e6}
SUCCESS_TASKS = ("Ant-goal", "Maze2d", "Hand-rotate", "Fetch-pick")


def paper_task(env_id):
    """Paper column of an env id: Hopper-v5 → Hopper, faopd_envs:FetchPick-v0 → Fetch-pick, …"""
    name = env_id.split(":")[-1].split("-v")[0].lower().replace("_", "").replace("-", "")
    for task in PAPER_BUDGET:
        key = task.lower().replace("-", "")
        if name.startswith(key) or key.startswith(name) or (key == "fetchpick" and "pick" in name) \
                or (key == "handrotate" and ("rotate" in name or "block" in name)) \
                or (key == "maze2d" and "maze" in name) or (key == "antgoal" and name.startswith("ant")):
            return task
    return None


def paper_method(algorithm):
    """The paper's row for a grid's algorithm name (`fm-ppo_fa-opd` → FM-PPO); an FM head has one only on FA-OPD's
    learned reward."""
    base, _, reward = algorithm.partition("_")
    base = base.upper()
    if base in FM_HEADS and reward != "fa-opd":
        return None
    return base if base in PAPER else None


def metric_of(env_id):
    """'success_rate' for the goal tasks (paper reports success), 'return_mean' for locomotion."""
    return "success_rate" if paper_task(env_id) in SUCCESS_TASKS else "return_mean"


def read_sps(run_dir):
    """(step, SPS) pairs of charts/SPS from the run's tensorboard file."""
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    acc = EventAccumulator(run_dir, size_guidance={"scalars": 0})
    acc.Reload()
    if "charts/SPS" not in acc.Tags()["scalars"]:
        return []
    return [(e.step, e.value) for e in acc.Scalars("charts/SPS")]


def load_record(run_copy):
    final = json.load(open(os.path.join(run_copy, "final.json")))
    for key in ("return_mean", "success_rate"):
        if not isinstance(final.get(key), (int, float)):
            raise ValueError(f"final.json's {key} is {final.get(key)!r}, not a number")
    rows = list(csv.DictReader(open(os.path.join(run_copy, "eval.csv"))))
    final["curve"] = [(int(r["global_step"]), float(r["return_mean"])) for r in rows]
    sps_path = os.path.join(run_copy, "sps.csv")
    final["sps_median"] = float(np.median([float(r["sps"]) for r in csv.DictReader(open(sps_path))])) \
        if os.path.exists(sps_path) else float("nan")
    return final


def collect(runs, workdir, out_dir):
    """One record per finished run: copy its compact logs from runs/ (if present) into out_dir/runs/<id>/,
    then read the copy. Runs copied before (committed) count too, so raw runs are not needed to rebuild."""
    records = []
    for run in runs:
        dest = os.path.join(out_dir, "runs", run.run_id)
        state, folder = run_state(run, workdir)
        if state == "finished":
            os.makedirs(dest, exist_ok=True)
            for name in ("eval.csv", "final.json"):  # final.json last: it marks the compact logs complete
                write_file(os.path.join(dest, name), open(os.path.join(folder, name), "rb").read())
            has_events = any(f.startswith("events") for f in os.listdir(folder))
            sps = read_sps(folder) if has_events else []
            if has_events:  # the run's training diagnostics, medians over its iterations (diagnostics.py)
                from diagnostics import summarize

                write_file(os.path.join(dest, "diagnostics.json"), json.dumps(summarize(folder), indent=1))
            if sps:
                write_file(os.path.join(dest, "sps.csv"),
                           "global_step,sps\n" + "".join(f"{s},{v:.1f}\n" for s, v in sps))
        if os.path.exists(os.path.join(dest, "final.json")):
            try:
                record = load_record(dest)
                record["curve_metric"] = read_curve(dest, metric_of(run.task))
            except (ValueError, KeyError, IndexError, TypeError) as e:  # a truncated or hand-edited file
                sys.exit(f"error: the compact logs in {dest} are unreadable ({type(e).__name__}: {e}); restore them "
                         f"(`git checkout -- '{dest}'`) or delete that folder and its run's folder in runs/ to redo it")
            record.update(run_id=run.run_id, algorithm=run.algorithm, task=run.task)
            records.append(record)
    return records


def read_curve(run_copy, metric):
    rows = list(csv.DictReader(open(os.path.join(run_copy, "eval.csv"))))
    step_key = "global_step" if "global_step" in rows[0] else "gradient_step"
    return [(int(r[step_key]), float(r[metric])) for r in rows]


def final_score(record):
    return record[metric_of(record["task"])]


def fmt(value, metric):
    return f"{value:.3f}" if metric == "success_rate" else f"{value:.1f}"


def budget_of(rs):
    r = rs[0]
    return f"{r['gradient_steps']:,} gradient steps" if "gradient_steps" in r else f"{r['global_step']:,} env steps"


def main_table(records, grid):
    tasks = list(dict.fromkeys(r["task"] for r in records))
    algorithms = [a for a in dict.fromkeys(r["algorithm"] for r in records)]
    def ours(task):  # the online runs' env steps as a share of the paper's budget for the task
        steps = [r["global_step"] for r in records if r["task"] == task and "gradient_steps" not in r]
        paper_steps = PAPER_BUDGET.get(paper_task(task))
        return f"ours, {100 * max(steps) / paper_steps:.3g} % of the paper's env steps" if steps and paper_steps else "ours"

    header = "| method | " + " | ".join(
        f"{t} ({ours(t)}) | {paper_task(t) or t} (paper, {PAPER_BUDGET.get(paper_task(t), 0) / 1e6:.0f}M steps)"
        for t in tasks) + " |"
    lines = [header, "|---|" + "---|---|" * len(tasks)]
    for algo in algorithms:
        cells = []
        for task in tasks:
            rs = [r for r in records if r["algorithm"] == algo and r["task"] == task]
            metric = metric_of(task)
            if rs:
                scores = np.array([final_score(r) for r in rs])
                cells.append(f"{fmt(scores.mean(), metric)} ± {fmt(scores.std(), metric)} "
                             f"({seeds(rs)}, {budget_of(rs)})")
            else:
                cells.append("–")
            paper = PAPER.get(paper_method(algo) or "", {}).get(paper_task(task) or "")
            cells.append("–" if paper is None else fmt(paper, metric))
        lines.append(f"| {algo} | " + " | ".join(cells) + " |")
    episodes = {}  # per task: the final evaluation's episode count(s)
    for r in records:
        episodes.setdefault(r["task"], set()).add(r.get("episodes", "?"))
    counts = {task: " or ".join(sorted(map(str, n))) for task, n in episodes.items()}
    per_run = (next(iter(counts.values())) if len(set(counts.values())) == 1
               else "; ".join(f"{task} {count}" for task, count in counts.items()))
    note = ("\nOurs: final evaluation (deterministic mean action, separate episodes, "
            f"{per_run} per run), mean ± std over seeds. Paper: its main table, at the paper's budgets "
            "(stated in the header), not at ours" + (
                "; the flow-matching heads: its controlled policy-head comparison on Maze2d, all on FA-OPD's learned "
                "reward, at a budget it does not state" if any(paper_method(a) in FM_HEADS for a in algorithms)
                else "") + ".\n")
    return "\n".join(lines) + "\n" + note


def reference_scores(tasks, cache_path, episodes=10):
    """(random, expert) score per task: the expert's from the shipped demonstration metadata, the random
    policy's measured here (uniform actions, `episodes` episodes) and cached."""
    try:
        cache = json.load(open(cache_path)) if os.path.exists(cache_path) else {}
    except ValueError:  # damaged by hand: it is only a cache, measured again
        print(f"note: {cache_path} is unreadable; the random policies' scores are measured again", file=sys.stderr)
        cache = {}
    for task in tasks:
        if task in cache:
            continue
        demo = os.path.join(REPO, "demos", f"{task.replace(':', '_')}.npz")
        if not os.path.exists(demo):
            continue
        meta = json.loads(str(np.load(demo, allow_pickle=True)["metadata"]))
        metric = metric_of(task)
        expert = meta["expert_eval_success_rate"] if metric == "success_rate" else meta["expert_eval_return"]
        cache[task] = {"random": random_score(task, metric, episodes), "expert": expert,
                       "expert_from": os.path.relpath(demo, REPO), "random_episodes": episodes}
    os.makedirs(os.path.dirname(cache_path), exist_ok=True)
    write_file(cache_path, json.dumps(cache, indent=1))
    return cache


def random_score(task, metric, episodes):
    import gymnasium as gym

    env = gym.make(task)
    env.action_space.seed(0)
    returns, successes = [], []
    for episode in range(episodes):
        env.reset(seed=episode)
        total, done, success = 0.0, False, 0.0
        while not done:
            _, reward, terminated, truncated, info = env.step(env.action_space.sample())
            total += reward
            success = max(success, float(info.get("success", info.get("is_success", 0.0))))
            done = terminated or truncated
        returns.append(total)
        successes.append(success)
    return float(np.mean(successes if metric == "success_rate" else returns))


def iqm(values):
    """Interquartile mean: the mean of the middle 50 % of the values (rliable's IQM)."""
    v = np.sort(np.asarray(values).ravel())
    n = len(v)
    return float(v[int(np.floor(0.25 * n)):int(np.ceil(0.75 * n))].mean()) if n else float("nan")


def stratified_bootstrap_iqm(scores_by_task, reps=2000, seed=0):
    """IQM over all runs of all tasks and its 95 % CI, resampling runs with replacement within each task."""
    rng = np.random.default_rng(seed)
    point = iqm(np.concatenate(list(scores_by_task.values())))
    samples = [iqm(np.concatenate([rng.choice(s, size=len(s)) for s in scores_by_task.values()]))
               for _ in range(reps)]
    return point, float(np.percentile(samples, 2.5)), float(np.percentile(samples, 97.5))


def probability_of_improvement(x_by_task, y_by_task):
    """rliable's P(X > Y): over the tasks both have, the mean of P(a run of X scores above a run of Y), ties
    counting half."""
    tasks = [t for t in x_by_task if t in y_by_task]
    return float(np.mean([np.mean((x_by_task[t][:, None] > y_by_task[t][None, :])
                                  + 0.5 * (x_by_task[t][:, None] == y_by_task[t][None, :])) for t in tasks]))


def improvement_table(records, method="fa-opd", reps=2000, seed=0):
    """P(method > each other algorithm) from the final scores (no normalisation needed: it compares within a
    task), with a 95 % CI that resamples each algorithm's runs within each task (stratified bootstrap)."""
    scores = {}
    for r in records:
        scores.setdefault(r["algorithm"], {}).setdefault(r["task"], []).append(final_score(r))
    scores = {a: {t: np.array(v) for t, v in by_task.items()} for a, by_task in scores.items()}
    if method not in scores or len(scores) < 2:
        return ""
    rng = np.random.default_rng(seed)
    resample = lambda by_task: {t: rng.choice(v, size=len(v)) for t, v in by_task.items()}  # noqa: E731
    lines = [f"| {method} over | P({method} > method) [95 % CI] | tasks |", "|---|---|---|"]
    for other, by_task in scores.items():
        shared = [t for t in scores[method] if t in by_task]
        if other == method or not shared:
            continue
        point = probability_of_improvement(scores[method], by_task)
        samples = [probability_of_improvement(resample(scores[method]), resample(by_task)) for _ in range(reps)]
        lines.append(f"| {other} | {point:.2f} [{np.percentile(samples, 2.5):.2f}, "
                     f"{np.percentile(samples, 97.5):.2f}] | {len(shared)} |")
    return ("\n".join(lines) + f"\n\nProbability of improvement (as rliable computes it): the chance that a run of "
            f"{method} ends above a run of the other method on the same task, ties counting half, averaged over "
            "the tasks both have.\n")


def competition_ranks(means):
    """{name: mean} → {name: rank}, 1 the highest; equal means share the better rank (1, 1, 3)."""
    return {name: 1 + sum(other > mean for other in means.values()) for name, mean in means.items()}


def ranking_table(records, reps=2000, seed=0):
    """Per task, the paper's methods (those with a row in its table) ranked by their mean final score here and, among
    the same methods, in the paper; the best here with a 95 % bootstrap interval of its mean (its runs resampled),
    and which methods' means reach that interval's lower end. Then how often each is best or within it."""
    rng = np.random.default_rng(seed)
    scores = {}
    for r in records:
        if paper_method(r["algorithm"]):
            scores.setdefault(r["task"], {}).setdefault(r["algorithm"], []).append(final_score(r))
    scores = {task: {a: np.array(v) for a, v in by_algo.items()} for task, by_algo in scores.items() if len(by_algo) > 1}
    if not scores:
        return ""
    algorithms = list(dict.fromkeys(a for by_algo in scores.values() for a in by_algo))
    lines = ["| task | best here: mean [95 % CI] | within its interval | the paper's best of these | "
             + " | ".join(f"{a}: rank here (paper)" for a in algorithms) + " |",
             "|---|---|---|---|" + "---|" * len(algorithms)]
    within_count = dict.fromkeys(algorithms, 0)
    for task, by_algo in scores.items():
        metric = metric_of(task)
        means = {a: float(v.mean()) for a, v in by_algo.items()}
        ranks = competition_ranks(means)
        paper = {a: PAPER[paper_method(a)].get(paper_task(task)) for a in by_algo}
        paper = {a: value for a, value in paper.items() if value is not None}
        paper_ranks = competition_ranks(paper)
        best = max(means, key=means.get)
        resampled = [rng.choice(by_algo[best], size=len(by_algo[best])).mean() for _ in range(reps)]
        low, high = np.percentile(resampled, 2.5), np.percentile(resampled, 97.5)
        within = [a for a in by_algo if means[a] >= low - 1e-9]
        for a in within:
            within_count[a] += 1
        paper_best = ", ".join(a for a in paper_ranks if paper_ranks[a] == 1) or "–"
        cells = [f"{ranks[a]} ({paper_ranks.get(a, '–')})" if a in by_algo else "–" for a in algorithms]
        lines.append(f"| {task} | {best} {fmt(means[best], metric)} [{fmt(low, metric)}, {fmt(high, metric)}] | "
                     f"{', '.join(within)} | {paper_best} | " + " | ".join(cells) + " |")
    tasks_of = {a: sum(a in by_algo for by_algo in scores.values()) for a in algorithms}
    lines.append("| best or within the best's interval | | | | "
                 + " | ".join(f"{within_count[a]} of {tasks_of[a]} tasks" for a in algorithms) + " |")
    return ("\n".join(lines) + "\n\nRanks among the paper's methods that have runs on the task (ppo-true-reward and "
            "variants are not ranked), by the mean final score over seeds, equal means sharing a rank; in brackets the "
            "rank the paper's main table gives the same methods on that task, at its budgets. Within its interval: "
            "the methods whose mean is at least the lower end of the 95 % interval of the best's mean (its runs "
            f"resampled with replacement, {reps} times).\n")


def normalized_table(records, refs):
    tasks = [t for t in dict.fromkeys(r["task"] for r in records) if t in refs]
    if not tasks:
        return "No task has a shipped expert score: no normalised scores.\n"
    algorithms = list(dict.fromkeys(r["algorithm"] for r in records))
    lines = ["| method | " + " | ".join(tasks) + " | IQM over runs × tasks [95 % CI] |",
             "|---|" + "---|" * (len(tasks) + 1)]
    for algo in algorithms:
        by_task, cells = {}, []
        for task in tasks:
            ref = refs[task]
            scale = ref["expert"] - ref["random"]
            scores = np.array([(final_score(r) - ref["random"]) / scale for r in records
                               if r["algorithm"] == algo and r["task"] == task])
            if len(scores):
                by_task[task] = scores
                cells.append(f"{scores.mean():.2f} ± {scores.std():.2f}")
            else:
                cells.append("–")
        point, lo, hi = stratified_bootstrap_iqm(by_task) if by_task else (np.nan, np.nan, np.nan)
        lines.append(f"| {algo} | " + " | ".join(cells) + f" | {point:.2f} [{lo:.2f}, {hi:.2f}] |")
    refs_line = "; ".join(f"{t}: random {refs[t]['random']:.3g} ({refs[t]['random_episodes']} episodes, uniform "
                          f"actions), expert {refs[t]['expert']:.4g} ({refs[t]['expert_from']})" for t in tasks)
    return "\n".join(lines) + f"\n\nNormalised score = (score − random) / (expert − random). {refs_line}.\n"


REFERENCE_ALGORITHM = "ppo-true-reward"  # the plain PPO: SPS ratios are taken against it, per task


def runs_table(records):
    reference_sps = {}  # per task, the plain PPO runs' median SPS: tasks without one get no ratio
    for q in records:
        if q["algorithm"] == REFERENCE_ALGORITHM:
            reference_sps.setdefault(q["task"], []).append(q["sps_median"])
    reference = {task: np.median(values) for task, values in reference_sps.items()}
    lines = ["| run | budget | final score | sampled policy | episode length | best evaluation (step) | median SPS | "
             "SPS / plain PPO | wall-clock |", "|---|---|---|---|---|---|---|---|---|"]
    for r in records:
        sps = "–" if np.isnan(r["sps_median"]) else f"{r['sps_median']:.0f}"
        ratio = r["sps_median"] / reference[r["task"]] if r["task"] in reference else np.nan
        metric = metric_of(r["task"])
        sampled = fmt(r["sampled_" + metric], metric) if "sampled_" + metric in r else "–"
        length = f"{r['length_mean']:.0f}" if "length_mean" in r else "–"
        curve = r.get("curve_metric") or []
        best = max(curve, key=lambda point: point[1]) if curve else None
        best = "–" if best is None else f"{fmt(best[1], metric)} ({best[0]:,})"
        lines.append(f"| {r['run_id']} | {budget_of([r])} | {fmt(final_score(r), metric)} | {sampled} | {length} | "
                     f"{best} | {sps} | {'–' if np.isnan(ratio) else f'{ratio:.2f}'} | {r['wall_s'] / 60:.1f} min |")
    return "\n".join(lines) + "\n\nFinal score: the deployed policy (the mean action; BC: its sampler). Sampled " \
                              "policy: the same final evaluation with actions sampled from the Gaussian. Episode " \
                              "length: mean over the final evaluation's episodes (mean action). Best evaluation: the highest of the " \
                              "run's evaluations (every --eval-every steps and the final one), reported for the " \
                              "curve's shape; the score is the final one. " \
                              "SPS: env steps per second of training (evaluation excluded), median over the " \
                              f"run; the ratio divides it by the median SPS of `{REFERENCE_ALGORITHM}` (the plain " \
                              "PPO, ppo.py) on the same task. Runs that shared the machine slow each " \
                              "other down.\n"


def seeds(rs):
    return f"{len(rs)} seed{'s' if len(rs) != 1 else ''}"


def plot_task(records, task, path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    metric = metric_of(task)
    rs_task = [r for r in records if r["task"] == task]
    online = [r for r in rs_task if "gradient_steps" not in r]
    x_max = max((s for r in online for s, _ in r["curve_metric"]), default=1)
    fig, ax = plt.subplots(figsize=(7.5, 4.5))
    for algo in dict.fromkeys(r["algorithm"] for r in rs_task):
        rs = [r for r in rs_task if r["algorithm"] == algo]
        if "gradient_steps" in rs[0]:  # offline: no env steps; its final score as a dashed line
            finals = np.array([final_score(r) for r in rs])
            x = np.array([0, x_max]) / 1e6
            line, = ax.plot(x, [finals.mean()] * 2, linestyle="--", label=f"{algo} (offline, final; {seeds(rs)})")
            ax.fill_between(x, finals.mean() - finals.std(), finals.mean() + finals.std(), alpha=0.12,
                            color=line.get_color())
            continue
        steps = sorted(set.intersection(*[set(s for s, _ in r["curve_metric"]) for r in rs]))
        values = np.array([[dict(r["curve_metric"])[s] for s in steps] for r in rs])
        mean, std = values.mean(0), values.std(0)
        line, = ax.plot(np.array(steps) / 1e6, mean, marker="o" if len(steps) < 4 else None, markersize=4,
                        label=f"{algo} ({seeds(rs)})")
        ax.fill_between(np.array(steps) / 1e6, mean - std, mean + std, alpha=0.2, color=line.get_color())
    ax.set_xlabel("environment steps (millions)")
    ax.set_ylabel("evaluation success rate" if metric == "success_rate" else
                  f"evaluation return ({rs_task[0]['episodes']} episodes, mean action)")
    ax.set_title(f"{task}: mean over seeds, band ± 1 std")
    ax.grid(alpha=0.3)
    ax.legend(loc="upper left", fontsize=8, ncol=2)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def write_report(grid, runs, workdir=REPO, update_readme=False):
    out_dir = os.path.join(workdir, "benchmark", "results", grid.STUDY)
    os.makedirs(out_dir, exist_ok=True)
    records = collect(runs, workdir, out_dir)
    if not records:
        print(f"report {grid.STUDY}: no finished runs yet")
        return None
    tasks = list(dict.fromkeys(r["task"] for r in records))
    refs = reference_scores(tasks, os.path.join(out_dir, "reference_scores.json"))
    parts = {"table.md": main_table(records, grid), "normalized.md": normalized_table(records, refs),
             "improvement.md": improvement_table(records), "ranking.md": ranking_table(records),
             "runs.md": runs_table(records)}
    for name, text in parts.items():
        if text:
            write_file(os.path.join(out_dir, name), text)
    for task in tasks:
        plot_task(records, task, os.path.join(out_dir, f"curves_{task.replace(':', '_')}.png"))
    finished = f"{len(records)} of {len(runs)} runs finished"
    sections = {"table": f"#### Final performance\n\n{parts['table.md']}\n",
                "normalized": f"#### Expert-normalised scores\n\n{parts['normalized.md']}\n",
                "improvement": f"#### Probability of improvement\n\n{parts['improvement.md']}\n"
                if parts["improvement.md"] else "",
                "ranking": f"#### Ranking per task, here and in the paper\n\n{parts['ranking.md']}\n"
                if parts["ranking.md"] else "",
                "curves": "#### Learning curves\n\n" + "".join(
                    f"![{t}](benchmark/results/{grid.STUDY}/curves_{t.replace(':', '_')}.png)\n" for t in tasks) + "\n",
                "runs": f"#### Runs\n\n{parts['runs.md']}"}
    report = (f"### Study `{grid.STUDY}` ({finished})\n\nMade by `python benchmark/run.py {grid.STUDY}` "
              f"(grid: benchmark/grids/{grid.STUDY}.py; report only: `python benchmark/report.py {grid.STUDY}`).\n\n"
              + "".join(sections[k] for k in getattr(grid, "REPORT_SECTIONS", sections)))
    write_file(os.path.join(out_dir, "report.md"), report)
    if update_readme:
        replace_readme_block(grid.STUDY, report)
    print(report)
    return report


def replace_readme_block(study, text, readme=os.path.join(REPO, "README.md")):
    begin, end = f"<!-- report:{study} begin -->", f"<!-- report:{study} end -->"
    content = open(readme).read()
    if begin not in content or end not in content:
        raise SystemExit(f"error: README.md has no '{begin}' … '{end}' block; add one where the report goes")
    head, rest = content.split(begin, 1)
    _, tail = rest.split(end, 1)
    write_file(readme, f"{head}{begin}\n{text}\n{end}{tail}")


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("grid", help="grid name (benchmark/grids/<name>.py) or path")
    parser.add_argument("--update-readme", action="store_true", help="rewrite README.md's block for this study")
    parser.add_argument("--workdir", default=REPO,
                        help="where the grid's runs/ are and its benchmark/results/ go (as run.py's --workdir)")
    args = parser.parse_args()

    grid = load_grid(args.grid)
    if not os.path.isdir(args.workdir):
        raise SystemExit(f"error: --workdir {args.workdir!r} is not a folder; pass the one run.py wrote to")
    write_report(grid, expand(grid), os.path.abspath(args.workdir), update_readme=args.update_readme)
