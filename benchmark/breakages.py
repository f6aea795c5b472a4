"""Deliberate breakages of the scripts (and of the tasks module and the benchmark runner and report), each run
against the tests that should see it: does the suite fail when the behaviour breaks? Each breakage replaces one
line (as written, in every file of SCRIPTS that holds it, so the shared sections stay alike and only behaviour
tests can catch it) in a temporary clone of this checkout, runs its tests with pytest -x in one process (so the
first failure ends it), and reverts it.

    python benchmark/breakages.py                 # all 128, about two and a half hours (a MISSED one runs all its tests)
    python benchmark/breakages.py 3 17            # by index
    python benchmark/breakages.py --list
    python benchmark/breakages.py --flags [names]  # a generated "--X ignored" per flag (all: about an hour and a half)

A line that no script holds any more is reported as such (the code moved: update its entry). CAUGHT means a test
failed; MISSED that every selected test passed (the rest of the suite may still catch it: run it to be sure).
"""

import ast
import os
import re
import subprocess
import sys
import tempfile
import time

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
SCRIPTS = ["ppo.py", "faopd_ppo.py", "gail_ppo.py", "drail_ppo.py", "fm_ppo.py", "fpo.py", "bc_flow.py",
           "bc_diffusion.py", "collect_experts.py", "faopd_envs.py", "benchmark/grid.py", "benchmark/run.py",
           "benchmark/report.py"]

