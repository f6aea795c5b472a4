"""Maze2d is the one goal task where FA-OPD (0.50 over 2 seeds in `faopd6`) does not beat offline cloning of the
same data (DP 0.58, FP 0.53), and its curve is flat from 150k steps on (README "FA-OPD on the six tasks").
Pilots of the FA-OPD defaults with one change each, at the faopd6 budget and evaluation, against faopd6's
`fa-opd` runs of the same seeds (commands that differ only by the flag): the weight β of action distillation
lower (the reference code's 0.5; 0, the reward alone) and higher (5, nearer cloning); and β falling linearly
from 2 to 0 over the run (`--beta-schedule linear`, as DAgger's mixing weight on the expert decays); and the
reference code's AD on the teacher's own joint samples (`--ad-states teacher`).

    python benchmark/run.py pilots_maze --workers 2
"""

STUDY = "pilots_maze"
SEEDS = [1, 2]
TASKS = {"faopd_envs:Maze2d-v0": {"steps": 499_712, "flags": "--eval-episodes 50"}}  # as in faopd6
ALGORITHMS = {
    "fa-opd-beta0.5": "faopd_ppo.py --ad-states student --beta 0.5",
    "fa-opd-beta0": "faopd_ppo.py --beta 0",
    "fa-opd-beta5": "faopd_ppo.py --ad-states student --beta 5",
    "fa-opd-betalinear": "faopd_ppo.py --ad-states student --beta-schedule linear",
    # the reference code's AD: on joint (s, a) samples of the c=1 teacher, i.e. on the demonstrations' support
    # only, where its targets are good (0.28 RMS at the expert's states, chance at the student's)
    "fa-opd-adteacher": "faopd_ppo.py --ad-states teacher --ad-teacher-draw minibatch --ad-teacher-steps 40",
}
COMMON = "--eval-every 50000"
