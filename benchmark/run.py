"""Run a grid of experiments (algorithms × tasks × seeds × overrides) locally or on a Ray cluster.

    python benchmark/run.py cpu                       # benchmark/grids/cpu.py, one worker per core
    python benchmark/run.py cpu --dry-run             # print the commands, run nothing
    python benchmark/run.py smoke --workers 2
    python benchmark/run.py paper --backend ray --ray-address HEAD_IP:6379
    python benchmark/run.py noise --only 'FetchPick.*seed1'   # a regex over run ids

A grid is a small Python file in benchmark/grids/ (see cpu.py). Each run is one command of a top-level script,
run from the repository root with `--exp-name {study}-{algorithm}{override} --seed N`, so its outputs land in
`runs/{env}__{study}-{algorithm}{override}__{seed}__{time}/` as usual. Its stdout/stderr go to
`runs/benchmark/{study}/logs/{run_id}.log`.

Resuming: a run whose folder holds `final.json` is finished and skipped, and so is one whose compact logs the
report has put in benchmark/results/{study}/runs/{run_id}/ (committed; runs/ itself does not travel between
machines: delete that folder to redo the run); one whose folder holds only
`checkpoint.pt` (killed, interrupted) is continued with `--resume <folder>/checkpoint.pt`. So re-running the
same command after an interruption finishes the grid without repeating work.

Backends: `local` runs `--workers` subprocesses at a time (default: the number of cores; each script uses one
torch thread). `ray` submits one Ray task per run (resources: `cpus` per run, from the grid) to the cluster at
`--ray-address` (`auto`, or host:port; start one with `ray start --head`). Each task runs the command on its
node from the same repository path (`--ray-repo`, default this checkout) and sends back the run's compact
outputs (final.json, eval.csv, the log), so the report works without a shared filesystem.
Ray ≥ 2.61 turns token authentication on for every cluster: this script connects with whatever token Ray
itself finds (RAY_AUTH_TOKEN, the file RAY_AUTH_TOKEN_PATH names, or ~/.ray/auth_token), so copy the
cluster's token there first (README "Benchmark runner").

When the grid is done, the report (benchmark/report.py) is written unless `--no-report`.
"""

import argparse
import fcntl
import os
import shlex
import sys
import time
from concurrent.futures import ThreadPoolExecutor, as_completed

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from grid import REPO, Run, expand, load_grid, log_rel_of, run_state, write_file  # noqa: E402,F401 (Run: for importers)

COMPACT_OUTPUTS = ("final.json", "eval.csv")          # what a remote run sends back
ELSEWHERE = "elsewhere"                               # a run another runner holds: skipped, not failed
DONE = ("finished", "committed")                      # run_state's states that are not run again


def command_for(run, root):
    state, folder = run_state(run, root)
    if state == "interrupted":
        return run.argv + ["--resume", os.path.join(os.path.relpath(folder, root), "checkpoint.pt")]
    return run.argv


def die_with_parent():
    """In the child, before exec (Linux): SIGTERM it when the runner dies, even by SIGKILL, so that no run goes on
    as an orphan; SIGTERM makes a script checkpoint and exit, and the next invocation resumes it."""
    import ctypes
    import signal as signal_

    ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, signal_.SIGTERM)  # 1 = PR_SET_PDEATHSIG


def run_command(argv, run_glob, log_rel, workdir, repo_root, compact_outputs=COMPACT_OUTPUTS):
    """Run one command (its script found in repo_root) from workdir, where its runs/ folder lands, its output
    appended to workdir/log_rel. Returns (exit code, host, {path relative to workdir: bytes} of the log and of
    the run folder's compact outputs). Self-contained, so that the Ray backend can run it on any node."""
    import glob as glob_
    import os as os_
    import shlex as shlex_
    import socket
    import subprocess as subprocess_
    import sys as sys_

    argv = [sys_.executable] + [os_.path.join(repo_root, argv[1])] + list(argv[2:])  # this node's python, script
    log_path = os_.path.join(workdir, log_rel)
    os_.makedirs(os_.path.dirname(log_path), exist_ok=True)
    env = dict(os_.environ, MUJOCO_GL=os_.environ.get("MUJOCO_GL", "egl"), PYTHONUNBUFFERED="1")
    with open(log_path, "a") as log:
        log.write(f"$ {' '.join(shlex_.quote(a) for a in argv)}\n")
        log.flush()
        code = subprocess_.call(argv, cwd=workdir, stdout=log, stderr=subprocess_.STDOUT, env=env,
                                preexec_fn=die_with_parent if sys_.platform == "linux" else None)
    files = {log_rel: open(log_path, "rb").read()}
    folders = sorted(glob_.glob(os_.path.join(workdir, run_glob)), key=os_.path.getmtime)
    for name in compact_outputs if folders else ():
        path = os_.path.join(folders[-1], name)
        if os_.path.exists(path):
            files[os_.path.join(os_.path.relpath(folders[-1], workdir), name)] = open(path, "rb").read()
    return code, socket.gethostname(), files


