"""The tests' fork server: one clean interpreter that has done the scripts' heavy imports (torch alone takes ≈ 3 s
of CPU on the CI machine, and the suite starts a script a few hundred times), then forks a child per request.

Each child is a new process (its own pid, signals and exit status) that runs a script as `python <script> <args>`
would: as __main__, from the request's working directory, with its argv and environment, stdin empty, stdout and
stderr unbuffered into the request's files. Its exit status goes to the request's status file when the server
reaps it, in `subprocess`'s convention (−N for a signal). Requests are JSON lines on stdin; the answer is the
child's pid. conftest.run_script drives it and falls back to a fresh interpreter where a request does not fit.
"""

import atexit
import io
import json
import os
import runpy
import signal
import sys
import threading
import traceback

os.environ.setdefault("MUJOCO_GL", "egl")  # read when mujoco is imported, so it is fixed here for every child
import gymnasium  # noqa: E402,F401
import mujoco  # noqa: E402,F401
import numpy  # noqa: E402,F401
import torch  # noqa: E402,F401
import tyro  # noqa: E402,F401
from torch.utils.tensorboard import SummaryWriter  # noqa: E402,F401

status_files = {}  # pid → the status file of its request


def reap(signum, frame):
    while True:
        try:
            pid, status = os.waitpid(-1, os.WNOHANG)
        except ChildProcessError:
            return
        if pid == 0:
            return
        path = status_files.pop(pid)
        with open(path + ".tmp", "w") as f:
            f.write(str(os.waitstatus_to_exitcode(status)))
        os.replace(path + ".tmp", path)  # whole or absent: the test polls for it


def run_child(request):
    """In the forked child: become `python script args` and exit as it would."""
    signal.signal(signal.SIGCHLD, signal.SIG_DFL)  # the script's own subprocesses are its to reap
    signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGCHLD})
    for fd, path, mode in ((0, os.devnull, os.O_RDONLY), (1, request["stdout"], os.O_WRONLY | os.O_CREAT),
                           (2, request["stderr"], os.O_WRONLY | os.O_CREAT)):
        os.dup2(os.open(path, mode), fd)
    sys.stdin = open(os.devnull)
    sys.stdout = io.TextIOWrapper(io.FileIO(1, "w", closefd=False), encoding="utf-8", write_through=True)
    sys.stderr = io.TextIOWrapper(io.FileIO(2, "w", closefd=False), encoding="utf-8", write_through=True)
    os.chdir(request["cwd"])
    os.environ.clear()
    os.environ.update(request["env"])
    script = request["argv"][0]
    sys.argv = list(request["argv"])
    tests_dir = os.path.dirname(os.path.abspath(__file__))  # on the zygote's path, not on a script's
    sys.path[:] = [os.path.dirname(script)] + [p for p in request["env"].get("PYTHONPATH", "").split(os.pathsep) if p] \
        + [p for p in sys.path if p != tests_dir]
    code = 0
    try:
        runpy.run_path(script, run_name="__main__")
        for thread in threading.enumerate():  # as the interpreter does at exit: wait for non-daemon threads
            if thread is not threading.main_thread() and not thread.daemon:
                thread.join()
    except SystemExit as e:
        if e.code is None or isinstance(e.code, int):
            code = e.code or 0
        else:
            print(e.code, file=sys.stderr)
            code = 1
    except BaseException:
        try:
            sys.excepthook(*sys.exc_info())
        except BaseException:
            traceback.print_exc()
        code = 1
    try:
        atexit._run_exitfuncs()
        sys.stdout.flush()
        sys.stderr.flush()
    finally:
        os._exit(code)


if __name__ == "__main__":
    signal.signal(signal.SIGCHLD, reap)
    for line in sys.stdin:
        request = json.loads(line)
        signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGCHLD})  # reap only once the pid is on record
        pid = os.fork()
        if pid == 0:
            run_child(request)
        status_files[pid] = request["status"]
        signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGCHLD})
        print(pid, flush=True)
