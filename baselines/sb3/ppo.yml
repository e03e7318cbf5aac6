# PPO hyperparameters for vt-gym in RL Zoo's format: one section per env id, read by RL Zoo itself
#   python -m rl_zoo3.train --algo ppo --env vt_gym/LiftGlass-v0 --gym-packages vt_gym -conf baselines/sb3/ppo.yml
# and, with the same meaning, by `vt-gym train` (vt_gym.evaluation.hyperparams).
# Keys: policy, n_timesteps, n_envs, env_kwargs (gym.make kwargs), policy_kwargs (a Python expression, as RL Zoo
# takes it), and PPO constructor arguments. The first section holds the shared values (anchor &ppo); the others
# merge them (<<: *ppo, resolved by yaml.safe_load, RL Zoo's loader) and override single keys.
# Not tuned: a starting point on a 2-core CPU. Numbers written out: YAML 1.1 (PyYAML) reads 1e6 as a string.
vt_gym/DetachBlackGrape-v0: &ppo
  policy: MultiInputPolicy          # Dict observation: NatureCNN per tactile image + MLP on proprioception
  n_timesteps: 1000000
  n_envs: 2                         # one env per core (vt-gym train: SubprocVecEnv; rl_zoo3: add --vec-env subproc)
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
  # cnn_output_dim per image (256 by default): the two images give 128 features, the proprioception joins them
  policy_kwargs: "dict(net_arch=[64, 64], features_extractor_kwargs=dict(cnn_output_dim=64))"

vt_gym/DetachTomato-v0:
  <<: *ppo

vt_gym/DetachWhiteGrape-v0:
  <<: *ppo

vt_gym/LiftEgg-v0:
  <<: *ppo

vt_gym/LiftGlass-v0:
  <<: *ppo
  n_timesteps: 500000               # the lightest rigid task: shortest to learn

vt_gym/PickGrapeFromBunch-v0:
  <<: *ppo

vt_gym/UnplugRoughConnector-v0:
  <<: *ppo

vt_gym/UnplugSmoothConnector-v0:
  <<: *ppo
