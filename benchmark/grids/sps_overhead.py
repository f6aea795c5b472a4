"""Teacher overhead side by side: faopd_ppo.py and the plain PPO on the true reward (ppo.py, the same
PPO code and sizes), Hopper-v5, 262,144 env steps each, run at once on two free cores (`--workers 2`)
so that both see the same machine; `fa-opd-paper-schedule` is the paper's/reference's teacher schedule (one
pass over the expert pairs in minibatches of 128: 8 updates per iteration). README "Teacher overhead".

    python benchmark/run.py sps_overhead --workers 2 --only 'fa-opd__|ppo-true-reward'
    python benchmark/run.py sps_overhead --workers 2 --only 'paper-schedule|ppo-true-reward'

The runs table's "SPS / plain PPO" column is the ratio. (The first committed numbers were made by a shell
script of the time, before this grid, with the code of then.)
"""

STUDY = "sps_overhead"
SEEDS = [1]
TASKS = {"Hopper-v5": {"steps": 262_144}}
ALGORITHMS = {
    "ppo-true-reward": "ppo.py",
    "fa-opd": "faopd_ppo.py --ad-states student",
    "fa-opd-paper-schedule": "faopd_ppo.py --ad-states student --disc-updates 8 --disc-batch-size 128",
}
COMMON = "--eval-every 0 --eval-episodes 2"
REPORT_SECTIONS = ("runs",)
# The ppo-true-reward runs committed before ppo.py existed were made by collect_experts.py's PPO branch
# (`--algo ppo`, with its task recipe: on Hopper-v5 and Walker2d-v5 `--clip-vloss --init-logstd 0`), the same
# code as `ppo.py` (a tiny run gives the same eval.csv with those flags).
