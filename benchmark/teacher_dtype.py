"""Does the teacher's arithmetic matter? `--teacher-dtype auto` computes FA-OPD's teacher in bfloat16 on CPUs
with AVX512-BF16/AMX and in float32 elsewhere, so the same command differs between machines. This measures by how
much, on a trained teacher (a faopd_ppo.py checkpoint), against the noise the method has anyway:

  * the reward's logit (Dist0 − Dist1)/τ of the same pairs, the expert's demonstrations and the student's own (its
    sampled policy in the env, as in a rollout), in float32 twice with independent Monte-Carlo draws of (t, x0)
    (the estimator's own noise at S = --num-samples) and in bfloat16 with the first float32 estimate's draws (the
    arithmetic alone); also the reward after the clip and the offset, and the share of pairs whose clip status
    changes;
  * the teacher's joint samples (s, a_G) ~ G_θ(· | c=1) that action distillation uses (--ad-teacher-steps Euler
    steps), in float32 and bfloat16 from the same x0: the action part's RMS difference beside its spread;
  * the gradient of the teacher's loss on one minibatch (--disc-batch-size expert and student pairs), in float32
    with fresh draws and in bfloat16 with the same draws: the cosine of each to the float32 gradient.

    python benchmark/teacher_dtype.py 'runs/Hopper-v5__faopd_ppo__7__*/checkpoint.pt'

Where the CPU has no bfloat16 instructions torch emulates them: slower (≈ 8×), with the same rounding of the
inputs and outputs of every matrix product to bfloat16, which is where the two differ.
"""

import argparse
import glob
import json
import os
import sys

import gymnasium as gym
import numpy as np
import torch

from faopd_checkpoint import fa, load_faopd_run, run_demonstrations


def student_pairs(agent, run_args, num_pairs, seed):
    """`num_pairs` (raw observation, executed action) pairs of the student's sampled policy, episodes back to back."""
    env = gym.make(run_args.env_id, **json.loads(run_args.env_kwargs))
    if isinstance(env.observation_space, gym.spaces.Dict):
        env = gym.wrappers.FlattenObservation(env)
    low, high = env.action_space.low, env.action_space.high
    obs, _ = env.reset(seed=seed)
    observations, actions = [], []
    while len(observations) < num_pairs:
        action = np.clip(agent.act(obs[None], stochastic=True)[0], low, high)
        observations.append(obs)
        actions.append(action)
        obs, _, terminated, truncated, _ = env.step(action)
        if terminated or truncated:
            obs, _ = env.reset()
    env.close()
    return (torch.as_tensor(np.array(observations), dtype=torch.float32),
            torch.as_tensor(np.array(actions), dtype=torch.float32))


def in_dtype(run_args, dtype):
    """The run's flags with the teacher computing in `dtype` (float32 or bfloat16)."""
    return fa.Args(**{**vars(run_args), "teacher_dtype": dtype})


def rms(a, b):
    return (a - b).pow(2).mean().sqrt().item()


def logits(teacher, x, run_args, dtype, seed):
    """The reward's logit of every row of x, its Monte-Carlo draws from `seed`, the teacher in `dtype`."""
    args = in_dtype(run_args, dtype)
    torch.manual_seed(seed)
    return fa.discriminator_logit(*fa.estimate_dist_chunked(teacher, x, args), args.temperature)


