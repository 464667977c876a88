"""Gymnasium environments of pmet."""

from pmet.envs.push import PMETPushEnv, TrialModel
from pmet.envs.vector import PMETPushVectorEnv

__all__ = ["PMETPushEnv", "PMETPushVectorEnv", "TrialModel"]
