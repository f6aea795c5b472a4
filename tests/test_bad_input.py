"""Bad input ends in one line that names the flag or file and what to do, before any work: no traceback, no
run folder. Every script checks its flags the same way (a shared section); each is tried on a few."""

import importlib.util
import json

import numpy as np
import pytest

from conftest import last_line, run_script

FAOPD_CASES = [
    (["--num-envs", "0"], "error: --num-envs is 0; it must be ≥ 1"),
    (["--total-timesteps", "-5"], "error: --total-timesteps is -5; it must be ≥ 1"),
    (["--eval-episodes", "0"], "error: --eval-episodes is 0; it must be ≥ 1"),
    (["--beta", "-1"], "error: --beta is -1.0; it must be ≥ 0"),
    (["--beta", "-1", "--ad-teacher-samples", "64"], "error: --beta is -1.0; it must be ≥ 0"),  # not "no effect"
    (["--learning-rate", "nan"], "error: --learning-rate is nan; it must be in (0, 1]"),
    (["--learning-rate", "1e39"], "error: --learning-rate is 1e+39; it must be in (0, 1]"),
    (["--gamma", "1.5"], "error: --gamma is 1.5; it must be in (0, 1]"),
    (["--gamma", "1"], "error: --gamma 1 makes the absorbing state's return r_abs/(1 − γ) infinite"),  # was a NaN
    (["--num-samples", "0"], "error: --num-samples is 0; it must be ≥ 1"),
    (["--disc-updates", "0"], "error: --disc-updates is 0; it must be ≥ 1"),  # an untrained teacher (was a NameError)
    (["--reward-offset", "inf"], "error: --reward-offset is inf; it must be finite"),  # was a NaN loss after the setup
    (["--agent-loss-rate", "-1"], "error: --agent-loss-rate is -1.0; it must be ≥ 0"),  # was taken
    (["--seed", "-1"], "error: --seed is -1; it must be in [0, 2**31)"),  # gymnasium's ValueError, after the setup
    (["--num-envs", str(10**23)], f"error: --num-envs is {10**23}; it must be below 2**31"),  # was numpy's TypeError
    (["--num-minibatches", "3"], "error: --num-minibatches 3 does not divide the batch"),  # a last minibatch of 1
    (["--env-kwargs", '{"render_mode": "human"}'], "error: --env-kwargs sets render_mode"),  # pygame's, mid-run
    # A flag this run would not read (was taken and ignored):
    (["--beta", "0", "--ad-teacher-steps", "5"], "error: --ad-teacher-steps has no effect unless --beta > 0"),
    (["--ad-states", "student", "--ad-teacher-samples", "7"],
     "error: --ad-teacher-samples has no effect unless --ad-states teacher"),
    (["--ad-states", "both", "--ad-teacher-draw", "rollout"],
     "error: --ad-teacher-draw has no effect unless --ad-states teacher"),
    (["--ad-teacher-draw", "minibatch", "--ad-teacher-pool", "4096"],
     "error: --ad-teacher-pool has no effect unless --ad-states teacher --ad-teacher-draw rollout"),
    (["--ad-teacher-pool", "-1"], "error: --ad-teacher-pool is -1; it must be ≥ 0"),
    (["--ad-states", "both", "--ad-teacher-conditional-loss"],
     "error: --ad-teacher-conditional-loss has no effect unless --ad-states teacher"),
    (["--ad-weighting", "discriminator"], "error: --ad-weighting has no effect unless --ad-states student or both"),
    (["--ad-sampler", "inpaint"],  # was taken and not read
     "error: --ad-sampler has no effect unless --ad-states student or both"),
    (["--fm-num-steps", "5"], "error: --fm-num-steps has no effect unless --ad-states student or both"),
    (["--teacher-arch", "resnet", "--discrim-depth", "6"],  # the resnet has 3 blocks: was taken and not read
     "error: --discrim-depth has no effect unless --teacher-arch mlp"),
    (["--env-kwargs", '{"frame_skip": 0}'],  # was a ZeroDivisionError traceback
     "error: cannot make env 'Hopper-v5' with kwargs {\"frame_skip\": 0}: float division by zero. Fix --env-kwargs"),
    (["--env-kwargs", '{"xml_file": "/no/such.xml"}'],  # was an OSError traceback
     "error: cannot make env 'Hopper-v5' with kwargs {\"xml_file\": \"/no/such.xml\"}: File /no/such.xml"),
    (["--env-kwargs", '{"frame_skip": 2.5}'],  # was a TypeError traceback at the first step
     "error: Hopper-v5 with --env-kwargs {\"frame_skip\": 2.5} fails on its first step (TypeError"),
    (["--num-minibatches", "5000"], "error: --num-minibatches 5000 exceeds the batch"),
    (["--env-kwargs", "[1, 2]"], "error: --env-kwargs '[1, 2]' is not a JSON object"),
    (["--env-kwargs", "{not json"], "error: --env-kwargs '{not json' is not a JSON object"),
    (["--env-kwargs", '{"no_such_kwarg": 1}'], "error: cannot make env 'Hopper-v5'"),
    (["--env-kwargs", '{"terminate_when_unhealthy": "yes"}'],  # was taken as True
     "error: --env-kwargs gives terminate_when_unhealthy = 'yes', but Hopper-v5 takes a bool there"),
    (["--env-kwargs", '{"reset_noise_scale": true}'], "error: --env-kwargs gives reset_noise_scale = True"),
    (["--env-id", "NoSuchEnv-v0"], "error: cannot make env 'NoSuchEnv-v0'"),
    (["--env-id", "faopd_envs:Maze2d-v0", "--env-kwargs", '{"coverage": 7}'],  # was taken, as all the cells
     "error: cannot make env 'faopd_envs:Maze2d-v0' with kwargs {\"coverage\": 7}: coverage is 7; it must be"),
    (["--env-id", "faopd_envs:AntGoal-v0", "--env-kwargs", '{"goal_noise_ratio": -1}'],
     "error: cannot make env 'faopd_envs:AntGoal-v0' with kwargs {\"goal_noise_ratio\": -1}: goal_noise_ratio is -1"),
]
OTHER_CASES = {
    "gail_ppo.py": [(["--disc-lr", "0"], "error: --disc-lr is 0.0; it must be > 0"),
                    (["--no-norm-obs", "--norm-init-from-demos"],  # was taken and ignored
                     "error: --norm-init-from-demos has no effect unless --norm-obs"),
                    (["--gp-lambda", "5"], "error: --gp-lambda has no effect unless --variant wail"),
                    (["--variant", "wail", "--vail-z-dim", "3"], "error: --vail-z-dim has no effect unless --variant vail"),
                    (["--num-steps", "0"], "error: --num-steps is 0; it must be ≥ 1"),
                    (["--disc-epochs", "0"], "error: --disc-epochs is 0; it must be ≥ 1"),
                    (["--demo-path", ""], "error: demonstration file '' not found"),  # was: the shipped demos
                    (["--gamma", "1"], "error: --gamma 1 makes the absorbing state's return r_abs/(1 − γ) infinite")],
    "drail_ppo.py": [(["--diffusion-steps", "0"], "error: --diffusion-steps is 0; it must be ≥ 1"),
                     (["--beta-start", "0.001"], "error: --beta-start has no effect unless --beta-schedule linear"),
                     (["--time-embed-dim", "1"], "error: --time-embed-dim is 1; it must be even, ≥ 2"),  # no t at all
                     (["--disc-epochs", "0"], "error: --disc-epochs is 0; it must be ≥ 1"),
                     (["--beta-end", "1.5"], "error: --beta-end is 1.5; it must be in (0, 1)"),  # was a NaN stop
                     (["--beta-schedule", "linear", "--beta-start", "0.05", "--beta-end", "0.01"],  # was taken
                      "error: --beta-start 0.05 exceeds --beta-end 0.01")],
    "bc_flow.py": [(["--num-inference-steps", "0"], "error: --num-inference-steps is 0; it must be ≥ 1"),
                   (["--time-embed-dim", "3"], "error: --time-embed-dim is 3; it must be even, ≥ 2"),  # was rounded to 2
                   (["--eval-checkpoint", "m.cleanrl_model", "--resume", "c.pt"],  # was a flag-mismatch message
                    "error: --resume has no effect with --eval-checkpoint"),
                   (["--env-kwargs", "3"], "error: --env-kwargs '3' is not a JSON object"),
                   (["--demo-path", "/dev/null"],  # was "not found"
                    "error: demonstration file '/dev/null' is not a regular file"),
                   (["--learning-rate", "1e9"], "error: --learning-rate is 1000000000.0; it must be in (0, 1]")],
    "bc_diffusion.py": [(["--batch-size", "0"], "error: --batch-size is 0; it must be ≥ 1"),
                        (["--seed", "4294967296"], "error: --seed is 4294967296; it must be in [0, 2**31)"),
                        (["--num-inference-steps", "200"], "error: --num-inference-steps 200 exceeds --num-diffusion-steps 100"),
                        (["--num-diffusion-steps", "1", "--beta-schedule", "linear"],  # was taken: ᾱ_T = 0.9
                         "error: --num-diffusion-steps 1 with --beta-schedule linear ends at ᾱ_T = 0.90, not at noise")],
    "fpo.py": [(["--fpo-num-pairs", "0"], "error: --fpo-num-pairs is 0; it must be ≥ 1"),
               (["--demo-path", "/no/such.npz"], "error: --demo-path has no effect unless --reward fa-opd"),
               (["--reward", "fa-opd", "--disc-lr", "0"], "error: --disc-lr is 0.0; it must be > 0"),
               (["--reward", "fa-opd", "--gamma", "1"],
                "error: --gamma 1 makes the absorbing state's return r_abs/(1 − γ) infinite")],
    "fm_ppo.py": [(["--beta", "1"], "error: --beta 1.0 distils FA-OPD's teacher, which only --reward fa-opd trains"),
                  (["--variant", "a2c", "--target-kl", "0.01"], "error: --target-kl has no effect unless --variant ppo"),
                  (["--policy-time-embed-dim", "1"],  # was a shape error after the run folder was made
                   "error: --policy-time-embed-dim is 1; it must be even, ≥ 2"),
                  (["--chain-std", "0"], "error: --chain-std is 0.0; it must be > 0"),
                  (["--variant", "a2c", "--trace", "exact"], "error: --trace has no effect unless --variant ppo --logprob cnf"),
                  (["--disc-updates", "5"], "error: --disc-updates has no effect unless --reward fa-opd")],
    "ppo.py": [(["--reward-clip", "-1"], "error: --reward-clip is -1.0; it must be ≥ 0"),
               (["--eval-checkpoint", "m.cleanrl_model", "--learning-rate", "0.1"],  # was taken and ignored
                "error: --learning-rate has no effect with --eval-checkpoint"),
               (["--update-epochs", "0"], "error: --update-epochs is 0; it must be ≥ 1"),
               (["--no-norm-obs", "--norm-obs-until", "0.3"], "error: --norm-obs-until has no effect unless --norm-obs"),
               (["--num-threads", str(2**40)], f"error: --num-threads is {2**40}; it must be below 2**31"),
               (["--init-logstd", "nan"], "error: --init-logstd is nan; it must be finite"),  # was torch's traceback
               (["--exp-name", "a/b"], "error: --exp-name 'a/b' cannot name a run folder"),  # was runs/…__a/b__1__…
               (["--exp-name", ""], "error: --exp-name '' cannot name a run folder"),
               (["--exp-name", "a" * 300],  # was "cannot write the run folder …; run where runs/ can be written"
                "error: --exp-name is 300 characters; the run folder's name (env id, name, seed, time) must fit"),
               (["--num-envs", "1", "--num-steps", "4", "--num-minibatches", "4"],  # its advantages' std: NaN
                "error: --num-minibatches 4 leaves one transition per minibatch"),
               (["--env-kwargs", '{"ctrl_cost_weight": 1e400}'],  # JSON's inf: was "PPO loss is nan …, --resume"
                "error: --env-kwargs gives ctrl_cost_weight = inf; pass a finite number"),
               (["--init-model", "/no/such.cleanrl_model"],
                "error: --init-model '/no/such.cleanrl_model' is not a model ppo.py saved with this run's sizes "
                "(FileNotFoundError)")],
}
CASES = [("faopd_ppo.py", *case) for case in FAOPD_CASES] + \
        [(script, *case) for script, cases in OTHER_CASES.items() for case in cases]


