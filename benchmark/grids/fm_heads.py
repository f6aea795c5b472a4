"""RQ4, flow-matching policies trained online, on Maze2d (the shipped demonstrations), 3 seeds, 0.5M env steps:
(A) the true (sparse) reward: FM-A2C and FM-PPO (fm_ppo.py), FPO (fpo.py), a Gaussian MLP PPO on the same reward
(ppo.py), and FA-OPD; (B) FA-OPD's learned reward: the heads under the same teacher (`--reward fa-opd`), and FM-PPO
with FA-OPD's action distillation (`--beta 2`).

    python benchmark/run.py fm_heads --workers 2
"""

STUDY = "fm_heads"
SEEDS = [1, 2, 3]
TASKS = {"faopd_envs:Maze2d-v0": {"steps": 499_712}}  # 122 iterations of 32 × 128
ALGORITHMS = {
    "fm-a2c_true-reward": "fm_ppo.py --variant a2c",
    "fm-ppo_true-reward": "fm_ppo.py",
    "fpo_true-reward": "fpo.py",
    "fm-a2c_fa-opd": "fm_ppo.py --variant a2c --reward fa-opd",
    "fm-ppo_fa-opd": "fm_ppo.py --reward fa-opd",
    "fm-ppo-ad_fa-opd": "fm_ppo.py --reward fa-opd --beta 2",
    "fpo_fa-opd": "fpo.py --reward fa-opd",
    "ppo_true-reward": "ppo.py",
    # action targets at the student's states, as fm_ppo.py's AD draws them, so that FM-PPO + AD and FA-OPD differ
    # in the policy head only: the command of faopd6's Maze2d `fa-opd-adstudent` runs (FA-OPD's default before
    # --ad-states teacher), whose seeds 1-3 are copied in (their final.json still says the exp-name they were made
    # under)
    "fa-opd": "faopd_ppo.py --ad-states student",
}
COMMON = "--eval-every 50000 --eval-episodes 50"
