"""Gymnasium environments of pmet."""

from pmet.envs.push import (
    GROUND_TRUTH_KEYS,
    PMETPushEnv,
    PMETPushGoalEnv,
    TrialModel,
    make_angles_env,
    make_env,
)
from pmet.envs.vector import PMETPushVectorEnv, make_angles_vector_env

__all__ = [
    "PMETPushEnv",
    "PMETPushGoalEnv",
    "PMETPushVectorEnv",
    "TrialModel",
    "make_env",
    "make_angles_env",
    "make_angles_vector_env",
    "GROUND_TRUTH_KEYS",
]
