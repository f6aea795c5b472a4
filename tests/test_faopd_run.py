"""faopd_ppo.py end to end on a tiny budget: what it writes, reload, resume, and bad input."""

import csv
import json
import os

import numpy as np
import pytest
import torch

from conftest import TINY, last_line, run_dirs, run_script, scalar_series, write_random_demos

FAST_TEACHER = ["--num-samples", "8", "--ad-teacher-samples", "64", "--ad-teacher-steps", "2"]  # the default AD
FAST_STUDENT = ["--num-samples", "8", "--ad-states", "student", "--fm-num-steps", "5"]  # AD at visited states


def test_hopper_end_to_end_writes_logs_model_and_reloads(tmp_path, hopper_demo):
    proc = run_script("faopd_ppo.py", "--env-id", "Hopper-v5", "--demo-path", hopper_demo, *TINY, *FAST_TEACHER,
                      "--total-timesteps", "512", "--eval-every", "256", "--save-model", cwd=tmp_path,
                      fresh=True)  # a new interpreter, as a user starts it (the other tests fork tests/zygote.py)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.splitlines()[1].startswith("step 128 of 512, SPS ") and "min left" in proc.stdout  # progress
    (run_dir,) = run_dirs(tmp_path)
    assert os.path.basename(run_dir).startswith("Hopper-v5__faopd_ppo__1__")
    files = os.listdir(run_dir)
    assert any(f.startswith("events.out.tfevents") for f in files)
    rows = list(csv.DictReader(open(os.path.join(run_dir, "eval.csv"))))
    assert [int(r["global_step"]) for r in rows] == [256, 512] and all(int(r["episodes"]) == 2 for r in rows)
    final = json.load(open(os.path.join(run_dir, "final.json")))
    assert final["global_step"] == 512 and np.isfinite(final["return_mean"]) and final["sps"] > 0

    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator
    acc = EventAccumulator(run_dir)
    acc.Reload()
    tags = set(acc.Tags()["scalars"])
    for tag in ("charts/episodic_return", "charts/SPS", "losses/policy_loss", "losses/action_distillation",
                "teacher/loss", "teacher/D_expert", "teacher/D_agent", "teacher/reward_mean",
                "teacher/reward_std", "teacher/Dist0", "teacher/Dist1", "eval/return", "eval/success_rate"):
        assert tag in tags, tag

    # The saved student carries its observation normaliser and evaluates to the same score when reloaded.
    model = os.path.join(run_dir, "faopd_ppo.cleanrl_model")
    state = torch.load(model, weights_only=False)["agent"]
    assert state["obs_rms.count"] > 100 and not torch.allclose(state["obs_rms.mean"], torch.zeros(11).double())
    proc = run_script("faopd_ppo.py", "--env-id", "Hopper-v5", "--eval-checkpoint", model, "--eval-episodes", "2",
                      cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert f"return {final['return_mean']:.2f}" in proc.stdout


def test_resume_continues_an_interrupted_run(tmp_path, hopper_demo):
    common = ["--env-id", "Hopper-v5", "--demo-path", hopper_demo, *TINY, *FAST_TEACHER, "--eval-every", "0"]
    assert run_script("faopd_ppo.py", *common, "--total-timesteps", "256", cwd=tmp_path).returncode == 0
    (run_dir,) = run_dirs(tmp_path)
    checkpoint = os.path.join(run_dir, "checkpoint.pt")
    assert torch.load(checkpoint, weights_only=False)["global_step"] == 256
    proc = run_script("faopd_ppo.py", *common, "--total-timesteps", "512", "--resume", checkpoint, cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert "resumed" in proc.stdout and run_dirs(tmp_path) == [run_dir]
    assert json.load(open(os.path.join(run_dir, "final.json")))["global_step"] == 512


def test_capture_video_headless(tmp_path, hopper_demo):
    proc = run_script("faopd_ppo.py", "--env-id", "Hopper-v5", "--demo-path", hopper_demo, *TINY, *FAST_TEACHER,
                      "--total-timesteps", "128", "--eval-every", "0", "--capture-video", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    (video_dir,) = os.listdir(tmp_path / "videos")
    assert video_dir.startswith("Hopper-v5__faopd_ppo__1__")
    videos = [f for f in os.listdir(tmp_path / "videos" / video_dir) if f.endswith(".mp4")]
    assert videos and os.path.getsize(tmp_path / "videos" / video_dir / videos[0]) > 1000


def test_dict_observation_env_with_success(tmp_path):
    env_id = "gymnasium_robotics:PointMaze_UMaze-v3"
    demo = str(tmp_path / "maze.npz")
    write_random_demos(demo, env_id, num_episodes=2, max_steps=50)
    assert np.load(demo)["observations"].shape[1] == 8  # observation 4 + achieved goal 2 + desired goal 2
    proc = run_script("faopd_ppo.py", "--env-id", env_id, "--demo-path", demo, *TINY, *FAST_TEACHER,
                      "--total-timesteps", "256", "--eval-every", "0", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    (run_dir,) = run_dirs(tmp_path)
    final = json.load(open(os.path.join(run_dir, "final.json")))
    assert 0.0 <= final["success_rate"] <= 1.0 and final["global_step"] == 256


def bad_input_error(tmp_path, *args):
    proc = run_script("faopd_ppo.py", *TINY, "--total-timesteps", "128", *args, cwd=tmp_path)
    assert proc.returncode != 0 and "Traceback" not in proc.stderr, proc.stderr
    return last_line(proc.stderr)


def test_missing_demo_file(tmp_path):
    msg = bad_input_error(tmp_path, "--demo-path", str(tmp_path / "nope.npz"))
    assert msg.startswith("error: demonstration file") and "not found" in msg and "collect_experts.py" in msg


def test_malformed_demo_file(tmp_path):
    # Not an archive at all (numpy would read it as a pickle and blame allow_pickle), or a bare array
    (tmp_path / "bad.npz").write_bytes(b"this is not an npz file")
    np.save(tmp_path / "bare.npy", np.zeros((3, 11)))
    for name in ("bad.npz", "bare.npy"):
        message = bad_input_error(tmp_path, "--demo-path", str(tmp_path / name))
        assert message.endswith(f"{name}' is not an .npz archive; pass one that collect_experts.py wrote"), message
    np.savez(tmp_path / "meta.npz", observations=np.zeros((3, 11)), actions=np.zeros((3, 3)), metadata="{no json")
    assert "is malformed (JSONDecodeError" in bad_input_error(tmp_path, "--demo-path", str(tmp_path / "meta.npz"))
    np.savez(tmp_path / "keys.npz", obs=np.zeros((3, 11)))
    assert "lacks ['observations', 'actions']" in bad_input_error(tmp_path, "--demo-path", str(tmp_path / "keys.npz"))
    np.savez(tmp_path / "nan.npz", observations=np.full((3, 11), np.nan), actions=np.zeros((3, 3)))
    assert "NaN" in bad_input_error(tmp_path, "--demo-path", str(tmp_path / "nan.npz"))


def test_demo_dimension_mismatch(tmp_path):
    demo = str(tmp_path / "walker.npz")
    write_random_demos(demo, "Walker2d-v5", num_episodes=1, max_steps=20)
    msg = bad_input_error(tmp_path, "--env-id", "Hopper-v5", "--demo-path", demo)
    assert "dims 17/6 but the env has 11/3" in msg and "Walker2d-v5" in msg


def test_unknown_env_id(tmp_path):
    msg = bad_input_error(tmp_path, "--env-id", "Hoper-v5")
    assert msg.startswith("error: cannot make env 'Hoper-v5'") and "module:EnvId" in msg


def hopper_run(tmp_path, name, hopper_demo, *flags):
    """faopd_ppo.py on Hopper-v5 from `hopper_demo` with `flags`, in tmp_path/name (its own runs/); its run folder."""
    cwd = tmp_path / name
    cwd.mkdir()
    proc = run_script("faopd_ppo.py", "--env-id", "Hopper-v5", "--demo-path", hopper_demo, *flags, cwd=cwd)
    assert proc.returncode == 0, (name, proc.stderr)
    (run_dir,) = run_dirs(cwd)
    return run_dir


def test_action_distillation_variants_run_and_differ(tmp_path, hopper_demo):
    """Each AD variant flag changes what the student is distilled on (same seed, same budget): the AD loss of
    every variant is finite and differs from the default's (the teacher's joint samples, a pool per rollout)."""
    common = [*TINY, "--num-samples", "8", "--total-timesteps", "256", "--eval-every", "0", "--eval-episodes", "1"]
    teacher = ["--ad-teacher-samples", "512", "--ad-teacher-steps", "5"]
    student = ["--ad-states", "student", "--fm-num-steps", "5"]
    series = {}
    for name, flags in {"default": teacher, "teacher-minibatch": teacher + ["--ad-teacher-draw", "minibatch"],
                        "teacher-pool": teacher + ["--ad-teacher-pool", "768"],
                        "teacher-steps": [*teacher[:-1], "2"],  # --ad-teacher-steps 2, not 5
                        "sample": teacher + ["--ad-action", "sample"], "sum": teacher + ["--ad-reduction", "sum"],
                        "student": student, "both": ["--ad-states", "both", "--fm-num-steps", "5"],
                        "inpaint": student + ["--ad-sampler", "inpaint"],
                        "student-steps": [*student[:-1], "2"]}.items():  # --fm-num-steps 2, not 5
        run_dir = hopper_run(tmp_path, name, hopper_demo, *common, *flags)
        series[name] = [round(v, 6) for v in scalar_series(run_dir, "losses/action_distillation")]
        assert series[name] and np.isfinite(series[name]).all(), name
        # The teacher's samples of the absorbing pair (the random demos' falls make one) are not distilled:
        # an untrained teacher flags some, and only the others are kept (the pool: 512 × 2 minibatches, or
        # --ad-teacher-pool; per minibatch: 512).
        dropped = scalar_series(run_dir, "teacher/ad_absorbing_fraction")
        kept = scalar_series(run_dir, "teacher/ad_samples_kept")
        if name in ("student", "both", "inpaint", "student-steps"):
            assert not dropped and not kept, name
        else:
            drawn = {"teacher-minibatch": 512, "teacher-pool": 768}.get(name, 1024)
            assert dropped and 0 < dropped[0] < 0.5 and kept[0] == pytest.approx(drawn * (1 - dropped[0])), name
    # The targets are the teacher's actions, of the demonstrations' size, where the untrained student's mean action
    # is ≈ 0 (its last layer starts at std 0.01): its first AD loss is their mean square, not the ≈ 1e-4 of a
    # student distilled on anything near its own output.
    assert min(values[0] for values in series.values()) > 0.01, series
    for name, values in series.items():
        if name != "default":
            assert values != series["default"], name
    assert series["both"] != series["student"] and series["inpaint"] != series["student"] != series["student-steps"]
    assert series["teacher-pool"] != series["teacher-minibatch"]


def test_observation_statistics_freeze_after_their_fraction_of_the_budget(tmp_path, hopper_demo):
    """--norm-obs-until f: the running statistics count the expert states (unless --no-norm-init-from-demos) and the
    visits of the first f of the budget, none after."""
    counts = {}
    for name, flags in (("1.0", []), ("0.5", []), ("no-demos", ["--no-norm-init-from-demos"])):
        until = "1.0" if name == "no-demos" else name
        run_dir = hopper_run(tmp_path, name, hopper_demo, *TINY, *FAST_TEACHER, "--total-timesteps", "512",
                             "--eval-every", "0", "--eval-episodes", "1", "--save-model", "--norm-obs-until", until,
                             *flags)
        state = torch.load(os.path.join(run_dir, "faopd_ppo.cleanrl_model"), weights_only=False)["agent"]
        counts[name] = state["obs_rms.count"].item()
    num_demo = len(np.load(hopper_demo)["observations"])
    assert abs(counts["1.0"] - (num_demo + 512)) < 1e-3 and abs(counts["0.5"] - (num_demo + 256)) < 1e-3, counts
    assert abs(counts["no-demos"] - 512) < 1e-3, counts


def test_a_linear_beta_schedule_falls_to_zero_and_changes_the_student(tmp_path, hopper_demo):
    """--beta-schedule linear: β of iteration i of N is β·(1 − (i − 1)/N) (2, 1.5, 1, 0.5 over four), and the
    student it trains differs from the constant schedule's from the second iteration on."""
    runs = {}
    for schedule in ("constant", "linear"):
        runs[schedule] = hopper_run(tmp_path, schedule, hopper_demo, *TINY, *FAST_TEACHER, "--total-timesteps", "512",
                                    "--eval-every", "0", "--eval-episodes", "1", "--beta-schedule", schedule)
    assert scalar_series(runs["constant"], "charts/beta") == [2.0, 2.0, 2.0, 2.0]
    assert scalar_series(runs["linear"], "charts/beta") == [2.0, 1.5, 1.0, 0.5]
    ad = {k: scalar_series(v, "losses/action_distillation") for k, v in runs.items()}
    assert ad["constant"][0] == ad["linear"][0] and ad["constant"][1:] != ad["linear"][1:]


def test_discriminator_weighted_action_distillation(tmp_path, hopper_demo):
    """--ad-weighting discriminator: each state's AD error is scaled by the teacher's D(s, a_G) ∈ (0, 1), so on
    the first iteration (the same targets, the same student) the logged AD loss falls below the unweighted one by
    about the weights' mean."""
    runs = {}
    for weighting in ("none", "discriminator"):
        runs[weighting] = hopper_run(tmp_path, weighting, hopper_demo, *TINY, *FAST_STUDENT, "--total-timesteps", "256",
                                     "--eval-every", "0", "--eval-episodes", "1", "--update-epochs", "1",
                                     "--num-minibatches", "1", "--ad-weighting", weighting)
    (weight,) = scalar_series(runs["discriminator"], "teacher/ad_weight_mean")[:1]
    assert 0.01 < weight < 0.99, weight
    first = {k: scalar_series(v, "losses/action_distillation")[0] for k, v in runs.items()}
    assert first["discriminator"] < 0.99 * first["none"], first
    assert 0.3 * weight < first["discriminator"] / first["none"] < 3 * weight, (first, weight)


def test_resume_follows_a_moved_demo_file_and_refuses_a_flag_newer_than_the_run(tmp_path, hopper_demo):
    """The demonstrations may move between start and --resume (their pairs' digest is what must match); a flag
    that the checkpoint does not record (a run started before the flag existed) is refused unless at its default."""
    import shutil

    from faopd_ppo import state_digest

    shutil.copy(hopper_demo, tmp_path / "demo.npz")
    common = ["--env-id", "Hopper-v5", *TINY, *FAST_STUDENT, "--eval-every", "0"]
    proc = run_script("faopd_ppo.py", *common, "--demo-path", "demo.npz", "--total-timesteps", "128", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    (run_dir,) = run_dirs(tmp_path)
    checkpoint = os.path.join(run_dir, "checkpoint.pt")
    (tmp_path / "moved").mkdir()
    shutil.move(tmp_path / "demo.npz", tmp_path / "moved" / "demo.npz")
    proc = run_script("faopd_ppo.py", "--resume", checkpoint, "--total-timesteps", "256",
                      "--demo-path", tmp_path / "moved" / "demo.npz", cwd=tmp_path)
    assert proc.returncode == 0 and "resumed" in proc.stdout, proc.stderr
    # --teacher-dtype auto resolves per machine: said at the start, logged, kept in the checkpoint, and a resume on
    # a CPU that resolves it otherwise (here: the checkpoint's flag flipped) says that the run mixes the two
    machine_bf16 = torch.cpu._is_avx512_bf16_supported()
    assert f"the teacher computes in {'bfloat16' if machine_bf16 else 'float32'}" in proc.stdout, proc.stdout
    assert set(scalar_series(run_dir, "teacher/bfloat16")) == {float(machine_bf16)}
    state = torch.load(checkpoint, weights_only=False)
    assert state["teacher_bfloat16"] == machine_bf16
    state.pop("sha256")
    state["teacher_bfloat16"] = not machine_bf16
    state["sha256"] = state_digest(state).hexdigest()
    torch.save(state, checkpoint)
    proc = run_script("faopd_ppo.py", "--resume", checkpoint, "--total-timesteps", "384", cwd=tmp_path)
    assert proc.returncode == 0 and "note: the teacher computed in " + (
        "float32 before the checkpoint and in bfloat16" if machine_bf16 else
        "bfloat16 before the checkpoint and in float32") in proc.stdout, proc.stdout
    state = torch.load(checkpoint, weights_only=False)
    state.pop("sha256")
    del state["args"]["ad_weighting"]  # as a checkpoint written before --ad-weighting existed
    state["sha256"] = state_digest(state).hexdigest()
    torch.save(state, checkpoint)
    proc = run_script("faopd_ppo.py", "--resume", checkpoint, "--total-timesteps", "512",
                      "--ad-weighting", "discriminator", cwd=tmp_path)
    assert proc.returncode != 0 and last_line(proc.stderr).startswith(
        f"error: --resume {checkpoint!r} predates --ad-weighting; resume without it"), proc.stderr


def test_reward_update_freq_skips_teacher_updates_and_logit_clip_bounds_the_reward(tmp_path, hopper_demo):
    """--reward-update-freq 2 trains the teacher on every other iteration (2 of 4 logged teacher losses), the
    reward still computed every iteration; --logit-clip 0.01 keeps every reward within offset ± 0.01 (the clip
    binding almost everywhere), where --logit-clip 0 (no clip) lets it spread beyond."""
    logged = {}
    for name, extra in (("default", []), ("every-other", ["--reward-update-freq", "2"]),
                        ("tight-clip", ["--logit-clip", "0.01"]), ("no-clip", ["--logit-clip", "0"])):
        folder = hopper_run(tmp_path, name, hopper_demo, *TINY, *FAST_TEACHER, "--total-timesteps", "512",
                            "--eval-every", "0", *extra)
        logged[name] = {tag: scalar_series(folder, f"teacher/{tag}")
                        for tag in ("loss", "reward_mean", "reward_std", "logit_clip_fraction")}
    assert len(logged["default"]["loss"]) == 4 and len(logged["every-other"]["loss"]) == 2
    assert len(logged["every-other"]["reward_mean"]) == 4
    tight = logged["tight-clip"]
    assert all(abs(m - 5.0) <= 0.01 for m in tight["reward_mean"]) and max(tight["reward_std"]) <= 0.01
    assert min(tight["logit_clip_fraction"]) > 0.9
    assert logged["no-clip"]["logit_clip_fraction"] == [0.0] * 4 and max(logged["no-clip"]["reward_std"]) > 0.02


def test_ad_teacher_conditional_loss_fits_the_flow_of_a_given_s_beside_the_joint_one(tmp_path, hopper_demo):
    """With AD at the teacher's joint samples the teacher fits the joint flow only; --ad-teacher-conditional-loss
    adds the flow of a | s on the expert pairs (logged as teacher/fm_expert_conditional), which moves the teacher
    and, through its targets, the student."""
    logged, weights = {}, {}
    for name, extra in (("default", []), ("conditional", ["--ad-teacher-conditional-loss"])):
        folder = hopper_run(tmp_path, name, hopper_demo, *TINY, *FAST_TEACHER, "--total-timesteps", "256",
                            "--eval-every", "0", *extra)
        logged[name] = scalar_series(folder, "teacher/fm_expert_conditional")
        weights[name] = torch.load(os.path.join(folder, "checkpoint.pt"), weights_only=False)["agent"]
    assert logged["default"] == [] and len(logged["conditional"]) == 2 and all(v > 0 for v in logged["conditional"])
    assert not torch.equal(weights["default"]["actor_mean.0.weight"], weights["conditional"]["actor_mean.0.weight"])
