"""drail_ppo.py: the diffusion discriminator's D and reward, learning a separable pair, end to end."""

import json
import os

import torch

import drail_ppo as dr
from conftest import TINY, run_dirs, run_script


def test_d_is_softmax_of_negative_denoising_losses_and_reward_is_its_logit():
    torch.manual_seed(0)
    model = dr.DiffusionDiscriminator(4, dr.Args(disc_hidden_size=32, disc_depth=2, diffusion_steps=50))
    x = torch.randn(16, 4)
    torch.manual_seed(1)
    loss_agent, loss_expert = dr.denoising_losses(model, x, 3)
    torch.manual_seed(1)
    logit = dr.drail_logit(model, x, 3)
    d_softmax = torch.softmax(torch.stack([-loss_expert, -loss_agent], 1), 1)[:, 0]
    assert torch.allclose(torch.sigmoid(logit), d_softmax, atol=1e-6)
    assert torch.allclose(logit, loss_agent - loss_expert)
    assert (loss_agent > 0).all() and (loss_expert > 0).all()


def test_diffusion_discriminator_learns_separable_batches():
    torch.manual_seed(2)
    gen = torch.Generator().manual_seed(3)
    model = dr.DiffusionDiscriminator(4, dr.Args(disc_hidden_size=64, disc_depth=3, diffusion_steps=100))
    opt = torch.optim.Adam(model.parameters(), lr=1e-3)
    x_e = 1.0 + 0.2 * torch.randn(256, 4, generator=gen)
    x_a = -1.0 + 0.2 * torch.randn(256, 4, generator=gen)
    losses = []
    for _ in range(400):
        loss, _ = dr.discriminator_loss(model, x_e, x_a)
        opt.zero_grad()
        loss.backward()
        opt.step()
        losses.append(loss.item())
    assert sum(losses[-20:]) / 20 < losses[0] - 0.3
    with torch.no_grad():
        r_e, r_a = dr.drail_logit(model, x_e, 16), dr.drail_logit(model, x_a, 16)
    assert (r_e > r_a.median()).float().mean() > 0.95 and r_e.mean() > r_a.mean() + 1.0


def test_end_to_end(tmp_path, hopper_demo):
    proc = run_script("drail_ppo.py", "--env-id", "Hopper-v5", "--demo-path", hopper_demo, *TINY,
                      "--total-timesteps", "256", "--eval-every", "0", "--disc-epochs", "2", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    (run_dir,) = run_dirs(tmp_path)
    assert json.load(open(os.path.join(run_dir, "final.json")))["exp_name"] == "drail_ppo"


def test_noise_schedules():
    """Both schedules fall from ≈ 1 (clean) to ≈ 0 (pure noise); the cosine one keeps more signal mid-way,
    which is why DRAIL uses it: under the linear one most steps k carry almost nothing of x."""
    cosine = dr.ddpm_alpha_bars(dr.Args(beta_schedule="cosine"))
    linear = dr.ddpm_alpha_bars(dr.Args(beta_schedule="linear"))
    for ab in (cosine, linear):
        assert ab.shape == (1000,) and (ab[1:] < ab[:-1]).all()
        assert ab[0] > 0.999 and ab[-1] < 1e-3
    assert (cosine > 0.1).float().mean() > 0.75 and (linear > 0.1).float().mean() < 0.5
    # The linear one's β range is --beta-start … --beta-end: ᾱ_0 = 1 − β_start, ᾱ_{T−1} = Π (1 − β_j) by hand.
    short = dr.ddpm_alpha_bars(dr.Args(beta_schedule="linear", diffusion_steps=3, beta_start=0.1, beta_end=0.3))
    assert torch.allclose(short, torch.tensor([0.9, 0.9 * 0.8, 0.9 * 0.8 * 0.7]))


def test_conditioning_reaches_every_layer_only_when_asked():
    x, k, c = torch.randn(8, 4), torch.randint(100, (8,)), torch.ones(8)
    for every in (True, False):
        model = dr.DiffusionDiscriminator(4, dr.Args(disc_hidden_size=16, disc_depth=3, diffusion_steps=100,
                                                     cond_every_layer=every))
        assert model(x, k, c).shape == (8, 4)
        extra = [layer.in_features - 16 for layer in model.hidden[1:]]
        assert extra == ([2 * (16 // 2) + 2] * 2 if every else [0, 0])
