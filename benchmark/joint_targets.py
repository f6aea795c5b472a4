"""How good are the default AD's targets, the teacher's joint samples (s_G, a_G)? The expert's own action at the
sampled state, expert(s_G), is the reference: the RMS of a_G − expert(s_G) over 4,000 samples (10 Euler steps, the
default --ad-teacher-steps) and the spread of a_G, beside the expert actions' own spread.

Two sources of teachers:
  * offline (`--demo`): FA-OPD's teacher loss (BCE of D + the expert flow matching) for `--steps` Adam steps
    (batches of 256, lr 1e-3: the defaults) against a pool of 8,192 pairs of a random Gaussian policy (σ 0.37, the
    student's initial σ) on the task, fitting the joint flow alone (the default with --ad-states teacher) or also
    the flow of a | s (`--ad-teacher-conditional-loss`); states normalised by the demonstrations' statistics;
  * online (`--checkpoint`): a faopd_ppo.py run's teacher, states un-normalised with the run's own statistics.

    python benchmark/joint_targets.py --expert <ppo.py model> --demo <demos.npz> --env-id faopd_envs:AntGoal-v0
    python benchmark/joint_targets.py --expert experts/Walker2d-v5/expert.pt --demo demos/Walker2d-v5.npz --env-id Walker2d-v5
    python benchmark/joint_targets.py --expert <ppo.py model> --checkpoint 'runs/<run>/checkpoint.pt'
"""

import argparse
import glob
import os

import gymnasium as gym
import numpy as np
import torch

from faopd_checkpoint import fa, load_faopd_run  # (puts the repository on the path, registers the tasks)
from collect_experts import load_expert_policy, load_model  # noqa: E402


def joint_quality(teacher, args, obs_dim, unnormalise, expert, num_samples=4000):
    """(RMS of a_G − expert(s_G), mean std of a_G over the action dimensions) of the teacher's joint samples."""
    x = fa.generate(teacher, args.ad_teacher_steps, args.noise_scale, num_samples=num_samples,
                    x_dim=teacher_x_dim(teacher))
    s_norm, a = x[:, :obs_dim], x[:, obs_dim + 1:].clamp(-1, 1)  # + 1: the absorbing flag
    target = torch.as_tensor(np.clip(expert(unnormalise(s_norm)), -1, 1), dtype=torch.float32)
    return (a - target).pow(2).mean().sqrt().item(), a.std(0).mean().item()


def teacher_x_dim(teacher):
    return teacher.net[-1].out_features if teacher.arch == "mlp" else teacher.out[-1].out_features


def random_agent_pairs(env_id, act_dim, n=8192, sigma=0.37, seed=0):
    env, rng, pairs = gym.make(env_id), np.random.default_rng(seed), []
    obs, _ = env.reset(seed=seed)
    for _ in range(n):
        action = np.clip(sigma * rng.standard_normal(act_dim), -1, 1)
        pairs.append(np.concatenate([obs, action]))
        obs, _, terminated, truncated, _ = env.step(action)
        if terminated or truncated:
            obs, _ = env.reset()
    return torch.as_tensor(np.array(pairs), dtype=torch.float32)


def offline(args, expert):
    demo = np.load(args.demo)
    obs = torch.as_tensor(demo["observations"], dtype=torch.float32)
    actions = torch.as_tensor(demo["actions"], dtype=torch.float32)
    obs_dim, act_dim = obs.shape[1], actions.shape[1]
    mean, std = obs.mean(0), obs.std(0) + 1e-4
    flag = lambda n: torch.zeros(n, 1)  # noqa: E731 (the absorbing flag of ordinary pairs)
    x_expert = torch.cat([((obs - mean) / std).clamp(-10, 10), flag(len(obs)), actions], 1)
    agent = random_agent_pairs(args.env_id, act_dim)
    x_agent = torch.cat([((agent[:, :obs_dim] - mean) / std).clamp(-10, 10), flag(len(agent)), agent[:, obs_dim:]], 1)
    unnormalise = lambda s: (s * std + mean).numpy()  # noqa: E731
    run_args = fa.Args(teacher_dtype="float32")
    print(f"{args.demo}: {len(obs):,} expert pairs, expert actions' std {actions.std(0).mean():.3f}; "
          f"{args.steps:,} teacher steps against a random policy's pairs\n")
    print("| teacher loss | RMS of a_G − expert(s_G) | std of a_G | D_expert | D_agent |\n|---|---|---|---|---|")
    for conditional in (False, True):
        torch.manual_seed(args.seed)
        teacher = fa.Teacher(x_expert.shape[1], run_args)
        optimizer = torch.optim.Adam(teacher.parameters(), lr=run_args.disc_lr)
        for _ in range(args.steps):
            loss, stats = fa.teacher_loss(teacher, x_expert[torch.randint(0, len(x_expert), (256,))],
                                          x_agent[torch.randint(0, len(x_agent), (256,))], run_args,
                                          obs_dim + 1, conditional)
            optimizer.zero_grad()
            loss.backward()
            optimizer.step()
        rms, spread = joint_quality(teacher, run_args, obs_dim, unnormalise, expert)
        name = "joint + a \\| s (--ad-teacher-conditional-loss)" if conditional else "joint flow only (default)"
        print(f"| {name} | {rms:.3f} | {spread:.3f} | {stats['D_expert']:.2f} | {stats['D_agent']:.2f} |")


def online(args, expert):
    print("| checkpoint | step | RMS of a_G − expert(s_G) | std of a_G |\n|---|---|---|---|")
    for path in sorted(glob.glob(args.checkpoint)):
        state, run_args, agent, teacher = load_faopd_run(path)
        run_args.teacher_dtype = "float32"
        obs_dim = state["agent"]["obs_rms.mean"].shape[0]
        stats = agent.obs_rms
        unnormalise = lambda s: (s.double() * torch.sqrt(stats.var + 1e-8) + stats.mean).numpy()  # noqa: E731
        rms, spread = joint_quality(teacher, run_args, obs_dim, unnormalise, expert)
        print(f"| {os.path.basename(os.path.dirname(path))} | {state['global_step']:,} | {rms:.3f} | {spread:.3f} |")


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--expert", required=True, help="a ppo.py model (.cleanrl_model or experts/<env>/expert.pt)")
    parser.add_argument("--demo", help="train offline teachers on these demonstrations")
    parser.add_argument("--env-id", help="with --demo: the task (for the random policy's pairs)")
    parser.add_argument("--checkpoint", help="instead: a faopd_ppo.py checkpoint.pt (a glob is fine)")
    parser.add_argument("--steps", type=int, default=3600, help="offline teacher steps (faopd6's Ant-goal run: "
                                                                  "30 per iteration × 122)")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    if bool(args.demo) == bool(args.checkpoint) or bool(args.demo) != bool(args.env_id):
        raise SystemExit("error: pass --demo with --env-id (offline teachers), or --checkpoint (a run's teacher)")
    torch.set_num_threads(1)
    load_expert_policy(args.expert)  # a one-line exit unless it is a ppo.py model
    expert = load_model(args.expert, None).act  # mean actions of a batch
    torch.manual_seed(args.seed)  # after the loading, which draws an initialisation
    (offline if args.demo else online)(args, expert)


if __name__ == "__main__":
    main()
