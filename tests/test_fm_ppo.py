"""fm_ppo.py: the flow policy's log-densities are densities (they integrate to 1 and match the sampler's
histogram), Hutchinson's estimator is unbiased for the exact trace, the chain's log-likelihood is the sum of its
Gaussian steps, the ratio is exactly 1 before the first update, and each log-density learns a contextual bandit."""

import csv
import os

import numpy as np
import pytest
import torch
from torch.distributions import Normal

import fm_ppo
from conftest import BANDIT, TINY, run_dirs, run_script, scalar_series
from test_faults import LEARNED_REWARD, check_a_killed_run_resumes_as_if_uninterrupted


def smooth_agent(act_dim, steps=50, **overrides):
    """A flow with a smooth, clearly non-trivial random velocity field (its last layer scaled up)."""
    torch.manual_seed(0)
    args = fm_ppo.Args(hidden_size=32, depth=2, num_inference_steps=steps, **overrides)
    agent = fm_ppo.FlowAgent(3, act_dim, args)
    with torch.no_grad():
        agent.velocity_net[-1].weight.mul_(20.0)
    return agent, args


@pytest.mark.parametrize("act_dim", [1, 2])
def test_the_cnf_log_density_integrates_to_one_and_matches_the_samples(act_dim):
    agent, _ = smooth_agent(act_dim)
    s = torch.randn(1, 3)
    edges = torch.linspace(-6, 6, 241 if act_dim == 1 else 81)
    centres, width = (edges[1:] + edges[:-1]) / 2, float(edges[1] - edges[0])
    grid = torch.cartesian_prod(*[centres] * act_dim).reshape(-1, act_dim)
    density = torch.cat([fm_ppo.cnf_log_prob(agent, s.expand(len(chunk), -1), chunk).exp().detach()
                         for chunk in grid.split(4096)])
    assert abs(density.sum().item() * width ** act_dim - 1) < 0.03
    with torch.no_grad():
        samples = agent.sample(s.expand(40_000, -1), torch.randn(40_000, act_dim))[:, -1]
    histogram = torch.from_numpy(np.histogramdd(samples.numpy(), bins=[edges.numpy()] * act_dim)[0]).float()
    histogram = histogram.reshape(-1) / (len(samples) * width ** act_dim)
    # total variation between the sampler's histogram and the density, both per unit area
    assert 0.5 * (histogram - density).abs().sum().item() * width ** act_dim < (0.05 if act_dim == 1 else 0.08)


def test_policy_noise_scale_is_the_source_std_of_the_sampler_and_both_densities():
    """--policy-noise-scale σ: with the velocity zeroed the flow is its source N(0, σ²I), so the rollout's samples
    have std σ and the cnf and chain log-densities (chain noise aside) are torch's Normal(0, σ) log-density."""
    torch.manual_seed(0)
    for scale in (0.4, 1.7):
        agent = fm_ppo.FlowAgent(3, 2, fm_ppo.Args(hidden_size=16, policy_noise_scale=scale))
        with torch.no_grad():
            agent.velocity_net[-1].weight.zero_()
            agent.velocity_net[-1].bias.zero_()
        s = torch.randn(20_000, 3)
        with torch.no_grad():
            actions = agent.get_action_and_value(s)[0]
        assert abs(actions.std().item() - scale) < 0.02 * scale
        a = torch.randn(6, 2)
        expected = Normal(0.0, scale).log_prob(a).sum(1)
        assert torch.allclose(fm_ppo.cnf_log_prob(agent, s[:6], a), expected, atol=1e-5)
        chains = a[:, None].expand(6, agent.num_steps + 1, 2)  # a zero-velocity chain that never moves
        agent.chain_std = 0.1
        steps = agent.num_steps * 2 * (-np.log(0.1) - 0.5 * np.log(2 * np.pi))
        assert torch.allclose(fm_ppo.chain_log_prob(agent, s[:6], chains), expected + steps, atol=1e-4)


def test_hutchinson_is_unbiased_for_the_exact_trace():
    agent, args = smooth_agent(3, steps=4)
    s, a = torch.randn(1, 3).expand(20_000, -1), torch.randn(1, 3).expand(20_000, -1)
    probes = torch.randint(0, 2, (20_000, 4, 3)).float() * 2 - 1
    exact = fm_ppo.cnf_log_prob(agent, s[:1], a[:1]).item()
    estimates = fm_ppo.cnf_log_prob(agent, s, a, probes).detach()
    assert abs(estimates.mean().item() - exact) < 4 * estimates.std().item() / np.sqrt(len(estimates)) + 1e-4
    assert estimates.std().item() > 1e-3  # a real estimator: the probes matter


