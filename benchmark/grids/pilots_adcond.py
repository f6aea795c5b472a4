"""With AD at the teacher's joint samples (the default), the teacher fits only the joint flow of (s, a); on
Ant-goal its joint samples' actions are then twice as spread as the expert's and 0.45 RMS from the expert's action
at the sampled state, where a teacher that also fits the flow of a | s (as the conditional sampler needs) comes
within 0.21 (offline, the same 3,600 steps; README "FA-OPD on the six tasks"). Does that auxiliary loss
(`--ad-teacher-conditional-loss`) make the student learn faster? Ant-goal on the demonstrations of the Markov PPO
expert (success 0.71; `benchmark/results/ant_expert_ppo/pilot_5m_demos/`), the default beside it (seed 1 is that
folder's FA-OPD run, copied: the same command, the demo file's path aside), and Walker2d against faopd6's `fa-opd`
runs of the same seeds; FP on the Ant-goal data as the floor (seed 1 is that folder's FP run, copied likewise). The
faopd6 budgets and evaluation. Then, before it could become the default, the goal tasks on their shipped
demonstrations against faopd6's `fa-opd` runs of the same seeds (they stand closest to their bars). Maze2d ended
lower on both seeds (README "FA-OPD on the six tasks"), so it stays a flag and Hopper was not run (a seed-1 run,
stopped at 168k steps, is not kept).

    python benchmark/run.py pilots_adcond --workers 2
"""

STUDY = "pilots_adcond"
SEEDS = [1, 2]
TASKS = {
    "faopd_envs:AntGoal-v0": {"steps": 499_712, "gradient_steps": 50_000, "flags": "--eval-episodes 50 --demo-path "
                                                         "benchmark/results/ant_expert_ppo/pilot_5m_demos/"
                                                         "faopd_envs_AntGoal-v0.npz"},
    "Walker2d-v5": {"steps": 999_424, "flags": "--eval-episodes 10", "skip": ["fa-opd", "fp"]},
    "faopd_envs:Maze2d-v0": {"steps": 499_712, "flags": "--eval-episodes 50", "skip": ["fa-opd", "fp"]},
    "faopd_envs:HandRotate-v0": {"steps": 299_008, "flags": "--eval-episodes 50", "skip": ["fa-opd", "fp"]},
    "faopd_envs:FetchPick-v0": {"steps": 499_712, "flags": "--eval-episodes 50", "skip": ["fa-opd", "fp"]},
}
ALGORITHMS = {
    "fa-opd-adcond": "faopd_ppo.py --ad-teacher-conditional-loss",
    "fa-opd": "faopd_ppo.py",
    "fp": "bc_flow.py",
}
COMMON = "--eval-every 50000"
OFFLINE_COMMON = "--eval-every 10000"