BREAKAGES = [  # (what breaks, the line as written, the line broken, the tests that should see it)
    ('learned reward never reaches PPO',
     'rewards.copy_(learned_reward.view(args.num_steps, args.num_envs))',
     'pass',
     ['tests/test_behaviour.py']),
    ('absorbing reward dropped',
     'rewards += terms * args.gamma * absorbing_reward / (1 - args.gamma)',
     'rewards += 0 * terms',
     ['tests/test_behaviour.py', 'tests/test_absorbing.py']),
    ('no bootstrap at truncation',
     'truncation_bootstrap[step, cut] = args.gamma * final_value',
     'truncation_bootstrap[step, cut] = 0.0 * final_value',
     ['tests/test_behaviour.py']),
    ('PPO clip range ×10',
     'torch.clamp(ratio, 1 - args.clip_coef, 1 + args.clip_coef)',
     'torch.clamp(ratio, 1 - 10 * args.clip_coef, 1 + 10 * args.clip_coef)',
     ['tests/test_ppo_update.py', 'tests/test_behaviour.py', 'tests/test_faopd_run.py']),
    ('teacher scores the sampled, unclipped actions',
     'x_agent = teacher_input(states_norm, env_actions.reshape(-1, act_dim))',
     'x_agent = teacher_input(states_norm, actions.reshape(-1, act_dim))',
     ['tests/test_behaviour.py', 'tests/test_faopd_run.py', 'tests/test_absorbing.py']),
    ('AD term never added',
     'return ad_weight() * ad_loss',
     'return 0 * ad_weight() * ad_loss',
     ['tests/test_faopd_run.py']),
    ('resume drops the optimiser state',
     '        optimizer.load_state_dict(resume_state["optimizer"])\n',
     '',
     ['tests/test_faults.py']),
    ('GAE leaks across episode ends',
     'delta + args.gamma * args.gae_lambda * nextnonterminal * lastgaelam',
     'delta + args.gamma * args.gae_lambda * lastgaelam',
     ['tests/test_ppo_update.py', 'tests/test_behaviour.py']),
    ('entropy bonus sign flipped',
     'loss = pg_loss - args.ent_coef * entropy_loss + v_loss * args.vf_coef',
     'loss = pg_loss + args.ent_coef * entropy_loss + v_loss * args.vf_coef',
     ['tests/test_ppo_update.py', 'tests/test_behaviour.py', 'tests/test_faopd_run.py']),
    ('expert states update the normaliser every iteration',
     '        x_expert = torch.cat([teacher_input(agent.normalize(expert_obs), expert_actions),',
     '        agent.obs_rms.update(expert_obs)\n        x_expert = torch.cat([teacher_input(agent.normalize(expert_obs), expert_actions),',
     ['tests/test_faopd_run.py', 'tests/test_behaviour.py']),
    ('WAIL gradient penalty ignored',
     'loss = f_a.mean() - f_e.mean() + args.gp_lambda * penalty',
     'loss = f_a.mean() - f_e.mean() + 0 * penalty',
     ['tests/test_gail.py']),
    ('evaluation samples actions',
     'ev = evaluate_and_log(lambda o: agent.act(o, args.eval_stochastic), global_step,',
     'ev = evaluate_and_log(lambda o: agent.act(o, True), global_step,',
     ['tests/test_faopd_run.py', 'tests/test_faults.py']),
    ('Dist stratification off',
     't = ((torch.arange(S, device=x1.device) + u) / S if stratified else u)',
     't = (u if stratified else u)',
     ['tests/test_faopd_math.py::test_dist_stratifies_t_which_keeps_it_unbiased_and_cuts_its_variance', 'tests/test_faopd_math.py']),
    ('Dist CRN off',
     'n_draws = 1 if common_random_numbers else 2',
     'n_draws = 2',
     ['tests/test_faopd_math.py', 'tests/test_faopd_run.py', 'tests/test_behaviour.py', 'tests/test_absorbing.py']),
    ('reward sign flipped',
     'return (dist0 - dist1) / temperature',
     'return (dist1 - dist0) / temperature',
     ['tests/test_faopd_math.py::test_discriminator_and_reward_identity', 'tests/test_behaviour.py::test_the_learned_reward_is_what_ppo_optimises']),
    ('temperature ignored',
     'return (dist0 - dist1) / temperature',
     'return (dist0 - dist1) / 1.0',
     ['tests/test_faopd_math.py::test_discriminator_and_reward_identity', 'tests/test_behaviour.py::test_the_learned_reward_is_what_ppo_optimises']),
    ('teacher BCE agent label flipped',
     '+ F.binary_cross_entropy_with_logits(logit_a, torch.zeros_like(logit_a)))\n    loss = bce',
     '+ F.binary_cross_entropy_with_logits(logit_a, torch.ones_like(logit_a)))\n    loss = bce',
     ['tests/test_faopd_math.py::test_teacher_loss_is_bce_of_d_plus_expert_flow_matching']),
    ('expert FM loss dropped',
     'loss = bce + args.expert_loss_rate * d1_e.mean() + args.agent_loss_rate * d1_a.mean()',
     'loss = bce + args.agent_loss_rate * d1_a.mean()',
     ['tests/test_faopd_math.py::test_teacher_loss_is_bce_of_d_plus_expert_flow_matching']),
    ('conditional FM trained with noisy state time',
     'err = (teacher(x_t, t, ones, t_state=ones)[:, state_dim:] - (a - a0)).pow(2)',
     'err = (teacher(x_t, t, ones, t_state=t)[:, state_dim:] - (a - a0)).pow(2)',
     ['tests/test_faopd_math.py::test_trained_teacher_samples_a_given_s', 'tests/test_faopd_run.py::test_ad_teacher_conditional_loss_fits_the_flow_of_a_given_s_beside_the_joint_one']),
    ('conditional sampler half step',
     'x[:, k:] += teacher(x, t, c, t_state=ones)[:, k:] / num_steps',
     'x[:, k:] += teacher(x, t, c, t_state=ones)[:, k:] / (2 * num_steps)',
     ['tests/test_faopd_math.py::test_conditional_sampler_samples_a_given_s_and_inpainting_does_not', 'tests/test_faopd_math.py::test_samplers_return_the_given_state_exactly']),
    ('teacher Euler at step end',
     't = torch.full((n,), step / num_steps, device=device)',
     't = torch.full((n,), (step + 1) / num_steps, device=device)',
     ['tests/test_faopd_math.py::test_the_teacher_sampler_takes_k_euler_steps_from_t_0', 'tests/test_faopd_math.py::test_conditional_sampler_samples_a_given_s_and_inpainting_does_not', 'tests/test_faopd_math.py::test_two_mode_teacher_generates_both_modes']),
    ('FM target x1 instead of velocity',
     'err = (teacher(x_t, t, c) - (x1 - x0)).pow(2)',
     'err = (teacher(x_t, t, c) - x1).pow(2)',
     ['tests/test_faopd_math.py::test_dist_estimator_matches_brute_force']),
    ('AD discriminator weighting ignored',
     'err = err * weights[:, None]',
     'err = err * 1',
     ['tests/test_faopd_run.py::test_discriminator_weighted_action_distillation']),
    ('beta schedule linear ignored',
     'if args.beta_schedule == "linear" else 1.0)',
     'if False else 1.0)',
     ['tests/test_faopd_run.py::test_a_linear_beta_schedule_falls_to_zero_and_changes_the_student']),
    ('reward_update_freq ignored',
     'if (iteration - 1) % args.reward_update_freq == 0:',
     'if True:',
     ['tests/test_faopd_run.py::test_reward_update_freq_skips_teacher_updates_and_logit_clip_bounds_the_reward']),
    ('disc_updates ignored',
     'for update in range(args.disc_updates):',
     'for update in range(1):',
     ['tests/test_faopd_run.py::test_reward_update_freq_skips_teacher_updates_and_logit_clip_bounds_the_reward', 'tests/test_faopd_run.py::test_hopper_end_to_end_writes_logs_model_and_reloads']),
    ('logit clip ignored',
     'learned_reward = logit.clamp(-args.logit_clip, args.logit_clip) if args.logit_clip > 0 else logit',
     'learned_reward = logit',
     ['tests/test_faopd_run.py::test_reward_update_freq_skips_teacher_updates_and_logit_clip_bounds_the_reward']),
    ('reward offset ignored',
     'learned_reward = learned_reward + args.reward_offset',
     'learned_reward = learned_reward + 0.0',
     ['tests/test_behaviour.py::test_the_learned_reward_is_what_ppo_optimises', 'tests/test_absorbing.py']),
    ('expert absorbing pairs dropped',
     'absorbing_pair.expand(num_expert_terminations, -1)])',
     'absorbing_pair.expand(0, -1)])',
     ['tests/test_absorbing.py']),
    ('reward normalisation dropped',
     'rewards /= torch.sqrt(return_rms.var.float() + 1e-8)',
     'rewards /= 1.0',
     ['tests/test_behaviour.py::test_the_learned_reward_is_what_ppo_optimises', 'tests/test_ppo_update.py']),
    ('discounted return not reset at episode ends',
     'discounted_return *= 1.0 - ends[step].numpy()',
     'discounted_return *= 1.0',
     ['tests/test_behaviour.py::test_the_learned_reward_is_what_ppo_optimises', 'tests/test_ppo_update.py']),
    ('norm_obs_until ignored',
     'if args.norm_obs and global_step <= args.norm_obs_until * args.total_timesteps:',
     'if args.norm_obs:',
     ['tests/test_faopd_run.py::test_observation_statistics_freeze_after_their_fraction_of_the_budget']),
    ('lr never annealed',
     'optimizer.param_groups[0]["lr"] = frac * args.learning_rate',
     'optimizer.param_groups[0]["lr"] = args.learning_rate',
     ['tests/test_ppo_update.py', 'tests/test_fm_ppo.py::test_fm_a2c_actor_learning_rate_is_its_own_and_anneals_with_the_critics']),
    ('best model replaced by any later one',
     'if ev["return_mean"] + ev["success_rate"] * 1e6 > best_eval_score:',
     'if True:',
     ['tests/test_faults.py']),
    ('resume forgets numpy RNG',
     'np.random.set_state(resume_state["rng"]["numpy"])',
     'pass',
     ['tests/test_faults.py::test_each_ppo_script_restores_what_it_holds_itself', 'tests/test_faults.py::test_killed_mid_run_resumes_in_its_own_folder_from_anywhere']),
    ('Welford variance misses the between-means term',
     'm2 = self.var * self.count + batch_var * batch_count + delta**2 * self.count * batch_count / tot',
     'm2 = self.var * self.count + batch_var * batch_count',
     ['tests/test_ppo_update.py', 'tests/test_behaviour.py::test_init_model_starts_from_the_saved_weights_and_observation_normaliser']),
    ('obs normaliser clip ignored',
     'return torch.clamp((x - self.mean) / torch.sqrt(self.var + 1e-8), -self.clip, self.clip).float()',
     'return ((x - self.mean) / torch.sqrt(self.var + 1e-8)).float()',
     ['tests/test_ppo_update.py', 'tests/test_behaviour.py::test_init_model_starts_from_the_saved_weights_and_observation_normaliser']),
    ('DRAIL logit sign',
     'return loss_agent - loss_expert',
     'return loss_expert - loss_agent',
     ['tests/test_drail.py']),
    ('DRAIL alpha_bars not cumulative',
     'return torch.cumprod(1 - torch.linspace(args.beta_start, args.beta_end, T), 0)',
     'return 1 - torch.linspace(args.beta_start, args.beta_end, T)',
     ['tests/test_drail.py']),
    ('DDPM sampling without noise',
     'a = mean + ((1 - ab_prev) / (1 - ab) * beta).sqrt() * torch.randn_like(a) if k > 0 else mean',
     'a = mean',
     ['tests/test_bc.py']),
    ('DDIM last step returns the noisy action',
     '            if i + 1 == len(steps):\n                return a0',
     '            if i + 1 == len(steps):\n                return a',
     ['tests/test_bc.py::test_diffusion_sampling_returns_the_data_point_an_exact_predictor_denoises_to', 'tests/test_bc.py']),
    ('bc_flow Euler at step end',
     'a = a + self.velocity(a, torch.full((len(s),), k / num_steps, device=s.device), s) / num_steps',
     'a = a + self.velocity(a, torch.full((len(s),), (k + 1) / num_steps, device=s.device), s) / num_steps',
     ['tests/test_bc.py']),
    ('bc_flow --deterministic ignored',
     'a = torch.zeros(len(s), self.act_dim, device=s.device) if deterministic else',
     'a = torch.zeros(len(s), self.act_dim, device=s.device) if False else',
     ['tests/test_bc.py']),
    ('bc_flow loss target',
     'return (self.velocity(a_t, t, s) - (actions - a0)).pow(2).sum(1).mean()',
     'return (self.velocity(a_t, t, s) - actions).pow(2).sum(1).mean()',
     ['tests/test_bc.py']),
    ('bc_diffusion clip_sample ignored',
     'return a0.clamp(-self.clip_sample, self.clip_sample) if self.clip_sample > 0 else a0',
     'return a0',
     ['tests/test_bc.py']),
    ('FPO log-ratio sign',
     'logratio = (b_old_losses[mb_inds] - losses).mean(1)',
     'logratio = (losses - b_old_losses[mb_inds]).mean(1)',
     ['tests/test_fpo.py']),
    ('FM-PPO ratio bound removed',
     'return logratio.clamp(max=MAX_LOGRATIO).exp()',
     'return logratio.exp()',
     ['tests/test_fm_ppo.py']),
    ('CNF log-prob trace sign',
     'return gaussian_log_prob(a, 0.0, agent.noise_scale) - integral',
     'return gaussian_log_prob(a, 0.0, agent.noise_scale) + integral',
     ['tests/test_fm_ppo.py']),
    ("chain log-prob drops a_0's density",
     'return gaussian_log_prob(chains[:, 0], 0.0, agent.noise_scale) + steps',
     'return steps',
     ['tests/test_fm_ppo.py']),
    ('A2C actor sample not clipped',
     'a_new = torch.clamp(a_new, action_low, action_high)',
     'a_new = a_new',
     ['tests/test_fm_ppo.py']),
    ('VAIL dual ascent sign',
     'return max(0.0, beta + args.vail_beta_lr * (kl - args.vail_info_constraint))',
     'return max(0.0, beta + args.vail_beta_lr * (args.vail_info_constraint - kl))',
     ['tests/test_gail.py::test_vail_coefficient_rises_when_kl_exceeds_target']),
    ('AIRL log pi not subtracted',
     'return disc(s, a, s_next, term, gamma) - log_pi',
     'return disc(s, a, s_next, term, gamma)',
     ['tests/test_gail.py::test_airl_reward_is_f_minus_log_pi']),
    ('GAIL softplus reward ignored',
     'return F.softplus(out)',
     'return out',
     ['tests/test_gail.py::test_softplus_reward_is_minus_log_one_minus_d']),
    ('WAIL centring ignored',
     'return out - 0.5 * (disc(*expert_pairs[:2]).mean() + out.mean())',
     'return out',
     ['tests/test_gail.py::test_wail_center_pays_the_critic_less_its_midpoint_whatever_its_level']),
    ('eval returns counted after episode end',
     'returns += reward * running',
     'returns += reward',
     ['tests/test_behaviour.py::test_each_evaluation_episode_counts_to_its_own_end', 'tests/test_behaviour.py::test_success_is_recorded', 'tests/test_faults.py::test_killed_during_the_final_evaluation_resumes_to_the_uninterrupted_result']),
    ('demo action bounds check dropped',
     'if (act < low - 1e-5).any() or (act > high + 1e-5).any():',
     'if False:',
     ['tests/test_bad_input.py::test_demonstrations_of_another_env_or_out_of_bounds_are_refused']),
    ('collect success-only filter ignored',
     'and (e["successes"].max() > 0 or not args.demo_success_only)]',
     'and (True or not args.demo_success_only)]',
     ['tests/test_collect_experts.py::test_demo_success_only_keeps_no_failed_episode', 'tests/test_collect_experts.py']),
    ('truncation treated like no end',
     'ends[step] = torch.as_tensor(terminations | truncations, dtype=torch.float32)',
     'ends[step] = torch.as_tensor(terminations, dtype=torch.float32)',
     ['tests/test_behaviour.py::test_a_time_limit_cut_bootstraps_and_a_termination_does_not', 'tests/test_ppo_update.py']),
    ('AD --ad-action mean ignored',
     'student_action = mean if args.ad_action == "mean" else',
     'student_action = mean + agent.actor_logstd.exp() * torch.randn_like(mean) if args.ad_action == "mean" else',
     ['tests/test_faopd_run.py::test_action_distillation_variants_run_and_differ']),
    ('eval.csv not truncated on resume',
     'kept = f.readlines()[:1 + resume_state["eval_rows"]]',
     'kept = f.readlines()',
     ['tests/test_faults.py']),
    ('resume with another demo file accepted',
     'if resume_state and resume_state.get("demo_sha256", metadata["sha256"]) != metadata["sha256"]:',
     'if False:',
     ['tests/test_faults.py::test_bc_killed_after_an_evaluation_resumes_with_every_row_and_refuses_a_damaged_eval_csv', 'tests/test_faopd_run.py::test_resume_follows_a_moved_demo_file_and_refuses_a_flag_newer_than_the_run']),
    # Round 3 (2026-12-22): the tasks, the demo writer, the runner and report, the baselines' variants, the faults.
    ('AD keeps the teacher samples of the absorbing pair',
     'joint = joint[ordinary]',
     'joint = joint',
     ['tests/test_absorbing.py', 'tests/test_faopd_run.py']),
    ('teacher ignores the state part\'s own flow time',
     't_state = t if t_state is None else t_state',
     't_state = t',
     ['tests/test_faopd_math.py']),
    ('conditional sampler does not hold the state',
     '            x[:, :k] = s\n',
     '            pass\n',
     ['tests/test_faopd_math.py']),
    ('the rollout\'s terminations add no absorbing pair',
     'num_agent_terminations = int(terms.sum()) if args.absorbing else 0',
     'num_agent_terminations = 0',
     ['tests/test_absorbing.py', 'tests/test_behaviour.py']),
    ('teacher minibatches never reshuffled',
     'if j == 0:  # a new pass over min(expert, agent) pairs',
     'if update == 0:',
     ['tests/test_faopd_math.py', 'tests/test_faopd_run.py']),
    ('VAIL code never sampled in training',
     'z = mu + torch.exp(0.5 * log_var) * torch.randn_like(mu) if sample else mu',
     'z = mu',
     ['tests/test_gail.py']),
    ('VAIL KL term dropped from the loss',
     'loss = loss + vail_beta * (torch.cat([kl_e, kl_a]).mean() - args.vail_info_constraint)',
     'loss = loss + 0 * vail_beta',
     ['tests/test_gail.py']),
    ('AIRL shaping terms dropped',
     'return (self.g(x) + gamma * (1 - term[:, None]) * self.h(s_next) - self.h(s)).squeeze(1)',
     'return self.g(x).squeeze(1)',
     ['tests/test_gail.py']),
    ('AIRL shaping bootstraps through terminations',
     'return (self.g(x) + gamma * (1 - term[:, None]) * self.h(s_next) - self.h(s)).squeeze(1)',
     'return (self.g(x) + gamma * self.h(s_next) - self.h(s)).squeeze(1)',
     ['tests/test_gail.py']),
    ('WAIL gradient penalty at the expert pairs only',
     'x_hat = (u * x_expert + (1 - u) * x_agent).requires_grad_(True)',
     'x_hat = x_expert.clone().requires_grad_(True)',
     ['tests/test_gail.py']),
    ('FPO draws fresh (τ, ε) whatever --fresh-draws says',
     'taus, noises = draw_pairs(len(mb_inds), args, act_dim) if args.fresh_draws else \\',
     'taus, noises = draw_pairs(len(mb_inds), args, act_dim) if True else \\',
     ['tests/test_fpo.py']),
    ('FM-PPO redraws its Hutchinson probes at the update',
     'None if b_chains is None else b_chains[mb_inds], b_probes[mb_inds], args)',
     'None if b_chains is None else b_chains[mb_inds], torch.randint(0, 2, b_probes[mb_inds].shape).float() * 2 - 1, args)',
     ['tests/test_fm_ppo.py']),
    ('the finished episode\'s true last observation ignored',
     'real_next_obs[done_envs] = np.stack(infos["final_obs"][done_envs])',
     'pass',
     ['tests/test_ppo_update.py', 'tests/test_behaviour.py']),
    ('NaN guard on the weights dropped',
     'if not all(torch.isfinite(p).all() for p in agent.parameters()):  # before they act or are checkpointed',
     'if False:',
     ['tests/test_ppo_update.py', 'tests/test_faults.py']),
    ('checkpoint checksum ignores tensors',
     'digest.update(obj.view(torch.uint8).numpy().tobytes())',
     'pass',
     ['tests/test_faults.py']),
    ('run folder not locked',
     'fcntl.flock(run_lock, fcntl.LOCK_EX | fcntl.LOCK_NB)',
     'pass',
     ['tests/test_faults.py', 'tests/test_benchmark_runner.py']),
    ('env kwargs never tried on a step',
     '        check_env_steps(args.env_id, args.env_kwargs)\n',
     '        pass\n',
     ['tests/test_bad_input.py']),
    ('Maze2d success radius doubled',
     'return bool(np.linalg.norm(obs[:2] - self.goal) <= self.success_radius)',
     'return bool(np.linalg.norm(obs[:2] - self.goal) <= 2 * self.success_radius)',
     ['tests/test_envs.py']),
    ('Ant-goal success not latched',
     'self.reached = self.reached or distance <= self.success_radius',
     'self.reached = distance <= self.success_radius',
     ['tests/test_envs.py']),
    ('demos record no terminations',
     'rec["terminations"].append(term)',
     'rec["terminations"].append(False)',
     ['tests/test_collect_experts.py', 'tests/test_absorbing.py']),
    ('a demo cut marked terminated, not truncated',
     'cut["terminations"][-1], cut["truncations"][-1] = False, True',
     'cut["terminations"][-1], cut["truncations"][-1] = True, False',
     ['tests/test_collect_experts.py']),
    ('runner restarts an interrupted run from scratch',
     'if state == "interrupted":',
     'if False:',
     ['tests/test_benchmark_runner.py']),
    ('runner ignores a finished run in runs/',
     'if os.path.exists(os.path.join(folder, "final.json")):',
     'if False:',
     ['tests/test_benchmark_runner.py']),
    ('report normalises with expert and random swapped',
     'scale = ref["expert"] - ref["random"]',
     'scale = ref["random"] - ref["expert"]',
     ['tests/test_benchmark_runner.py']),
    ('PPO --target-kl ignored',
     'if args.target_kl is not None and approx_kl > args.target_kl:',
     'if False:',
     ['tests/test_ppo_update.py', 'tests/test_behaviour.py']),
    ('advantages never normalised',
     '                if args.norm_adv:\n',
     '                if False:\n',
     ['tests/test_ppo_update.py']),
    ('--clip-vloss inverted',
     '                if args.clip_vloss:\n',
     '                if not args.clip_vloss:\n',
     ['tests/test_ppo_update.py']),
    ('gradient norm never clipped',
     'nn.utils.clip_grad_norm_(agent.parameters(), args.max_grad_norm)',
     'pass',
     ['tests/test_ppo_update.py']),
    ('bc_diffusion linear schedule not scaled with T',
     '        scale = 1000 / T\n',
     '        scale = 1.0\n',
     ['tests/test_bc.py']),
    # round 4 (2026-12-23)
    ('the final evaluation never kept as the best model',
     '    best_eval_score = keep_if_best(ev, best_eval_score)  # (a run killed',
     '    pass  # (a run killed',
     ['tests/test_faults.py']),
    ('the sampled evaluation takes the mean action',
     'act_sampled=lambda o: agent.act(o, True))',
     'act_sampled=lambda o: agent.act(o, False))',
     ['tests/test_behaviour.py', 'tests/test_faopd_run.py', 'tests/test_faults.py']),
    ('an evaluation shifts the training random stream',
     'with torch.random.fork_rng(devices=[]):  # a sampling policy must not shift',
     'with torch.no_grad():  # a sampling policy must not shift',
     ['tests/test_behaviour.py', 'tests/test_faults.py']),
    ('--eval-stochastic ignored',
     'lambda o: agent.act(o, args.eval_stochastic)',
     'lambda o: agent.act(o, False)',
     ['tests/test_behaviour.py', 'tests/test_faopd_run.py']),
    ('AD --ad-reduction sum ignored',
     'err = err.sum(1, keepdim=True) if args.ad_reduction == "sum" else err',
     'err = err',
     ['tests/test_faopd_run.py', 'tests/test_faopd_math.py']),
    ('expert pairs skip the student\'s normaliser (teacher)',
     'x_expert = torch.cat([teacher_input(agent.normalize(expert_obs), expert_actions),',
     'x_expert = torch.cat([teacher_input(torch.as_tensor(expert_obs, dtype=torch.float32), expert_actions),',
     ['tests/test_behaviour.py', 'tests/test_faopd_run.py', 'tests/test_absorbing.py']),
    ('the rollout never updates the observation normaliser',
     '                agent.obs_rms.update(next_obs_raw)\n',
     '                pass\n',
     ['tests/test_faopd_run.py', 'tests/test_behaviour.py', 'tests/test_ppo_update.py']),
    ('--norm-init-from-demos ignored',
     '        agent.obs_rms.update(expert_obs)\n',
     '        pass\n',
     ['tests/test_behaviour.py', 'tests/test_faopd_run.py']),
    ('the absorbing reward read from the first pair',
     'learned_reward, absorbing_reward = learned_reward[:-1], learned_reward[-1]',
     'learned_reward, absorbing_reward = learned_reward[1:], learned_reward[0]',
     ['tests/test_absorbing.py', 'tests/test_behaviour.py']),
    ('GAIL/DRAIL BCE labels the expert 0',
     'F.binary_cross_entropy_with_logits(logit_e, torch.ones_like(logit_e))',
     'F.binary_cross_entropy_with_logits(logit_e, torch.zeros_like(logit_e))',
     ['tests/test_gail.py', 'tests/test_drail.py']),
    ('report IQM is the plain mean',
     'return float(v[int(np.floor(0.25 * n)):int(np.ceil(0.75 * n))].mean()) if n else float("nan")',
     'return float(v.mean()) if n else float("nan")',
     ['tests/test_benchmark_runner.py']),
    ('report P(improvement) counts ties as losses',
     '+ 0.5 * (x_by_task[t][:, None] == y_by_task[t][None, :])',
     '+ 0.0 * (x_by_task[t][:, None] == y_by_task[t][None, :])',
     ['tests/test_benchmark_runner.py']),
    ('collect --demo-closest-return ignored',
     'kept = [min(kept, key=lambda e: abs(e["rewards"].sum() - args.demo_closest_return))]',
     'kept = kept[:1]',
     ['tests/test_collect_experts.py']),
    # round 5 (2026-12-24)
    ('report bootstrap never resamples the runs',
     'rng.choice(s, size=len(s))',
     's',
     ['tests/test_benchmark_runner.py']),
    ('FM-A2C Q not frozen for the actor term',
     'frozen_q = {name: w.detach() for name, w in agent.q_net.named_parameters()}',
     'frozen_q = dict(agent.q_net.named_parameters())',
     ['tests/test_fm_ppo.py']),
    ('demonstrations of another env accepted',
     'if metadata.get("env_id", args.env_id) != args.env_id:',
     'if False:',
     ['tests/test_bad_input.py']),
    ('collect --expert on a goal task keeps its planner',
     'recipe.pop("planner", None)',
     'pass',
     ['tests/test_collect_experts.py']),
    ('runner reruns a run committed with the results',
     'if os.path.exists(os.path.join(committed_dir(run, root), "final.json")):',
     'if False:',
     ['tests/test_benchmark_runner.py']),
    ('FPO log-ratio summed over its pairs, not averaged',
     'logratio = (b_old_losses[mb_inds] - losses).mean(1)  # FPO\'s log-ratio',
     'logratio = (b_old_losses[mb_inds] - losses).sum(1)  # FPO\'s log-ratio',
     ['tests/test_fpo.py']),
    ('CNF exact trace misses an action dimension',
     'for i in range(a.shape[1]))',
     'for i in range(a.shape[1] - 1))',
     ['tests/test_fm_ppo.py']),
    # round 6 (2026-12-24)
    ('Maze2d leaves its XML in the temp folder',
     'os.remove(self.maze_env.tmp_xml_file_path)',
     'pass',
     ['tests/test_envs.py']),
    ('--vf-coef ignored',
     'loss = pg_loss - args.ent_coef * entropy_loss + v_loss * args.vf_coef',
     'loss = pg_loss - args.ent_coef * entropy_loss + v_loss * 0.5',
     ['tests/test_ppo_update.py']),
    ('--ad-teacher-steps ignored (the joint samples take --fm-num-steps)',
     'joint = generate(teacher, args.ad_teacher_steps, args.noise_scale, num_samples=num_samples,',
     'joint = generate(teacher, args.fm_num_steps, args.noise_scale, num_samples=num_samples,',
     ['tests/test_faopd_run.py', 'tests/test_faopd_math.py']),
    ("the reward's Dist always a mean (--dist-reduction ignored)",
     '                               args.dist_reduction, args.common_random_numbers)\n',
     '                               "mean", args.common_random_numbers)\n',
     ['tests/test_faopd_math.py', 'tests/test_faopd_run.py']),
    ('--reward-clip ignored',
     'rewards.clamp_(-args.reward_clip, args.reward_clip)',
     'rewards.clamp_(-1e9, 1e9)',
     ['tests/test_ppo_update.py']),
    ('resume forgets the return normaliser',
     '        return_rms.load_state_dict(resume_state["return_rms"])\n',
     '',
     ['tests/test_faults.py']),
    ('every evaluation episode starts alike',
     'obs, _ = envs.reset(seed=seed)',
     'obs, _ = envs.reset(seed=[seed] * num_episodes)',
     ['tests/test_behaviour.py', 'tests/test_faopd_run.py']),
    ('PPO minibatches never reshuffled',
     '            np.random.shuffle(b_inds)\n',
     '',
     ['tests/test_ppo_update.py', 'tests/test_behaviour.py']),
    ("the student's gradients accumulate over minibatches",
     '                optimizer.zero_grad()\n',
     '',
     ['tests/test_ppo_update.py', 'tests/test_behaviour.py']),
    ("the teacher's gradients accumulate over minibatches",
     '                teacher_optimizer.zero_grad()\n',
     '',
     ['tests/test_faopd_math.py', 'tests/test_faopd_run.py', 'tests/test_behaviour.py']),
    ("GAIL's and DRAIL's discriminator gradients accumulate over minibatches",
     '                    disc_optimizer.zero_grad()\n',
     '',
     ['tests/test_gail.py', 'tests/test_drail.py']),
    # round 7 (2026-12-24): the resume plumbing, line by line
    ('a checkpoint only at the start, never per iteration',
     '        save_checkpoint(iteration)  # every iteration: cheap (≈1 MB), and an interruption loses at most one',
     '        pass',
     ['tests/test_faults.py']),
    ('the wall-clock starts again at 0 on resume',
     'previous_wall_s = resume_state["wall_s"] if resume_state else 0.0  # wall-clock before this process',
     'previous_wall_s = 0.0',
     ['tests/test_faults.py']),
    ('resume restarts the step counter',
     'global_step, start_iteration = resume_state["global_step"], resume_state["iteration"] + 1',
     'global_step, start_iteration = 0, resume_state["iteration"] + 1',
     ['tests/test_faults.py']),
    ('SIGTERM not caught (no clean exit, no one-line message)',
     '    signal.signal(signal.SIGTERM, on_signal)\n',
     '',
     ['tests/test_faults.py', 'tests/test_benchmark_runner.py']),
    ('resume forgets the torch RNG',
     '        torch.set_rng_state(resume_state["rng"]["torch"])\n',
     '',
     ['tests/test_faults.py', 'tests/test_fm_ppo.py']),
    ('no checkpoint before the first iteration',
     '        save_checkpoint(0)  # so that a failure in the first iteration still leaves a good checkpoint',
     '        pass',
     ['tests/test_faults.py', 'tests/test_bad_input.py']),
    ("resume drops the teacher's optimiser state",
     '        teacher_optimizer.load_state_dict(resume_state["teacher_optimizer"])\n',
     '',
     ['tests/test_faults.py', 'tests/test_faopd_run.py', 'tests/test_fpo.py']),
]


