"""Does the deployed (mean-action) student fail for want of noise? A trained student's mean action is evaluated with
Gaussian noise of growing std added, beside the dataset's action jitter (mean |a_t − a_{t−1}| within its episodes).

    python benchmark/action_noise.py runs/<run>/checkpoint.pt [more checkpoints] --episodes 50

Reads a faopd_ppo.py checkpoint (the student at the checkpoint's step) and the default demonstrations of its
task; writes benchmark/results/pilots_faopd/action_noise.md.
"""

import argparse
import os
import sys
from types import SimpleNamespace

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)
import faopd_ppo  # noqa: E402
from faopd_checkpoint import read_checkpoint  # noqa: E402


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("checkpoints", nargs="+")
    parser.add_argument("--noise", default="0,0.05,0.1,0.2,0.37")
    parser.add_argument("--episodes", type=int, default=50)
    parser.add_argument("--out", default=os.path.join(ROOT, "benchmark", "results", "pilots_faopd", "action_noise.md"))
    args = parser.parse_args()
    noises = [float(x) for x in args.noise.split(",")]
    lines = [f"Mean action + N(0, σ²) noise, {args.episodes} evaluation episodes each (`python benchmark/action_noise.py "
             f"<checkpoint> --episodes {args.episodes}`), beside the demonstrations' action jitter.", "",
             "| run (step) | student σ | dataset |Δa| / |a| | " + " | ".join(f"success, σ = {n}" for n in noises) + " |",
             "|---|---|---|" + "---|" * len(noises)]
    for path in args.checkpoints:
        state = read_checkpoint(path, scripts=("faopd_ppo.py", "gail_ppo.py", "drail_ppo.py"))  # with demos
        run_args = state["args"]
        env_args = SimpleNamespace(env_id=run_args["env_id"], env_kwargs=run_args["env_kwargs"])
        envs = faopd_ppo.make_vector_env(env_args, 1, "probe")
        obs_dim, act_dim = envs.single_observation_space.shape[0], envs.single_action_space.shape[0]
        envs.close()
        agent = faopd_ppo.Agent(obs_dim, act_dim, run_args["hidden_size"], run_args["norm_obs"])
        agent.load_state_dict(state["agent"])
        rng = np.random.default_rng(0)
        rates = []
        for sigma in noises:
            def act(o, sigma=sigma):
                mean = agent.act(o)
                return mean + sigma * rng.normal(size=mean.shape)

            _, successes, _ = faopd_ppo.evaluate(act, env_args, args.episodes, seed=10_000 + run_args["seed"])
            rates.append(successes.mean())
        demo_path = run_args["demo_path"] or os.path.join(ROOT, "demos", run_args["env_id"].replace(":", "_") + ".npz")
        with np.load(demo_path) as demo:
            acts, starts = demo["actions"], demo["episode_starts"]
        jitter = np.abs(np.diff(acts, axis=0))[~starts[1:]].mean()
        name = f"{run_args['env_id']}__{run_args['exp_name']}__seed{run_args['seed']} ({state['global_step']:,})"
        lines.append(f"| {name} | {agent.actor_logstd.exp().mean().item():.3f} | {jitter:.2f} / "
                     f"{np.abs(acts).mean():.2f} | " + " | ".join(f"{r:.2f}" for r in rates) + " |")
        print(lines[-1], flush=True)
    open(args.out, "w").write("\n".join(lines) + "\n")
