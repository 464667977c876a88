"""The true-state references: privileged planners that know the physics.

At every push it tries K candidate pushes on a snapshot of the simulation (the true state and
the true table, from its ``truth["simulation"]``) and makes the one that leaves the object
closest to the goal (the largest true control-point distance). Each candidate meets per-push
friction and sensor noise drawn afresh from the agent's own seed
(``pmet_env::task::PushTask::try_pushes``), never the draws the real push will meet: it knows
the table, not the noise to come. It competes with no one: it shows how far an agent is from a
planner that knows the physics, one push ahead.

The lookahead true-state reference looks two pushes ahead on the same simulation, within a
fixed budget of simulated pushes per decision (:data:`BRANCHES`, :data:`SECOND_PLACES`): the
headroom the leaderboard measures every agent against.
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


BRANCHES = 4
"""First pushes of the lookahead reference that it follows with a second push: its best by the
true error after one push."""

SECOND_PLACES = 8
"""Candidate outline positions of the lookahead reference's second push (× the
:data:`LENGTH_FRACTIONS`: 32 second pushes per branch)."""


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


class LookaheadTrueStateReference(GreedyTrueStateReference):
    """The lookahead true-state reference (privileged): the greedy reference's K = 128 first
    pushes, then, from each of its best ``branches`` (:data:`BRANCHES`), ``second_places`` ×
    4 second pushes (:data:`SECOND_PLACES`), all on copies of the simulation with fresh noise;
    it makes the first push whose best second push leaves the smallest true error, or a first
    push that succeeds at once. A decision simulates K + branches · (1 + 4 · second_places)
    pushes: 260 by default, about twice the greedy reference's 128. A branch simulates the
    first push with the candidate's own noise, so it continues from the very state that the
    candidate's error was measured at."""

    def __init__(
        self,
        ctx: AgentContext,
        places: int = PLACES,
        fractions: Sequence[float] = LENGTH_FRACTIONS,
        branches: int = BRANCHES,
        second_places: int = SECOND_PLACES,
    ):
        super().__init__(ctx, places, fractions)
        self.branches = int(branches)
        self.u2 = 2 * (np.arange(second_places) + 0.5) / second_places - 1

    def second_candidates(self, error_m: float) -> np.ndarray:
        """The second pushes' (K₂, 2) continuous actions at a true error of ``error_m``."""
        lengths = np.clip(self.fractions * error_m, self.lo, self.hi)
        a1 = 2 * (lengths - self.lo) / (self.hi - self.lo) - 1
        return np.array([[u, b] for u in self.u2 for b in a1], np.float64)

    def act(self, obs: Any, info: Dict[str, Any], truth: Dict[str, Any]) -> np.ndarray:
        sim = truth["simulation"]
        cands = self.candidates(float(truth["true_max_error"]))
        k2 = len(self.u2) * len(self.fractions)
        noise = (self.seed + self.decisions * (len(cands) + self.branches * k2)) % 2**64
        self.decisions += 1
        err = sim.try_pushes(cands, noise)
        err = np.where(np.isnan(err), np.inf, err)
        order = [int(k) for k in np.argsort(err, kind="stable")[: self.branches] if np.isfinite(err[k])]
        best, choice = np.inf, int(np.argmin(err))
        for j, k in enumerate(order):
            branch = sim.snapshot()
            branch.reseed_noise((noise + k) % 2**64)  # the candidate's own noise: its very outcome
            _, _, terminated, truncated, after = branch.step_continuous(float(cands[k][0]), float(cands[k][1]))
            if after.get("is_success"):
                return cands[k].astype(np.float32)  # the best first push that succeeds at once
            if terminated or truncated:  # a failure, or the budget's last push
                value = np.inf if terminated else float(after["true_max_error"])
            else:
                second = branch.try_pushes(
                    self.second_candidates(float(after["true_max_error"])),
                    (noise + len(cands) + j * k2) % 2**64,
                )
                value = float(np.min(np.where(np.isnan(second), np.inf, second)))
            if value < best:
                best, choice = value, k
        return cands[choice].astype(np.float32)


@privileged
def make_lookahead(ctx: AgentContext) -> LookaheadTrueStateReference:
    """The registered ``lookahead_true_state_reference`` agent (128 first pushes, 4 branches of
    32 second pushes)."""
    return LookaheadTrueStateReference(ctx)


@privileged
def make(ctx: AgentContext) -> GreedyTrueStateReference:
    """The registered ``greedy_true_state_reference`` agent (K = 32 places × 4 lengths)."""
    return GreedyTrueStateReference(ctx)