# --flags: a generated breakage per flag, "--X ignored": every read of `args.X` (outside the flag checks, which
# test_bad_input.py covers) becomes `Args.X`, the default, in every script that reads it; it runs against the tests
# that name the flag (a test that leaves it at its default cannot see it ignored).
FLAG_SCRIPTS = ["ppo.py", "faopd_ppo.py", "gail_ppo.py", "drail_ppo.py", "fm_ppo.py", "fpo.py", "bc_flow.py",
                "bc_diffusion.py", "collect_experts.py"]
NOT_FLAG_READS = ("check_", "load_checkpoint", "flags_given", "load_for_evaluation")  # functions left as written
PLUMBING = {"track", "wandb_project_name", "wandb_entity", "eval_checkpoint", "resume", "num_threads",
            "torch_deterministic", "batch_size", "minibatch_size", "num_iterations"}  # CleanRL's, or computed
NOT_FLAG_TESTS = {"tests/test_bad_input.py", "tests/test_shared_sections.py", "tests/test_install.py"}


def test_sources():
    """[(test id, its source with that of the module-level names it uses)] over tests/ less NOT_FLAG_TESTS: a test
    names a flag if its code, its parametrisation, or a constant or helper of its file spells it."""
    out = []
    for name in sorted(os.listdir(os.path.join(REPO, "tests"))):
        path = f"tests/{name}"
        if not (name.startswith("test_") and name.endswith(".py")) or path in NOT_FLAG_TESTS:
            continue
        text = open(os.path.join(REPO, path)).read()
        tree = ast.parse(text)
        constants = {t.id: ast.get_source_segment(text, node) for node in tree.body if isinstance(node, ast.Assign)
                     for t in node.targets if isinstance(t, ast.Name)}
        constants.update({node.name: ast.get_source_segment(text, node) for node in tree.body  # its helpers
                          if isinstance(node, ast.FunctionDef) and not node.name.startswith("test_")})
        for node in tree.body:
            if isinstance(node, ast.FunctionDef) and node.name.startswith("test_"):
                source = "\n".join(ast.get_source_segment(text, d) for d in node.decorator_list)
                source += ast.get_source_segment(text, node)
                used = {n.id for n in ast.walk(node) if isinstance(n, ast.Name)}
                out.append((f"{path}::{node.name}", source + "".join(constants[u] for u in used & set(constants))))
    return out


