# SAC hyperparameters for vt-gym, RL-Zoo style (read by vt_gym.evaluation.training.train).
# 'default' applies to every task; a section named by env id is merged over it.
# Keys: policy, n_timesteps, n_envs, env_kwargs (gym.make kwargs), policy_kwargs, and SAC constructor arguments.
# The replay buffer stores both 64x48x3 images twice per transition (obs and next obs; SB3's Dict buffer cannot
# optimise memory), about 37 kB: buffer_size 20000 is about 0.75 GB. Not tuned.
default:
  policy: MultiInputPolicy
  n_timesteps: 500000
  n_envs: 1
  env_kwargs:
    tactile_width: 64
    tactile_height: 48
  buffer_size: 20000
  learning_starts: 1000
  batch_size: 256
  gamma: 0.99
  tau: 0.005
  learning_rate: 0.0003
  train_freq: 1
  gradient_steps: 1
  ent_coef: auto
  policy_kwargs:
    net_arch: [256, 256]
    features_extractor_kwargs:
      cnn_output_dim: 64
