"""The paper's main table (RQ1) at the cpu budgets: every method on the six tasks, 3 seeds, from each task's
shipped default demonstrations, with the evaluation of faopd6 (10 episodes on locomotion, 50 on the goal tasks).
The adversarial baselines run with the treatment FA-OPD has (absorbing states, the logit clip + offset, no
value clipping: README "Terminations", "Adversarial baselines"), each at its script's defaults on every task.

    python benchmark/run.py main --workers 2       # many hours: rerun to continue, commit each task's logs
    python benchmark/report.py main --update-readme
"""

STUDY = "main"
SEEDS = [1, 2, 3]
LOCOMOTION = {"gradient_steps": 50_000, "flags": "--eval-episodes 10"}
GOAL = {"gradient_steps": 50_000, "flags": "--eval-episodes 50"}  # a success rate wants more episodes
TASKS = {  # as in faopd6
    "Hopper-v5": dict(LOCOMOTION, steps=999_424),                 # 244 iterations of 32 × 128
    "Walker2d-v5": dict(LOCOMOTION, steps=999_424),
    "faopd_envs:Maze2d-v0": dict(GOAL, steps=499_712),            # 122 iterations
    "faopd_envs:FetchPick-v0": dict(GOAL, steps=499_712),
    "faopd_envs:HandRotate-v0": dict(GOAL, steps=299_008),        # 73 iterations
    "faopd_envs:AntGoal-v0": dict(GOAL, steps=499_712),
}
# fa-opd, fp and dp on every task but Ant-goal's fa-opd are faopd6's runs, and Maze2d's ppo-true-reward fm_heads',
# copied into benchmark/results/main/runs/: the same commands, the exp-name in their final.json aside; so are
# WAIL's seeds 1-2 where pilots_wail ran them (`wail-center`: gail_ppo.py's default since). Ant-goal runs from
# its shipped (MPPI) demonstrations like every task, FA-OPD's there being faopd6's too; the column is rerun if a
# Markov expert replaces them (README "FA-OPD on the six tasks"). The rest (the copied runs count as finished):
#     python benchmark/run.py main --workers 2 --no-report --only '^(?!faopd_envs:AntGoal-v0__fa-opd__)'
ALGORITHMS = {
    "gail": "gail_ppo.py --variant gail",
    "vail": "gail_ppo.py --variant vail",
    "wail": "gail_ppo.py --variant wail",
    "airl": "gail_ppo.py --variant airl",
    "drail": "drail_ppo.py",
    "fp": "bc_flow.py",
    "dp": "bc_diffusion.py",
    "fa-opd": "faopd_ppo.py",
    # the plain PPO on the true reward, same sizes and budgets: the reference of the SPS ratio
    "ppo-true-reward": "ppo.py",
}
COMMON = "--eval-every 50000"
OFFLINE_COMMON = "--eval-every 10000"
