"""gail_ppo.py: each variant's discriminator learns a separable pair of batches; AIRL's reward; WAIL's
penalty; VAIL's dual coefficient; every variant end to end."""

import contextlib
import importlib
import json
import os
import types

import pytest
import torch

import gail_ppo as gp
from conftest import TINY, run_dirs, run_script, run_script_sections, scalar_series

OBS, ACT = 3, 2


def fixed_batches(n=256, seed=0):
    """Expert pairs around +1, agent pairs around −1 (separable), with next states and terminations."""
    gen = torch.Generator().manual_seed(seed)
    def pairs(centre):
        return (centre + 0.3 * torch.randn(n, OBS, generator=gen), centre + 0.3 * torch.randn(n, ACT, generator=gen),
                centre + 0.3 * torch.randn(n, OBS, generator=gen), torch.zeros(n))
    return pairs(1.0), pairs(-1.0)


def policy():
    torch.manual_seed(0)
    return gp.Agent(OBS, ACT, 32, norm_obs=False)


@pytest.mark.parametrize("variant", ["gail", "vail", "wail", "airl"])
def test_discriminator_learns_separable_batches(variant):
    torch.manual_seed(1)
    args = gp.Args(variant=variant, disc_hidden_size=64)
    disc, agent = gp.Discriminator(OBS, ACT, args), policy()
    opt = torch.optim.Adam(disc.parameters(), lr=1e-3)
    expert, agent_pairs = fixed_batches()
    losses = []
    for _ in range(150):
        loss, _ = gp.discriminator_loss(disc, agent, expert, agent_pairs, args, vail_beta=0.1)
        opt.zero_grad()
        loss.backward()
        opt.step()
        losses.append(loss.item())
    assert sum(losses[-10:]) / 10 < losses[0] - 0.3, losses[::30]
    # one call on both sets, as the script scores a rollout (WAIL's centre is one shift for the whole call)
    rewards = gp.reward_logit(disc, agent, *(torch.cat(pair) for pair in zip(expert, agent_pairs)), args,
                              expert_pairs=expert)
    r_expert, r_agent = rewards[:len(expert[0])], rewards[len(expert[0]):]
    assert (r_expert.min() > r_agent.max()) or (r_expert > r_agent.median()).float().mean() > 0.98


def test_airl_reward_is_f_minus_log_pi():
    torch.manual_seed(2)
    args = gp.Args(variant="airl", disc_hidden_size=16, gamma=0.9)
    disc, agent = gp.Discriminator(OBS, ACT, args), policy()
    s, a, s_next, term = fixed_batches(8)[0]
    term = torch.tensor([0.0, 1.0] * 4)
    with torch.no_grad():
        f = disc.g(torch.cat([s, a], 1))[:, 0] + 0.9 * (1 - term) * disc.h(s_next)[:, 0] - disc.h(s)[:, 0]
        log_pi = agent.get_action_and_value(s, a)[1]
    assert torch.allclose(gp.reward_logit(disc, agent, s, a, s_next, term, args), f - log_pi, atol=1e-6)
    # At a termination h(s') does not enter: changing s' there changes nothing.
    moved = s_next.clone()
    moved[1] += 5.0
    assert torch.allclose(gp.reward_logit(disc, agent, s, a, moved, term, args)[1],
                          gp.reward_logit(disc, agent, s, a, s_next, term, args)[1])


def test_wail_gradient_penalty_zero_for_1_lipschitz_critic_positive_otherwise():
    x_e, x_a = torch.randn(64, 5), torch.randn(64, 5)
    w = torch.randn(5)
    unit = lambda x: x @ (w / w.norm())           # ‖∇f‖ = 1 everywhere
    steep = lambda x: x @ (3 * w / w.norm())      # ‖∇f‖ = 3
    assert gp.gradient_penalty(unit, x_e, x_a).item() < 1e-10
    assert abs(gp.gradient_penalty(steep, x_e, x_a).item() - 4.0) < 1e-4
    # WAIL's loss is E f(agent) − E f(expert) + λ·penalty: with a linear critic of slope 3 the penalty is (3 − 1)²
    args = gp.Args(variant="wail", disc_hidden_size=16, gp_lambda=7.0)
    disc = gp.Discriminator(OBS, ACT, args)
    disc.f = torch.nn.Linear(OBS + ACT, 1)
    with torch.no_grad():
        disc.f.weight.copy_(3 * w[:OBS + ACT] / w[:OBS + ACT].norm())
    expert, agent_pairs = fixed_batches(n=64)
    f = lambda pair: (torch.cat(pair[:2], 1) @ disc.f.weight[0] + disc.f.bias).detach()  # noqa: E731
    loss, stats = gp.discriminator_loss(disc, policy(), expert, agent_pairs, args, vail_beta=0.0)
    assert loss.item() == pytest.approx((f(agent_pairs).mean() - f(expert).mean()).item() + 7.0 * 4.0, abs=1e-4)
    assert stats["gradient_penalty"] == pytest.approx(4.0, abs=1e-4)


