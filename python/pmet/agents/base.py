"""The agent protocol: what an agent is given (:class:`AgentContext`), what it implements
(:class:`Policy`), the privileged marker, and the simplest agents (random, adapters).
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass
from typing import Any, Dict, Optional, Protocol, runtime_checkable

from pmet import _core

MIN_PUSH: float = _core.MIN_PUSH
"""Shortest push, m (``pmet_env::task::MIN_PUSH``)."""


MAX_PUSH: float = _core.MAX_PUSH
"""Longest push, m (``pmet_env::task::MAX_PUSH``)."""


def push_length(a1: float) -> float:
    """The push length, m, that the env makes of the continuous action's length component
    ``a1`` in [-1, 1] (``pmet_env::task::decode``): :data:`MIN_PUSH` at −1, :data:`MAX_PUSH` at
    +1, linear between. :func:`length_action` is its inverse."""
    return MIN_PUSH + (float(a1) + 1.0) / 2.0 * (MAX_PUSH - MIN_PUSH)


def length_action(length: float) -> float:
    """The continuous action's length component that makes a push of ``length`` m: the inverse
    of :func:`push_length`, unclipped."""
    return (length - MIN_PUSH) / (MAX_PUSH - MIN_PUSH) * 2.0 - 1.0


def agent_seed(trial_seed: int) -> int:
    """The agent seed of a trial: the first 63 bits of SHA-256 of ``pmet-agent-seed:<trial
    seed>``. One-way, so that an agent given it cannot recover the trial seed (and replay the
    trial's table in an env of its own); an agent's random draws come from it.

    Args:
        trial_seed: the trial's seed.

    Returns:
        The agent seed, in [0, 2**63).
    """
    digest = hashlib.sha256(f"pmet-agent-seed:{int(trial_seed)}".encode()).digest()
    return int.from_bytes(digest[:8], "little") >> 1


@dataclass(frozen=True)
class AgentContext:
    """What an agent factory is given for one trial: enough to build a policy, nothing that
    reveals the trial. Not the env (a live env hands over ground truth and a way to replay
    the trial), not the trial seed (a shadow env reset with it replays the table), not the
    scenario dict (it holds the support friction, which the agent must find out)."""

    observation_space: Any
    """The env's observation space."""
    action_space: Any
    """The env's action space (a fresh copy, the agent's to seed)."""
    action_mode: str
    """``continuous`` or ``discrete``."""
    scenario: str
    """The scenario's name (not its contents)."""
    seed: int
    """The agent seed (:func:`agent_seed` of the trial seed): for the agent's own draws."""
    max_pushes: int = _core.DEFAULT_MAX_PUSHES
    """The push budget of an iteration."""

    @property
    def point_bins(self) -> Optional[int]:
        """The discrete mode's point bins (None in the continuous mode)."""
        return int(self.action_space.nvec[0]) if self.action_mode == "discrete" else None


def privileged(obj: Any) -> Any:
    """Mark an agent factory (or policy) as privileged: an evaluation calls its policy's
    ``reset_trial(info, truth)``, ``act(obs, info, truth)`` and ``observe(obs, reward,
    terminated, info, truth)`` with the ground truth (a dict of the ``GROUND_TRUTH_KEYS``), its
    results file says ``privileged: true``, and every table ranks it apart from the agents
    that see estimates only. For reference planners and learners given the true state. Its
    ``truth`` also holds ``simulation``, a snapshot of the task (a ``pmet._core.Task``: the
    true state and the true table), on which ``try_pushes`` tries candidate pushes with fresh
    noise (:class:`pmet.agents.oracle.GreedyTrueStateReference`).

    Args:
        obj: an agent factory or policy (an object that can take a ``privileged`` attribute).

    Returns:
        ``obj`` itself, marked (so that this works as a decorator).
    """
    obj.privileged = True
    return obj


def is_privileged(obj: Any) -> bool:
    """Whether an agent is privileged.

    Args:
        obj: a factory or policy.

    Returns:
        True if it is marked :func:`privileged`.
    """
    return getattr(obj, "privileged", False) is True


@runtime_checkable
class Policy(Protocol):
    """What an agent implements: the three calls an evaluation makes, in this order in a trial:
    ``reset_trial`` once, then per push ``act`` and ``observe``. A :func:`privileged` agent's
    calls also take ``truth``, a dict of the ground-truth keys, as their last argument."""

    def reset_trial(self, info: Dict[str, Any]) -> None:
        """Start a trial.

        Args:
            info: the info of the trial's first reset, without ground truth; it carries
                ``info["model"]``, the acquired :class:`~pmet.envs.TrialModel`.
        """
        ...

    def act(self, obs: Any, info: Dict[str, Any]) -> Any:
        """Choose the next push.

        Args:
            obs: the env's observation.
            info: the last info, without ground truth.

        Returns:
            An action of the env's action space.
        """
        ...

    def observe(self, obs: Any, reward: float, terminated: bool, info: Dict[str, Any]) -> None:
        """Learn from the push just made (called after each step).

        Args:
            obs: the observation after the push.
            reward: the env's reward.
            terminated: the iteration ended (success, unless ``info`` has a ``failure``).
            info: the step's info, without ground truth.
        """
        ...


class RandomAgent:
    """Uniformly random actions from the env's action space (seeded)."""

    def __init__(self, action_space, seed: int = 0):
        self.action_space = action_space
        self.action_space.seed(seed)

    @classmethod
    def for_env(cls, env, seed: int = 0) -> "RandomAgent":
        import copy

        return cls(copy.deepcopy(env.action_space), seed)

    @classmethod
    def for_context(cls, ctx: AgentContext) -> "RandomAgent":
        import copy

        return cls(copy.deepcopy(ctx.action_space), ctx.seed)

    def reset_trial(self, info: Dict[str, Any]) -> None:
        pass

    def act(self, obs: Any, info: Dict[str, Any]):
        return self.action_space.sample()

    def observe(self, obs: Any, reward: float, terminated: bool, info: Dict[str, Any]) -> None:
        pass


class CallablePolicy:
    """Adapts a plain callable ``fn(obs) -> action`` (or ``fn(obs, info)`` with
    ``with_info=True``) to the :class:`Policy` protocol; it does not learn."""

    def __init__(self, fn, with_info: bool = False):
        self.fn, self.with_info = fn, with_info

    def reset_trial(self, info: Dict[str, Any]) -> None:
        pass

    def act(self, obs: Any, info: Dict[str, Any]):
        return self.fn(obs, info) if self.with_info else self.fn(obs)

    def observe(self, obs: Any, reward: float, terminated: bool, info: Dict[str, Any]) -> None:
        pass


class SB3Policy:
    """Adapts a trained Stable-Baselines3 model (anything with ``predict(obs, deterministic)``)
    to the :class:`Policy` protocol; evaluation does not train it."""

    def __init__(self, model, deterministic: bool = True):
        self.model, self.deterministic = model, deterministic

    def reset_trial(self, info: Dict[str, Any]) -> None:
        pass

    def act(self, obs: Any, info: Dict[str, Any]):
        action, _ = self.model.predict(obs, deterministic=self.deterministic)
        return action

    def observe(self, obs: Any, reward: float, terminated: bool, info: Dict[str, Any]) -> None:
        pass
