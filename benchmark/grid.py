"""A grid: the runs (algorithms × tasks × seeds × overrides) a file under benchmark/grids/ defines, and the state
of each run's folder. benchmark/run.py runs them; benchmark/report.py reports them; both import this."""

import glob
import importlib.util
import os
import shlex
from dataclasses import dataclass

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
GRID_DIR = os.path.join(REPO, "benchmark", "grids")
OFFLINE_SCRIPTS = ("bc_flow.py", "bc_diffusion.py")  # budgets in gradient steps, not env steps


def write_file(path, data):
    """Write `data` (str or bytes) to `path` through a temporary name: a kill mid-write leaves the old file whole."""
    tmp = f"{path}.tmp{os.getpid()}"
    try:
        with open(tmp, "wb" if isinstance(data, bytes) else "w") as f:
            f.write(data)
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.remove(tmp)


@dataclass
class Run:
    run_id: str          # {task}__{algorithm}{override}__seed{N}
    study: str
    task: str
    algorithm: str       # algorithm name plus override suffix: the report's row label
    seed: int
    argv: list           # the command, relative to the repository root
    cpus: float = 1.0

    @property
    def exp_name(self):
        return f"{self.study}-{self.algorithm}"

    @property
    def run_glob(self):
        return os.path.join("runs", f"{self.task}__{self.exp_name}__{self.seed}__*")

    def command(self):
        return " ".join(shlex.quote(a) for a in self.argv)


def load_grid(name_or_path):
    """A grid module by name (benchmark/grids/<name>.py) or path."""
    path = name_or_path if name_or_path.endswith(".py") else os.path.join(GRID_DIR, f"{name_or_path}.py")
    if not os.path.exists(path):
        known = sorted(f[:-3] for f in os.listdir(GRID_DIR) if f.endswith(".py") and not f.startswith("_"))
        raise SystemExit(f"error: no grid {name_or_path!r}; use one of {', '.join(known)} or a path to a .py file")
    spec = importlib.util.spec_from_file_location(f"grid_{os.path.basename(path)[:-3]}", path)
    module = importlib.util.module_from_spec(spec)
    try:
        spec.loader.exec_module(module)
    except Exception as e:  # a syntax error or a failing line in the grid file
        line = f", line {e.lineno}" if isinstance(e, SyntaxError) else ""
        raise SystemExit(f"error: grid {path} cannot be read ({type(e).__name__}{line}: {e}); fix that file")
    for required in ("STUDY", "ALGORITHMS", "TASKS", "SEEDS"):
        if not hasattr(module, required):
            raise SystemExit(f"error: grid {path} defines no {required} (see benchmark/grids/cpu.py)")
    kinds = {"STUDY": (str, "a plain name"), "ALGORITHMS": (dict, "a dict name → command"),
             "TASKS": (dict, "a dict env id → {'steps': …}"), "SEEDS": ((list, tuple), "a list of ints"),
             "OVERRIDES": (dict, "a dict suffix → flags")}
    for name, (kind, what) in kinds.items():
        if hasattr(module, name) and not isinstance(getattr(module, name), kind):
            raise SystemExit(f"error: grid {path}: {name} must be {what}, not {getattr(module, name)!r}")
    if not all(isinstance(seed, int) for seed in module.SEEDS):
        raise SystemExit(f"error: grid {path}: SEEDS must be a list of ints, not {module.SEEDS!r}")
    if not module.STUDY or os.path.basename(module.STUDY) != module.STUDY or module.STUDY.startswith("."):
        raise SystemExit(f"error: grid {path}: STUDY {module.STUDY!r} must be a plain name (no '/', not '.' or '..')")
    for suffix, flags in getattr(module, "OVERRIDES", {}).items():
        fixed = {"--seed", "--exp-name", "--env-id", "--total-timesteps", "--num-gradient-steps"} & {
            f.split("=")[0] for f in str(flags).split()}
        if fixed:
            raise SystemExit(f"error: grid {path}: OVERRIDES[{suffix!r}] sets {', '.join(sorted(fixed))}, which the "
                             "runner sets per run (use SEEDS, TASKS and their 'steps')")
    return module