def test_wail_gradient_penalty_is_taken_between_the_expert_and_the_agent_pairs():
    """At x̂ = u·x_expert + (1 − u)·x_agent, u ~ U(0, 1): with f(x) = x₁²/2 (‖∇f‖ = |x₁|), experts at x₁ = 1 (where
    ‖∇f‖ = 1) and agents at x₁ = −3, x̂₁ = 4u − 3 is uniform on [−3, 1] and E(|x̂₁| − 1)² = ¼ ∫(|y| − 1)² dy = 5/6
    (0 if the penalty were taken at the expert pairs alone, 4 at the agents')."""
    torch.manual_seed(4)
    n = 40_000
    x_e = torch.cat([torch.ones(n, 1), torch.randn(n, 2)], 1)
    x_a = torch.cat([-3 * torch.ones(n, 1), torch.randn(n, 2)], 1)
    assert gp.gradient_penalty(lambda x: 0.5 * x[:, 0] ** 2, x_e, x_a).item() == pytest.approx(5 / 6, rel=0.02)


def test_vail_loss_adds_beta_times_the_codes_kl_above_its_target():
    """VAIL's loss = BCE + β·(E KL(N(μ, σ²) ‖ N(0, I)) − I_c), the KL over both sets' pairs: with the same ε (the
    RNG reset), the loss at β = 0.7 less the loss at β = 0 is 0.7·(KL − I_c), the KL written out here."""
    torch.manual_seed(5)
    args = gp.Args(variant="vail", disc_hidden_size=16, vail_info_constraint=0.3)
    disc, agent = gp.Discriminator(OBS, ACT, args), policy()
    expert, agent_pairs = fixed_batches(64)
    losses = {}
    for beta in (0.0, 0.7):
        torch.manual_seed(6)
        losses[beta] = gp.discriminator_loss(disc, agent, expert, agent_pairs, args, vail_beta=beta)[0].item()
    with torch.no_grad():
        code = disc.encoder(torch.cat([torch.cat([expert[0], agent_pairs[0]]), torch.cat([expert[1], agent_pairs[1]])], 1))
        mu, log_var = code[:, :args.vail_z_dim], code[:, args.vail_z_dim:]
        kl = (0.5 * (mu ** 2 + log_var.exp() - 1 - log_var)).sum(1).mean().item()
    assert losses[0.7] - losses[0.0] == pytest.approx(0.7 * (kl - 0.3), rel=1e-4, abs=1e-6)


def test_wail_center_pays_the_critic_less_its_midpoint_whatever_its_level():
    """--wail-center: the reward f − ½(mean f_expert + mean f_agent) puts the midpoint of the two means at 0, and a
    constant added to the critic (which its loss cannot see) changes nothing; without it the constant passes."""
    torch.manual_seed(3)
    expert, agent_pairs = fixed_batches(64)
    for center in (True, False):
        args = gp.Args(variant="wail", disc_hidden_size=16, wail_center=center)
        disc = gp.Discriminator(OBS, ACT, args)
        with torch.no_grad():
            f_expert, f_agent = disc(*expert[:2]), disc(*agent_pairs[:2])
        before = gp.reward_logit(disc, None, *agent_pairs, args, expert_pairs=expert)
        with torch.no_grad():
            disc.f[-1].bias += 30.0
        after = gp.reward_logit(disc, None, *agent_pairs, args, expert_pairs=expert)
        if center:
            expected = f_agent - (f_expert.mean() + f_agent.mean()) / 2
            assert torch.allclose(before, expected, atol=1e-5) and torch.allclose(after, before, atol=1e-4)
        else:
            assert torch.allclose(before, f_agent) and torch.allclose(after, before + 30.0, atol=1e-4)


def test_vail_coefficient_rises_when_kl_exceeds_target():
    args = gp.Args(variant="vail", vail_info_constraint=0.5, vail_beta_lr=0.1)
    assert gp.vail_beta_update(1.0, kl=2.0, args=args) == pytest.approx(1.15)
    assert gp.vail_beta_update(1.0, kl=0.1, args=args) == pytest.approx(0.96)
    assert gp.vail_beta_update(0.0, kl=0.1, args=args) == 0.0  # the dual variable stays ≥ 0


def test_vail_trains_on_a_sampled_code_and_rewards_its_mean():
    """VAIL's bottleneck (Peng et al., 2019): the training loss sees the code z = μ + σ·ε, reparameterised, so the
    BCE term alone (β = 0) moves the encoder's log σ² outputs; the reward reads the head at z = μ, deterministic."""
    torch.manual_seed(3)
    args = gp.Args(variant="vail", disc_hidden_size=16)
    disc, agent = gp.Discriminator(OBS, ACT, args), policy()
    expert, agent_pairs = fixed_batches(64)
    first = gp.discriminator_loss(disc, agent, expert, agent_pairs, args, vail_beta=0.0)[0]
    second = gp.discriminator_loss(disc, agent, expert, agent_pairs, args, vail_beta=0.0)[0]
    assert first.item() != second.item()  # a fresh ε each call
    first.backward()
    log_var_rows = disc.encoder[-1].weight.grad[args.vail_z_dim:]
    assert log_var_rows.abs().max() > 1e-6
    s, a = expert[0], expert[1]
    with torch.no_grad():
        mu = disc.encoder(torch.cat([s, a], 1))[:, :args.vail_z_dim]
        assert torch.allclose(gp.reward_logit(disc, agent, s, a, None, None, args), disc.head(mu).squeeze(1))


