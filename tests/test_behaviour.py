"""What the scripts are for, checked from outside: the learned reward is what PPO optimises, the teacher scores
the executed actions, a termination collects the absorbing reward for ever, a time-limit cut bootstraps, success is
recorded, each evaluation episode counts to its own end and leaves training as it was, --eval-stochastic deploys the
sampled actions, every GAIL variant is a different method, bc_flow's K is the number of Euler steps it takes, each
size flag shapes its network, and --env-kwargs reach the env."""

import csv
import importlib
import os

import numpy as np
import pytest
import torch

import ppo

from conftest import FAST, TINY, last_line, optimiser_settings, run_dirs, run_script, scalar_series


@pytest.mark.parametrize("script", ["faopd_ppo.py", "gail_ppo.py", "drail_ppo.py", "fpo.py"])
def test_the_learned_reward_is_what_ppo_optimises(tmp_path, fake_env_demos, script):
    """The task's true reward is 0 everywhere; the learned one (offset: r ≥ 0) is not. PPO's value targets (its
    returns) are far from 0, so its critic's loss is large, only if they were made from the learned reward. (On the
    way: --adam-eps and --disc-lr reach the student's and the teacher's optimisers, --no-anneal-lr keeps the
    student's learning rate, --init-logstd sets its σ, and --cuda is read.)"""
    env_id = "fake_envs:ZeroReward-v0"
    proc = run_script(script, "--env-id", env_id, "--demo-path", fake_env_demos(env_id), *TINY, *FAST[script],
                      "--total-timesteps", "512", "--eval-every", "0", "--adam-eps", "1e-7", "--disc-lr", "2e-3",
                      "--no-anneal-lr", "--learning-rate", "5e-4", *([] if script == "gail_ppo.py" else ["--cuda"]),
                      *([] if script == "fpo.py" else ["--init-logstd", "-2"]), cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    if script != "gail_ppo.py" and not torch.cuda.is_available():  # --cuda is read: without a GPU it says so
        assert "--cuda: no CUDA device is available; running on the CPU" in proc.stdout
    (folder,) = run_dirs(tmp_path)
    assert optimiser_settings(folder) == {1e-7} and optimiser_settings(folder, setting="lr") == {5e-4}
    if script != "fpo.py":  # a Gaussian student whose log σ starts at --init-logstd: 8 Adam steps move it ≤ 0.004
        agent = torch.load(os.path.join(folder, "checkpoint.pt"), weights_only=False)["agent"]
        assert torch.allclose(agent["actor_logstd"], torch.tensor(-2.0), atol=0.01), agent["actor_logstd"]
    teacher = "disc_optimizer" if script in ("gail_ppo.py", "drail_ppo.py") else "teacher_optimizer"
    assert optimiser_settings(folder, teacher, "lr") == {2e-3}
    assert max(scalar_series(folder, "charts/episodic_return")) == 0.0  # the true reward, for the record
    assert min(scalar_series(folder, "teacher/reward_mean")) > 0.5
    assert min(scalar_series(folder, "losses/value_loss")) > 1.0


STRONG_TEACHER = {"faopd_ppo.py": [*FAST["faopd_ppo.py"], "--disc-updates", "60", "--disc-lr", "3e-3"],
                  "gail_ppo.py": ["--disc-epochs", "20", "--disc-lr", "3e-3"]}


@pytest.mark.parametrize("script", sorted(STRONG_TEACHER))
def test_the_teacher_scores_the_executed_actions_not_the_sampled_ones(tmp_path, fake_env_demos, script):
    """NarrowBounds clips every action to ±0.01, as the demonstrations' are; the student samples with σ = 1. Scoring
    the executed (clipped) pairs, a strong teacher cannot tell them from the expert's (D_agent ≥ 0.47); scoring the
    sampled ones it does (measured: FA-OPD's teacher D_agent 0.24–0.28, GAIL's falling to 0.10)."""
    env_id = "fake_envs:NarrowBounds-v0"
    proc = run_script(script, "--env-id", env_id, "--demo-path", fake_env_demos(env_id), *TINY, *STRONG_TEACHER[script],
                      "--init-logstd", "0", "--total-timesteps", "512", "--eval-every", "0", "--eval-episodes", "1",
                      cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    (folder,) = run_dirs(tmp_path)
    assert min(scalar_series(folder, "teacher/D_agent")) > 0.4, scalar_series(folder, "teacher/D_agent")


@pytest.mark.parametrize("script", ["faopd_ppo.py", "gail_ppo.py", "drail_ppo.py"])
def test_a_termination_collects_the_absorbing_reward_for_ever(tmp_path, fake_env_demos, script):
    """InstantSuccess ends every episode, the expert's and the student's, by termination on its first step, so the
    absorbing pair is as common on both sides and scores near the offset (r_abs > 1). Each return is then
    r + γ·r_abs/(1 − γ) (DAC), ≈ 99·r_abs at γ = 0.99: the barely trained critic's value loss is of order
    (99·r_abs)²/2. Were r_abs collected once (γ·r_abs), it would be of order r_abs²."""
    env_id = "fake_envs:InstantSuccess-v0"
    proc = run_script(script, "--env-id", env_id, "--demo-path", fake_env_demos(env_id), *TINY, *FAST[script],
                      "--total-timesteps", "256", "--eval-every", "0", "--eval-episodes", "1", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    (folder,) = run_dirs(tmp_path)
    r_abs, value_loss = scalar_series(folder, "teacher/reward_absorbing")[0], scalar_series(folder, "losses/value_loss")
    assert r_abs > 1.0
    assert value_loss[0] > 0.1 * 0.5 * (0.99 * r_abs / (1 - 0.99)) ** 2, (r_abs, value_loss)


def test_a_time_limit_cut_bootstraps_and_a_termination_does_not(tmp_path, fake_env_demos):
    """Endless pays 1 per step and is only ever cut by its 4-step time limit: bootstrapping across the cuts, its
    value climbs towards 1/(1 − γ) = 100; treated as terminal (`--timeout-terminal`), it stays at the 4-step return's
    mean, ≤ 4. Ending is terminated at its first step: its value is that step's 1, never bootstrapped. The critic
    is read from the saved model by hand (the observation is constant 0, so normalised 0). (fake_env_demos: tests/
    on the scripts' PYTHONPATH; no demonstrations needed.)"""
    values = {}
    for name, env_id, extra in (("bootstrap", "Endless-v0", []), ("terminal", "Endless-v0", ["--timeout-terminal"]),
                                ("termination", "Ending-v0", [])):
        cwd = tmp_path / name
        cwd.mkdir()
        proc = run_script("ppo.py", "--env-id", f"fake_envs:{env_id}", "--no-reward-norm", "--num-envs", "2",
                          "--num-steps", "64", "--num-minibatches", "2", "--total-timesteps", "2560", "--eval-every",
                          "0", "--eval-episodes", "1", "--save-model", "--hidden-size", "16", "--learning-rate",
                          "0.01", "--no-anneal-lr", *extra, cwd=cwd)
        assert proc.returncode == 0, proc.stderr
        (folder,) = run_dirs(cwd)
        w = torch.load(os.path.join(folder, "ppo.cleanrl_model"), weights_only=False)["agent"]
        h = torch.tanh(w["critic.2.weight"] @ torch.tanh(w["critic.0.bias"]) + w["critic.2.bias"])
        values[name] = float(w["critic.4.weight"] @ h + w["critic.4.bias"])
    assert values["bootstrap"] > 10 and values["terminal"] < 4 and abs(values["termination"] - 1) < 0.5, values


def test_init_model_starts_from_the_saved_weights_and_observation_normaliser(tmp_path, fake_env_demos):
    """A run started with --init-model (one iteration at a tiny learning rate) ends next to the model it started
    from, its observation normaliser's count included; the same run started afresh does not. A model of other
    sizes is refused in one line, before a run folder is made."""
    flags = ["--env-id", "fake_envs:Endless-v0", "--num-envs", "2", "--num-steps", "64", "--num-minibatches", "2",
             "--eval-every", "0", "--eval-episodes", "1", "--save-model", "--hidden-size", "16"]
    final = {}
    for name, extra in (("source", ["--total-timesteps", "1280"]),
                        ("fine-tuned", ["--total-timesteps", "128", "--learning-rate", "1e-9", "--init-model"]),
                        ("fresh", ["--total-timesteps", "128", "--learning-rate", "1e-9", "--init-logstd", "-2.5"])):
        cwd = tmp_path / name
        cwd.mkdir()
        if name == "fine-tuned":
            extra = [*extra, final["source path"]]
        proc = run_script("ppo.py", *flags, *extra, cwd=cwd)
        assert proc.returncode == 0, proc.stderr
        (folder,) = run_dirs(cwd)
        final[f"{name} path"] = os.path.join(folder, "ppo.cleanrl_model")
        final[name] = torch.load(final[f"{name} path"], weights_only=False)["agent"]
    gap = {name: max(float((final[name][k].float() - final["source"][k].float()).abs().max())
                     for k in final["source"] if not k.startswith("obs_rms")) for name in ("fine-tuned", "fresh")}
    assert gap["fine-tuned"] < 1e-4 < 0.01 < gap["fresh"], gap
    assert torch.allclose(final["fresh"]["actor_logstd"], torch.tensor(-2.5), atol=1e-6)  # --init-logstd, unmoved
    count = {name: float(final[name]["obs_rms.count"]) for name in ("source", "fine-tuned", "fresh")}
    assert count["fine-tuned"] > count["source"] > count["fresh"], count
    (tmp_path / "other").mkdir()
    refused = run_script("ppo.py", "--env-id", "Hopper-v5", "--init-model", final["source path"], "--hidden-size",
                         "16", cwd=tmp_path / "other")
    assert refused.returncode != 0 and "Traceback" not in refused.stderr, refused.stderr
    assert last_line(refused.stderr).startswith(f"error: --init-model {final['source path']!r} is not a model "
                                                "ppo.py saved with this run's sizes (RuntimeError)")
    assert not (tmp_path / "other" / "runs").exists()


@pytest.mark.parametrize("env_id,length", [("fake_envs:InstantSuccess-v0", "1.0000"),
                                            ("fake_envs:TransientSuccess-v0", "50.0000")])
def test_success_is_recorded(tmp_path, fake_env_demos, env_id, length):
    """An episode that succeeds counts, whether its success ends it or comes in passing."""
    proc = run_script("faopd_ppo.py", "--env-id", env_id, "--demo-path", fake_env_demos(env_id), *TINY,
                      *FAST["faopd_ppo.py"], "--total-timesteps", "256", "--eval-every", "128", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    (folder,) = run_dirs(tmp_path)
    rows = list(csv.DictReader(open(os.path.join(folder, "eval.csv"))))
    assert [(r["success_rate"], r["sampled_success_rate"], r["length_mean"]) for r in rows] == \
        [("1.0000", "1.0000", length)] * 2
    if env_id.endswith("InstantSuccess-v0"):  # training episodes: success recorded at their end
        assert scalar_series(folder, "charts/success") and min(scalar_series(folder, "charts/success")) == 1.0


def test_gail_variants_are_different_methods(tmp_path, hopper_demo):
    """Each variant's discriminator has its own parts, and GAIL and WAIL (the same network) train differently."""
    parts = {"gail": {"f"}, "wail": {"f"}, "vail": {"encoder", "head"}, "airl": {"g", "h"}}
    losses = {}
    for variant, expected in parts.items():
        cwd = tmp_path / variant
        cwd.mkdir()
        proc = run_script("gail_ppo.py", "--variant", variant, "--env-id", "Hopper-v5", "--demo-path", hopper_demo,
                          *TINY, "--total-timesteps", "256", "--eval-every", "0", "--disc-epochs", "2", cwd=cwd)
        assert proc.returncode == 0, proc.stderr
        (folder,) = run_dirs(cwd)
        disc = torch.load(os.path.join(folder, "checkpoint.pt"), weights_only=False)["disc"]
        assert {key.split(".")[0] for key in disc} == expected, variant
        losses[variant] = scalar_series(folder, "teacher/loss")
    assert losses["gail"] != losses["wail"]


def test_each_evaluation_episode_counts_to_its_own_end(fake_env_demos):
    """evaluate() runs one episode per env and stops counting an env's reward when its episode ends, though the
    others run on (and it autoresets): on SeedLength-v0 each return is the episode's own length, 1 + seed mod 3."""
    args = ppo.Args(env_id="fake_envs:SeedLength-v0")  # the fixture registers tests/fake_envs.py's tasks
    returns, successes, lengths = ppo.evaluate(lambda obs: np.zeros((len(obs), 1)), args, 6, seed=4)
    expected = [1 + (4 + i) % 3 for i in range(6)]  # env i is reset with seed + i
    assert returns.tolist() == expected and lengths.tolist() == expected and not successes.any()


def test_eval_stochastic_deploys_the_sampled_actions(tmp_path):
    """--eval-stochastic evaluates the sampling policy: on the same episodes' seeds and the same random stream as
    the sampled column, so the two columns agree; without it the mean action's column is another policy's."""
    rows = {}
    for flag in ([], ["--eval-stochastic"]):
        cwd = tmp_path / ("stochastic" if flag else "mean")
        cwd.mkdir()
        proc = run_script("ppo.py", *TINY, "--total-timesteps", "128", "--eval-every", "0", *flag, cwd=cwd)
        assert proc.returncode == 0, proc.stderr
        (folder,) = run_dirs(cwd)
        (rows[bool(flag)],) = list(csv.DictReader(open(os.path.join(folder, "eval.csv"))))
    assert rows[True]["return_mean"] == rows[True]["sampled_return_mean"]
    assert rows[True]["length_mean"] == rows[True]["sampled_length_mean"]
    assert rows[False]["return_mean"] != rows[False]["sampled_return_mean"]
    assert rows[False]["sampled_return_mean"] == rows[True]["sampled_return_mean"]  # the same student, sampled


EVALUATION_RUNS = {  # script: (flags, --eval-every, its saved model's weights key, eval.csv rows with the header)
    "bc_diffusion.py": (["--num-gradient-steps", "200", "--eval-episodes", "1", "--num-diffusion-steps", "10"], "50",
                        "policy", 5),  # DP's evaluation draws its sampler's noise
    "ppo.py": ([*TINY, "--total-timesteps", "384"], "128", "agent", 4),  # each evaluation also samples actions
}


@pytest.mark.parametrize("script", sorted(EVALUATION_RUNS))
def test_evaluations_leave_training_as_it_was(tmp_path, hopper_demo, script):
    """A policy that samples while it is evaluated draws from a forked random stream, so the trained weights do not
    depend on how often the run evaluates (a seed then reproduces across benchmark profiles)."""
    flags, eval_every, key, rows = EVALUATION_RUNS[script]
    demo = [] if script == "ppo.py" else ["--env-id", "Hopper-v5", "--demo-path", hopper_demo]
    weights = []
    for every in ("0", eval_every):
        cwd = tmp_path / f"eval{every}"
        cwd.mkdir()
        proc = run_script(script, *demo, *flags, "--eval-every", every, "--save-model", cwd=cwd)
        assert proc.returncode == 0, proc.stderr
        (run_dir,) = run_dirs(cwd)
        assert len(open(os.path.join(run_dir, "eval.csv")).read().splitlines()) == (2 if every == "0" else rows)
        model = os.path.join(run_dir, f"{script[:-3]}.cleanrl_model")
        weights.append(torch.load(model, weights_only=False)[key])
    assert all(torch.equal(weights[0][k], weights[1][k]) for k in weights[0])


NETWORK_SIZES = [  # (script, how its network is built from Args, the size flags it takes)
    ("faopd_ppo.py", lambda m, a: m.Teacher(5, a), "time_embed_dim label_repeat discrim_depth discrim_num_unit"),
    ("gail_ppo.py", lambda m, a: m.Discriminator(3, 2, a), "vail_z_dim disc_hidden_size"),
    ("drail_ppo.py", lambda m, a: m.DiffusionDiscriminator(5, a), "time_embed_dim disc_hidden_size disc_depth"),
    ("fm_ppo.py", lambda m, a: m.FlowAgent(3, 2, a), "policy_time_embed_dim depth hidden_size"),
    ("fpo.py", lambda m, a: m.FlowAgent(3, 2, a), "policy_time_embed_dim depth hidden_size"),
    ("bc_flow.py", lambda m, a: m.FlowPolicy(3, 2, a), "time_embed_dim depth hidden_size"),
    ("bc_diffusion.py", lambda m, a: m.DiffusionPolicy(3, 2, a), "time_embed_dim depth hidden_size"),
]


@pytest.mark.parametrize("script,build,flags", NETWORK_SIZES, ids=[n[0] for n in NETWORK_SIZES])
def test_each_size_flag_shapes_its_network(script, build, flags):
    """A size flag two above its default changes the shapes of the network it names (gail: the VAIL one)."""
    module = importlib.import_module(script[:-3])
    base = {"variant": "vail"} if script == "gail_ppo.py" else {}

    def shapes(**sizes):
        return [tuple(p.shape) for p in build(module, module.Args(**base, **sizes)).state_dict().values()]

    for flag in flags.split():
        default = module.Args.__dataclass_fields__[flag].default
        assert shapes(**{flag: default + 2}) != shapes(), flag


def test_env_kwargs_reach_the_env(tmp_path):
    """--env-kwargs '{"max_episode_steps": 7}' cuts Hopper's episodes at 7 steps, in training and evaluation."""
    proc = run_script("ppo.py", *TINY, "--total-timesteps", "128", "--eval-every", "0", "--env-kwargs",
                      '{"max_episode_steps": 7}', cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    (folder,) = run_dirs(tmp_path)
    assert set(scalar_series(folder, "charts/episodic_length")) == {7.0}
    (row,) = csv.DictReader(open(os.path.join(folder, "eval.csv")))
    assert float(row["length_mean"]) == 7.0
