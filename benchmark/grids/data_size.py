"""RQ2, amount of expert data: Walker2d-v5 with 1000 / 1500 / 2000 / 2500 expert transitions
(the first N transitions of the shipped pool), 8M env steps, 4 seeds."""

STUDY = "data_size"
SEEDS = [1, 2, 3, 4]
TASKS = {"Walker2d-v5": {"steps": 8_000_000, "gradient_steps": 50_000}}
ALGORITHMS = {"fa-opd": "faopd_ppo.py", "drail": "drail_ppo.py", "gail": "gail_ppo.py --variant gail",
              "dp": "bc_diffusion.py", "fp": "bc_flow.py"}
OVERRIDES = {f"_n{n}": f"--demo-path demos/Walker2d-v5_{n}transitions.npz" for n in (1000, 1500, 2000, 2500)}
COMMON = "--eval-every 250000 --eval-episodes 10"
OFFLINE_COMMON = "--eval-every 10000 --eval-episodes 10"
