"""fpo.py: the flow-matching losses behind its ratio, the ratio exactly 1 before the first update (and not with
the reference's fresh draws), the K-step Euler policy, and learning a contextual bandit."""

import csv
import os

import pytest
import torch

import fpo
from conftest import BANDIT, FAST, TINY, run_dirs, run_script, scalar_series


def tiny_agent(**overrides):
    args = fpo.Args(hidden_size=16, depth=2, num_inference_steps=3, **overrides)
    return fpo.FlowAgent(3, 2, args), args


def test_flow_losses_match_a_hand_computation():
    torch.manual_seed(0)
    agent, args = tiny_agent(fpo_num_pairs=3)
    s, a = torch.randn(4, 3), torch.randn(4, 2)
    taus, noises = fpo.draw_pairs(4, args, 2)
    losses = fpo.flow_losses(agent, s, a, taus, noises)
    assert losses.shape == (4, 3)  # N = --fpo-num-pairs (τ, ε) pairs per transition
    for b in range(4):
        for i in range(args.fpo_num_pairs):
            tau, eps = taus[b, i], noises[b, i]
            a_t = (1 - tau) * eps + tau * a[b]
            v = agent.velocity(a_t[None], tau[None], s[b][None])[0]
            assert torch.allclose(losses[b, i], ((v - (a[b] - eps)) ** 2).sum(), atol=1e-5)


def test_the_policy_integrates_k_euler_steps():
    torch.manual_seed(0)
    agent, _ = tiny_agent()
    s, a0 = torch.randn(5, 3), torch.randn(5, 2)
    a = a0.clone()
    for k in range(3):  # by hand: a ← a + v(a, k/K | s)/K
        a = a + agent.velocity(a, torch.full((5,), k / 3), s) / 3
    assert torch.allclose(agent.sample(s, a0), a, atol=1e-6)


@pytest.mark.parametrize("fresh_draws", [False, True])
def test_the_ratio_is_one_before_the_first_update_unless_draws_are_fresh(tmp_path, fake_env_demos, fresh_draws):
    proc = run_script("fpo.py", *BANDIT, "--total-timesteps", "512", "--eval-every", "0",
                      *(["--fresh-draws"] if fresh_draws else []), cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    (run_dir,) = run_dirs(tmp_path)
    deviation = scalar_series(run_dir, "losses/ratio_deviation_at_start")
    clipped = scalar_series(run_dir, "losses/clipfrac_at_start")
    assert len(deviation) == 2 and scalar_series(run_dir, "losses/clipfrac")
    # the first rollout's samples ≈ a_0 ~ N(0, 1) (a near-zero velocity at init): P(|a_i| > 1) ≈ 0.32 are clipped
    assert 0.2 < scalar_series(run_dir, "charts/action_clip_fraction")[0] < 0.45
    if fresh_draws:  # the reference's defect: most ratios already outside the 0.05 clip at identical weights
        assert min(clipped) > 0.5
    else:
        assert max(deviation) < 1e-5 and max(clipped) == 0.0


def test_fpo_learns_a_contextual_bandit(tmp_path, fake_env_demos):
    """Reward −‖a − c/2‖², c ~ U[−1, 1]²: the zero action earns −E‖c/2‖² = −1/6; FPO must get close to 0."""
    proc = run_script("fpo.py", *BANDIT, "--total-timesteps", "8192", "--eval-every", "0", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    (run_dir,) = run_dirs(tmp_path)
    (final,) = list(csv.DictReader(open(os.path.join(run_dir, "eval.csv"))))
    assert float(final["return_mean"]) > -0.01 and float(final["sampled_return_mean"]) > -0.05, final


def test_fpo_with_the_learned_reward_resumes_its_teacher(tmp_path, hopper_demo):
    """--reward fa-opd: the teacher (faopd_ppo.py's) is checkpointed with the policy and its optimiser, and a longer
    budget resumes them all from the finished run."""
    args = ["--reward", "fa-opd", "--env-id", "Hopper-v5", "--demo-path", hopper_demo, *TINY, *FAST["fpo.py"][2:],
            "--eval-every", "0"]
    assert run_script("fpo.py", *args, "--total-timesteps", "128", cwd=tmp_path).returncode == 0
    (run_dir,) = run_dirs(tmp_path)
    checkpoint = os.path.join(run_dir, "checkpoint.pt")
    first = torch.load(checkpoint, weights_only=False)
    assert first["teacher"] and first["teacher_optimizer"]["state"]  # trained
    proc = run_script("fpo.py", *args, "--total-timesteps", "256", "--resume", checkpoint, cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    second = torch.load(checkpoint, weights_only=False)
    assert second["global_step"] == 256 and any(
        not torch.equal(first["teacher"][k], second["teacher"][k]) for k in first["teacher"])
    steps = [{int(v["step"]) for v in state["teacher_optimizer"]["state"].values()} for state in (first, second)]
    assert steps[1] == {2 * n for n in steps[0]}  # its optimiser went on from the checkpoint: two iterations' steps
