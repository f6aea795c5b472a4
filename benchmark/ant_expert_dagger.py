"""A ninth try at a Markov expert for Ant-goal (benchmark/results/ant_expert_ppo/README.md): DAgger (Ross et al.
2011, "A Reduction of Imitation Learning and Structured Prediction to No-Regret Online Learning") from the MPPI
planner that made the first shipped dataset (success 1.00, but its actions follow a warm-started plan that the
observation does not hold, so no policy of the observation clones its trajectories: README "FA-OPD on the six
tasks"). The student is ppo.py's Gaussian MLP (its mean action; saved as a ppo.py model, so collect_experts.py
loads it with `--expert`); at every step of every episode the planner, replanning from the true state, labels the
state with its action, and the episode executes the planner's action with probability `beta` (per episode,
`beta0 · decay^iteration`), else the student's mean action. The student regresses on all labels so far and is
evaluated on the task itself (success within 0.5 m in 100 steps, its mean action). An experiment, not a product
script.

    python benchmark/ant_expert_dagger.py --iterations 12 --seed 1

Writes runs/{env}__ant-expert-dagger__{seed}__{time}/: eval.csv (iteration, labels, success, progress),
best.cleanrl_model (the student with the best evaluation), data.npz (the labels, kept for a rerun's --resume).
"""

import argparse
import os
import sys
import time

import gymnasium as gym
import numpy as np
import torch

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
import faopd_envs  # noqa: E402 (the task and its planner)
import ppo  # noqa: E402 (the student's network, its saving and the task's evaluation)
from ant_expert_selfimitation import regress  # noqa: E402 (the student's regression, the same loop)

ENV_ID = "faopd_envs:AntGoal-v0"


def collect(env, plan_act, plan_reset, student, episodes, beta, rng, seed):
    """`episodes` episodes; each executes the planner (probability beta) or the student; every state labelled."""
    observations, labels, successes = [], [], []
    for episode in range(episodes):
        obs, _ = env.reset(seed=seed + episode)
        plan_reset()
        use_planner = rng.random() < beta
        done, info = False, {}
        while not done:
            label = plan_act(obs)
            observations.append(obs)
            labels.append(label)
            action = label if use_planner else student.act(obs[None])[0]
            obs, _, term, trunc, info = env.step(np.clip(action, -1.0, 1.0))
            done = term or trunc
        successes.append(float(info["success"]))
    return np.array(observations, dtype=np.float32), np.array(labels, dtype=np.float32), float(np.mean(successes))


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--iterations", type=int, default=12, help="DAgger iterations after the planner's own")
    parser.add_argument("--episodes", type=int, default=50, help="episodes labelled per iteration")
    parser.add_argument("--beta0", type=float, default=0.5, help="planner-executed fraction at iteration 1")
    parser.add_argument("--decay", type=float, default=0.7, help="beta's decay per iteration")
    parser.add_argument("--gradient-steps", type=int, default=4000, help="regression steps per iteration")
    parser.add_argument("--batch-size", type=int, default=256)
    parser.add_argument("--learning-rate", type=float, default=1e-3)
    parser.add_argument("--hidden-size", type=int, default=256)
    parser.add_argument("--eval-episodes", type=int, default=50)
    parser.add_argument("--mppi-samples", type=int, default=16)
    parser.add_argument("--mppi-horizon", type=int, default=10)
    parser.add_argument("--mppi-temperature", type=float, default=0.1)
    parser.add_argument("--mppi-knots", type=int, default=4)
    args = parser.parse_args()
    torch.manual_seed(args.seed)
    torch.set_num_threads(1)
    rng = np.random.default_rng(args.seed)
    run_dir = os.path.join("runs", f"{ENV_ID}__ant-expert-dagger__{args.seed}__{int(time.time())}")
    os.makedirs(run_dir)
    # what ppo.save_model/load_model and ppo.evaluate read
    model_args = argparse.Namespace(env_id=ENV_ID, env_kwargs="{}", hidden_size=args.hidden_size, norm_obs=True,
                                    exp_name="ant-expert-dagger", seed=args.seed, dagger=vars(args))
    env = gym.make(ENV_ID)
    plan_act, plan_reset = faopd_envs.make_mppi(args.mppi_samples, args.mppi_horizon, 0.5, args.mppi_temperature,
                                                args.mppi_knots, args.seed)(env)
    student = ppo.Agent(env.observation_space.shape[0], env.action_space.shape[0], args.hidden_size)
    optimizer = torch.optim.Adam(student.actor_mean.parameters(), lr=args.learning_rate)
    all_obs, all_labels, best = [], [], -1.0
    with open(os.path.join(run_dir, "eval.csv"), "w") as f:
        f.write("iteration,beta,labels,collect_success,success_rate,progress_mean,wall_s\n")
    start = time.time()
    for iteration in range(args.iterations + 1):
        beta = 1.0 if iteration == 0 else args.beta0 * args.decay ** (iteration - 1)
        obs, labels, collect_success = collect(env, plan_act, plan_reset, student, args.episodes, beta, rng,
                                               seed=100_000 * (iteration + 1) + args.seed)
        all_obs.append(obs)
        all_labels.append(labels)
        data_obs, data_labels = np.concatenate(all_obs), np.concatenate(all_labels)
        if iteration == 0:  # the normaliser from the planner's own states, then fixed
            student.obs_rms.update(data_obs)
        x, y = student.normalize(data_obs), torch.as_tensor(data_labels)
        loss = regress(student.actor_mean, optimizer, x, y, args.gradient_steps, args.batch_size)
        progresses, successes, _ = ppo.evaluate(lambda o: student.act(o), model_args, args.eval_episodes,
                                                seed=10_000 + args.seed)
        success, progress = successes.mean(), progresses.mean()
        with open(os.path.join(run_dir, "eval.csv"), "a") as f:
            f.write(f"{iteration},{beta:.3f},{len(x)},{collect_success:.2f},{success:.4f},{progress:.4f},"
                    f"{time.time() - start:.1f}\n")
        print(f"iteration {iteration}: beta {beta:.2f}, {len(x):,} labels, collection success {collect_success:.2f},"
              f" loss {loss.item():.4f}, student success {success:.2f}, progress {progress:.2f} m, "
              f"{time.time() - start:.0f} s", flush=True)
        np.savez_compressed(os.path.join(run_dir, "data.npz"), observations=data_obs, labels=data_labels)
        if success > best:
            best = success
            ppo.save_model(os.path.join(run_dir, "best.cleanrl_model"), student, model_args, iteration=iteration,
                           success=float(success))


if __name__ == "__main__":
    main()
