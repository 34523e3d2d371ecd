# Sit, tuned for <= 2 hours on a 2-core CPU machine (issue 12; results in docs/results.md).
# Smaller networks than the paper's {1024, 512} so an update (PPO + discriminator) costs seconds, not
# minutes; more envs per actor because batched stepping amortizes the per-step overhead; a distance
# curriculum (objects 1-4 m away instead of 1-10 m) so early episodes reach the chair. Evaluation still
# uses the paper protocol (1-10 m, held-out objects).
# Issue 12's mechanism fixes are defaults now (schema.py): the policy starts at the standing action,
# old log-probs are recomputed at the learner with truncated importance weights for stale fragments, and
# the learning rate adapts to a KL of 0.01. Departures from the paper for a 2-hour budget, each measured
# in docs/results.md: exploration std held at 0.03 (the schedule to 0.055 made training episodes shorter),
# an alive bonus (falling must never be return-optimal) and a linear progress term in the walk reward.
name: sit_cpu
task:
  name: sit
  progress_weight: 1.0  # slow steps towards the chair already pay (schema.py TaskConfig)
env:
  max_object_distance: 4.0
  rsi_prob: 0.9  # paper section 6: (nearly) every episode starts from a dataset frame
ppo:
  policy_hidden: [512, 256]
  value_hidden: [512, 256]
  learning_rate: 5.0e-5
  min_learning_rate: 1.0e-5
  max_learning_rate: 3.0e-4
  action_log_std: -3.5  # std 0.03, held: stands long enough to learn from, without freezing the trust region
  action_log_std_final: -3.5
  horizon: 32
  minibatch_size: 2048
  epochs: 4
  batch_samples: 8192
  max_policy_lag: 2
amp:
  alive_bonus: 0.25  # per step; a fall forfeits about 25 of discounted return
  disc_hidden: [256, 128]
  demo_batch_size: 512
  disc_minibatch_size: 2048
  replay_size: 100000
  demo_buffer_size: 50000
actors:
  num_actors: 2
  envs_per_actor: 32
learner:
  run_dir: runs/sit_cpu
  checkpoint_every_updates: 10
  keep_checkpoints: 3
service:
  grpc_port: 0
  status_port: 0