def flag_breakages(names=()):
    """[(flag, {script: broken text}, tests)], one per Args field of FLAG_SCRIPTS (or of `names`) read anywhere."""
    fields, sources = set(), {}
    for script in FLAG_SCRIPTS:
        text = open(os.path.join(REPO, script)).read()
        tree = ast.parse(text)
        skipped = set()
        for node in ast.walk(tree):
            if isinstance(node, ast.ClassDef) and node.name == "Args":
                fields |= {s.target.id for s in node.body if isinstance(s, ast.AnnAssign)}
            if isinstance(node, ast.FunctionDef) and node.name.startswith(NOT_FLAG_READS):
                skipped |= set(range(node.lineno, node.end_lineno + 1))
        sources[script] = (text, skipped)
    unknown = sorted(set(names) - fields)
    if unknown:
        sys.exit(f"error: --flags takes flag names as the scripts' Args spell them (e.g. clip_coef); "
                 f"{unknown[0]!r} is none")
    out, tests_and_sources = [], test_sources()
    for flag in sorted((set(names) or fields) - PLUMBING):
        read = re.compile(rf"\bargs\.{flag}\b(?!\s*=[^=])")  # a read, not an assignment
        scripts = {}
        for script, (text, skipped) in sources.items():
            lines = text.splitlines(keepends=True)
            changed = [read.sub(f"Args.{flag}", line) if i + 1 not in skipped else line for i, line in enumerate(lines)]
            if changed != lines:
                scripts[script] = "".join(changed)
        dashed = flag.replace("_", "-")
        exact = (flag,) if "_" in flag else (f"{flag}=", f'"{flag}"', f"'{flag}'")  # `seed` alone is everywhere
        spelled = (f"--{dashed}", f"--no-{dashed}", *exact)
        word = re.compile(rf"[\"' ]{flag}[\"' ]")  # a word of a string that lists flags ("depth hidden_size")
        tests = [test for test, source in tests_and_sources
                 if any(s in source for s in spelled) or word.search(source)]
        out.append((f"--{dashed} ignored", scripts, tests))
    return out


