"""A tenth try at a Markov expert for Ant-goal (benchmark/results/ant_expert_ppo/README.md): success-filtered
self-imitation of the best PPO expert (the third try's 5M model, success 0.71 over 100 task episodes). Each
iteration rolls the policy out with Gaussian action noise (its own σ times `--noise-scale`), keeps the episodes
that reach the goal within `--keep-within` steps, and regresses the policy's mean action on the actions those
episodes executed (all kept episodes so far: filtered behaviour cloning, as in reward-weighted regression with a
0/1 weight). Supervised on its own successful behaviour, the gait is kept where the RL fine-tunes lost it. The
value network is untouched. An experiment, not a product script; the result is a ppo.py model.

    python benchmark/ant_expert_selfimitation.py --init-model <5M model> --iterations 10 --seed 1

Writes runs/{env}__ant-expert-selfimitation__{seed}__{time}/: eval.csv (iteration, kept episodes, success and
progress of the mean action over --eval-episodes task episodes), best.cleanrl_model (by that evaluation).
"""

import argparse
import os
import sys
import time

import gymnasium as gym
import numpy as np
import torch

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
import faopd_envs  # noqa: E402,F401 (registers the tasks)
import ppo  # noqa: E402 (the model's loading and saving, the task's evaluation)
from faopd_checkpoint import read_torch_file  # noqa: E402

ENV_ID = "faopd_envs:AntGoal-v0"


