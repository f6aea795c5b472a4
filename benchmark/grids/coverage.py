"""RQ2, expert coverage: Maze2d with demonstrations from 25 / 50 / 75 / 100 % of the start/goal cells."""

STUDY = "coverage"
SEEDS = [1, 2, 3, 4]
TASKS = {"faopd_envs:Maze2d-v0": {"steps": 5_000_000, "gradient_steps": 50_000}}
ALGORITHMS = {"fa-opd": "faopd_ppo.py", "drail": "drail_ppo.py", "gail": "gail_ppo.py --variant gail",
              "dp": "bc_diffusion.py", "fp": "bc_flow.py"}
# 25 %: the default dataset; 50–100 %: the coverage sets (collect_experts.py --demo-name cov50 …)
OVERRIDES = {"_cov25": "--demo-path demos/faopd_envs_Maze2d-v0.npz",
             **{f"_cov{c}": f"--demo-path demos/faopd_envs_Maze2d-v0_cov{c}.npz" for c in (50, 75, 100)}}
COMMON = "--eval-every 250000 --eval-episodes 50"
OFFLINE_COMMON = "--eval-every 10000 --eval-episodes 50"
