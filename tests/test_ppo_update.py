"""PPO's bootstrap at time limits, reward scaling, advantage estimate and update, the shared sections every PPO
script runs (`rollout-env`, `reward-scaling`, `gae`, `ppo-update`, `ppo-step`), executed as written on batches set
by hand, against the discounted return's running std, GAE, the clipped surrogate, the value loss and the
Gaussian's entropy computed here from their definitions (Schulman et al. 2016, 2017), and the observation
normaliser against pooled statistics: a changed clip, sign, coefficient or episode cut fails it. The sections are
word-for-word the same in every script (test_shared_sections), so ppo.py's copy stands for all."""

import math
import types

import numpy as np
import pytest
import torch

import ppo
from conftest import run_script_sections


def run_sections(first, last, **names):
    return run_script_sections("ppo.py", ppo, first, last, **names)


def update_args(N, **overrides):
    """The flags the `ppo-update`/`ppo-step` sections read, for one minibatch of all N transitions."""
    base = dict(batch_size=N, minibatch_size=N, update_epochs=1, clip_coef=0.2, norm_adv=True, clip_vloss=False,
                ent_coef=0.0, vf_coef=0.5, max_grad_norm=0.5, target_kl=None)
    return types.SimpleNamespace(**dict(base, **overrides))


def test_gae_sums_discounted_td_errors_within_each_episode():
    T, E, gamma, lam = 7, 3, 0.9, 0.8
    gen = torch.Generator().manual_seed(0)
    rewards, values = torch.randn(T, E, generator=gen), torch.randn(T, E, generator=gen)
    ends = torch.zeros(T, E)
    ends[2, 0], ends[4, 1], ends[6, 2] = 1.0, 1.0, 1.0  # an episode ends there (the next row is a new one's)
    truncation_bootstrap = torch.zeros(T, E)
    truncation_bootstrap[4, 1] = 0.37  # that end was a time limit: γ·V(final obs)
    next_value = torch.randn(E, generator=gen)
    agent = types.SimpleNamespace(normalize=lambda x: x, get_value=lambda x: next_value.clone())
    args = types.SimpleNamespace(num_steps=T, gamma=gamma, gae_lambda=lam)
    ns = run_sections("gae", "gae", agent=agent, args=args, rewards=rewards, values=values, ends=ends,
                      truncation_bootstrap=truncation_bootstrap, next_obs_raw=np.zeros((E, 1)),
                      obs=torch.zeros(T, E, 1), logprobs=torch.zeros(T, E), actions=torch.zeros(T, E, 1),
                      obs_dim=1, act_dim=1)
    # A_t = Σ_l (γλ)^l δ_{t+l} over the rest of t's episode, δ_t = r_t + b_t + γ V_{t+1} (0 after an end) − V_t
    for e in range(E):
        v_next = [values[t + 1, e].item() if t + 1 < T else next_value[e].item() for t in range(T)]
        delta = [rewards[t, e].item() + truncation_bootstrap[t, e].item()
                 + gamma * v_next[t] * (1 - ends[t, e].item()) - values[t, e].item() for t in range(T)]
        for t in range(T):
            expected, weight = 0.0, 1.0
            for u in range(t, T):
                expected += weight * delta[u]
                if ends[u, e]:
                    break
                weight *= gamma * lam
            assert ns["advantages"][t, e].item() == pytest.approx(expected, abs=1e-5), (t, e)
    assert torch.allclose(ns["b_returns"], (ns["advantages"] + values).reshape(-1))