def main(argv):
    flags = argv[:1] == ["--flags"]
    if flags:  # [(what breaks, {script: its broken text}, tests)]
        entries = flag_breakages([a for a in argv[1:] if a != "--list"])
    else:
        entries = [(name, {s: None for s in SCRIPTS}, tests, (old, new)) for name, old, new, tests in BREAKAGES]
    if "--list" in argv:
        for i, (name, scripts, tests, *_) in enumerate(entries):
            print(f"{i:2d} {name}: {' '.join(tests)}" + (f" ({' '.join(scripts)})" if flags else ""))
        return 0
    try:
        only = set() if flags else {int(a) for a in argv}
    except ValueError:
        sys.exit("error: pass breakage indices (see --list), or --flags [flag names]")
    if only - set(range(len(entries))):
        sys.exit(f"error: indices run from 0 to {len(entries) - 1} (see --list)")
    missed = caught = 0
    with tempfile.TemporaryDirectory() as tmp:
        clone = os.path.join(tmp, "clone")
        subprocess.run(["git", "clone", "-q", REPO, clone], check=True)
        subprocess.run(["cp", "-r", os.path.join(REPO, "tests"), clone], check=True)  # the working tree's, committed
        for name in SCRIPTS:                                                              # or not
            subprocess.run(["cp", os.path.join(REPO, name), os.path.join(clone, name)], check=True)
        for i, (name, scripts, tests, *line) in enumerate(entries):
            if only and i not in only:
                continue
            saved = {s: open(os.path.join(clone, s)).read() for s in scripts}
            if line:  # a line as written, replaced in every file that holds it
                old, new = line[0]
                broken = {s: text.replace(old, new) for s, text in saved.items() if old in text}
            else:
                broken = scripts
            tests = [t for t in tests if t.split("::")[0] == t or t.split("::")[0] not in tests]  # a file holds its tests
            if not broken or not tests:
                print(f"{i:2d} {'NO LINE' if not broken else 'NO TEST NAMES IT'} | {name}", flush=True)
                missed += bool(broken)
                continue
            start = time.time()
            try:
                for s, text in broken.items():
                    open(os.path.join(clone, s), "w").write(text)
                proc = subprocess.run([sys.executable, "-m", "pytest", "-q", "-x", "-p", "no:cacheprovider", *tests],
                                      cwd=clone, capture_output=True, text=True)  # one process: -x stops at once
            finally:
                for s in broken:
                    open(os.path.join(clone, s), "w").write(saved[s])
            summary = proc.stdout.strip().splitlines()[-1] if proc.stdout.strip() else proc.stderr.strip()[-200:]
            failed = [line.split(" ")[1] for line in proc.stdout.splitlines() if line.startswith("FAILED")]
            caught += proc.returncode != 0
            missed += proc.returncode == 0
            print(f"{i:2d} {'CAUGHT' if proc.returncode else 'MISSED'} | {name} | {len(broken)} scripts | {summary} | "
                  f"{failed[:2]} | {time.time() - start:.0f} s", flush=True)
    print(f"caught {caught} of {caught + missed}")
    return 1 if missed else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
