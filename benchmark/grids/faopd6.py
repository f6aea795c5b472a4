"""FA-OPD with its final defaults on all six tasks at the cpu budgets, 3 seeds, from each task's shipped
default demonstrations, with the offline cloners FP and DP on the same data as the floor and the plain PPO on
the true reward as the reference of the runs table's SPS ratio.

    python benchmark/run.py faopd6                 # ≈ 4 h on a 2-core machine; resumable: rerun to continue
    python benchmark/report.py faopd6 --update-readme
"""

STUDY = "faopd6"
SEEDS = [1, 2, 3]
LOCOMOTION = {"gradient_steps": 50_000, "flags": "--eval-episodes 10"}
GOAL = {"gradient_steps": 50_000, "flags": "--eval-episodes 50"}  # a success rate wants more episodes
TASKS = {
    "Hopper-v5": dict(LOCOMOTION, steps=999_424),                 # 244 iterations of 32 × 128
    "Walker2d-v5": dict(LOCOMOTION, steps=999_424),
    "faopd_envs:Maze2d-v0": dict(GOAL, steps=499_712),            # 122 iterations
    "faopd_envs:FetchPick-v0": dict(GOAL, steps=499_712),
    "faopd_envs:HandRotate-v0": dict(GOAL, steps=299_008),        # 73 iterations
    "faopd_envs:AntGoal-v0": dict(GOAL, steps=499_712),
}
ALGORITHMS = {
    # seeds 1-2 on Hopper, Walker2d, Maze2d, Hand-rotate and seed 1 on Fetch-pick are pilots_adteacher's
    # `fa-opd-adteacher-rollout1024-k10` runs, copied: the same command (AD at the teacher's joint samples, a pool
    # of 32768 per rollout, 10 Euler steps, is the default since then), the exp-name in their final.json aside
    "fa-opd": "faopd_ppo.py",
    # the earlier default, AD at the student-visited states (README "FA-OPD on the six tasks"): made as `fa-opd`
    # when that was the default (seeds 1-2 on four tasks are pilots_teacher's `fa-opd-du30`), kept for the comparison
    "fa-opd-adstudent": "faopd_ppo.py --ad-states student",
    # the earlier default, 150 teacher steps per update (README "Teacher strength"): made as `fa-opd` when 150 was
    # the default (their final.json says so), kept for the comparison
    "fa-opd-du150": "faopd_ppo.py --disc-updates 150",
    # the earlier default, the AD term summed over the action dimensions (README "FA-OPD on the six tasks"): its
    # finished runs are kept; its goal-task seed-2 runs were never made (exclude it: --only 'fa-opd__|fp__|dp__')
    "fa-opd-adsum": {"command": "faopd_ppo.py --ad-reduction sum", "seeds": [1, 2]},
    # the plain PPO on the true reward, same sizes and budgets: the reference the SPS ratio divides by
    "ppo-true-reward": "ppo.py",
    "fp": "bc_flow.py",
    "dp": "bc_diffusion.py",
}
COMMON = "--eval-every 50000"
OFFLINE_COMMON = "--eval-every 10000"
