"""The teacher's cost of the action-distillation default: FA-OPD with AD at the teacher's own joint samples (a pool
of 32768 per rollout, 10 Euler steps; the default since `pilots_adteacher`) and with the earlier default, AD at the
student-visited states (`--ad-states student`, 100 Euler steps), beside the plain PPO on the true reward, Hopper-v5,
131,072 env steps each, one at a time on the same machine (`--workers 1`), as `sps` does:

    python benchmark/run.py sps_adteacher --workers 1

runs.md's "SPS / plain PPO" column is the ratio.
"""

STUDY = "sps_adteacher"
SEEDS = [1]
TASKS = {"Hopper-v5": {"steps": 131_072}}
ALGORITHMS = {
    "ppo-true-reward": "ppo.py",
    "fa-opd": "faopd_ppo.py",
    "fa-opd-adstudent": "faopd_ppo.py --ad-states student",
}
COMMON = "--eval-every 0 --eval-episodes 2"
REPORT_SECTIONS = ("runs",)  # the scores after 131k steps mean nothing; the SPS column is the point