def expand(grid):
    """The grid's runs: SEEDS × ALGORITHMS × TASKS × OVERRIDES, in that nesting (so that, with few workers,
    every algorithm gets its first seed early). Budgets: TASKS[task]['steps'] env steps for online scripts,
    TASKS[task]['gradient_steps'] for the offline ones (their own default where absent). `{seed}` and
    `{task}` in any flag are replaced by the run's values."""
    overrides = getattr(grid, "OVERRIDES", {"": ""})
    runs = []
    for seed in grid.SEEDS:
        for algorithm, spec in grid.ALGORITHMS.items():
            spec = {"command": spec} if isinstance(spec, str) else dict(spec)
            if seed not in spec.get("seeds", grid.SEEDS):
                continue
            try:
                script_argv = shlex.split(spec["command"])
            except ValueError as e:  # an unclosed quote
                raise SystemExit(f"error: grid {grid.STUDY}: ALGORITHMS[{algorithm!r}] cannot be split ({e}); fix "
                                 "its quotes")
            offline = os.path.basename(script_argv[0]) in OFFLINE_SCRIPTS
            common = shlex.split(getattr(grid, "OFFLINE_COMMON" if offline else "COMMON", ""))
            for task, task_spec in grid.TASKS.items():
                task_spec = task_spec or {}
                if algorithm in task_spec.get("skip", ()):
                    continue
                budget = []
                if offline and task_spec.get("gradient_steps"):
                    budget = ["--num-gradient-steps", str(task_spec["gradient_steps"])]
                elif not offline and task_spec.get("steps"):
                    budget = ["--total-timesteps", str(task_spec["steps"])]
                for suffix, flags in overrides.items():
                    name = f"{algorithm}{suffix}"
                    argv = (["python"] + script_argv + ["--env-id", task] + budget
                            + shlex.split(task_spec.get("flags", "")) + common + shlex.split(flags)
                            + ["--exp-name", f"{grid.STUDY}-{name}", "--seed", str(seed)])
                    argv = [a.replace("{seed}", str(seed)).replace("{task}", task) for a in argv]
                    runs.append(Run(f"{task}__{name}__seed{seed}", grid.STUDY, task, name, seed, argv,
                                    float(spec.get("cpus", getattr(grid, "CPUS_PER_RUN", 1)))))
    ids = [r.run_id for r in runs]
    duplicates = sorted({i for i in ids if ids.count(i) > 1})
    if duplicates:
        raise SystemExit(f"error: grid {grid.STUDY} has duplicate runs {duplicates[:3]}: give overrides distinct names")
    return runs


def committed_dir(run, root):
    """Where the report keeps a finished run's compact logs (committed with the results)."""
    return os.path.join(root, "benchmark", "results", run.study, "runs", run.run_id)


def run_state(run, root):
    """('finished' | 'committed' | 'interrupted' | 'new', folder or None). The newest matching folder under runs/
    decides; 'committed': no finished folder there, but the run's compact logs are in the grid's results (made
    on another machine, or copied in), so it is not run again (delete that folder to redo it)."""
    folders = sorted(glob.glob(os.path.join(root, run.run_glob)), key=os.path.getmtime)
    for folder in reversed(folders):
        if os.path.exists(os.path.join(folder, "final.json")):
            return "finished", folder
    if os.path.exists(os.path.join(committed_dir(run, root), "final.json")):
        return "committed", committed_dir(run, root)
    for folder in reversed(folders):
        if os.path.exists(os.path.join(folder, "checkpoint.pt")):
            return "interrupted", folder
    return "new", None


def log_rel_of(run):
    return os.path.join("runs", "benchmark", run.study, "logs", f"{run.run_id}.log")
