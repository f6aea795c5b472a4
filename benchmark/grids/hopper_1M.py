"""FA-OPD on Hopper-v5 with the paper's student learning rate 1e-4, 1M env steps, 3 seeds, from the shipped
1-trajectory demonstrations: the setting of README "Earlier: FA-OPD on Hopper-v5 with the paper's student
learning rate 1e-4". Its committed results (benchmark/results/hopper_1M/) were made by code of that time (the
defaults then: replacement inpainting, AD on the sample, no absorbing states, value clipping); this grid runs
the same setting with today's code.

    python benchmark/run.py hopper_1M --workers 2
"""

STUDY = "hopper_1M"
SEEDS = [1, 2, 3]
TASKS = {"Hopper-v5": {"steps": 999_424}}
ALGORITHMS = {"fa-opd-lr1e-4": "faopd_ppo.py --ad-states student --learning-rate 1e-4"}
COMMON = "--eval-every 50000 --eval-episodes 10"
