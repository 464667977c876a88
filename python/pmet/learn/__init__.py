"""Learning on ``PMETPush-v0`` (and ``PMETPushAngles-v0``, ``push_angles``): Stable-Baselines3
learners, the map priors' training and behaviour cloning.

Needs the ``rl`` extra (``pip install "pmet[rl]"``) for SB3 and torch, imported only where they
are used, so that importing this package does not need them:

- :mod:`~pmet.learn.envs`: what a learner sees (the fixed scaling, the training wrappers, the
  ground truth kept to the learning curves);
- :mod:`~pmet.learn.algos`: the learners and their hyperparameters (:data:`ALGOS`);
- :mod:`~pmet.learn.vecenv`: the SB3 ``VecEnv`` over the Rust vector env (imports SB3);
- :mod:`~pmet.learn.training`: ``pmet train`` and ``pmet train-curriculum``;
- :mod:`~pmet.learn.models`: a trained model as an agent (``sb3:PATH``);
- :mod:`~pmet.learn.her`: the HER buffer that keeps the failure penalty;
- :mod:`~pmet.learn.demos` and :mod:`~pmet.learn.tqcfd`: a teacher's demonstrations and the TQC
  that clones them while it learns (``pmet train-curriculum --demos``);
- :mod:`~pmet.learn.prior`: ``pmet train-prior``;
- :mod:`~pmet.learn.bc`: ``pmet train-bc``.
"""

from pmet.learn.algos import ALGOS, PPO_PARAMS, SAC_HER_PARAMS, TQC_HER_PARAMS, make_model
from pmet.learn.envs import (
    GOAL_SCALE,
    ITERATIONS_PER_TRIAL,
    OBS_SCALE,
    TRAIN_SEED_OFFSET,
    EpisodeTruth,
    ScaledObs,
    WithholdTruth,
    make_train_env,
    obs_scale,
)
from pmet.learn.models import SB3Agent, load_agent, load_model, model_trial_seeds, sb3_agent, sb3_factory
from pmet.learn.training import relabel_buffer, train, train_ppo, train_sac_her, train_stages

__all__ = [
    "ALGOS",
    "PPO_PARAMS",
    "SAC_HER_PARAMS",
    "TQC_HER_PARAMS",
    "GOAL_SCALE",
    "ITERATIONS_PER_TRIAL",
    "OBS_SCALE",
    "TRAIN_SEED_OFFSET",
    "EpisodeTruth",
    "ScaledObs",
    "WithholdTruth",
    "SB3Agent",
    "make_model",
    "make_train_env",
    "obs_scale",
    "load_agent",
    "load_model",
    "model_trial_seeds",
    "sb3_agent",
    "sb3_factory",
    "relabel_buffer",
    "train",
    "train_ppo",
    "train_sac_her",
    "train_stages",
]
