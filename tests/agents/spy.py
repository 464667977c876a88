"""A spy agent for the tests of the evaluation's hygiene: it fails if a ground-truth key
reaches it, or if its factory is handed anything but one AgentContext holding no env, no
scenario dict and no trial seed of the run (harness seed ``SPY_SEED``: trial seeds
``SPY_SEED · 10007 + t``). It pushes at random from its own seed, so that it also fails
sometimes and the failure paths are spied on too."""

import os

import gymnasium as gym
import numpy as np
from pmet.agents import AgentContext
from pmet.envs import GROUND_TRUTH_KEYS

SPY_SEED = int(os.environ.get("PMET_SPY_SEED", "3"))
TRIAL_SEEDS = range(SPY_SEED * 10_007, SPY_SEED * 10_007 + 1000)


def _check_info(where, info):
    leaked = sorted(set(GROUND_TRUTH_KEYS) & set(info))
    if leaked:
        raise AssertionError(f"ground truth reached the agent's {where}: {leaked}")


class Spy:
    def __init__(self, ctx):
        self.rng = np.random.default_rng(ctx.seed)
        self.calls = 0

    def reset_trial(self, info):
        _check_info("reset_trial", info)
        assert "model" in info

    def act(self, obs, info):
        _check_info("act", info)
        self.calls += 1
        return self.rng.uniform(-1, 1, 2).astype(np.float32)

    def observe(self, obs, reward, terminated, info):
        _check_info("observe", info)


def make(*args, **kwargs):
    if len(args) != 1 or kwargs:
        raise AssertionError(f"the factory was handed {len(args)} arguments and {sorted(kwargs)}")
    ctx = args[0]
    if not isinstance(ctx, AgentContext):
        raise AssertionError(f"the factory was handed {type(ctx).__name__}, not an AgentContext")
    for name, value in vars(ctx).items():
        if isinstance(value, gym.Env) or hasattr(value, "unwrapped"):
            raise AssertionError(f"the factory was handed an env in ctx.{name}")
        if isinstance(value, dict):
            raise AssertionError(f"the factory was handed a dict (a scenario?) in ctx.{name}")
        if isinstance(value, (int, np.integer)) and not isinstance(value, bool) and int(value) in TRIAL_SEEDS:
            raise AssertionError(f"the factory was handed a trial seed in ctx.{name} = {value}")
    if not isinstance(ctx.scenario, str):
        raise AssertionError(f"ctx.scenario is {type(ctx.scenario).__name__}, not a name")
    return Spy(ctx)
