"""The sections that algorithm scripts share are copies on purpose; this test keeps them word-for-word equal.

A shared section is marked `# >>> shared: NAME` ... `# <<< shared: NAME`. Every section must be identical
(after removing the common indentation) in every top-level script that has it, so that `diff faopd_ppo.py
gail_ppo.py` shows only the algorithm.
"""

import glob
import os
import re
import textwrap

from conftest import ROOT

MARK = re.compile(r"^[ \t]*# (>>>|<<<) shared: ([\w-]+)[ \t]*$")


def shared_sections(path):
    sections, open_name, lines = {}, None, []
    for number, line in enumerate(open(path), 1):
        m = MARK.match(line.rstrip("\n"))
        if not m:
            if open_name:
                lines.append(line)
            continue
        kind, name = m.groups()
        if kind == ">>>":
            assert open_name is None, f"{path}:{number}: section {name} opens inside {open_name}"
            open_name, lines = name, []
        else:
            assert open_name == name, f"{path}:{number}: closes {name} but {open_name} is open"
            assert name not in sections, f"{path}:{number}: section {name} appears twice"
            sections[name], open_name = textwrap.dedent("".join(lines)), None
    assert open_name is None, f"{path}: section {open_name} never closes"
    return sections


def scripts():
    return sorted(glob.glob(os.path.join(ROOT, "*.py")))


def test_the_imitation_scripts_are_ppo_py_plus_their_algorithm():
    """Every section of the plain PPO (ppo.py) is in each PPO-based imitation script: a diff shows the algorithm."""
    root = set(shared_sections(os.path.join(ROOT, "ppo.py")))
    assert {"args-plumbing", "args-ppo", "make-env", "normaliser", "gaussian-agent", "rollout", "rollout-env",
            "gae", "ppo-update", "ppo-step", "iteration-end", "checkpointing"} <= root
    for script in ("faopd_ppo.py", "gail_ppo.py", "drail_ppo.py"):
        assert root <= set(shared_sections(os.path.join(ROOT, script))), script


def test_every_rollout_buffer_a_script_fills_is_read_by_it():
    """A buffer filled at every step but never read is dead weight a shared section can smuggle in (ppo.py held
    the teacher's raw observations, executed actions and termination flags until they were split off)."""
    allocation = re.compile(r"^\s*(\w+) = torch\.zeros\(\(args\.num_steps, args\.num_envs", re.M)
    for path in scripts():
        text = open(path).read()
        for found in allocation.finditer(text):  # read after it is made (a function's parameter is no read)
            name, after = found.group(1), text[found.end():]
            reads = [m for m in re.finditer(rf"\b{name}\b", after)
                     if not re.match(rf"{name}\[step[^\]]*\] = ", after[m.start():])]
            assert reads, f"{os.path.basename(path)}: rollout buffer {name!r} is filled but never read"


def test_shared_sections_are_identical_across_scripts():
    by_name = {}
    for path in scripts():
        for name, text in shared_sections(path).items():
            by_name.setdefault(name, []).append((os.path.basename(path), text))
    assert len({f for copies in by_name.values() for f, _ in copies}) >= 2, "nothing to compare"
    for name, copies in by_name.items():
        reference_file, reference = copies[0]
        for other_file, text in copies[1:]:
            assert text == reference, f"shared section '{name}' differs between {reference_file} and {other_file}"


def test_marker_parser_detects_drift(tmp_path):
    a, b = tmp_path / "a.py", tmp_path / "b.py"
    a.write_text("x = 1\n# >>> shared: s\ny = 2\n# <<< shared: s\n")
    b.write_text("def f():\n    # >>> shared: s\n    y = 2\n    # <<< shared: s\n")
    assert shared_sections(a) == shared_sections(b) == {"s": "y = 2\n"}
    b.write_text("# >>> shared: s\ny = 3\n# <<< shared: s\n")
    assert shared_sections(a) != shared_sections(b)
