"""smoke profile: every script on every task for a few thousand steps (≈ 10 min on 2 cores), each with the
task's shipped default demonstrations. It checks that everything runs and writes its outputs, not that anything
learns.

    python benchmark/run.py smoke
"""

STUDY = "smoke"
SEEDS = [1]
TASKS = {task: {"steps": 4096, "gradient_steps": 200} for task in (
    "Hopper-v5", "Walker2d-v5", "faopd_envs:Maze2d-v0", "faopd_envs:FetchPick-v0", "faopd_envs:HandRotate-v0",
    "faopd_envs:AntGoal-v0")}
ALGORITHMS = {
    "fa-opd": "faopd_ppo.py --ad-states student --fm-num-steps 10 --num-samples 10 --disc-updates 4",
    "gail": "gail_ppo.py --variant gail",
    "vail": "gail_ppo.py --variant vail",
    "wail": "gail_ppo.py --variant wail",
    "airl": "gail_ppo.py --variant airl",
    "drail": "drail_ppo.py",
    "fp": "bc_flow.py",
    "dp": "bc_diffusion.py",
    "ppo-true-reward": "ppo.py",
}
COMMON = "--num-envs 4 --num-steps 256 --num-minibatches 4 --update-epochs 2 --eval-every 0 --eval-episodes 2"
OFFLINE_COMMON = "--eval-every 0 --eval-episodes 2"
# The ppo-true-reward runs committed before ppo.py existed were made by collect_experts.py's PPO branch
# (`--algo ppo`, with its task recipe: on Hopper-v5 and Walker2d-v5 `--clip-vloss --init-logstd 0`), the same
# code as `ppo.py` (a tiny run gives the same eval.csv with those flags).
