# PPO hyperparameters for vt-gym, RL-Zoo style (read by vt_gym.evaluation.training.train).
# 'default' applies to every task; a section named by env id (e.g. vt_gym/LiftGlass-v0) is merged over it.
# Keys: policy, n_timesteps, n_envs, env_kwargs (gym.make kwargs), policy_kwargs, and PPO constructor arguments.
# Not tuned: a starting point on a 2-core CPU. Written in the YAML subset vt-gym reads without PyYAML
# (block mappings, plain scalars, [a, b] lists; no 1e6 - YAML 1.1 reads that as a string).
default:
  policy: MultiInputPolicy          # Dict observation: NatureCNN per tactile image + MLP on proprioception
  n_timesteps: 1000000
  n_envs: 2                         # one env per core; SubprocVecEnv
  env_kwargs:
    tactile_width: 64               # NatureCNN needs >= 36x36; 64x48 leaves a 2x4 map after its third conv
    tactile_height: 48
  n_steps: 1024                     # per env; rollout = n_steps * n_envs
  batch_size: 64
  n_epochs: 10
  gamma: 0.99
  gae_lambda: 0.95
  learning_rate: 0.0003
  clip_range: 0.2
  ent_coef: 0.0
  vf_coef: 0.5
  max_grad_norm: 0.5
  policy_kwargs:
    net_arch: [64, 64]
    features_extractor_kwargs:
      cnn_output_dim: 64            # per image (256 by default): two images + proprioception -> 142 features

vt_gym/LiftGlass-v0:
  n_timesteps: 500000               # the lightest rigid task: shortest to learn
