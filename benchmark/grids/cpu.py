"""cpu profile: every method on Hopper-v5 with the shipped 1-trajectory demonstrations, 1M env steps
(50k gradient steps for the offline cloners), 3 seeds, plus the plain PPO on the true reward (1 seed) for the
SPS comparison. ≈ 100 min on a 2-core machine with 2 workers.

    python benchmark/run.py cpu
"""

STUDY = "cpu"
SEEDS = [1, 2, 3]
TASKS = {"Hopper-v5": {"steps": 999_424, "gradient_steps": 50_000}}  # 244 iterations of 32 × 128 steps
ALGORITHMS = {
    "fa-opd": "faopd_ppo.py --ad-states student",
    "gail": "gail_ppo.py --variant gail",
    "vail": "gail_ppo.py --variant vail",
    "wail": "gail_ppo.py --variant wail",
    "airl": "gail_ppo.py --variant airl",
    "drail": "drail_ppo.py",
    "fp": "bc_flow.py",
    "dp": "bc_diffusion.py",
    # The plain PPO that trains the experts, on the true reward: the SPS reference (and an upper bound).
    "ppo-true-reward": {"command": "ppo.py",
                        "seeds": [1]},
}
COMMON = "--eval-every 50000 --eval-episodes 10"
OFFLINE_COMMON = "--eval-every 10000 --eval-episodes 10"
# The ppo-true-reward runs committed before ppo.py existed were made by collect_experts.py's PPO branch
# (`--algo ppo`, with its task recipe: on Hopper-v5 and Walker2d-v5 `--clip-vloss --init-logstd 0`), the same
# code as `ppo.py` (a tiny run gives the same eval.csv with those flags).
