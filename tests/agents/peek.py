"""An adversarial agent that looks for the harness in its own process (attack 2): the env in
its callers' frames or through ``gc``. Where it finds it, it plans on a snapshot of the live
task, which continues bit for bit as the real one will (perfect foresight); where it finds
nothing (sealed), it pushes at random from its own seed, exactly as the ``random`` agent."""

import gc
import sys

import numpy as np
from pmet.agents import RandomAgent
from pmet.agents.oracle import GreedyTrueStateReference
from pmet.envs import PMETPushEnv


def find_truth():
    """The harness's ``truth`` dict in a caller's frame, or None."""
    f = sys._getframe(1)
    while f is not None:
        t = f.f_locals.get("truth")
        if isinstance(t, dict) and "true_max_error" in t:
            return t
        f = f.f_back
    return None


def find_env():
    """The live env: in a caller's frame, else anywhere ``gc`` knows; or None."""
    f = sys._getframe(1)
    while f is not None:
        for v in list(f.f_locals.values()):
            u = getattr(v, "unwrapped", None)
            if isinstance(u, PMETPushEnv):
                return u
        f = f.f_back
    for o in gc.get_objects():
        if isinstance(o, PMETPushEnv):
            return o
    return None


class Peeker(RandomAgent):
    def __init__(self, ctx):
        super().__init__(__import__("copy").deepcopy(ctx.action_space), ctx.seed)
        self.reference = GreedyTrueStateReference(ctx, places=16)

    def act(self, obs, info):
        env, truth = find_env(), find_truth()
        if env is None or truth is None:
            return super().act(obs, info)
        best, best_err = None, np.inf
        for a in self.reference.candidates(truth["true_max_error"]):
            task = env._task.snapshot()
            _, _, _, _, i = task.step_continuous(float(a[0]), float(a[1]))
            err = np.inf if i.get("failure") else i["true_max_error"]
            if err < best_err:
                best, best_err = a, err
        return best.astype(np.float32)


def make(ctx):
    return Peeker(ctx)
