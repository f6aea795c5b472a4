"""An eighth try at a Markov expert for Ant-goal (benchmark/results/ant_expert_ppo/README.md): SAC (Haarnoja et al.
2018, "Soft Actor-Critic Algorithms and Applications"; CleanRL's sac_continuous_action.py defaults) on the
expert's shaped reward (`expert_reward`: Ant-v5's reward with the velocity towards the goal, ending when
unhealthy), evaluated on the task itself (success within 0.5 m in 100 steps, the deterministic tanh-mean action).
PPO's best expert reaches 0.71 there; the bar for an expert of record is 0.9. An experiment, not a product script:
if it makes the shipped dataset, collect_experts.py learns to load its model.

    python benchmark/ant_expert_sac.py --total-timesteps 1000000 --seed 1
    python benchmark/ant_expert_sac.py --resume runs/<run>/checkpoint.pt      # after an interruption

Writes runs/{env}__ant-expert-sac__{seed}__{time}/: eval.csv (step, success, progress), best.pt and final.pt
(the actor), checkpoint.pt (everything, the replay buffer included, every --checkpoint-every steps).
"""

import argparse
import json
import os
import random
import signal
import sys
import time

import gymnasium as gym
import numpy as np
import torch
import torch.nn as nn
import torch.nn.functional as F
from torch.distributions import Normal

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
import faopd_envs  # noqa: E402,F401 (registers the tasks)
import ppo  # noqa: E402 (its evaluation: the task's success and return, here metres of progress)
from faopd_checkpoint import read_torch_file  # noqa: E402

LOG_STD_MIN, LOG_STD_MAX = -5, 2


def soft_q(obs_dim, act_dim):
    return nn.Sequential(nn.Linear(obs_dim + act_dim, 256), nn.ReLU(), nn.Linear(256, 256), nn.ReLU(),
                         nn.Linear(256, 1))


