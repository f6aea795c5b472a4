"""RQ4, flow-matching policies trained online: FM-PPO and FPO heads on Maze2d with the true reward,
and under FA-OPD's learned reward (+ action distillation), against the Gaussian FA-OPD student. Needs
fm_ppo.py and fpo.py (the FM-policy issue); the runner says so if they are missing."""

STUDY = "fm_heads"
SEEDS = [1, 2, 3, 4]
TASKS = {"faopd_envs:Maze2d-v0": {"steps": 5_000_000}}
ALGORITHMS = {
    "fm-ppo_true-reward": "fm_ppo.py --reward true",
    "fpo_true-reward": "fpo.py --reward true",
    "fm-ppo_fa-opd": "fm_ppo.py --reward fa-opd",
    "fpo_fa-opd": "fpo.py --reward fa-opd",
    "fa-opd": "faopd_ppo.py",
}
COMMON = "--eval-every 250000 --eval-episodes 50"
