"""The install is reproducible: requirements.txt pins every direct dependency exactly, requirements.lock pins the
whole resolved set with the same versions, and the environment running the suite is the locked one."""

import os
import re
from importlib import metadata

import pytest

from conftest import ROOT

REFRESH = ("refresh the lock with the command in README 'Installs and the lock', or reinstall with "
           "`pip install -r requirements.txt -c requirements.lock`")


def canonical(name):
    return re.sub(r"[-_.]+", "-", name).lower()


def parse_pins(path):
    """{canonical name: version} of a requirements file; fails on any line that is not `name[extras]==version`."""
    pins = {}
    for number, line in enumerate(open(path), 1):
        line = line.split("#", 1)[0].strip()
        if not line:
            continue
        m = re.fullmatch(r"([A-Za-z0-9][A-Za-z0-9._-]*)(\[[^\]]+\])?==([^\s;]+)", line)
        assert m, f"{os.path.basename(path)}:{number}: {line!r} is not pinned as name==version"
        pins[canonical(m.group(1))] = m.group(3)
    return pins


def test_parse_pins_rejects_a_range(tmp_path):
    (tmp_path / "r.txt").write_text("numpy==2.4.6  # fine\ngymnasium[mujoco]==1.4.0\nray>=2.40,<3\n")
    with pytest.raises(AssertionError, match=r"r.txt:3: 'ray>=2.40,<3' is not pinned"):
        parse_pins(tmp_path / "r.txt")


def test_requirements_agree_with_the_lock():
    direct = parse_pins(os.path.join(ROOT, "requirements.txt"))
    locked = parse_pins(os.path.join(ROOT, "requirements.lock"))
    for name in ("torch", "gymnasium", "gymnasium-robotics", "mujoco", "tyro", "tensorboard", "numpy", "pytest",
                 "matplotlib", "moviepy", "ray"):
        assert name in direct, f"requirements.txt does not pin {name}"
    disagree = {n: (v, locked.get(n)) for n, v in direct.items() if locked.get(n) != v}
    assert not disagree, f"requirements.txt and requirements.lock disagree on {disagree}: {REFRESH}"
    assert int(direct["mujoco"].split(".")[0]) == 3 and int(direct["mujoco"].split(".")[1]) < 12, \
        "mujoco >= 3.12 breaks gymnasium-robotics 1.4.2's Fetch/Hand envs"


def test_the_suite_runs_in_the_locked_environment():
    """What is installed is what the lock says (a local build label such as +cpu aside)."""
    locked = parse_pins(os.path.join(ROOT, "requirements.lock"))
    installed = {canonical(d.metadata["Name"]): d.version.split("+")[0] for d in metadata.distributions()}
    wrong = {n: (v, installed.get(n, "not installed")) for n, v in locked.items() if installed.get(n) != v}
    assert not wrong, f"installed versions differ from requirements.lock (locked, installed): {wrong}; {REFRESH}"


def test_the_readme_counts_the_tests_this_suite_has(request):
    """README's 'Run the tests' says how many tests its command runs: the number this suite collects (checked when
    the whole of tests/ was collected, as that command does, a -k selection or deselection of it included)."""
    tests_dir = os.path.dirname(os.path.abspath(__file__))
    if [os.path.abspath(arg.split("::")[0]) for arg in request.config.args] != [tests_dir]:
        pytest.skip("only part of the suite was collected")
    collected = len(request.session.items) + getattr(request.config, "deselected_tests", 0)
    said = re.search(r"\*\*Run the tests\*\*[^*]*?(\d+) tests", open(os.path.join(ROOT, "README.md")).read())
    assert said, "README's 'Run the tests' paragraph no longer says how many tests there are"
    assert int(said.group(1)) == collected, \
        f"README says {said.group(1)} tests; the suite has {collected}: update 'Run the tests'"
