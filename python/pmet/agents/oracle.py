"""The greedy true-state reference: a privileged reference planner that knows the physics.

At every push it tries K candidate pushes on a snapshot of the simulation (the true state and
the true table, from its ``truth["simulation"]``) and makes the one that leaves the object
closest to the goal (the largest true control-point distance). Each candidate meets per-push
friction and sensor noise drawn afresh from the agent's own seed
(``pmet_env::task::PushTask::try_pushes``), never the draws the real push will meet: it knows
the table, not the noise to come. It competes with no one: it shows how far an agent is from a
planner that knows the physics, one push ahead.
"""

from __future__ import annotations

from typing import Any, Dict, Sequence

import numpy as np

from pmet.agents.base import AgentContext, privileged

PLACES = 32
"""Candidate outline positions, equally spaced in C's arc length."""

LENGTH_FRACTIONS = (0.3, 0.6, 1.0, 1.6)
"""Candidate push lengths as fractions of the current true largest control-point error (each
clipped to the env's 0.5–30 mm): a fixed set of lengths either cannot make the last
sub-millimetre corrections or wastes its candidates far from the goal."""


class GreedyTrueStateReference:
    """The greedy true-state reference (privileged): of ``places`` × ``fractions`` candidate
    pushes (:data:`PLACES` × :data:`LENGTH_FRACTIONS`, K = 128 by default; lengths scaled to
    the true error), each tried once on a copy of the simulation with fresh noise, the one
    with the smallest true error after it."""

    def __init__(self, ctx: AgentContext, places: int = PLACES, fractions: Sequence[float] = LENGTH_FRACTIONS):
        from pmet import _core

        if ctx.action_mode != "continuous":
            raise ValueError("the greedy true-state reference acts in the continuous action mode")
        self.lo, self.hi = _core.MIN_PUSH, _core.MAX_PUSH
        self.u = 2 * (np.arange(places) + 0.5) / places - 1
        self.fractions = np.asarray(fractions, np.float64)
        self.seed = int(ctx.seed) & (2**63 - 1)
        self.decisions = 0

    def candidates(self, error_m: float) -> np.ndarray:
        """The (K, 2) continuous actions at a true largest control-point error of ``error_m``."""
        lengths = np.clip(self.fractions * error_m, self.lo, self.hi)
        a1 = 2 * (lengths - self.lo) / (self.hi - self.lo) - 1
        return np.array([[u, b] for u in self.u for b in a1], np.float64)

    def reset_trial(self, info: Dict[str, Any], truth: Dict[str, Any]) -> None:
        pass

    def act(self, obs: Any, info: Dict[str, Any], truth: Dict[str, Any]) -> np.ndarray:
        cands = self.candidates(float(truth["true_max_error"]))
        # the candidates' noise: the agent's own stream, a new block of K per decision
        noise = (self.seed + self.decisions * len(cands)) % 2**64
        self.decisions += 1
        err = truth["simulation"].try_pushes(cands, noise)
        err = np.where(np.isnan(err), np.inf, err)
        return cands[int(np.argmin(err))].astype(np.float32)

    def observe(self, obs: Any, reward: float, terminated: bool, info: Dict[str, Any], truth: Dict[str, Any]) -> None:
        pass


@privileged
def make(ctx: AgentContext) -> GreedyTrueStateReference:
    """The registered ``greedy_true_state_reference`` agent (K = 32 places × 4 lengths)."""
    return GreedyTrueStateReference(ctx)