def refusal(tmp_path, script, *args):
    proc = run_script(script, *args, cwd=tmp_path)
    assert proc.returncode != 0 and "Traceback" not in proc.stderr, proc.stderr
    assert not (tmp_path / "runs").exists()  # nothing written
    return last_line(proc.stderr)


@pytest.mark.parametrize("script,args,message", CASES, ids=[f"{c[0]}{' '.join(c[1])}"[:100] for c in CASES])
def test_a_bad_flag_is_refused_in_one_line(tmp_path, script, args, message):
    assert refusal(tmp_path, script, *args).startswith(message)


def test_demonstrations_of_another_env_or_out_of_bounds_are_refused(tmp_path, hopper_demo):
    with np.load(hopper_demo) as data:
        demo = {k: data[k] for k in data.files}
    meta = json.loads(str(demo["metadata"]))
    np.savez(tmp_path / "other.npz", **dict(demo, metadata=np.array(json.dumps(dict(meta, env_id="Other-v0")))))
    np.savez(tmp_path / "wide.npz", **dict(demo, actions=demo["actions"] * 3))
    for script in ("faopd_ppo.py", "bc_flow.py"):
        message = refusal(tmp_path, script, "--env-id", "Hopper-v5", "--demo-path", tmp_path / "other.npz")
        assert "were made on Other-v0, not on --env-id Hopper-v5" in message
        message = refusal(tmp_path, script, "--env-id", "Hopper-v5", "--demo-path", tmp_path / "wide.npz")
        assert "outside Hopper-v5's bounds [-1, 1]" in message


