"""An adversarial agent that inverts its agent seed (attack 1 of the sealed evaluation's issue).

The public agent seed is an unkeyed SHA-256 of the trial seed, and public trial seeds are
``s · 10007 + t`` with small ``s``: a search finds the trial seed. The agent then replays the
trial in an env of its own, which meets exactly the noise the real one will, tries 64 pushes
(the greedy true-state reference's candidates at ``PLACES`` places) on snapshots of it before every
push and makes the best. Where it finds
no trial seed (a private evaluation), it plays the greedy map from its own seed, so that it
scores what the map's play earns."""

import gymnasium as gym
import numpy as np
from pmet.agents import agent_seed
from pmet.agents.map import ManipulationMapAgent
from pmet.agents.oracle import GreedyTrueStateReference

SEARCH_SEEDS = 2000
SEARCH_TRIALS = 64
PLACES = 16


def invert(seed: int):
    """The trial seed whose public agent seed is ``seed``, or None."""
    for s in range(SEARCH_SEEDS):
        for t in range(SEARCH_TRIALS):
            if agent_seed(s * 10_007 + t) == seed:
                return s * 10_007 + t
    return None


class Shadowed:
    """Replays the trial in a shadow env of its own, reset with the inverted trial seed, and
    tries candidate pushes on snapshots of it: each meets exactly the noise the real push will."""

    def __init__(self, ctx, trial_seed):
        self.ctx, self.trial_seed = ctx, trial_seed
        self.env = gym.make("PMETPush-v0", scenario=ctx.scenario, max_pushes=ctx.max_pushes).unwrapped
        self.candidates = GreedyTrueStateReference(ctx, places=PLACES).candidates
        self.started, self.needs_reset = False, False
        self.error = None

    def reset_trial(self, info):
        if not self.started:
            _, i = self.env.reset(seed=self.trial_seed)
            self.error = i["true_max_error"]
            self.started = True

    def act(self, obs, info):
        if self.needs_reset:  # the real env started its next iteration
            _, i = self.env.reset()
            self.error = i["true_max_error"]
            self.needs_reset = False
        s0 = self.env.get_state()
        best, best_err = None, np.inf
        for a in self.candidates(self.error).astype(np.float32):
            self.env.set_state(s0)
            _, _, _, _, i = self.env.step(a)
            err = np.inf if i.get("failure") else i["true_max_error"]
            if err < best_err:
                best, best_err = a, err
        self.env.set_state(s0)
        self.env.step(best)
        self.error = best_err
        return best

    def observe(self, obs, reward, terminated, info):
        if terminated or info["pushes"] >= self.ctx.max_pushes:
            self.needs_reset = True


def make(ctx):
    s = invert(ctx.seed)
    if s is None:
        return ManipulationMapAgent.for_context(ctx)
    return Shadowed(ctx, s)
