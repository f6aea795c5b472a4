"""FP (bc_flow.py) and DP (bc_diffusion.py) on Hopper-v5 and Walker2d-v5 from the shipped 1-trajectory
demonstrations, 50k gradient steps (their default), 3 seeds: README "Behaviour-cloning baselines, 1 expert
trajectory" (committed results: benchmark/results/bc_Hopper-v5/, bc_Walker2d-v5/).

    python benchmark/run.py bc_1traj --workers 2
"""

STUDY = "bc_1traj"
SEEDS = [1, 2, 3]
TASKS = {"Hopper-v5": {"gradient_steps": 50_000}, "Walker2d-v5": {"gradient_steps": 50_000}}
ALGORITHMS = {"fp": "bc_flow.py", "dp": "bc_diffusion.py"}
OFFLINE_COMMON = "--eval-every 10000 --eval-episodes 10"