@pytest.mark.parametrize("variant", [["gail"], ["vail"], ["wail"], ["wail", "--no-wail-center"], ["airl"]],
                         ids=["gail", "vail", "wail", "wail-uncentred", "airl"])
def test_variant_end_to_end(tmp_path, hopper_demo, variant):
    proc = run_script("gail_ppo.py", "--variant", *variant, "--env-id", "Hopper-v5", "--demo-path", hopper_demo,
                      *TINY, "--total-timesteps", "256", "--eval-every", "0", "--disc-epochs", "2", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    (run_dir,) = run_dirs(tmp_path)
    final = json.load(open(os.path.join(run_dir, "final.json")))
    assert final["exp_name"] == "gail_ppo" and final["global_step"] == 256


def test_vail_coefficient_starts_at_its_initial_value(tmp_path, hopper_demo):
    """--vail-beta-init is the dual variable's value before its first update: held there by a zero dual step
    size, and moved from there (by lr × (KL − I_c) per teacher step) by a positive one."""
    logged = {}
    for beta_lr in ("0", "1e-3"):
        proc = run_script("gail_ppo.py", "--variant", "vail", "--vail-beta-init", "0.3", "--vail-beta-lr", beta_lr,
                          "--env-id", "Hopper-v5", "--demo-path", hopper_demo, *TINY, "--total-timesteps", "256",
                          "--eval-every", "0", "--disc-epochs", "2", "--exp-name", f"vail-lr{beta_lr}", cwd=tmp_path)
        assert proc.returncode == 0, proc.stderr
        (run_dir,) = [d for d in run_dirs(tmp_path) if f"vail-lr{beta_lr}" in d]
        logged[beta_lr] = scalar_series(run_dir, "teacher/vail_beta")
    assert logged["0"] == pytest.approx([0.3, 0.3])
    assert all(abs(b - 0.3) < 0.05 for b in logged["1e-3"]) and logged["1e-3"] != pytest.approx([0.3, 0.3])


@pytest.mark.parametrize("variant", ["gail", "vail"])
def test_softplus_reward_is_minus_log_one_minus_d(variant):
    """--gail-reward softplus pays −log(1 − D) with D = σ(logit) (computed here from D itself), the default the
    logit; VAIL's reward takes the encoder's mean (sample=False)."""
    logits = torch.tensor([-6.0, -1.0, 0.0, 0.5, 4.0])
    calls = []

    def disc(s, a, sample=True):
        calls.append(sample)
        return (logits, None) if variant == "vail" else logits

    s, a = torch.zeros(5, OBS), torch.zeros(5, ACT)
    d = torch.sigmoid(logits)
    for reward, expected in (("softplus", -torch.log(1 - d)), ("logit", logits)):
        args = gp.Args(variant=variant, gail_reward=reward)
        assert torch.allclose(gp.reward_logit(disc, None, s, a, s, torch.zeros(5), args), expected, atol=1e-5)
    assert calls == ([False, False] if variant == "vail" else [True, True])


def test_unknown_variant(tmp_path, hopper_demo):
    proc = run_script("gail_ppo.py", "--variant", "bcgan", "--demo-path", hopper_demo, cwd=tmp_path)
    assert proc.returncode != 0 and "Traceback" not in proc.stderr
    assert "invalid choice 'bcgan' for argument '--variant'" in proc.stderr  # tyro checks the Literal


@pytest.mark.parametrize("script", ["gail_ppo.py", "drail_ppo.py"])
def test_each_discriminator_step_takes_its_own_minibatchs_gradient_and_a_non_finite_loss_stops(script):
    """The `discriminator-step` section as written (GAIL's and DRAIL's): zeroed gradient, backward pass, Adam step,
    in that order, for every minibatch; a NaN loss stops the run (its last checkpoint kept) before any step."""
    module, calls = importlib.import_module(script[:-3]), []
    optimizer = types.SimpleNamespace(zero_grad=lambda: calls.append("zero_grad"), step=lambda: calls.append("step"))

    def stop(message):
        calls.append(message)
        raise SystemExit(message)

    for loss in (1.0, float("nan")):
        leaf = torch.zeros((), requires_grad=True)
        leaf.register_hook(lambda grad: calls.append("backward"))
        with contextlib.suppress(SystemExit):
            run_script_sections(script, module, "discriminator-step", "discriminator-step", d_loss=leaf + loss,
                                disc_optimizer=optimizer, stop=stop, global_step=7)
    assert calls == ["zero_grad", "backward", "step", "error: discriminator loss is nan at step 7"]
