"""bc_flow.py and bc_diffusion.py: both clone a two-mode action distribution; end-to-end runs; save/reload."""

import json
import os

import pytest
import torch

import bc_diffusion
import bc_flow
from conftest import last_line, run_dirs, run_script

MODULES = {"bc_flow": bc_flow, "bc_diffusion": bc_diffusion}


def two_mode_data(n, gen):
    """1-D state s ~ U(−1, 1); 2-D action at +(0.8, 0.8) with probability 0.7 if s > 0 else 0.3, otherwise at
    −(0.8, 0.8); std 0.05. The conditional mean lies between the modes, where no action is."""
    s = torch.rand(n, 1, generator=gen) * 2 - 1
    p_plus = torch.where(s[:, 0] > 0, 0.7, 0.3)
    sign = torch.where(torch.rand(n, generator=gen) < p_plus, 1.0, -1.0)
    return s, sign[:, None] * torch.tensor([0.8, 0.8]) + 0.05 * torch.randn(n, 2, generator=gen)


def fit(policy, steps=2500, lr=2e-3):
    gen = torch.Generator().manual_seed(0)
    opt = torch.optim.Adam(policy.parameters(), lr=lr)
    for _ in range(steps):
        s, a = two_mode_data(256, gen)
        loss = policy.loss(s, a)
        opt.zero_grad()
        loss.backward()
        opt.step()
    return policy


@pytest.fixture(scope="module")
def fitted():
    torch.manual_seed(0)
    flow = fit(bc_flow.FlowPolicy(1, 2, bc_flow.Args(hidden_size=128, depth=3, num_inference_steps=20)))
    diffusion = fit(bc_diffusion.DiffusionPolicy(1, 2, bc_diffusion.Args(hidden_size=128, depth=3,
                                                                       num_diffusion_steps=50)))
    regressor = torch.nn.Sequential(torch.nn.Linear(1, 128), torch.nn.SiLU(), torch.nn.Linear(128, 128),
                                    torch.nn.SiLU(), torch.nn.Linear(128, 2))
    opt, gen = torch.optim.Adam(regressor.parameters(), lr=2e-3), torch.Generator().manual_seed(1)
    for _ in range(2500):
        s, a = two_mode_data(256, gen)
        loss = (regressor(s) - a).pow(2).mean()
        opt.zero_grad()
        loss.backward()
        opt.step()
    return {"flow": flow, "diffusion": diffusion, "regressor": regressor}


def mode_fractions(actions):
    plus = ((actions - 0.8).norm(dim=1) < 0.3).float().mean().item()
    minus = ((actions + 0.8).norm(dim=1) < 0.3).float().mean().item()
    return plus, minus


@pytest.mark.parametrize("name,kwargs", [("flow", {}), ("diffusion", {}), ("diffusion", {"num_steps": 10})])
def test_generative_policies_reproduce_both_modes_in_proportion(fitted, name, kwargs):
    torch.manual_seed(2)
    for state, expected_plus in ((-0.5, 0.3), (0.5, 0.7)):
        actions = fitted[name].sample(torch.full((2000, 1), state), **kwargs)
        plus, minus = mode_fractions(actions)
        assert plus + minus > 0.9, (name, state, plus, minus)
        assert abs(plus / (plus + minus) - expected_plus) < 0.12, (name, state, plus, minus)


def test_mse_regressor_averages_the_modes(fitted):
    with torch.no_grad():
        pred = fitted["regressor"](torch.tensor([[-0.5], [0.5]]))
    plus, minus = mode_fractions(pred)
    assert plus == minus == 0.0  # it predicts between the modes, where the data has no action
    assert torch.allclose(pred, torch.tensor([[-0.32, -0.32], [0.32, 0.32]]), atol=0.15)


def test_flow_deterministic_and_one_step_options(fitted):
    flow = fitted["flow"]
    s = torch.full((5, 1), 0.5)
    a1, a2 = flow.sample(s, deterministic=True), flow.sample(s, deterministic=True)
    assert torch.equal(a1, a2) and torch.allclose(a1, a1[:1].expand(5, -1))
    one_step = flow.sample(torch.full((500, 1), 0.5), num_steps=1)
    assert torch.isfinite(one_step).all() and one_step.shape == (500, 2)


