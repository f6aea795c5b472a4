"""How good are FA-OPD's action-distillation targets? At the expert's own states, draw a_G ~ G_θ(· | s, c=1)
from a trained teacher with each sampler and compare with the expert's action: the RMS error per action
dimension, and the draw-to-draw spread (two independent draws at the same state, RMS difference / √2).

    python benchmark/ad_target_error.py 'runs/Walker2d-v5__pilots_faopd-fa-opd__1__*/checkpoint.pt'

The teacher must have been trained with the conditional flow of a | s (`--ad-sampler conditional`, the
default) for that sampler to mean anything; replacement inpainting (`inpaint`) works on any teacher.
"""

import argparse
import glob
import os

import gymnasium as gym
import numpy as np
import torch

from faopd_checkpoint import fa, load_faopd_run, run_demonstrations  # (puts the repository on the path)
import faopd_envs  # noqa: E402  (the tasks' planners)
from collect_experts import load_expert_policy  # noqa: E402

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
EXPERTS = {"faopd_envs:Maze2d-v0": faopd_envs.maze_planner, "faopd_envs:FetchPick-v0": faopd_envs.fetch_script,
           **{env_id: lambda env, env_id=env_id: (load_expert_policy(os.path.join(ROOT, "experts", env_id,
                                                                                   "expert.pt"))[0], None)
              for env_id in ("Hopper-v5", "Walker2d-v5")}}


def student_rollouts(agent, env_id, episodes):
    """The student's mean action (clipped to the bounds) on `episodes` fresh episodes (seeds 20,000 …), and the
    expert's action at every visited state."""
    env = gym.make(env_id)
    plan, reset_plan = EXPERTS[env_id](env)
    visited = []
    for episode in range(episodes):
        obs, _ = env.reset(seed=20_000 + episode)
        if reset_plan is not None:
            reset_plan()
        done = False
        while not done:
            visited.append(obs)
            obs, _, terminated, truncated, _ = env.step(np.clip(agent.act(obs[None])[0], -1, 1))
            done = terminated or truncated
    visited = np.array(visited)
    return visited, np.clip(np.array([plan(o) for o in visited]), -1, 1)  # as the env applies it


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("checkpoint", help="a faopd_ppo.py checkpoint.pt (a glob is fine)")
    parser.add_argument("--pairs", type=int, default=1000, help="expert pairs to score")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--student-episodes", type=int, default=0,
                        help="also score the targets at the student's states against the expert (not Hand-rotate, Ant-goal)")
    args = parser.parse_args(argv)
    paths = sorted(glob.glob(args.checkpoint))
    if not paths:
        raise SystemExit(f"error: no checkpoint matches {args.checkpoint}")
    torch.manual_seed(args.seed)
    torch.set_num_threads(1)
    print("| checkpoint | step | sampler | K | RMS error to the expert's action (per dim) | draw-to-draw spread |")
    print("|---|---|---|---|---|---|")
    student_rows = []
    for path in paths:
        state, run_args, agent, teacher = load_faopd_run(path)
        run_args.teacher_dtype = "float32"
        demo = run_demonstrations(run_args)
        obs = torch.as_tensor(demo["observations"][:args.pairs], dtype=torch.float32)
        actions = torch.as_tensor(demo["actions"][:args.pairs], dtype=torch.float32)
        flag_dim = int(run_args.absorbing)
        states = torch.cat([agent.normalize(obs), torch.zeros(len(obs), flag_dim)], 1)
        x_dim = states.shape[1] + actions.shape[1]
        for sampler in ("conditional", "inpaint"):
            draws = [fa.generate(teacher, run_args.fm_num_steps, run_args.noise_scale, states=states, x_dim=x_dim,
                                 sampler=sampler)[:, states.shape[1]:] for _ in range(2)]
            rms = (draws[0] - actions).pow(2).mean(0).sqrt()
            spread = ((draws[0] - draws[1]).pow(2).mean(0) / 2).sqrt()
            print(f"| {os.path.basename(os.path.dirname(path))} | {state['global_step']:,} | {sampler} | "
                  f"{run_args.fm_num_steps} | {rms.mean():.3f} ({', '.join(f'{v:.2f}' for v in rms)}) | "
                  f"{spread.mean():.3f} |")
        if args.student_episodes and run_args.env_id in EXPERTS:
            visited, planned = student_rollouts(agent, run_args.env_id, args.student_episodes)
            for where, o, a in (("expert", obs, actions), ("student", torch.as_tensor(visited, dtype=torch.float32),
                                                             torch.as_tensor(planned, dtype=torch.float32))):
                s = torch.cat([agent.normalize(o), torch.zeros(len(o), flag_dim)], 1)
                target = fa.generate(teacher, run_args.fm_num_steps, run_args.noise_scale, states=s,
                                     x_dim=x_dim)[:, s.shape[1]:]
                mean = torch.as_tensor(agent.act(o.numpy()), dtype=torch.float32).clamp(-1, 1)
                logit = fa.discriminator_logit(*fa.estimate_dist_chunked(teacher, torch.cat([s, target], 1), run_args),
                                               run_args.temperature)
                rms = lambda x: (x - a).pow(2).mean().sqrt().item()  # noqa: E731 (over the pairs and dims)
                student_rows.append(f"| {os.path.basename(os.path.dirname(path))} | {where} ({len(o):,}) | "
                                    f"{rms(target):.3f} | {rms(mean):.3f} | {logit.median():.1f} |")
    if student_rows:
        print("\n| checkpoint | states (pairs) | targets' RMS error to the expert (per dim) | student mean's RMS error "
              "| median logit of D at (s, a_G) |\n|---|---|---|---|---|")
        print("\n".join(student_rows))


if __name__ == "__main__":
    main()
