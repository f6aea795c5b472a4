"""--cuda's plumbing, checked on the CPU: the networks that --cuda moves (FA-OPD's teacher, DRAIL's
discriminator, the BC policies) are put on the `meta` device with their inputs; a tensor made anywhere on the CPU
instead (a factory call without `device=`) then fails the computation, as it would on a GPU."""

import pytest
import torch

import bc_diffusion
import bc_flow
import drail_ppo
import faopd_ppo

OBS_DIM, ACT_DIM = 3, 2
META = torch.device("meta")


@pytest.mark.parametrize("sampler", ["conditional", "inpaint"])
def test_the_faopd_teacher_computes_on_its_device(sampler):
    args = faopd_ppo.Args(discrim_depth=2, discrim_num_unit=16, num_samples=4, chunk_size=16, teacher_dtype="float32")
    x_dim = OBS_DIM + ACT_DIM
    teacher = faopd_ppo.Teacher(x_dim, args).to(META)
    x1 = torch.zeros(6, x_dim, device=META)
    for common_random_numbers in (True, False):
        d0, d1 = faopd_ppo.estimate_dist(teacher, x1, 4, 0.5, "mean", common_random_numbers)
        assert d0.device == d1.device == META and d0.shape == (6,)
    d0, d1 = faopd_ppo.estimate_dist_chunked(teacher, x1, args)
    assert d0.device == META and d0.shape == (6,)
    assert faopd_ppo.conditional_flow_matching_error(teacher, x1, OBS_DIM, 0.5, "sum").device == META
    targets = faopd_ppo.generate(teacher, 3, 0.5, states=x1[:, :OBS_DIM], x_dim=x_dim, chunk_size=4, sampler=sampler)
    assert targets.device == META and targets.shape == (6, x_dim)
    joint = faopd_ppo.generate(teacher, 3, 0.5, num_samples=5, x_dim=x_dim)
    assert joint.device == META and joint.shape == (5, x_dim)


def test_the_drail_discriminator_computes_on_its_device():
    args = drail_ppo.Args(disc_hidden_size=16, diffusion_steps=10)
    disc = drail_ppo.DiffusionDiscriminator(OBS_DIM + ACT_DIM, args).to(META)
    for num_samples in (1, 3):  # the BCE's and the reward's
        logit = drail_ppo.drail_logit(disc, torch.zeros(6, OBS_DIM + ACT_DIM, device=META), num_samples)
        assert logit.device == META and logit.shape == (6,)

@pytest.mark.parametrize("policy", [
    lambda: bc_flow.FlowPolicy(OBS_DIM, ACT_DIM, bc_flow.Args(hidden_size=16, num_inference_steps=3)),
    lambda: bc_flow.FlowPolicy(OBS_DIM, ACT_DIM, bc_flow.Args(hidden_size=16, deterministic=True)),
    lambda: bc_diffusion.DiffusionPolicy(OBS_DIM, ACT_DIM, bc_diffusion.Args(hidden_size=16, num_diffusion_steps=5)),
    lambda: bc_diffusion.DiffusionPolicy(OBS_DIM, ACT_DIM, bc_diffusion.Args(hidden_size=16, num_diffusion_steps=10,
                                                                           num_inference_steps=3))],
    ids=["flow", "flow-deterministic", "ddpm", "ddim"])
def test_the_bc_policies_compute_on_their_device(policy):
    agent = policy().to(META)
    states = agent.normalize([[0.0] * OBS_DIM] * 6)
    assert states.device == META
    assert agent.loss(states, torch.zeros(6, ACT_DIM, device=META)).device == META
    assert agent.sample(states).device == META