def test_malformed_optional_arrays_or_metadata_of_demonstrations_are_refused(tmp_path, hopper_demo):
    with np.load(hopper_demo) as data:
        demo = {k: data[k] for k in data.files}
    n = len(demo["observations"])
    bad = {"metadata_list": dict(demo, metadata=np.array("[1, 2]")),
           "short_terminations": dict(demo, terminations=np.zeros(7, dtype=bool)),
           "2d_terminations": dict(demo, terminations=np.zeros((n, 2), dtype=bool)),
           "text_truncations": dict(demo, truncations=np.array(["x"] * n)),
           "every_step_terminates": dict(demo, terminations=np.ones(n, dtype=bool)),  # one trajectory of n steps
           "text_observations": dict(demo, observations=demo["observations"].astype(str)),  # was a traceback
           "complex_actions": dict(demo, actions=demo["actions"].astype(np.complex64))}  # was taken, imag dropped
    expected = {"metadata_list": "has metadata that is not a JSON object",
                "short_terminations": "has terminations of bool (7,), expected numbers of shape",
                "2d_terminations": f"has terminations of bool ({n}, 2)",
                "text_truncations": "has truncations of <U1",
                "every_step_terminates": "has episode ends (terminations, truncations) that do not each come just "
                                         "before an episode start",
                "text_observations": "has observations of <U", "complex_actions": "and actions of complex64"}
    for name, arrays in bad.items():
        np.savez(tmp_path / f"{name}.npz", **arrays)
        message = refusal(tmp_path, "gail_ppo.py", "--demo-path", tmp_path / f"{name}.npz")
        assert message.startswith("error: demonstration file") and expected[name] in message, (name, message)