def test_the_chain_log_likelihood_is_the_sum_of_its_gaussian_steps():
    agent, args = smooth_agent(2, steps=3, logprob="chain", chain_std=0.2)
    s = torch.randn(4, 3)
    with torch.no_grad():
        chains = agent.sample(s, torch.randn(4, 2), chain_std=0.2)
    by_hand = Normal(0.0, agent.noise_scale).log_prob(chains[:, 0]).sum(1)
    for k in range(3):
        mean = chains[:, k] + agent.velocity(chains[:, k], torch.full((4,), k / 3), s) / 3
        by_hand = by_hand + Normal(mean, 0.2).log_prob(chains[:, k + 1]).sum(1)
    assert torch.allclose(fm_ppo.chain_log_prob(agent, s, chains), by_hand, atol=1e-4)


@pytest.mark.parametrize("logprob", [["--logprob", "cnf"], ["--logprob", "cnf", "--trace", "exact"],
                                     ["--logprob", "chain"]], ids=["hutchinson", "exact", "chain"])
def test_fm_ppo_starts_at_ratio_one_and_learns_a_contextual_bandit(tmp_path, fake_env_demos, logprob):
    """Reward −‖a − c/2‖², c ~ U[−1, 1]²: the zero action earns −E‖c/2‖² = −1/6; FM-PPO must get close to 0."""
    proc = run_script("fm_ppo.py", *BANDIT, *logprob, "--total-timesteps", "8192", "--eval-every", "0", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    (run_dir,) = run_dirs(tmp_path)
    assert max(scalar_series(run_dir, "losses/ratio_deviation_at_start")) < 1e-5
    assert max(scalar_series(run_dir, "losses/logratio_bounded_fraction")) == 0  # the bound never binds here
    (final,) = list(csv.DictReader(open(os.path.join(run_dir, "eval.csv"))))
    assert float(final["return_mean"]) > -0.02 and float(final["sampled_return_mean"]) > -0.05, final


def test_the_ratio_is_exp_below_its_bound_and_finite_past_it():
    """A log-ratio of 110.7 (measured on Maze2d) overflowed exp to inf and the loss with it: the bounded ratio is
    finite with no gradient there, and is exp, with exp's gradient, everywhere below the bound."""
    values = np.array([-230.0, -1.0, 0.5, 19.0, 110.7], dtype=np.float32)  # ratios outside the clip range only
    logratio = torch.tensor(values, requires_grad=True)
    ratio = fm_ppo.ppo_ratio(logratio)
    advantages = -torch.ones(5)  # A < 0: PPO keeps the unclipped r·A, so an infinite r would make the loss infinite
    loss = torch.max(-advantages * ratio, -advantages * torch.clamp(ratio, 0.8, 1.2)).sum()
    loss.backward()
    assert torch.isfinite(loss) and torch.isfinite(logratio.grad).all()
    below = np.exp(values[:4])  # float32, as the script computes it
    np.testing.assert_allclose(ratio[:4].detach().numpy(), below, rtol=1e-6)
    # d(r·|A|)/d log r = r where the unclipped term is kept (r > 1.2), 0 where the clipped one is (r < 0.8)
    np.testing.assert_allclose(logratio.grad[:4].numpy(), np.where(below > 1.2, below, 0.0), rtol=1e-6)
    assert ratio[4].item() == pytest.approx(np.exp(fm_ppo.MAX_LOGRATIO), rel=1e-6) and logratio.grad[4].item() == 0


def test_fm_a2c_learns_a_contextual_bandit(tmp_path, fake_env_demos):
    """FM-A2C: the actor's reparameterised sample climbs Q (frozen for that term), on two time scales."""
    proc = run_script("fm_ppo.py", *BANDIT, "--variant", "a2c", "--total-timesteps", "32768", "--eval-every", "0",
                      cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    (run_dir,) = run_dirs(tmp_path)
    assert scalar_series(run_dir, "losses/q_loss")
    assert min(scalar_series(run_dir, "losses/actor_grad_norm")) > 0  # the diagnostic of an actor that stalls
    # the first rollout's samples ≈ a_0 ~ N(0, 1) (a near-zero velocity at init): P(|a_i| > 1) ≈ 0.32 are clipped
    assert 0.2 < scalar_series(run_dir, "charts/action_clip_fraction")[0] < 0.45
    (final,) = list(csv.DictReader(open(os.path.join(run_dir, "eval.csv"))))
    assert float(final["return_mean"]) > -0.05, final


def test_fm_a2c_actor_learning_rate_is_its_own_and_anneals_with_the_critics(tmp_path, fake_env_demos):
    """--actor-learning-rate sets the actor's step size (the slower time scale), annealed by the critics' fraction."""
    proc = run_script("fm_ppo.py", *BANDIT, "--variant", "a2c", "--learning-rate", "1e-3", "--actor-learning-rate",
                      "3e-4", "--total-timesteps", "1024", "--eval-every", "0", "--eval-episodes", "1", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    (run_dir,) = run_dirs(tmp_path)
    critic, actor = scalar_series(run_dir, "charts/learning_rate"), scalar_series(run_dir, "charts/actor_learning_rate")
    iterations = 1024 // (16 * 16)
    fractions = [1 - i / iterations for i in range(iterations)]  # --anneal-lr's schedule, first iteration at 1
    assert actor == pytest.approx([3e-4 * f for f in fractions]) and critic == pytest.approx([1e-3 * f for f in fractions])


def test_fm_a2c_actor_term_moves_the_actor_not_q():
    agent, _ = smooth_agent(2, steps=3, variant="a2c")
    low, high = torch.full((2,), -1e3), torch.full((2,), 1e3)  # bounds no sample reaches
    actor_loss, q_loss = fm_ppo.a2c_losses(agent, torch.randn(8, 3), torch.randn(8, 2), torch.randn(8), low, high)
    actor_loss.backward()
    assert all(w.grad is None for w in agent.q_net.parameters())  # Q frozen for the actor's term
    assert all(w.grad is not None and w.grad.abs().sum() > 0 for w in agent.velocity_net.parameters())
    q_loss.backward()
    assert all(w.grad is not None for w in agent.q_net.parameters())


def test_fm_a2c_climbs_q_at_clipped_samples_and_fits_q_at_the_executed_actions():
    """Q is only ever fitted inside the bounds, so the actor's sample is clipped to them before Q: a flow that
    sends every sample to +50 is scored at the bound, and gets no push further out."""
    agent, _ = smooth_agent(2, steps=3, variant="a2c")
    with torch.no_grad():
        agent.velocity_net[-1].weight.zero_()
        agent.velocity_net[-1].bias.fill_(50.0)
    s, executed, returns = torch.randn(8, 3), torch.rand(8, 2) * 2 - 1, torch.randn(8)
    low, high = torch.tensor([-1.0, -0.5]), torch.tensor([1.0, 0.5])
    actor_loss, q_loss = fm_ppo.a2c_losses(agent, s, executed, returns, low, high)
    with torch.no_grad():
        q_at_bound = agent.q_net(torch.cat([s, high.expand(8, 2)], 1)).mean()
        q_fit = 0.5 * ((agent.q_net(torch.cat([s, executed], 1)).view(-1) - returns) ** 2).mean()
    assert actor_loss.item() == pytest.approx(-q_at_bound.item(), abs=1e-6)
    assert q_loss.item() == pytest.approx(q_fit.item(), abs=1e-6)
    actor_loss.backward()
    assert all(w.grad is None or w.grad.abs().max() == 0 for w in agent.velocity_net.parameters())


def test_fm_ppo_with_action_distillation_on_the_learned_reward(tmp_path, hopper_demo):
    """FM-PPO + AD: FA-OPD's teacher supplies the reward and the action targets; the AD term is logged, and it
    shrinks as the policy's deployed action is pulled to the targets (a high β, so that it dominates)."""
    proc = run_script("fm_ppo.py", "--reward", "fa-opd", "--beta", "50", "--env-id", "Hopper-v5", "--demo-path",
                      hopper_demo, *TINY, "--num-samples", "8", "--disc-updates", "2", "--fm-num-steps", "5",
                      "--update-epochs", "4", "--total-timesteps", "512", "--eval-every", "0", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    (run_dir,) = run_dirs(tmp_path)
    ad = scalar_series(run_dir, "losses/action_distillation")
    assert len(ad) == 4 and np.isfinite(ad).all() and ad[-1] < ad[0], ad
    assert min(scalar_series(run_dir, "teacher/reward_mean")) > 0  # the learned reward, offset


@pytest.mark.parametrize("extra", [
    ["--variant", "a2c"],  # two optimiser groups (critics, actor), a Q critic
    ["--reward", "fa-opd", "--beta", "2", *LEARNED_REWARD, "--num-samples", "8", "--disc-updates", "2",
     "--fm-num-steps", "2", "--trace", "exact"]], ids=["fm-a2c", "fm-ppo-ad"])
def test_a_killed_flow_policy_run_resumes_as_if_uninterrupted(tmp_path, extra):
    """The flow heads' own state (the velocity net, FM-A2C's two optimiser groups and Q, FA-OPD's teacher and its
    optimiser): killed in the final evaluation, the resumed run ends bit-exactly as the uninterrupted one."""
    check_a_killed_run_resumes_as_if_uninterrupted(tmp_path, "fm_ppo.py", extra)