def rollouts(agent, envs, noise_std, rng, seed, group):
    """One episode per env (the task's episodes always last 100 steps), `group` consecutive envs from the same
    initial state and goal: observations, executed actions, and the first step at which each episode is within
    reach of the goal (-1: never) and the closest it came."""
    obs, _ = envs.reset(seed=[seed + i // group for i in range(envs.num_envs)])
    observations, actions, first_success = [], [], np.full(envs.num_envs, -1)
    closest = np.full(envs.num_envs, np.inf)
    for t in range(100):
        mean = agent.act(obs)
        action = np.clip(mean + noise_std * rng.standard_normal(mean.shape), -1.0, 1.0)
        observations.append(obs)
        actions.append(action)
        obs, _, term, trunc, infos = envs.step(action)
        newly = (np.asarray(infos["success"], dtype=bool) | np.asarray(infos.get("final_info", {}).get(
            "success", np.zeros(envs.num_envs, dtype=bool)), dtype=bool)) & (first_success < 0)
        first_success[newly] = t
        ended = trunc | term  # an ended episode's info is in final_info (the reset's info holds no distance)
        distance = np.where(ended, infos.get("final_info", {}).get("distance", np.inf), infos.get("distance", np.inf))
        closest = np.minimum(closest, distance)
    return np.stack(observations, 1), np.stack(actions, 1), first_success, closest  # (envs, 100, ·)


def regress(net, optimizer, x, y, steps, batch_size):
    """`steps` Adam steps of the mean squared error of net(x) against y on random minibatches; the last loss."""
    for _ in range(steps):
        idx = torch.randint(0, len(x), (batch_size,))
        loss = ((net(x[idx]) - y[idx]) ** 2).mean()
        optimizer.zero_grad()
        loss.backward()
        optimizer.step()
    return loss


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--init-model", required=True, help="a ppo.py model of the task")
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--iterations", type=int, default=10)
    parser.add_argument("--episodes", type=int, default=200, help="noisy episodes per iteration")
    parser.add_argument("--noise-scale", type=float, default=1.0, help="action noise: the policy's σ times this")
    parser.add_argument("--keep-within", type=int, default=100, help="keep episodes that succeed by this step")
    parser.add_argument("--best-of", type=int, default=1, help="noisy episodes per initial state and goal, of "
                        "which only the earliest to succeed is kept (1: every successful episode)")
    parser.add_argument("--keep-top", type=int, default=0, help="with --best-of: keep this many episodes of each "
                        "group, the earliest to succeed first, then the closest to the goal, successful or not "
                        "(0: the earliest successful one)")
    parser.add_argument("--window", type=int, default=0, help="regress on the kept episodes of the last this "
                        "many iterations (0: of all)")
    parser.add_argument("--gradient-steps", type=int, default=2000)
    parser.add_argument("--batch-size", type=int, default=256)
    parser.add_argument("--learning-rate", type=float, default=1e-4)
    parser.add_argument("--eval-episodes", type=int, default=100)
    args = parser.parse_args()
    if args.episodes % args.best_of:
        parser.error(f"--episodes {args.episodes} is not a multiple of --best-of {args.best_of}")
    torch.manual_seed(args.seed)
    torch.set_num_threads(1)
    rng = np.random.default_rng(args.seed)
    model_args = argparse.Namespace(env_id=ENV_ID, env_kwargs="{}")  # what ppo.evaluate reads
    checkpoint = read_torch_file(parser, "--init-model", args.init_model, ("agent", "obs_dim", "act_dim", "args"))
    if checkpoint.get("script", "ppo.py") != "ppo.py" or checkpoint["args"].get("env_id") != ENV_ID:
        parser.error(f"--init-model {args.init_model!r} is not a ppo.py model of {ENV_ID}")
    agent = ppo.load_model(args.init_model, model_args)
    run_dir = os.path.join("runs", f"{ENV_ID}__ant-expert-selfimitation__{args.seed}__{int(time.time())}")
    os.makedirs(run_dir)
    noise_std = args.noise_scale * agent.actor_logstd.exp().detach().numpy()[0]
    optimizer = torch.optim.Adam(agent.actor_mean.parameters(), lr=args.learning_rate)
    envs = gym.vector.SyncVectorEnv([lambda: gym.make(ENV_ID) for _ in range(args.episodes)],
                                    autoreset_mode=gym.vector.AutoresetMode.SAME_STEP)

    def evaluate():
        # seeds 50,000+: apart from collect_experts.py's evaluation (10,000+) and demonstrations (100,000+), so that
        # choosing the best model here does not flatter the expert's score there
        _, successes, _ = ppo.evaluate(lambda o: agent.act(o), model_args, args.eval_episodes, seed=50_000 + args.seed)
        return float(successes.mean())

    with open(os.path.join(run_dir, "eval.csv"), "w") as f:
        f.write("iteration,kept,kept_total,noisy_success,success_rate,wall_s\n")
    best, start, kept_obs, kept_actions = evaluate(), time.time(), [], []
    with open(os.path.join(run_dir, "eval.csv"), "a") as f:
        f.write(f"0,0,0,,{best:.4f},0.0\n")
    print(f"iteration 0 (the model as given): success {best:.2f}", flush=True)
    for iteration in range(1, args.iterations + 1):
        obs, actions, first_success, closest = rollouts(agent, envs, noise_std, rng, group=args.best_of,
                                                        seed=1_000_000 * iteration + args.seed)
        # each episode's place in its group: arrival step if it arrived in time, else 100 + its closest approach
        arrived = (first_success >= 0) & (first_success < args.keep_within)
        rank = np.where(arrived, first_success, 100 + closest).reshape(-1, args.best_of)
        place = np.argsort(np.argsort(rank, 1, kind="stable"), 1).reshape(-1)  # 0: the group's best
        keep = place < args.keep_top if args.keep_top else arrived & (place == 0)
        kept_obs.append(obs[keep].reshape(-1, obs.shape[-1]))
        kept_actions.append(actions[keep].reshape(-1, actions.shape[-1]))
        x = agent.normalize(np.concatenate(kept_obs[-args.window:]))
        y = torch.as_tensor(np.concatenate(kept_actions[-args.window:]), dtype=torch.float32)
        loss = regress(agent.actor_mean, optimizer, x, y, args.gradient_steps, args.batch_size)
        success = evaluate()
        with open(os.path.join(run_dir, "eval.csv"), "a") as f:
            f.write(f"{iteration},{keep.sum()},{len(x) // 100},{(first_success >= 0).mean():.3f},{success:.4f},"
                    f"{time.time() - start:.1f}\n")
        print(f"iteration {iteration}: kept {keep.sum()} of {args.episodes} noisy episodes (success "
              f"{(first_success >= 0).mean():.2f}), loss {loss.item():.4f}, mean-action success {success:.2f}, "
              f"{time.time() - start:.0f} s", flush=True)
        if success > best:
            best = success
            ppo.save_model(os.path.join(run_dir, "best.cleanrl_model"), agent,
                           argparse.Namespace(**checkpoint["args"]), iteration=iteration, success=success,
                           selfimitation=vars(args))


if __name__ == "__main__":
    main()