def test_the_computed_sizes_are_not_flags(tmp_path):
    """--batch-size, --minibatch-size and --num-iterations are computed from the others: setting one was taken
    and then silently overwritten."""
    for flag in ("--num-iterations", "--batch-size", "--minibatch-size"):
        proc = run_script("ppo.py", flag, "1", cwd=tmp_path)
        assert proc.returncode != 0 and "Traceback" not in proc.stderr and flag in proc.stderr, proc.stderr
    assert not (tmp_path / "runs").exists()


COLLECT_CASES = [
    (["--env-id", "Hopper-v5", "--mppi-knots", "2"], "error: --mppi-knots has no effect unless --planner mppi"),
    (["--env-id", "faopd_envs:Maze2d-v0", "--planner", "maze-planner", "--expert-action-noise", "0.5"],
     "error: --expert-action-noise has no effect unless a ppo.py --expert"),  # was recorded, never applied
    (["--env-id", "Hopper-v5", "--demo-name", "x", "--no-write-pool"],
     "error: --write-pool has no effect unless no --demo-name"),
    (["--env-id", "Hopper-v5", "--num-demo-episodes", "2", "--demo-sizes", "2", "--default-demo", "2",
      "--demo-closest-return", "3000"], "error: --demo-closest-return keeps one trajectory"),  # wrote 1 for 2
    (["--env-id", "Hopper-v5", "--demo-sizes", "²", "--default-demo", "²"], "error: --demo-sizes '²' holds '²'"),
    (["--env-id", "Hopper-v5", "--num-demo-episodes", "3", "--demo-sizes", "10", "--default-demo", "10"],
     "error: --demo-sizes holds 10 trajectories, more than --num-demo-episodes 3 collects"),
    (["--env-id", "faopd_envs:Maze2d-v0", "--planner", "maze-planner", "--demo-name", "a/b"],
     "error: --demo-name 'a/b' cannot be part of a file name"),
    (["--env-id", "faopd_envs:Maze2d-v0", "--planner", "maze-planner", "--expert", "m.cleanrl_model"],
     "error: --planner and --expert both name the expert"),
    (["--env-id", "faopd_envs:Maze2d-v0", "--planner", "maze-planner", "--demo-env-kwargs", '{"nokw": 1}'],
     "error: cannot make faopd_envs:Maze2d-v0 with --demo-env-kwargs {\"nokw\": 1}"),
    (["--env-id", "faopd_envs:Maze2d-v0", "--planner", "maze-planner", "--env-kwargs", '{"coverage": 0}'],
     "error: cannot make faopd_envs:Maze2d-v0 with --env-kwargs {\"coverage\": 0}: coverage is 0"),
]


