"""Cost of the policy heads of the case study (RQ4) beside FA-OPD's MLP student, measured in one process, one head
at a time, one torch thread: the seconds of one PPO-style update pass over 8192 transitions (minibatches of 256,
the loss and its backward pass, the heads' own extra work: FPO's N flow losses, FM-PPO's log-density, FM-A2C's Q)
and the seconds to act on 40,000 single observations (the deployed policy, as in evaluation).

    python benchmark/fm_timing.py --env-id faopd_envs:Maze2d-v0

Weights do not change a pass's cost, so freshly built networks are timed on random transitions. Writes
benchmark/results/fm_timing_<env>.md. The teacher's cost (FA-OPD's reward, FM-PPO + AD's targets) is not included:
it is the same for every head under the learned reward (`teacher/seconds_per_iteration` in a run's logs).
"""

import argparse
import os
import sys
import time

import numpy as np
import torch

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)
import faopd_envs  # noqa: E402,F401 (registers the goal tasks)
import faopd_ppo  # noqa: E402
import fm_ppo  # noqa: E402
import fpo  # noqa: E402
from faopd_checkpoint import task_env  # noqa: E402

BATCH, MINIBATCH, ACT_STEPS = 8192, 256, 40_000


def update_pass(loss_of_minibatch, params):
    """Seconds of one pass over BATCH transitions in minibatches: the loss, its backward pass, an Adam step."""
    optimizer = torch.optim.Adam(params, lr=1e-4)
    start = time.perf_counter()
    for i in range(0, BATCH, MINIBATCH):
        loss = loss_of_minibatch(slice(i, i + MINIBATCH))
        optimizer.zero_grad()
        loss.backward()
        optimizer.step()
    return time.perf_counter() - start


def acting(act, obs):
    start = time.perf_counter()
    for i in range(ACT_STEPS):
        act(obs[i % len(obs)][None])
    return time.perf_counter() - start


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--env-id", default="faopd_envs:Maze2d-v0")
    args = parser.parse_args()
    torch.set_num_threads(1)
    torch.manual_seed(0)
    envs = task_env(args.env_id)
    obs_dim, act_dim = envs.single_observation_space.shape[0], envs.single_action_space.shape[0]
    raw_obs = np.stack([envs.single_observation_space.sample() for _ in range(1000)]).clip(-10, 10)
    envs.close()
    s, a = torch.randn(BATCH, obs_dim), torch.randn(BATCH, act_dim).clamp(-1, 1)
    adv, ret = torch.randn(BATCH), torch.randn(BATCH)
    rows = []

    student = faopd_ppo.Agent(obs_dim, act_dim, faopd_ppo.Args().hidden_size, init_logstd=-1.0)
    old = student.get_action_and_value(s, a)[1].detach()
    rows.append(("FA-OPD student (Gaussian MLP, faopd_ppo.py; PPO loss only)", update_pass(
        lambda mb: -(student.get_action_and_value(s[mb], a[mb])[1] - old[mb]).exp().mul(adv[mb]).mean(),
        student.parameters()), acting(lambda o: student.act(o), raw_obs)))

    fpo_args = fpo.Args()
    head = fpo.FlowAgent(obs_dim, act_dim, fpo_args)
    taus, noises = fpo.draw_pairs(BATCH, fpo_args, act_dim)
    old = fpo.flow_losses(head, s, a, taus, noises).detach()
    rows.append((f"FPO (fpo.py; N = {fpo_args.fpo_num_pairs}, K = {fpo_args.num_inference_steps})", update_pass(
        lambda mb: -(old[mb] - fpo.flow_losses(head, s[mb], a[mb], taus[mb], noises[mb])).mean(1).exp()
        .mul(adv[mb]).mean(), head.parameters()), acting(lambda o: head.act(o), raw_obs)))

    for name, flags in (("FM-PPO, Hutchinson trace (fm_ppo.py)", {}), ("FM-PPO, exact trace", {"trace": "exact"}),
                        ("FM-PPO, noise-injected chain", {"logprob": "chain"})):
        fm_args = fm_ppo.Args(**flags)
        head = fm_ppo.FlowAgent(obs_dim, act_dim, fm_args)
        probes = torch.randint(0, 2, (BATCH, fm_args.num_inference_steps, act_dim)).float() * 2 - 1
        with torch.no_grad():
            chains = head.sample(s, torch.randn(BATCH, act_dim), fm_args.chain_std)
        acts = chains[:, -1] if fm_args.logprob == "chain" else a
        old = torch.cat([fm_ppo.log_prob(head, s[i:i + MINIBATCH], acts[i:i + MINIBATCH], chains[i:i + MINIBATCH],
                                         probes[i:i + MINIBATCH], fm_args).detach() for i in range(0, BATCH, MINIBATCH)])
        rows.append((f"{name}, K = {fm_args.num_inference_steps}", update_pass(
            lambda mb: -(fm_ppo.log_prob(head, s[mb], acts[mb], chains[mb], probes[mb], fm_args) - old[mb]).exp()
            .mul(adv[mb]).mean(), head.parameters()), acting(lambda o: head.act(o), raw_obs)))

    a2c_args = fm_ppo.Args(variant="a2c")
    head = fm_ppo.FlowAgent(obs_dim, act_dim, a2c_args)
    rows.append(("FM-A2C (fm_ppo.py --variant a2c)", update_pass(
        lambda mb: sum(fm_ppo.a2c_losses(head, s[mb], a[mb], ret[mb])), head.parameters()),
        acting(lambda o: head.act(o), raw_obs)))

    student_train, student_act = rows[0][1], rows[0][2]
    lines = [f"Policy heads on {args.env_id} (one process, 1 CPU thread, one head at a time; `python "
             f"benchmark/fm_timing.py --env-id {args.env_id}`):", "",
             f"| head | update pass over {BATCH} transitions (s) | × student | acting on {ACT_STEPS:,} observations (s) "
             "| × student |", "|---|---|---|---|---|"]
    for name, train, act in rows:
        lines.append(f"| {name} | {train:.2f} | {train / student_train:.1f} | {act:.1f} | {act / student_act:.1f} |")
    text = "\n".join(lines) + "\n"
    out = os.path.join(ROOT, "benchmark", "results", f"fm_timing_{args.env_id.replace(':', '_')}.md")
    open(out, "w").write(text)
    print(text)
