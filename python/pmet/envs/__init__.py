"""Gymnasium environments of pmet."""

from pmet.envs.push import PMETPushEnv

__all__ = ["PMETPushEnv"]