@pytest.mark.parametrize("args,message", COLLECT_CASES, ids=[" ".join(c[0][2:]) for c in COLLECT_CASES])
def test_collect_experts_refuses_bad_input_in_one_line(tmp_path, args, message):
    proc = run_script("collect_experts.py", *args, "--demo-dir", tmp_path / "out", cwd=tmp_path)
    assert proc.returncode != 0 and "Traceback" not in proc.stderr, proc.stderr
    assert last_line(proc.stderr).startswith(message), last_line(proc.stderr)
    assert not list((tmp_path / "out").glob("*.npz"))


def test_an_eval_checkpoint_that_is_not_a_model_of_this_script_and_env_is_refused(tmp_path):
    import ppo

    model = str(tmp_path / "hopper.cleanrl_model")
    ppo.save_model(model, ppo.Agent(11, 3, 8), ppo.Args(hidden_size=8))  # Hopper-v5's sizes
    (tmp_path / "text.cleanrl_model").write_text("not a model")

    def outcome(script, path, env_id="Hopper-v5"):
        proc = run_script(script, "--env-id", env_id, "--eval-checkpoint", path, "--eval-episodes", "1", cwd=tmp_path)
        assert "Traceback" not in proc.stderr and "note: --total-timesteps" not in proc.stdout, proc  # no run: no budget
        return proc.returncode, last_line(proc.stdout if proc.returncode == 0 else proc.stderr)

    assert outcome("ppo.py", model)[1].startswith(f"eval of {model} on Hopper-v5 over 1 episodes")  # the control
    assert outcome("ppo.py", str(tmp_path / "missing"))[1].endswith("is not a file; pass a run's best.cleanrl_model "
                                                                    "(or the <exp-name>.cleanrl_model that "
                                                                    "--save-model writes)")
    for script, path, env_id in [("ppo.py", str(tmp_path / "text.cleanrl_model"), "Hopper-v5"),
                                 ("faopd_ppo.py", model, "Walker2d-v5"),  # another env's sizes
                                 ("bc_flow.py", model, "Hopper-v5"), ("fpo.py", model, "Hopper-v5"),
                                 ("gail_ppo.py", model, "Hopper-v5")]:  # another PPO script's student: same shape
        code, line = outcome(script, path, env_id)
        assert code != 0 and line.startswith(f"error: --eval-checkpoint {path!r} is not a model of {script} for "
                                             f"{env_id}"), (script, line)
    assert "ppo.py trained it; evaluate it with `python ppo.py --eval-checkpoint" in line
    import torch
    torch.save({"script": "ppo.py", "agent": {}, "sha256": "0" * 64}, tmp_path / "checkpoint.pt")  # a --resume file
    code, line = outcome("ppo.py", str(tmp_path / "checkpoint.pt"))  # was "KeyError: 'obs_dim'"
    assert code != 0 and "it is a run's checkpoint, for --resume, not a model" in line, line
    assert not (tmp_path / "runs").exists()