def test_flow_k_is_the_number_of_euler_steps(fitted):
    """K = 1 (`--num-inference-steps 1`) is one Euler step from the noise, a0 + v(a0, 0 | s), computed by hand
    here; K = 20 (the fitted policy's) gives other actions from the same noise."""
    trained = fitted["flow"]
    one_step = bc_flow.FlowPolicy(1, 2, bc_flow.Args(hidden_size=128, depth=3, num_inference_steps=1))
    one_step.load_state_dict(trained.state_dict())
    s = torch.full((300, 1), 0.5)
    torch.manual_seed(3)
    a0 = trained.noise_scale * torch.randn(300, 2)
    with torch.no_grad():
        by_hand = a0 + trained.velocity(a0, torch.zeros(300), s)
    torch.manual_seed(3)
    assert torch.allclose(one_step.sample(s), by_hand, atol=1e-6)
    torch.manual_seed(3)
    assert (trained.sample(s) - by_hand).abs().max() > 0.05


@pytest.mark.parametrize("script", ["bc_flow.py", "bc_diffusion.py"])
def test_end_to_end_save_and_reload(tmp_path, hopper_demo, script):
    extra = ["--deterministic"] if script == "bc_flow.py" else ["--num-diffusion-steps", "20"]
    proc = run_script(script, "--env-id", "Hopper-v5", "--demo-path", hopper_demo, "--num-gradient-steps", "2000",
                      "--eval-every", "1000", "--eval-episodes", "2", "--save-model", "--cuda", *extra,
                      cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    if not torch.cuda.is_available():  # --cuda is read: without a GPU it says so, and runs on the CPU
        assert "--cuda: no CUDA device is available; running on the CPU" in proc.stdout
    (run_dir,) = run_dirs(tmp_path)
    name = script[:-3]
    assert os.path.basename(run_dir).startswith(f"Hopper-v5__{name}__1__")
    final = json.load(open(os.path.join(run_dir, "final.json")))
    assert final["gradient_steps"] == 2000 and final["global_step"] == 0
    rows = open(os.path.join(run_dir, "eval.csv")).read().splitlines()
    assert [r.split(",")[0] for r in rows[1:]] == ["1000", "2000"]
    model = os.path.join(run_dir, f"{name}.cleanrl_model")
    # Reloaded with its own inference settings (the flags' defaults had replaced them), its evaluation recorded.
    proc = run_script(script, "--env-id", "Hopper-v5", "--eval-checkpoint", model, "--eval-episodes", "2",
                      "--capture-video", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    settings = "--num-inference-steps 10, --deterministic True" if script == "bc_flow.py" else \
        "--num-inference-steps 0, --clip-sample 1.0"
    assert f"eval of {model} ({settings}) on Hopper-v5" in proc.stdout
    if script == "bc_flow.py":  # deterministic: the reloaded policy scores exactly the same
        assert f"return {final['return_mean']:.2f}" in proc.stdout
    assert [f for f in os.listdir(tmp_path / "videos" / "Hopper-v5__eval") if f.endswith(".mp4")]
    # A setting given on the command line replaces the saved one; a training flag is refused, unread.
    proc = run_script(script, "--env-id", "Hopper-v5", "--eval-checkpoint", model, "--eval-episodes", "1",
                      "--num-inference-steps", "2", cwd=tmp_path)
    assert proc.returncode == 0 and "(--num-inference-steps 2, " in proc.stdout, proc.stderr
    proc = run_script(script, "--env-id", "Hopper-v5", "--eval-checkpoint", model, "--hidden-size", "64",
                      cwd=tmp_path)
    assert proc.returncode != 0 and last_line(proc.stderr).startswith(
        "error: --hidden-size has no effect with --eval-checkpoint"), proc.stderr
    if script == "bc_diffusion.py":  # more steps than the model's own T = 20 (not the flag's default 100)
        proc = run_script(script, "--env-id", "Hopper-v5", "--eval-checkpoint", model, "--num-inference-steps", "50",
                          cwd=tmp_path)
        assert proc.returncode != 0 and last_line(proc.stderr).startswith(
            "error: --num-inference-steps 50 exceeds the T = 20 steps that"), proc.stderr


def test_missing_demo_is_a_clear_error(tmp_path):
    proc = run_script("bc_flow.py", "--demo-path", str(tmp_path / "none.npz"), cwd=tmp_path)
    assert proc.returncode != 0 and last_line(proc.stderr).startswith("error: demonstration file")


@pytest.mark.parametrize("schedule", ["linear", "cosine"])
def test_diffusion_schedules_end_in_noise_and_sample_the_data_at_the_scripts_T(schedule):
    """At the script's own T, ᾱ_T ≈ 0 (sampling starts from N(0, I) for a reason), and DDPM and DDIM-10 with the
    exact noise predictor of 1-d data a ~ N(0.3, 0.1²) reproduce its mean (the unscaled linear range, ᾱ_T =
    0.36, gave 0.285 with DDIM-10). Their spread is not checked: with T = 100, DDPM's posterior variance and
    DDIM's ten deterministic steps both under-disperse (std 0.05–0.09), whatever the schedule."""
    args = bc_diffusion.Args(beta_schedule=schedule)
    policy = bc_diffusion.DiffusionPolicy(1, 1, args)
    assert policy.T == 100 and float(policy.alpha_bars[-1]) < 1e-3
    shorter = bc_diffusion.DiffusionPolicy(1, 1, bc_diffusion.Args(beta_schedule=schedule, num_diffusion_steps=50))
    assert shorter.T == 50 and shorter.betas.shape == (50,) and float(shorter.alpha_bars[-1]) < 1e-3  # its own T
    mu, sd = 0.3, 0.1

    def exact_noise(a_k, k, s):  # E[ε | a_k] for Gaussian data, by hand
        ab = policy.alpha_bars[k][:, None]
        return (1 - ab).sqrt() * (a_k - ab.sqrt() * mu) / (ab * sd ** 2 + 1 - ab)

    policy.predict_noise = exact_noise
    torch.manual_seed(0)
    for steps in (None, 10):
        a = policy.sample(torch.zeros(20_000, 1), num_steps=steps)
        assert abs(float(a.mean()) - mu) < 0.005, (steps, float(a.mean()))


@pytest.mark.parametrize("schedule", ["linear", "cosine"])
def test_diffusion_sampling_returns_the_data_point_an_exact_predictor_denoises_to(schedule):
    """Data that is one point a* = 0.3: the exact noise predictor ε = (a_k − sqrt(ᾱ_k)·a*) / sqrt(1 − ᾱ_k) makes
    every predicted clean action a*, so DDPM and DDIM (any step count) must end on a* itself, not on the last
    noisy iterate (which lies sqrt(1 − ᾱ_0)·ε ≈ 0.03·ε away)."""
    policy = bc_diffusion.DiffusionPolicy(1, 1, bc_diffusion.Args(beta_schedule=schedule))
    target = 0.3
    policy.predict_noise = lambda a_k, k, s: ((a_k - policy.alpha_bars[k][:, None].sqrt() * target)
                                              / (1 - policy.alpha_bars[k][:, None]).sqrt())
    torch.manual_seed(0)
    for steps in (None, 10, 3):
        a = policy.sample(torch.zeros(1000, 1), num_steps=steps)
        assert (a - target).abs().max() < 1e-4, (steps, float((a - target).abs().max()))


def test_capture_video_records_the_final_evaluation(tmp_path, hopper_demo):
    proc = run_script("bc_flow.py", "--env-id", "Hopper-v5", "--demo-path", hopper_demo, "--num-gradient-steps", "200",
                      "--eval-every", "0", "--eval-episodes", "2", "--capture-video", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    (video_dir,) = os.listdir(tmp_path / "videos")
    assert video_dir == os.path.basename(run_dirs(tmp_path)[0])
    videos = [f for f in os.listdir(tmp_path / "videos" / video_dir) if f.endswith(".mp4")]
    assert videos and os.path.getsize(tmp_path / "videos" / video_dir / videos[0]) > 1000
