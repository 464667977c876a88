"""Agents for ``PMETPush-v0`` and the small protocol they share.

- :class:`ManipulationMap`: the paper's manipulation map (eqs. 5–7) and greedy planner, in Rust.
- :class:`ManipulationMapAgent`: the reference policy; learns across the iterations of a trial.
  With ``lookahead`` it plans several pushes ahead (``manipulation_map_lookahead``), with
  ``prior`` it starts each trial from a map learned on other trials (:mod:`pmet.agents.prior`).
- :class:`RandomAgent`: uniformly random pushes.
- :mod:`pmet.agents.registry`: every agent name (``--agent``) as a spec, parsed once.

A :class:`Policy` has ``reset_trial(info)`` (called with the info of a trial's first reset, which
carries ``info["model"]``), ``act(obs, info) -> action`` and ``observe(obs, reward, terminated,
info)`` (called after each step). Agents only use what the env observes: the estimated pose of
the model frame, the goal and the acquired model — never ground truth; an evaluation hands
them infos without it.

An agent factory takes one :class:`AgentContext` (the spaces, the action mode, the scenario's
name, the push budget and an agent seed) and returns a Policy. A factory or policy marked
:func:`privileged` is called with the ground truth as an extra, explicit ``truth`` argument and
is ranked apart; ``trained_trial_seeds`` on a factory or policy names the trial seeds it
learned from, which an evaluation then refuses to score it on; ``action_components`` (2, or 3
for ``PMETPushAngles-v0``) the action it acts with, which an evaluation in the other action
space refuses before any trial.
"""

from pmet.agents.base import (
    MAX_PUSH,
    MIN_PUSH,
    AgentContext,
    CallablePolicy,
    Policy,
    RandomAgent,
    SB3Policy,
    agent_seed,
    is_privileged,
    privileged,
)
from pmet.agents.map import ManipulationMap, ManipulationMapAgent
from pmet.agents.prior import MapPrior, OutlinePrior, ShapePrior, load_prior, prior_factory
from pmet.agents.registry import (
    AgentRef,
    AgentSpec,
    AgentSpecError,
    ResolvedAgent,
    agent_label,
    agent_names,
    load_entry_point,
    make_agent,
    parse_agent,
    register,
    registry,
    resolve_agent,
)

__all__ = [
    "Policy",
    "ManipulationMap",
    "ManipulationMapAgent",
    "RandomAgent",
    "CallablePolicy",
    "SB3Policy",
    "AgentContext",
    "agent_seed",
    "privileged",
    "is_privileged",
    "MIN_PUSH",
    "MAX_PUSH",
    "OutlinePrior",
    "MapPrior",
    "ShapePrior",
    "load_prior",
    "prior_factory",
    "AgentRef",
    "AgentSpec",
    "agent_names",
    "load_entry_point",
    "AgentSpecError",
    "ResolvedAgent",
    "agent_label",
    "make_agent",
    "parse_agent",
    "register",
    "registry",
    "resolve_agent",
]