def run_local(runs, workers, workdir):
    """Run the commands with a pool of `workers` subprocesses; returns {run_id: exit code}."""
    codes = {}

    def one(run):
        """The run under a lock of its own: a second runner on the same grid (or on an overlapping --only) skips
        what the first has in hand, instead of starting it again in a folder of its own."""
        lock_path = os.path.join(workdir, "runs", "benchmark", run.study, "locks", f"{run.run_id}.lock")
        os.makedirs(os.path.dirname(lock_path), exist_ok=True)
        with open(lock_path, "w") as lock:
            try:
                fcntl.flock(lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except OSError:
                return ELSEWHERE
            if run_state(run, workdir)[0] in DONE:  # by another runner, since this one started
                return 0
            return run_command(command_for(run, workdir), run.run_glob, log_rel_of(run), workdir, REPO)[0]

    with ThreadPoolExecutor(max_workers=workers) as pool:
        futures = {pool.submit(one, run): run for run in runs}
        progress = Progress(len(runs))
        for future in as_completed(futures):
            run = futures[future]
            codes[run.run_id] = future.result()
            progress.report(run, codes[run.run_id])
    return codes


def run_ray(runs, address, repo, workdir):
    """One Ray task per run, `cpus` CPUs each; the task runs the command on its node and returns the run's
    compact outputs, written here under workdir/runs/ (a no-op on a shared filesystem)."""
    import ray

    try:
        ray.init(address=address, log_to_driver=False)
    except ray.exceptions.AuthenticationError:
        raise SystemExit(f"error: connecting to the Ray cluster at --ray-address {address} needs its authentication "
                         "token (Ray >= 2.61 asks for one by default) and this machine has none: run "
                         "`ray get-auth-token` on its head node and save the token "
                         "to ~/.ray/auth_token here (or point RAY_AUTH_TOKEN_PATH at a file holding it)")
    except Exception as e:  # ConnectionError, or a RuntimeError after GCS time-outs: all mean "no cluster there"
        reason = (str(e).strip().splitlines() or [type(e).__name__])[0]
        raise SystemExit(f"error: cannot connect to a Ray cluster at --ray-address {address} ({reason}); start one "
                         "with `ray start --head` or pass its host:port")

    if __name__ != "__main__":  # imported (tests): ship this module's functions by value to the workers
        ray.cloudpickle.register_pickle_by_value(sys.modules[__name__])
    remote_run = ray.remote(run_command)

    pending = {}
    for run in runs:
        # On the nodes, runs land in their copy of the repository (`repo`), unless it is this one.
        node_workdir = workdir if repo == REPO else repo
        ref = remote_run.options(num_cpus=run.cpus).remote(
            command_for(run, workdir), run.run_glob, log_rel_of(run), node_workdir, repo, COMPACT_OUTPUTS)
        pending[ref] = run
    codes, progress = {}, Progress(len(runs))
    while pending:
        done, _ = ray.wait(list(pending), num_returns=1)
        run = pending.pop(done[0])
        code, host, files = ray.get(done[0])
        for rel, data in files.items():
            path = os.path.join(workdir, rel)
            os.makedirs(os.path.dirname(path), exist_ok=True)
            if not os.path.exists(path) or open(path, "rb").read() != data:
                write_file(path, data)
        codes[run.run_id] = code
        progress.report(run, code, where=host)
    ray.shutdown()
    return codes


class Progress:
    def __init__(self, total):
        self.total, self.done, self.failed, self.start = total, 0, 0, time.time()

    def report(self, run, code, where=None):
        self.done += 1
        self.failed += code not in (0, ELSEWHERE)
        elapsed = time.time() - self.start
        eta = elapsed / self.done * (self.total - self.done)
        status = ("ok" if code == 0 else "skipped: another runner is running it" if code == ELSEWHERE
                  else f"FAILED (exit {code}; see {log_rel_of(run)})")
        host = f" on {where}" if where else ""
        print(f"[{self.done}/{self.total} done, {self.failed} failed, {elapsed / 60:.1f} min, "
              f"~{eta / 60:.0f} min left] {run.run_id}{host}: {status}", flush=True)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("grid", help="grid name (benchmark/grids/<name>.py) or path to a grid file")
    parser.add_argument("--workers", type=int, default=os.cpu_count(), help="local worker processes")
    parser.add_argument("--backend", choices=("local", "ray"), default="local")
    parser.add_argument("--ray-address", default="auto", help="Ray cluster address (host:port or auto)")
    parser.add_argument("--ray-repo", default=REPO, help="path of this repository on the Ray nodes")
    parser.add_argument("--dry-run", action="store_true", help="print the commands (with --resume where due)")
    parser.add_argument("--only", default=None, help="regex: run only the runs whose id matches")
    parser.add_argument("--no-report", action="store_true", help="do not write the report afterwards")
    parser.add_argument("--update-readme", action="store_true", help="rewrite README.md's block for this study")
    parser.add_argument("--workdir", default=REPO,
                        help="where runs/ and benchmark/results/ are written (default: this repository)")
    args = parser.parse_args(argv)
    if args.workers < 1:
        raise SystemExit(f"error: --workers is {args.workers}; it must be ≥ 1")
    given = {a.split("=")[0] for a in (sys.argv[1:] if argv is None else argv)}
    for flag, read, unless in (("--ray-address", args.backend == "ray", "without --backend ray"),
                               ("--ray-repo", args.backend == "ray", "without --backend ray"),
                               ("--update-readme", not args.no_report, "with --no-report")):
        if flag in given and not read:
            raise SystemExit(f"error: {flag} has no effect {unless}; drop one of them")

    grid = load_grid(args.grid)
    runs = expand(grid)
    if args.only:
        import re

        try:
            only = re.compile(args.only)
        except re.error as e:
            raise SystemExit(f"error: --only {args.only!r} is not a regular expression ({e}); e.g. 'Hopper.*seed1'")
        runs = [r for r in runs if only.search(r.run_id)]
        if not runs:
            raise SystemExit(f"error: --only {args.only!r} matches none of grid {grid.STUDY}'s runs "
                             f"(ids look like {expand(grid)[0].run_id!r})")
    workdir = os.path.abspath(args.workdir)
    missing = sorted({r.argv[1] for r in runs if not os.path.exists(os.path.join(REPO, r.argv[1]))})
    if missing:
        raise SystemExit(f"error: grid {grid.STUDY} needs {', '.join(missing)}, which this checkout lacks")
    states = {r.run_id: run_state(r, workdir)[0] for r in runs}
    todo = [r for r in runs if states[r.run_id] not in DONE]
    committed = sum(states[r.run_id] == "committed" for r in runs)
    print(f"grid {grid.STUDY}: {len(runs)} runs, {len(runs) - len(todo)} finished"
          + (f" ({committed} only in benchmark/results/{grid.STUDY}/runs/)" if committed else "") + ", "
          f"{sum(states[r.run_id] == 'interrupted' for r in todo)} to resume, "
          f"{sum(states[r.run_id] == 'new' for r in todo)} new", flush=True)
    if args.dry_run:
        for r in runs:
            mark = "# finished: " if states[r.run_id] in DONE else ""
            print(mark + " ".join(shlex.quote(a) for a in command_for(r, workdir)))
        return 0
    if todo:
        codes = run_local(todo, args.workers, workdir) if args.backend == "local" else \
            run_ray(todo, args.ray_address, args.ray_repo, workdir)
        failed = [run_id for run_id, code in codes.items() if code not in (0, ELSEWHERE)]
    else:
        failed = []
    if not args.no_report:
        from report import write_report  # benchmark/report.py, next to this file

        write_report(grid, runs, workdir, update_readme=args.update_readme)
    if failed:
        print(f"{len(failed)} runs failed: {', '.join(sorted(failed))}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    try:
        sys.exit(main())
    except BrokenPipeError:  # `--dry-run | head`: the reader has gone; nothing more to say
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        sys.exit(0)