@pytest.mark.parametrize("clip_vloss", [False, True])
def test_the_update_minimises_the_clipped_surrogate_value_loss_and_entropy_bonus(clip_vloss):
    N, OBS, ACT, clip, ent_coef, vf_coef = 64, 3, 2, 0.2, 0.01, 0.7  # not the defaults: a flag ignored fails
    torch.manual_seed(0)
    agent = ppo.Agent(OBS, ACT, 16, norm_obs=False, init_logstd=-0.5)
    gen = torch.Generator().manual_seed(1)
    b_obs, b_actions = torch.randn(N, OBS, generator=gen), torch.randn(N, ACT, generator=gen)
    with torch.no_grad():  # log π and V of the current weights, by hand
        mean, log_std = agent.actor_mean(b_obs), agent.actor_logstd.expand(N, ACT)
        log_pi = (-0.5 * ((b_actions - mean) / log_std.exp()) ** 2 - log_std - 0.5 * math.log(2 * math.pi)).sum(1)
        value = agent.critic(b_obs).view(-1)
    log_ratio = torch.linspace(-0.6, 0.6, N)[torch.randperm(N, generator=gen)]  # ratios 0.55 … 1.82
    b_advantages = torch.randn(N, generator=gen)
    b_values = value + 0.5 * torch.randn(N, generator=gen)  # the rollout's V: the clip of V binds for some
    b_returns = value + torch.randn(N, generator=gen)
    args = update_args(N, clip_coef=clip, clip_vloss=clip_vloss, ent_coef=ent_coef, vf_coef=vf_coef)

    def stop(message):
        raise AssertionError(message)

    ns = run_sections("ppo-update", "ppo-step", args=args, agent=agent, b_obs=b_obs, b_actions=b_actions,
                      b_logprobs=log_pi - log_ratio, b_advantages=b_advantages, b_values=b_values,
                      b_returns=b_returns, optimizer=torch.optim.SGD(agent.parameters(), lr=0.0), global_step=0,
                      stop=stop)

    r, adv = np.exp(log_ratio.numpy().astype(np.float64)), b_advantages.numpy().astype(np.float64)
    adv = (adv - adv.mean()) / (adv.std(ddof=1) + 1e-8)
    # L^CLIP: min(r A, clip(r, 1 − ε, 1 + ε) A), i.e. r capped at 1 + ε where A > 0 and floored at 1 − ε where A < 0
    surrogate = np.where(adv > 0, np.minimum(r, 1 + clip) * adv, np.maximum(r, 1 - clip) * adv)
    v, v_old, ret = value.numpy(), b_values.numpy(), b_returns.numpy()
    if clip_vloss:
        v_clipped = v_old + np.clip(v - v_old, -clip, clip)
        value_loss = 0.5 * np.maximum((v - ret) ** 2, (v_clipped - ret) ** 2).mean()
    else:
        value_loss = 0.5 * ((v - ret) ** 2).mean()
    entropy = float((0.5 + 0.5 * math.log(2 * math.pi) + agent.actor_logstd.detach().numpy()).sum())
    assert ns["pg_loss"].item() == pytest.approx(-surrogate.mean(), abs=1e-5)
    assert ns["v_loss"].item() == pytest.approx(value_loss, rel=1e-5)
    assert ns["entropy_loss"].item() == pytest.approx(entropy, rel=1e-5)
    assert ns["loss"].item() == pytest.approx(-surrogate.mean() - ent_coef * entropy + vf_coef * value_loss, abs=1e-5)
    assert ns["clipfracs"] == [pytest.approx(float((np.abs(r - 1) > clip).mean()))]
    assert 0.3 < ns["clipfracs"][0] < 0.9  # the clip binds for some transitions and not for others


