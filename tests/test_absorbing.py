"""Absorbing states (DAC) in every adversarial script: terminations reach the teacher/discriminator on the
right side. Hopper's expert never terminates (one 1000-step trajectory, truncated) while a random student
falls within tens of steps, so the absorbing pair must score as non-expert (r_abs < 0); Maze2d's expert ends
every episode by success while the student times out, so it must score as expert (r_abs > 0). Without
--absorbing, no absorbing reward exists."""

import os

import numpy as np
import pytest

from conftest import ROOT, TINY, run_dirs, run_script, scalar_series

CASES = {  # script: flags that keep its teacher/discriminator cheap; no offset, so r_abs is the clipped logit
    "faopd_ppo.py": ["--num-samples", "8", "--ad-teacher-samples", "64", "--ad-teacher-steps", "2", "--reward-offset", "0"],
    "gail_ppo.py": ["--variant", "gail", "--disc-epochs", "20", "--reward-offset", "0"],
    "drail_ppo.py": ["--disc-epochs", "20", "--num-samples", "4", "--disc-lr", "1e-3", "--reward-offset", "0"],
}


@pytest.mark.parametrize("script", sorted(CASES))
@pytest.mark.parametrize("env_id, demo, sign", [("Hopper-v5", "Hopper-v5.npz", -1),
                                                ("faopd_envs:Maze2d-v0", "faopd_envs_Maze2d-v0.npz", +1)])
def test_absorbing_pair_scores_on_the_side_that_terminates(tmp_path, script, env_id, demo, sign):
    proc = run_script(script, "--env-id", env_id, "--demo-path", os.path.join(ROOT, "demos", demo), *TINY,
                      *CASES[script], "--total-timesteps", "768", "--eval-every", "0", "--eval-episodes", "1",
                      cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    (run_dir,) = run_dirs(tmp_path)
    r_abs = scalar_series(run_dir, "teacher/reward_absorbing")
    assert r_abs and sign * r_abs[-1] > 0, r_abs
    # Each termination of the demonstrations is one absorbing pair on the expert side (Maze2d's 100, Hopper's none).
    with np.load(os.path.join(ROOT, "demos", demo)) as data:
        expert_terminations = int(data["terminations"].sum())
    assert scalar_series(run_dir, "teacher/absorbing_pairs_expert")[-1] == expert_terminations


def test_no_absorbing_reward_without_the_flag(tmp_path):
    proc = run_script("gail_ppo.py", "--env-id", "Hopper-v5", "--demo-path", os.path.join(ROOT, "demos", "Hopper-v5.npz"),
                      *TINY, "--total-timesteps", "256", "--eval-every", "0", "--eval-episodes", "1",
                      "--no-absorbing", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    (run_dir,) = run_dirs(tmp_path)
    assert not scalar_series(run_dir, "teacher/reward_absorbing")
    assert scalar_series(run_dir, "teacher/reward_mean")