def loss_gradient(teacher, x_expert, x_agent, run_args, state_dim, dtype, seed):
    """The gradient of the teacher's loss (BCE + flow matching, + the flow of a | s where the run fits it) on one
    minibatch, flattened, its draws from `seed`, the teacher in `dtype`."""
    args = in_dtype(run_args, dtype)
    fits_conditional = args.beta > 0 and (args.ad_teacher_conditional_loss if args.ad_states == "teacher"
                                          else args.ad_sampler == "conditional")  # as faopd_ppo.py decides
    torch.manual_seed(seed)
    teacher.zero_grad()
    with fa.teacher_autocast(args, torch.device("cpu")):
        loss, _ = fa.teacher_loss(teacher, x_expert, x_agent, args, state_dim, fits_conditional)
    loss.backward()
    return torch.cat([p.grad.flatten() for p in teacher.parameters()])


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("checkpoint", help="a faopd_ppo.py checkpoint.pt (a glob is fine)")
    parser.add_argument("--pairs", type=int, default=1000, help="expert pairs and student pairs to score, each")
    parser.add_argument("--joint-samples", type=int, default=4096, help="teacher joint samples to draw")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)
    paths = sorted(glob.glob(args.checkpoint))
    if not paths:
        sys.exit(f"error: no checkpoint matches {args.checkpoint!r}; pass a faopd_ppo.py run's checkpoint.pt")
    torch.set_num_threads(1)
    reward_rows, sample_rows, gradient_rows = [], [], []
    for path in paths:
        state, run_args, agent, teacher = load_faopd_run(path)
        demo = run_demonstrations(run_args)
        expert_obs = torch.as_tensor(demo["observations"][:args.pairs], dtype=torch.float32)
        expert_actions = torch.as_tensor(demo["actions"][:args.pairs], dtype=torch.float32)
        obs_dim, act_dim = expert_obs.shape[1], expert_actions.shape[1]
        flag_dim = int(run_args.absorbing)
        x_dim = obs_dim + flag_dim + act_dim

        def teacher_input(obs, actions):
            return torch.cat([agent.normalize(obs), torch.zeros(len(obs), flag_dim), actions], 1)

        name, step = os.path.basename(os.path.dirname(path)), state["global_step"]
        trained_in = "bfloat16" if state.get("teacher_bfloat16") else "float32"
        x_expert = teacher_input(expert_obs, expert_actions)
        torch.manual_seed(args.seed)  # the student's sampled actions
        x_student = teacher_input(*student_pairs(agent, run_args, args.pairs, args.seed))
        for label, x in (("expert", x_expert), ("student", x_student)):
            base = logits(teacher, x, run_args, "float32", args.seed)
            redrawn = logits(teacher, x, run_args, "float32", args.seed + 1)
            bf16 = logits(teacher, x, run_args, "bfloat16", args.seed)

            def reward(logit):  # as faopd_ppo.py pays it: the clip, then the offset
                clipped = logit.clamp(-run_args.logit_clip, run_args.logit_clip) if run_args.logit_clip > 0 else logit
                return clipped + run_args.reward_offset

            binds = lambda logit: logit.abs() >= run_args.logit_clip  # noqa: E731
            reward_rows.append(
                f"| {name} ({trained_in}) | {step:,} | {label} ({len(x):,}) | {base.median():.2f} | {base.std():.2f} | "
                f"{rms(redrawn, base):.3f} | {rms(bf16, base):.3f} | {(bf16 - base).abs().max():.3f} | "
                f"{rms(reward(redrawn), reward(base)):.3f} | {rms(reward(bf16), reward(base)):.3f} | "
                f"{(binds(redrawn) != binds(base)).float().mean():.3f} | {(binds(bf16) != binds(base)).float().mean():.3f} |")
        n = min(run_args.disc_batch_size, len(x_expert), len(x_student))
        grads = {(dtype, seed): loss_gradient(teacher, x_expert[:n], x_student[:n], run_args, obs_dim + flag_dim,
                                              dtype, seed)
                 for dtype, seed in (("float32", args.seed), ("float32", args.seed + 1), ("bfloat16", args.seed))}
        base = grads["float32", args.seed]
        cosine = lambda g: torch.nn.functional.cosine_similarity(g, base, dim=0).item()  # noqa: E731
        gradient_rows.append(f"| {name} ({trained_in}) | {step:,} | {n} + {n} | "
                             f"{cosine(grads['float32', args.seed + 1]):.3f} | {cosine(grads['bfloat16', args.seed]):.4f} |")
        samples = {}
        for dtype in ("float32", "bfloat16"):
            torch.manual_seed(args.seed)
            with fa.teacher_autocast(in_dtype(run_args, dtype), torch.device("cpu")):
                samples[dtype] = fa.generate(teacher, run_args.ad_teacher_steps, run_args.noise_scale,
                                             num_samples=args.joint_samples, x_dim=x_dim).float()
        a32, a16 = samples["float32"][:, obs_dim + flag_dim:], samples["bfloat16"][:, obs_dim + flag_dim:]
        sample_rows.append(f"| {name} ({trained_in}) | {step:,} | {run_args.ad_teacher_steps} | {len(a32):,} | "
                           f"{a32.std(0).mean():.3f} | {(a16 - a32).pow(2).mean(0).sqrt().mean():.4f} | "
                           f"{(a16 - a32).abs().max():.3f} |")
    print("The reward's logit (Dist0 − Dist1)/τ: float32 against float32 with fresh draws (the estimator's noise), and "
          "against bfloat16 with the same draws (the arithmetic's)\n")
    print("| checkpoint (teacher trained in) | step | pairs | median logit | logit std over pairs | logit RMS: redrawn | "
          "logit RMS: bfloat16 | max abs: bfloat16 | reward RMS: redrawn | reward RMS: bfloat16 | clip status "
          "changes: redrawn | clip status changes: bfloat16 |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|")
    print("\n".join(reward_rows))
    print("\nThe teacher's joint samples (action distillation's targets), float32 and bfloat16 from the same x0\n")
    print("| checkpoint (teacher trained in) | step | Euler steps | samples | action spread (std per dim) | "
          "RMS difference per dim | max abs difference |")
    print("|---|---|---|---|---|---|---|")
    print("\n".join(sample_rows))
    print("\nThe gradient of the teacher's loss on one minibatch: its cosine to the float32 gradient\n")
    print("| checkpoint (teacher trained in) | step | pairs (expert + student) | float32, fresh draws | "
          "bfloat16, the same draws |")
    print("|---|---|---|---|---|")
    print("\n".join(gradient_rows))


if __name__ == "__main__":
    main()