def test_each_epoch_is_a_fresh_partition_and_each_step_takes_its_own_minibatchs_gradient():
    """update_epochs passes over the batch, each a new random partition into minibatches (every transition once);
    each optimiser step gets the gradient of its own minibatch alone: with every transition alike, every step's
    gradient is the same (accumulated ones would grow)."""
    N, OBS, ACT, epochs = 8, 3, 2, 4
    torch.manual_seed(0)
    np.random.seed(0)
    agent = ppo.Agent(OBS, ACT, 16, norm_obs=False, init_logstd=-0.5)
    seen, forward = [], agent.get_action_and_value

    def recording(x, action=None):
        seen.append(x[:, 0].long().tolist())
        return forward(x, action)

    class RecordingOptimizer:
        param_groups = [{"lr": 0.0}]

        def __init__(self, params):
            self.params, self.grads = list(params), []

        def zero_grad(self):
            for p in self.params:
                p.grad = None

        def step(self):  # the weights stay: every minibatch is scored at the same ones
            self.grads.append(torch.cat([p.grad.flatten() for p in self.params]).clone())

    def stop(message):
        raise AssertionError(message)

    def update(b_obs, b_actions, b_advantages, norm_adv):
        optimizer = RecordingOptimizer(agent.parameters())
        run_sections("ppo-update", "ppo-step", agent=agent, b_obs=b_obs, b_actions=b_actions, b_logprobs=torch.zeros(N),
                     b_advantages=b_advantages, b_values=torch.zeros(N), b_returns=torch.ones(N),
                     optimizer=optimizer, global_step=0, stop=stop,
                     args=update_args(N, minibatch_size=N // 2, update_epochs=epochs, norm_adv=norm_adv))
        return optimizer.grads

    agent.get_action_and_value = recording
    distinct = torch.cat([torch.arange(N, dtype=torch.float32)[:, None], torch.zeros(N, OBS - 1)], 1)
    update(distinct, torch.zeros(N, ACT), torch.linspace(-1, 1, N), norm_adv=True)
    passes = [seen[2 * e] + seen[2 * e + 1] for e in range(epochs)]
    assert all(sorted(p) == list(range(N)) for p in passes)  # each pass: every transition once
    partitions = {tuple(sorted(map(frozenset, (seen[2 * e], seen[2 * e + 1])), key=min)) for e in range(epochs)}
    assert len(partitions) > 1 and passes[0] != list(range(N))  # reshuffled, not the batch's own order

    alike = torch.ones(N, OBS)
    grads = update(alike, torch.full((N, ACT), 0.3), torch.full((N,), 0.5), norm_adv=False)  # (normalised: 0)
    assert len(grads) == 2 * epochs and grads[0].abs().sum() > 0
    for g in grads[1:]:
        assert torch.allclose(g, grads[0], atol=1e-6)


def pooled_with_prior(rows, prior=1e-4):
    """Mean and variance of `rows` pooled with RunningMeanStd's prior (mean 0, var 1, weight `prior`): the
    count-weighted variances plus the spread of the two means."""
    n, mean = len(rows), rows.mean(0)
    return n * mean / (n + prior), (prior + n * rows.var(0) + mean**2 * prior * n / (n + prior)) / (n + prior)


@pytest.mark.parametrize("carried", [False, True])
def test_rewards_are_divided_by_the_running_std_of_the_discounted_return_and_clipped(carried):
    """`reward-scaling` (CleanRL's NormalizeReward): G_t = γ G_{t−1} + r_t, restarted after each episode end and
    carried over from the previous rollout; every G_t joins the running statistics, whose prior is mean 0, var 1
    with weight 1e-4; the rewards are divided by their std and clipped at ±reward_clip."""
    T, E, gamma, clip = 6, 3, 0.9, 0.8
    gen = torch.Generator().manual_seed(1)
    raw = torch.randn(T, E, generator=gen) * 3 + 1
    ends = torch.zeros(T, E)
    ends[1, 0], ends[3, 2], ends[4, 2] = 1.0, 1.0, 1.0
    start = np.array([0.5, -2.0, 4.0]) if carried else np.zeros(E)
    args = types.SimpleNamespace(num_steps=T, gamma=gamma, reward_norm=True, reward_clip=clip)
    ns = run_sections("reward-scaling", "reward-scaling", args=args, rewards=raw.clone(), ends=ends,
                      discounted_return=start.copy(), return_rms=ppo.RunningMeanStd(()))
    returns, g = [], start.astype(float).copy()
    for t in range(T):  # by hand, one env at a time
        for e in range(E):
            g[e] = gamma * g[e] + raw[t, e].item()
            returns.append(g[e])
            if ends[t, e]:
                g[e] = 0.0
    _, var = pooled_with_prior(np.array(returns))
    expected = np.clip(raw.numpy() / np.sqrt(var + 1e-8), -clip, clip)
    assert np.allclose(ns["rewards"].numpy(), expected, atol=1e-5)
    assert (np.abs(expected) == clip).any() and (np.abs(expected) < clip).any()  # the clip binds, not everywhere
    assert np.allclose(ns["discounted_return"], g)  # carried into the next rollout


def test_the_observation_normaliser_pools_every_batch_and_clips_at_ten_std():
    """RunningMeanStd (`normaliser`) after batches of unequal means and sizes holds the statistics of all their
    rows pooled with its prior (mean 0, var 1, weight 1e-4); forward standardises and clips to ±10."""
    gen = np.random.default_rng(0)
    batches = [gen.normal(loc, scale, size=(n, 2)) for loc, scale, n in ((5.0, 1.0, 7), (-3.0, 2.0, 3), (0.0, 0.5, 11))]
    rms = ppo.RunningMeanStd(2)
    for batch in batches:
        rms.update(batch)
    expected_mean, expected_var = pooled_with_prior(np.concatenate(batches))
    assert np.allclose(rms.mean.numpy(), expected_mean) and np.allclose(rms.var.numpy(), expected_var)
    std = np.sqrt(expected_var + 1e-8)
    x = np.stack([expected_mean + 3 * std, expected_mean - 25 * std])
    assert np.allclose(rms(x).numpy(), [[3.0, 3.0], [-10.0, -10.0]], atol=1e-5)


def test_a_time_limit_bootstraps_from_the_episodes_own_last_observation():
    """The `rollout-env` section as written, on a stub vector env with SAME_STEP autoreset: env 1's episode is cut
    by its time limit, env 2's terminates. The observation returned with them is already the next episode's; the
    cut one is bootstrapped with γ·V of its true last observation (info['final_obs']), the terminated one not."""
    gamma, reset_obs = 0.9, np.array([[1.0, 1.0], [50.0, 50.0], [60.0, 60.0]])
    final_obs = np.empty(3, dtype=object)
    final_obs[1], final_obs[2] = np.array([7.0, 3.0]), np.array([9.0, 9.0])
    infos = {"final_obs": final_obs, "_final_obs": np.array([False, True, True]),
             "final_info": {"episode": {"r": np.array([0.0, 5.0, 6.0]), "l": np.array([0, 10, 4])},
                            "_episode": np.array([False, True, True])}}
    envs = types.SimpleNamespace(step=lambda action: (reset_obs, np.ones(3), np.array([False, False, True]),
                                                      np.array([False, True, False]), infos))
    value = lambda x: torch.as_tensor(x, dtype=torch.float32).sum(1, keepdim=True)  # noqa: E731  V(s) = Σ s
    agent = types.SimpleNamespace(normalize=lambda x: x, get_value=value)
    ns = run_sections("rollout-env", "rollout-env", envs=envs, env_action=np.zeros((3, 1)), step=0,
                      rewards=torch.zeros(1, 3), ends=torch.zeros(1, 3), truncation_bootstrap=torch.zeros(1, 3),
                      agent=agent, args=types.SimpleNamespace(timeout_terminal=False, gamma=gamma),
                      writer=types.SimpleNamespace(add_scalar=lambda *a: None), global_step=0, recent_returns=[])
    assert ns["truncation_bootstrap"][0].tolist() == pytest.approx([0.0, gamma * 10.0, 0.0])
    assert ns["ends"][0].tolist() == [0.0, 1.0, 1.0] and ns["recent_returns"] == [5.0, 6.0]
    assert ns["next_obs_raw"] is reset_obs  # the policy acts next on the new episodes' first observations


def test_weights_that_turn_non_finite_on_a_finite_loss_stop_the_run_before_they_act():
    """The update's guard (`ppo-step`): a step that leaves a weight inf, though the loss was finite, stops the run
    (with the last good checkpoint) before the weights act or are checkpointed."""
    torch.manual_seed(0)
    agent = ppo.Agent(3, 2, 8, norm_obs=False)
    N = 16

    class Diverging(torch.optim.SGD):
        def step(self, closure=None):
            with torch.no_grad():
                agent.actor_logstd.fill_(float("inf"))

    args = update_args(N)
    stops = []

    def stop(message):
        stops.append(message)
        raise SystemExit(message)

    with pytest.raises(SystemExit, match="the student's weights diverged"):
        run_sections("ppo-update", "ppo-step", args=args, agent=agent, b_obs=torch.randn(N, 3),
                     b_actions=torch.randn(N, 2), b_logprobs=torch.zeros(N), b_advantages=torch.randn(N),
                     b_values=torch.zeros(N), b_returns=torch.zeros(N), global_step=7, stop=stop,
                     optimizer=Diverging(agent.parameters(), lr=0.0))
    assert stops == ["error: the student's weights diverged (inf or NaN) at step 7"]


def test_the_step_clips_the_gradient_norm_and_target_kl_ends_the_epochs():
    """One SGD step (lr 1) moves the weights by exactly max_grad_norm when the gradient is longer than that; with
    --target-kl below the first minibatch's approx_kl the update stops after its first epoch (of 3)."""
    N = 32
    gen = torch.Generator().manual_seed(2)
    batch = dict(b_obs=torch.randn(N, 3, generator=gen), b_actions=torch.randn(N, 2, generator=gen),
                 b_logprobs=torch.randn(N, generator=gen), b_advantages=torch.randn(N, generator=gen),
                 b_values=torch.zeros(N), b_returns=100 * torch.ones(N))  # far off: a long value gradient
    for target_kl, epochs in ((None, 3), (1e-9, 1)):
        torch.manual_seed(0)
        agent = ppo.Agent(3, 2, 16, norm_obs=False)
        before = torch.cat([p.detach().flatten().clone() for p in agent.parameters()])
        args = update_args(N, update_epochs=3, target_kl=target_kl)
        ns = run_sections("ppo-update", "ppo-step", args=args, agent=agent, global_step=0, stop=None,
                          optimizer=torch.optim.SGD(agent.parameters(), lr=1.0), **batch)
        moved = torch.cat([p.detach().flatten() for p in agent.parameters()]) - before
        assert len(ns["clipfracs"]) == epochs
        if epochs == 1:
            assert moved.norm().item() == pytest.approx(0.5, rel=1e-3)
        else:  # three steps of length 0.5 each
            assert 0.5 < moved.norm().item() <= 1.5 + 1e-4
