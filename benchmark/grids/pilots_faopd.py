"""Pilots for the FA-OPD defaults of README "Terminations", "Action targets" and "Deviations", two seeds each
at half the cpu budgets: `fa-opd`, the first new defaults (AD on the mean action at the visited states, the
conditional sampler, absorbing states, no value clipping); `fa-opd-adboth`, AD at the visited and as many
expert states (DAgger's aggregate); and, each against `fa-opd`, the earlier clip + offset treatment of
terminations instead of absorbing states, a weaker teacher, the unclipped logit, value clipping, and the
observation statistics frozen after half the budget (`-freeze`).

    python benchmark/run.py pilots_faopd --workers 2
"""

STUDY = "pilots_faopd"
SEEDS = [1, 2]
TASKS = {
    "Walker2d-v5": {"steps": 499_712},            # 122 iterations of 32 × 128
    "Hopper-v5": {"steps": 499_712, "skip": ["fa-opd-du30", "fa-opd-noclip"]},
    "faopd_envs:Maze2d-v0": {"steps": 299_008, "skip": ["fa-opd-noclip", "fa-opd-vclip", "fa-opd-adboth-freeze",
                                                         "fa-opd-freeze"]},
    # does the deployed (mean-action) student succeed where the sampled one does?
    "faopd_envs:FetchPick-v0": {"steps": 200_704, "skip": ["fa-opd-offset", "fa-opd-du30", "fa-opd-adboth",
                                                                      "fa-opd-noclip", "fa-opd-vclip",
                                                                      "fa-opd-adboth-freeze", "fa-opd-freeze",
                                                                      "fa-opd-adboth5", "fa-opd-du30-5", "fa-opd-du30-37",
                                                                      "fa-opd-adboth37"]},
}
ALGORITHMS = {
    "fa-opd": "faopd_ppo.py --ad-states student --init-logstd 0 --norm-obs-until 1.0 --reward-offset 0",
    "fa-opd-offset": "faopd_ppo.py --ad-states student --init-logstd 0 "
                     "--norm-obs-until 1.0 --no-absorbing --reward-offset 5",
    # absorbing states with the offset: the same returns up to a constant, values near 0 for a falling robot
    "fa-opd-absoffset": "faopd_ppo.py --ad-states student --init-logstd 0 --norm-obs-until 1.0 --reward-offset 5",
    # a weaker teacher (5× fewer minibatch steps per update): does the reward stay informative?
    "fa-opd-du30": "faopd_ppo.py --ad-states student --init-logstd 0 "
                   "--norm-obs-until 1.0 --disc-updates 30 --reward-offset 0",
    # action distillation at DAgger's aggregate: the visited states and as many expert states
    "fa-opd-adboth": "faopd_ppo.py --init-logstd 0 --norm-obs-until 1.0 --ad-states both --reward-offset 0",
    # the logit unclipped (absorbing states keep its sign harmless), rewards scaled by the return's running std
    "fa-opd-noclip": "faopd_ppo.py --ad-states student --init-logstd 0 "
                     "--norm-obs-until 1.0 --logit-clip 0 --reward-norm --reward-offset 0",
    # the value loss clipped at ±0.2 (the earlier default): how well does the critic fit?
    "fa-opd-vclip": "faopd_ppo.py --ad-states student --init-logstd 0 "
                    "--norm-obs-until 1.0 --clip-vloss --reward-offset 0",
    # the observation statistics frozen after half the budget. The runs above were made before this flag
    # existed, by code that updated them to the end (`--norm-obs-until 1.0`), and all but `-offset` and
    # `-absoffset` before the offset's default became 5 (`--reward-offset 0`); all but `-sigma37` before σ0's
    # default became 0.37 (`--init-logstd 0`): the flags say what ran.
    "fa-opd-adboth-freeze": "faopd_ppo.py --ad-states both --norm-obs-until 0.5 --reward-offset 0",
    "fa-opd-freeze": "faopd_ppo.py --ad-states student --init-logstd 0 --norm-obs-until 0.5 --reward-offset 0",
    # round 2, from the current defaults (absorbing states with offset 5, statistics updated to the end):
    # a smaller initial σ (0.37), so that the visited states are nearer the deployed mean policy's
    "fa-opd-sigma37": "faopd_ppo.py --ad-states student --init-logstd -1",
    # DAgger's aggregate with the offset
    "fa-opd-adboth5": "faopd_ppo.py --init-logstd 0 --ad-states both",
    # a weaker teacher with the offset
    "fa-opd-du30-5": "faopd_ppo.py --ad-states student --init-logstd 0 --disc-updates 30",
    # round 3, from the defaults with σ0 = 0.37: a weaker teacher; AD at DAgger's aggregate
    "fa-opd-du30-37": "faopd_ppo.py --ad-states student --disc-updates 30",
    "fa-opd-adboth37": "faopd_ppo.py --ad-states both",
    # the AD term per action dimension (mean, not the paper's sum): at β = 2, and at the reference's 0.5
    "fa-opd-admean": "faopd_ppo.py --ad-states student --ad-reduction mean",
    "fa-opd-adref": "faopd_ppo.py --ad-states student --ad-reduction mean --beta 0.5",
}
ROUND_3 = ("fa-opd-du30-37", "fa-opd-adboth37", "fa-opd-admean", "fa-opd-adref")
# Hand-rotate and Ant-goal (20 and 8 action dimensions), where the summed AD term broke the trust region: only
# round 3, at half the cpu budgets
for _task, _steps in (("faopd_envs:HandRotate-v0", 149_504), ("faopd_envs:AntGoal-v0", 249_856)):
    TASKS[_task] = {"steps": _steps, "skip": [name for name in ALGORITHMS if name not in ROUND_3]}
COMMON = "--eval-every 50000 --eval-episodes 10"
OFFLINE_COMMON = "--eval-every 10000 --eval-episodes 10"