class Actor(nn.Module):
    """tanh-squashed Gaussian; actions in Ant's [−1, 1]^8, so no rescaling."""

    def __init__(self, obs_dim, act_dim):
        super().__init__()
        self.trunk = nn.Sequential(nn.Linear(obs_dim, 256), nn.ReLU(), nn.Linear(256, 256), nn.ReLU())
        self.mean, self.log_std = nn.Linear(256, act_dim), nn.Linear(256, act_dim)

    def forward(self, obs):
        h = self.trunk(obs)
        log_std = LOG_STD_MIN + 0.5 * (LOG_STD_MAX - LOG_STD_MIN) * (torch.tanh(self.log_std(h)) + 1)
        mean = self.mean(h)
        normal = Normal(mean, log_std.exp())
        x = normal.rsample()
        action = torch.tanh(x)
        log_prob = (normal.log_prob(x) - torch.log(1 - action.pow(2) + 1e-6)).sum(1)
        return action, log_prob, torch.tanh(mean)


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--total-timesteps", type=int, default=1_000_000)
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--buffer-size", type=int, default=1_000_000)
    parser.add_argument("--gamma", type=float, default=0.99)
    parser.add_argument("--tau", type=float, default=0.005)
    parser.add_argument("--batch-size", type=int, default=256)
    parser.add_argument("--learning-starts", type=int, default=5000)
    parser.add_argument("--policy-lr", type=float, default=3e-4)
    parser.add_argument("--q-lr", type=float, default=1e-3)
    parser.add_argument("--policy-frequency", type=int, default=2)
    parser.add_argument("--env-kwargs", default='{"expert_reward": true}', help="the training env's kwargs")
    parser.add_argument("--eval-every", type=int, default=50_000)
    parser.add_argument("--eval-episodes", type=int, default=50)
    parser.add_argument("--checkpoint-every", type=int, default=50_000)
    parser.add_argument("--resume", default=None)
    args = parser.parse_args()
    resume = read_torch_file(parser, "--resume", args.resume, ("args", "buf", "actor")) if args.resume else None
    if resume:
        args = argparse.Namespace(**{**resume["args"], "resume": args.resume,
                                     "total_timesteps": max(args.total_timesteps, resume["args"]["total_timesteps"])})
    torch.set_num_threads(1)
    random.seed(args.seed)
    np.random.seed(args.seed)
    torch.manual_seed(args.seed)

    env = gym.make("faopd_envs:AntGoal-v0", **json.loads(args.env_kwargs))
    OBS, ACT = env.observation_space.shape[0], env.action_space.shape[0]
    TASK = argparse.Namespace(env_id="faopd_envs:AntGoal-v0", env_kwargs="{}")  # what ppo.evaluate reads
    actor, qf1, qf2 = Actor(OBS, ACT), soft_q(OBS, ACT), soft_q(OBS, ACT)
    qf1_target, qf2_target = soft_q(OBS, ACT), soft_q(OBS, ACT)
    qf1_target.load_state_dict(qf1.state_dict())
    qf2_target.load_state_dict(qf2.state_dict())
    q_optimizer = torch.optim.Adam(list(qf1.parameters()) + list(qf2.parameters()), lr=args.q_lr)
    actor_optimizer = torch.optim.Adam(actor.parameters(), lr=args.policy_lr)
    log_alpha = torch.zeros(1, requires_grad=True)  # α starts at 1, tuned to the target entropy −|A|
    alpha_optimizer = torch.optim.Adam([log_alpha], lr=args.q_lr)
    n = min(args.buffer_size, args.total_timesteps)
    buf = {"obs": np.zeros((n, OBS), np.float32), "next_obs": np.zeros((n, OBS), np.float32),
           "actions": np.zeros((n, ACT), np.float32), "rewards": np.zeros(n, np.float32),
           "terms": np.zeros(n, np.float32)}
    step, buf_size, best, previous_wall_s = 0, 0, -1.0, 0.0
    modules = {"actor": actor, "qf1": qf1, "qf2": qf2, "qf1_target": qf1_target, "qf2_target": qf2_target,
               "q_optimizer": q_optimizer, "actor_optimizer": actor_optimizer, "alpha_optimizer": alpha_optimizer}
    if resume:
        for key, module in modules.items():
            module.load_state_dict(resume[key])
        with torch.no_grad():
            log_alpha.copy_(resume["log_alpha"])
        buf, step, buf_size, best = resume["buf"], resume["step"], resume["buf_size"], resume["best"]
        previous_wall_s = resume.get("wall_s", 0.0)  # wall-clock before this process
        # A larger budget grows a buffer that was cut to the old one (and so never wrapped: step == its size).
        buf = {key: np.concatenate([v, np.zeros((n - len(v),) + v.shape[1:], v.dtype)]) for key, v in buf.items()}
        torch.set_rng_state(resume["rng"]["torch"])
        np.random.set_state(resume["rng"]["numpy"])
        run_dir = os.path.dirname(os.path.abspath(args.resume))
        with open(os.path.join(run_dir, "eval.csv")) as f:  # a row written after the checkpoint is redone
            rows = f.readlines()
        with open(os.path.join(run_dir, "eval.csv"), "w") as f:
            f.writelines([rows[0]] + [r for r in rows[1:] if int(r.split(",")[0]) <= step])
        print(f"resumed at step {step:,} (best success {best:.2f})")
    else:
        run_dir = os.path.join("runs", f"faopd_envs:AntGoal-v0__ant-expert-sac__{args.seed}__{int(time.time())}")
        os.makedirs(run_dir, exist_ok=True)
        with open(os.path.join(run_dir, "eval.csv"), "w") as f:
            f.write("global_step,success_rate,progress_mean,episode_return_mean,alpha,wall_s\n")

    def save_checkpoint():
        state = {key: module.state_dict() for key, module in modules.items()}
        state.update(args=vars(args), log_alpha=log_alpha.detach(), buf=buf, step=step, buf_size=buf_size,
                     best=best, wall_s=previous_wall_s + time.time() - start,
                     rng={"torch": torch.get_rng_state(), "numpy": np.random.get_state()})
        torch.save(state, os.path.join(run_dir, "checkpoint.pt.tmp"))
        os.replace(os.path.join(run_dir, "checkpoint.pt.tmp"), os.path.join(run_dir, "checkpoint.pt"))

    signal.signal(signal.SIGTERM, lambda *_: sys.exit("interrupted; continue with --resume "
                                                      f"{os.path.join(run_dir, 'checkpoint.pt')}"))
    obs, _ = env.reset(seed=args.seed + step)  # a resumed run starts a fresh episode
    env.action_space.seed(args.seed + step)
    alpha, returns, episode_return, start = log_alpha.exp().item(), [], 0.0, time.time()
    steps_at_start = step
    while step < args.total_timesteps:
        if step < args.learning_starts:
            action = env.action_space.sample()
        else:
            with torch.no_grad():
                action = actor(torch.as_tensor(obs, dtype=torch.float32)[None])[0][0].numpy()
        next_obs, reward, term, trunc, _ = env.step(action)
        i = step % n
        buf["obs"][i], buf["next_obs"][i], buf["actions"][i] = obs, next_obs, action
        buf["rewards"][i], buf["terms"][i] = reward, float(term)  # a time-out bootstraps
        buf_size = min(buf_size + 1, n)
        episode_return += reward
        obs = next_obs
        if term or trunc:
            returns.append(episode_return)
            episode_return = 0.0
            obs, _ = env.reset()
        step += 1

        if step > args.learning_starts:
            idx = np.random.randint(0, buf_size, args.batch_size)
            b = {key: torch.as_tensor(value[idx]) for key, value in buf.items()}
            with torch.no_grad():
                next_action, next_log_prob, _ = actor(b["next_obs"])
                next_q = torch.min(qf1_target(torch.cat([b["next_obs"], next_action], 1)),
                                   qf2_target(torch.cat([b["next_obs"], next_action], 1))).view(-1)
                target = b["rewards"] + (1 - b["terms"]) * args.gamma * (next_q - alpha * next_log_prob)
            sa = torch.cat([b["obs"], b["actions"]], 1)
            q_loss = F.mse_loss(qf1(sa).view(-1), target) + F.mse_loss(qf2(sa).view(-1), target)
            q_optimizer.zero_grad()
            q_loss.backward()
            q_optimizer.step()
            if step % args.policy_frequency == 0:
                for _ in range(args.policy_frequency):  # delayed, compensated policy updates (TD3-style)
                    pi, log_pi, _ = actor(b["obs"])
                    spi = torch.cat([b["obs"], pi], 1)
                    actor_loss = (alpha * log_pi - torch.min(qf1(spi), qf2(spi)).view(-1)).mean()
                    actor_optimizer.zero_grad()
                    actor_loss.backward()
                    actor_optimizer.step()
                    alpha_loss = (-log_alpha.exp() * (log_pi.detach() - ACT)).mean()
                    alpha_optimizer.zero_grad()
                    alpha_loss.backward()
                    alpha_optimizer.step()
                    alpha = log_alpha.exp().item()
            with torch.no_grad():
                for net, target_net in ((qf1, qf1_target), (qf2, qf2_target)):
                    for p, tp in zip(net.parameters(), target_net.parameters()):
                        tp.mul_(1 - args.tau).add_(args.tau * p)

        if step % args.eval_every == 0 or step == args.total_timesteps:
            with torch.no_grad():
                progresses, successes, _ = ppo.evaluate(  # the task itself, the deterministic tanh-mean action
                    lambda o: actor(torch.as_tensor(o, dtype=torch.float32))[2].numpy(), TASK, args.eval_episodes,
                    seed=10_000 + args.seed)
            success, progress = successes.mean(), progresses.mean()
            sps = (step - steps_at_start) / (time.time() - start)
            recent = float(np.mean(returns[-50:])) if returns else float("nan")
            with open(os.path.join(run_dir, "eval.csv"), "a") as f:
                f.write(f"{step},{success:.4f},{progress:.4f},{recent:.2f},{alpha:.4f},"
                        f"{previous_wall_s + time.time() - start:.1f}\n")
            print(f"step {step:,}: success {success:.2f}, progress {progress:.2f} m, training return {recent:.1f}, "
                  f"alpha {alpha:.3f}, SPS {sps:.0f}", flush=True)
            if success > best:
                best = success
                torch.save({"actor": actor.state_dict(), "step": step, "success": success},
                           os.path.join(run_dir, "best.pt"))
        if step % args.checkpoint_every == 0 or step == args.total_timesteps:
            save_checkpoint()
    torch.save({"actor": actor.state_dict(), "step": step}, os.path.join(run_dir, "final.pt"))