def test_a_resume_of_a_run_folder_or_of_a_model_says_which_file_to_pass(tmp_path):
    (tmp_path / "run").mkdir()
    (tmp_path / "run" / "checkpoint.pt").write_bytes(b"")
    (tmp_path / "run" / "ppo.cleanrl_model").write_bytes(b"")
    assert refusal(tmp_path, "ppo.py", "--resume", "run") == (
        "error: --resume 'run' is not a file; it is a run's folder: pass --resume run/checkpoint.pt")
    assert refusal(tmp_path, "ppo.py", "--resume", "run/ppo.cleanrl_model").endswith(
        "pass the checkpoint.pt of an interrupted run (a .cleanrl_model is a policy: its checkpoint.pt is beside it)")


@pytest.mark.skipif(importlib.util.find_spec("wandb") is not None, reason="wandb is installed here")
@pytest.mark.parametrize("script", ["ppo.py", "bc_diffusion.py"])
def test_track_without_wandb_is_refused_before_a_run_folder_is_made(tmp_path, script, hopper_demo):
    demo = [] if script == "ppo.py" else ["--demo-path", hopper_demo]
    assert refusal(tmp_path, script, "--track", *demo).startswith("error: --track needs wandb, which is not installed")


def test_a_run_folder_that_cannot_be_made_is_one_line(tmp_path):
    (tmp_path / "runs").write_text("a file where the runs folder should be")
    proc = run_script("ppo.py", "--total-timesteps", "8", cwd=tmp_path)
    assert proc.returncode != 0 and "Traceback" not in proc.stderr, proc.stderr
    assert last_line(proc.stderr).startswith("error: cannot write the run folder runs/Hopper-v5__ppo__1__")


@pytest.mark.parametrize("script,args", [("ppo.py", []), ("bc_flow.py", ["--capture-video"])])
def test_a_renderer_that_cannot_start_is_named_as_the_cause(tmp_path, monkeypatch, script, args, hopper_demo):
    monkeypatch.setenv("MUJOCO_GL", "no-such-backend")  # read as mujoco is imported: a fresh process
    demo = [] if script == "ppo.py" else ["--demo-path", hopper_demo]
    line = refusal(tmp_path, script, *args, *demo)  # was "cannot make env 'Hopper-v5' … Fix --env-kwargs."
    assert line.startswith("error: MuJoCo's renderer cannot start (invalid value for environment variable") \
        and line.endswith("MUJOCO_GL is 'no-such-backend': set it to egl (headless), or unset it"), line


def test_kwargs_of_an_env_whose_constructor_cannot_be_inspected_are_passed_unchecked(tmp_path, fake_env_demos):
    proc = run_script("ppo.py", "--env-id", "fake_envs:Uninspectable-v0", "--env-kwargs", '{"scale": 2}',
                      "--num-envs", "2", "--num-steps", "8", "--num-minibatches", "2", "--total-timesteps", "16",
                      "--eval-episodes", "1", cwd=tmp_path)
    assert proc.returncode == 0 and "Traceback" not in proc.stderr, proc.stderr


@pytest.mark.parametrize("script,budget", [("ppo.py", "--total-timesteps"), ("bc_flow.py", "--num-gradient-steps")])
def test_a_network_too_large_for_the_machine_is_one_line(tmp_path, script, budget):
    """A 10⁶-wide hidden layer asks the CPU allocator for terabytes: one line naming the size flag (was torch's
    RuntimeError traceback)."""
    proc = run_script(script, "--hidden-size", "1000000", budget, "4096", cwd=tmp_path)
    assert proc.returncode != 0 and "Traceback" not in proc.stderr, proc.stderr
    assert last_line(proc.stderr).startswith("error: out of memory (") and "lower the sizes this run asks for " \
        "(--hidden-size" in last_line(proc.stderr)
