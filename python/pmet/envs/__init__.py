"""Gymnasium environments of pmet."""

from pmet.envs.push import GROUND_TRUTH_KEYS, PMETPushEnv, PMETPushGoalEnv, TrialModel, make_env
from pmet.envs.vector import PMETPushVectorEnv

__all__ = ["PMETPushEnv", "PMETPushGoalEnv", "PMETPushVectorEnv", "TrialModel", "make_env", "GROUND_TRUTH_KEYS"]
