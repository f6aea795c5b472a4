"""Throughput of every PPO-based script next to the plain PPO (issue: teacher/discriminator overhead): Hopper-v5,
131,072 env steps (32 iterations of 32 × 128), no intermediate evaluation, 1 seed. Run it alone on the machine
with one worker (`--workers 1`), so that no two runs share a core and each sees the same machine:

    python benchmark/run.py sps --workers 1

runs.md then lists each script's median SPS; divide by ppo-true-reward's for the overhead ratio.
"""

STUDY = "sps"
SEEDS = [1]
TASKS = {"Hopper-v5": {"steps": 131_072}}
ALGORITHMS = {
    "ppo-true-reward": "ppo.py",
    "fa-opd": "faopd_ppo.py --ad-states student",
    "fa-opd-du30": "faopd_ppo.py --ad-states student --disc-updates 30",  # the weaker teacher of `pilots_teacher`
    "gail": "gail_ppo.py --variant gail",
    "vail": "gail_ppo.py --variant vail",
    "wail": "gail_ppo.py --variant wail",
    "airl": "gail_ppo.py --variant airl",
    "drail": "drail_ppo.py",
}
COMMON = "--eval-every 0 --eval-episodes 2"
REPORT_SECTIONS = ("runs",)  # the scores after 131k steps mean nothing; the SPS column is the point
# The ppo-true-reward runs committed before ppo.py existed were made by collect_experts.py's PPO branch
# (`--algo ppo`, with its task recipe: on Hopper-v5 and Walker2d-v5 `--clip-vloss --init-logstd 0`), the same
# code as `ppo.py` (a tiny run gives the same eval.csv with those flags).
