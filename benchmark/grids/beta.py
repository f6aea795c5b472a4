"""β ablation: FA-OPD on Fetch-pick with action-distillation weight β ∈ {0, 0.1, 0.5, 1, 2, 5, 10}."""

STUDY = "beta"
SEEDS = [1, 2, 3, 4]
TASKS = {"faopd_envs:FetchPick-v0": {"steps": 10_000_000}}
ALGORITHMS = {"fa-opd": "faopd_ppo.py"}
OVERRIDES = {f"_beta{b:g}": f"--beta {b}" for b in (0, 0.1, 0.5, 1, 2, 5, 10)}
COMMON = "--eval-every 250000 --eval-episodes 50"
