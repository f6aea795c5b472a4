"""paper profile: the main table (RQ1): every method × the six tasks × 4 seeds at the reference step
budgets (Ant-goal 5M, Maze2d 5M, Hand-rotate 3M, Fetch-pick 10M, Hopper 25M, Walker2d 8M env steps), with each
task's shipped default demonstrations. 1.34 billion env steps in all (6 online methods × 56M × 4 seeds): at the
1–2.5k steps/s per core measured on Hopper here, some 150–400 CPU-hours; meant for a cluster (`--backend ray`).

    python benchmark/run.py paper --backend ray --ray-address HEAD:6379
"""

STUDY = "paper"
SEEDS = [1, 2, 3, 4]
TASKS = {
    "faopd_envs:AntGoal-v0": {"steps": 5_000_000, "gradient_steps": 50_000},
    "faopd_envs:Maze2d-v0": {"steps": 5_000_000, "gradient_steps": 50_000},
    "faopd_envs:HandRotate-v0": {"steps": 3_000_000, "gradient_steps": 50_000},
    "faopd_envs:FetchPick-v0": {"steps": 10_000_000, "gradient_steps": 50_000},
    "Hopper-v5": {"steps": 25_000_000, "gradient_steps": 50_000},
    "Walker2d-v5": {"steps": 8_000_000, "gradient_steps": 50_000},
}
ALGORITHMS = {
    "drail": "drail_ppo.py",
    "gail": "gail_ppo.py --variant gail",
    "wail": "gail_ppo.py --variant wail",
    "vail": "gail_ppo.py --variant vail",
    "airl": "gail_ppo.py --variant airl",
    "dp": "bc_diffusion.py",
    "fp": "bc_flow.py",
    "fa-opd": "faopd_ppo.py",
}
# Goal tasks: the reference's longer rollouts (T = 500) and more evaluation episodes.
COMMON = "--eval-every 250000 --eval-episodes 50"
OFFLINE_COMMON = "--eval-every 10000 --eval-episodes 50"
