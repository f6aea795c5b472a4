"""RQ2, generalisation to noise: Hand-rotate and Fetch-pick with initial-state and goal noise ratios
1.00 … 2.25 (1.00 = the demonstrations' setting), FA-OPD and the cloners, 4 seeds, reference budgets."""

STUDY = "noise"
SEEDS = [1, 2, 3, 4]
TASKS = {
    "faopd_envs:HandRotate-v0": {"steps": 3_000_000, "gradient_steps": 50_000},
    "faopd_envs:FetchPick-v0": {"steps": 10_000_000, "gradient_steps": 50_000},
}
ALGORITHMS = {"fa-opd": "faopd_ppo.py", "drail": "drail_ppo.py", "gail": "gail_ppo.py --variant gail",
              "dp": "bc_diffusion.py", "fp": "bc_flow.py"}
OVERRIDES = {f"_noise{r:.2f}": f"--env-kwargs '{{\"init_noise_ratio\": {r}, \"goal_noise_ratio\": {r}}}'"
             for r in (1.00, 1.25, 1.50, 1.75, 2.00, 2.25)}
COMMON = "--eval-every 250000 --eval-episodes 50"
OFFLINE_COMMON = "--eval-every 10000 --eval-episodes 50"
