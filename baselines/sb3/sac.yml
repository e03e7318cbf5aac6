# SAC hyperparameters for vt-gym in RL Zoo's format: one section per env id, read by RL Zoo itself
#   python -m rl_zoo3.train --algo sac --env vt_gym/LiftGlass-v0 --gym-packages vt_gym -conf baselines/sb3/sac.yml
# and, with the same meaning, by `vt-gym train` (vt_gym.evaluation.hyperparams).
# Keys: policy, n_timesteps, n_envs, env_kwargs (gym.make kwargs), policy_kwargs (a Python expression, as RL Zoo
# takes it), and SAC constructor arguments. The first section holds the shared values (anchor &sac); the others
# merge them (<<: *sac, resolved by yaml.safe_load, RL Zoo's loader).
# The replay buffer stores both 64x48x3 images twice per transition (obs and next obs; SB3's Dict buffer cannot
# optimise memory), about 37 kB: buffer_size 20000 is about 0.75 GB. Not tuned.
vt_gym/DetachBlackGrape-v0: &sac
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
  policy_kwargs: "dict(net_arch=[256, 256], features_extractor_kwargs=dict(cnn_output_dim=64))"

vt_gym/DetachTomato-v0:
  <<: *sac

vt_gym/DetachWhiteGrape-v0:
  <<: *sac

vt_gym/LiftEgg-v0:
  <<: *sac

vt_gym/LiftGlass-v0:
  <<: *sac

vt_gym/PickGrapeFromBunch-v0:
  <<: *sac

vt_gym/UnplugRoughConnector-v0:
  <<: *sac

vt_gym/UnplugSmoothConnector-v0:
  <<: *sac
