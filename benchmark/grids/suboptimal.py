"""RQ3, robustness to sub-optimal experts: Walker2d-v5 with one trajectory from each of five experts
of increasing quality (paper IDs 1–5: returns ≈ 265, 1966, 2662, 4654, 5357; ours are recorded in the files),
DP, FP and FA-OPD, 8M env steps, 4 seeds."""

STUDY = "suboptimal"
SEEDS = [1, 2, 3, 4]
TASKS = {"Walker2d-v5": {"steps": 8_000_000, "gradient_steps": 50_000}}
ALGORITHMS = {"fa-opd": "faopd_ppo.py", "dp": "bc_diffusion.py", "fp": "bc_flow.py"}
OVERRIDES = {f"_expert{i}": f"--demo-path demos/Walker2d-v5_expert{i}.npz" for i in range(1, 6)}
COMMON = "--eval-every 250000 --eval-episodes 10"
OFFLINE_COMMON = "--eval-every 10000 --eval-episodes 10"
