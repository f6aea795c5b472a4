"""The tests run the scripts in processes forked from tests/zygote.py (imports done once); a forked run must end
as a fresh interpreter's does: the same exit status, stdout and stderr, and nothing importable that a fresh one
could not import."""

import signal
import time

import pytest

from conftest import run_script

SCRIPTS = {
    "exit_message": "import sys\nprint('é ≈ σ')\nsys.exit('error: a one-line message')\n",
    "exit_code": "import sys\nsys.exit(3)\n",
    "traceback": "raise ValueError('boom')\n",
    "test_helpers_unreachable": "import conftest\n",  # tests/ is on the zygote's path, never on a script's
    "argv_and_main": "import sys\nprint(sys.argv[1:], __name__, __file__.endswith('argv_and_main.py'))\n",
}


@pytest.mark.parametrize("name", sorted(SCRIPTS))
def test_a_forked_run_ends_as_a_fresh_interpreter_does(tmp_path, name):
    script = tmp_path / f"{name}.py"
    script.write_text(SCRIPTS[name])
    forked, fresh = (run_script(str(script), "--x", "1", cwd=tmp_path, fresh=f) for f in (False, True))
    assert (forked.returncode, forked.stdout) == (fresh.returncode, fresh.stdout)
    assert forked.stderr.strip().splitlines()[-1:] == fresh.stderr.strip().splitlines()[-1:]
    assert ("Traceback" in forked.stderr) == ("Traceback" in fresh.stderr)


def test_a_killed_forked_run_reports_the_signal(tmp_path):
    script = tmp_path / "sleeper.py"
    script.write_text("import time\nprint('up', flush=True)\ntime.sleep(60)\n")
    proc = run_script(str(script), cwd=tmp_path, background=True)
    deadline = time.time() + 30
    while "up" not in open(proc.files["stdout"]).read() and time.time() < deadline:
        time.sleep(0.01)
    assert proc.poll() is None
    proc.send_signal(signal.SIGKILL)
    assert proc.wait(timeout=30) == -signal.SIGKILL


def test_pythonpath_is_each_runs_own(tmp_path, monkeypatch):
    """A module on one run's PYTHONPATH is importable there and not in a later run without it, even when the
    zygote itself was started under that PYTHONPATH."""
    from conftest import ForkedRun

    (tmp_path / "lib").mkdir()
    (tmp_path / "lib" / "helper_module.py").write_text("")
    script = tmp_path / "imports.py"
    script.write_text("import helper_module\n")
    monkeypatch.setenv("PYTHONPATH", str(tmp_path / "lib"))
    if ForkedRun.zygote is not None:  # the next run starts a zygote under this PYTHONPATH
        ForkedRun.zygote.kill()
        ForkedRun.zygote.wait()
    assert run_script(str(script), cwd=tmp_path).returncode == 0
    monkeypatch.delenv("PYTHONPATH")
    assert run_script(str(script), cwd=tmp_path).returncode == 1
