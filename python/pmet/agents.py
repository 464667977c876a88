"""Agents for ``PMETPush-v0`` and the small protocol they share.

- :class:`ManipulationMap`: the paper's manipulation map (eqs. 5–7) and greedy planner, in Rust.
- :class:`ManipulationMapAgent`: the reference policy; learns across the iterations of a trial.
  With ``lookahead`` it plans several pushes ahead (``manipulation_map_lookahead``), with
  ``prior`` it starts each trial from a map learned on other trials (:mod:`pmet.prior`).
- :class:`RandomAgent`: uniformly random pushes.

A :class:`Policy` has ``reset_trial(info)`` (called with the info of a trial's first reset, which
carries ``info["model"]``), ``act(obs, info) -> action`` and ``observe(obs, reward, terminated,
info)`` (called after each step). Agents only use what the env observes: the estimated pose of
the model frame, the goal and the acquired model — never ground truth; an evaluation hands
them infos without it.

An agent factory takes one :class:`AgentContext` (the spaces, the action mode, the scenario's
name, the push budget and an agent seed) and returns a Policy. A factory or policy marked
:func:`privileged` is called with the ground truth as an extra, explicit ``truth`` argument and
is ranked apart; ``trained_trial_seeds`` on a factory or policy names the trial seeds it
learned from, which an evaluation then refuses to score it on.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass
from typing import Any, Dict, Optional, Protocol, Sequence, runtime_checkable

import numpy as np

from pmet import _core
from pmet.sim import NOT_EXECUTED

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
]

MIN_PUSH: float = _core.MIN_PUSH
"""Shortest push, m (``pmet_env::task::MIN_PUSH``)."""
MAX_PUSH: float = _core.MAX_PUSH
"""Longest push, m (``pmet_env::task::MAX_PUSH``)."""


def agent_seed(trial_seed: int) -> int:
    """The agent seed of a trial: the first 63 bits of SHA-256 of ``pmet-agent-seed:<trial
    seed>``. One-way, so that an agent given it cannot recover the trial seed (and replay the
    trial's table in an env of its own); an agent's random draws come from it."""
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
    that see estimates only. For reference planners and learners given the true state."""
    obj.privileged = True
    return obj


def is_privileged(obj: Any) -> bool:
    """Whether ``obj`` (a factory or policy) is marked :func:`privileged`."""
    return getattr(obj, "privileged", False) is True


@runtime_checkable
class Policy(Protocol):
    def reset_trial(self, info: Dict[str, Any]) -> None: ...

    def act(self, obs: Any, info: Dict[str, Any]) -> Any: ...

    def observe(self, obs: Any, reward: float, terminated: bool, info: Dict[str, Any]) -> None: ...


class ManipulationMap:
    """The manipulation map of paper section IV: for every push point y_k (frame M) with inward
    normal u_k, q_k = [dx, dy, dθ], the pose change of M per metre of push in the object frame at
    the start of the push (0.01 rad/mm = 10 rad/m), and a weight w_k.

    Initialised to q_k = [u_x, u_y, N(0,1)·10 rad/m], w_k = 0.3. ``config`` overrides fields of
    the Rust ``MapConfig`` (``sigma`` = 0.010 m, ``sigmoid_center`` = 0.005 m, ``sigmoid_scale`` =
    0.001 m, ``initial_weight`` = 0.3, ``initial_rotation_sd`` = 10 rad/m, ``length_step`` =
    0.0005 m, ``min_max_length`` = 0.005 m, ``max_max_length`` = 0.030 m, ``full_length_weight`` =
    2.0: the weight at which the maximum candidate length reaches 30 mm)."""

    def __init__(
        self, push_points: Sequence[Sequence[float]], normals: Sequence[Sequence[float]], seed: int = 0, **config: Any
    ):
        pts = np.asarray(push_points, dtype=float).reshape(-1, 2).tolist()
        nrm = np.asarray(normals, dtype=float).reshape(-1, 2).tolist()
        self._m = _core.ManipulationMap(pts, nrm, int(seed), config)

    def update(self, k: int, length: float, delta: Sequence[float]) -> None:
        """Learn from a push at point ``k`` of measured travel ``length`` (m) that changed the pose
        of M by ``delta`` = (dx, dy, dθ) in the frame of M at the start of the push (eqs. 5–7)."""
        d = tuple(float(v) for v in delta)
        self._m.update(int(k), float(length), d)

    def adjustments(self, k: int, length: float) -> np.ndarray:
        """The adjustments a_i of eq. 5 for a push of ``length`` at point ``k``."""
        return self._m.adjustments(int(k), float(length))

    def best_push(
        self, pose: Sequence[float], goal: Sequence[float], control_points, exclude: Sequence[int] = ()
    ) -> tuple:
        """The greedy push (index, length m, predicted metric m²) from ``pose`` towards ``goal``
        (poses of M): every push point not in ``exclude``, lengths every 0.5 mm up to its
        maximum."""
        cp = np.asarray(control_points, dtype=float).reshape(-1, 2).tolist()
        return self._m.best_push(tuple(map(float, pose)), tuple(map(float, goal)), cp, [int(k) for k in exclude])

    def plan_lookahead(
        self,
        pose: Sequence[float],
        goal: Sequence[float],
        control_points,
        exclude: Sequence[int] = (),
        **config: Any,
    ) -> Dict[str, Any]:
        """The lookahead plan from ``pose`` towards ``goal`` (poses of M): a beam search over
        push sequences through the map's predictions (see :class:`ManipulationMapAgent`).
        ``config`` overrides fields of the Rust ``LookaheadConfig`` (``depth`` = 3 pushes,
        ``beam`` = 16 sequences, chosen on validation seeds by ``pmet benchmark-agents``, ``per_point`` = 2, ``arrive_rms`` = 0.0005 m, ``score`` = ``"path"``:
        the sum of the predicted errors after each push of a sequence, or ``"final"``: the error
        after it). Returns a dict:
        ``first`` (``index``, ``length`` m, ``metric`` m² after it: the push to make now),
        ``pushes`` (the planned sequence of (index, length)), ``metric`` (predicted sum of
        squared control-point distances after the sequence, m²) and ``arrives``."""
        cp = np.asarray(control_points, dtype=float).reshape(-1, 2).tolist()
        return self._m.plan_lookahead(
            tuple(map(float, pose)), tuple(map(float, goal)), cp, [int(k) for k in exclude], config
        )

    def set_entries(self, q, w) -> None:
        """Replace every entry with a prior: ``q`` (k, 3) per metre of push in frame M, ``w``
        (k,) positive weights."""
        q = np.asarray(q, dtype=float).reshape(-1, 3).tolist()
        self._m.set_entries(q, np.asarray(w, dtype=float).reshape(-1).tolist())

    def predict(self, pose: Sequence[float], k: int, length: float) -> np.ndarray:
        return np.array(self._m.predict(tuple(map(float, pose)), int(k), float(length)))

    def max_length(self, k: int) -> float:
        return self._m.max_length(int(k))

    @property
    def q(self) -> np.ndarray:
        return self._read_only(self._m.q())

    @property
    def w(self) -> np.ndarray:
        return self._read_only(self._m.w())

    @property
    def push_points(self) -> np.ndarray:
        return self._read_only(self._m.push_points())

    @property
    def normals(self) -> np.ndarray:
        return self._read_only(self._m.normals())

    @staticmethod
    def _read_only(a: np.ndarray) -> np.ndarray:
        a.flags.writeable = False
        return a


def _relative_change(before: np.ndarray, after: np.ndarray) -> np.ndarray:
    c, s = np.cos(before[2]), np.sin(before[2])
    d = after[:2] - before[:2]
    return np.array([c * d[0] + s * d[1], -s * d[0] + c * d[1], after[2] - before[2]])


class ManipulationMapAgent:
    """The paper's reference policy for ``PMETPush-v0``: plan the greedy push with the map,
    execute it, learn from the estimated pose change. Works in both action modes; the map lives
    for a trial and keeps learning across its iterations. A push point whose push could not be
    executed (status ``out_of_workspace``, ``lineup_blocked`` or ``no_contact``) is left out of
    the planning until a push moves the object: the env does not re-localize after a push that
    simulated nothing, so the same estimate would plan the same push again.

    Beyond the paper (both off by default, which is the paper's agent):

    - ``lookahead``: a dict of ``LookaheadConfig`` fields (``{}`` for the defaults: 3 pushes
      ahead, a beam of 16). Each push is the first of the best planned sequence
      (:meth:`ManipulationMap.plan_lookahead`), replanned after every push.
    - ``prior``: a :class:`pmet.prior.MapPrior`; each trial's map starts from its q and weights
      at the trial's push points instead of the paper's translation along the normal."""

    def __init__(
        self,
        action_mode: str = "continuous",
        point_bins: Optional[int] = None,
        seed: int = 0,
        lookahead: Optional[Dict[str, Any]] = None,
        prior: Any = None,
        **config: Any,
    ):
        if action_mode not in ("continuous", "discrete"):
            from pmet.errors import InvalidArgumentError

            raise InvalidArgumentError(
                f"invalid argument `action_mode` = {action_mode!r}: must be continuous or discrete"
            )
        self.action_mode, self.point_bins, self.seed, self.config = action_mode, point_bins, seed, config
        self.lookahead = None if lookahead is None else dict(lookahead)
        self.prior = prior
        self.map: Optional[ManipulationMap] = None
        self._trials = 0

    @classmethod
    def for_context(
        cls, ctx: AgentContext, lookahead: Optional[Dict[str, Any]] = None, prior: Any = None, **config: Any
    ) -> "ManipulationMapAgent":
        """The agent for an evaluation's :class:`AgentContext` (its action mode and seed)."""
        return cls(ctx.action_mode, ctx.point_bins, ctx.seed, lookahead=lookahead, prior=prior, **config)

    @classmethod
    def for_env(
        cls, env, seed: int = 0, lookahead: Optional[Dict[str, Any]] = None, prior: Any = None, **config: Any
    ) -> "ManipulationMapAgent":
        """The agent for an env of one's own (its action mode), with ``seed``."""
        u = env.unwrapped
        bins = int(u.action_space.nvec[0]) if u.action_mode == "discrete" else None
        return cls(u.action_mode, bins, seed, lookahead=lookahead, prior=prior, **config)

    def reset_trial(self, info: Dict[str, Any]) -> None:
        model = info["model"]
        self.model = model
        self.control_points = model.control_points
        # the map's draws come from the agent's own stream (Purpose::Agent) of this seed
        self.map = ManipulationMap(
            model.push_points, model.push_normals, seed=(self.seed + 1_000_003 * self._trials) % 2**64, **self.config
        )
        if self.prior is not None:
            self.map.set_entries(*self.prior.entries_for(model))
        self._trials += 1
        self._infeasible: set = set()

    def act(self, obs: Any, info: Dict[str, Any]):
        pose, goal = info["estimated_pose"], info["goal"]
        n = len(self.map.push_points)
        if len(self._infeasible) >= n:
            self._infeasible.clear()
        if self.lookahead is None:
            k, length, _ = self.map.best_push(pose, goal, self.control_points, sorted(self._infeasible))
        else:
            first = self.map.plan_lookahead(
                pose, goal, self.control_points, sorted(self._infeasible), **self.lookahead
            )["first"]
            k, length = first["index"], first["length"]
        self._before, self._planned = np.array(pose), k
        if self.action_mode == "continuous":
            # the outline position of push point k, which the env maps back to k exactly
            a0 = self.model.action_for(k)
            a1 = (length - MIN_PUSH) / (MAX_PUSH - MIN_PUSH) * 2.0 - 1.0
            return np.clip(np.array([a0, a1], dtype=np.float32), -1.0, 1.0)
        b = self.model.bin_for(k, self.point_bins)
        # the length bins are MIN_PUSH apart, bin 0 at MIN_PUSH (pmet_env::task::decode)
        return np.array([b, int(round(length / MIN_PUSH)) - 1], dtype=np.int64)

    def observe(self, obs: Any, reward: float, terminated: bool, info: Dict[str, Any]) -> None:
        push = info.get("push")
        if not push:
            return
        # A push that moved nothing (line-up or end out of reach, line-up blocked, nothing met)
        # would be planned again from the same estimate: leave its point out until a push
        # moves the object. The planned point, which in discrete mode can differ from the one
        # its bin maps back to (the executed `index`), and the executed one.
        if push["status"] in NOT_EXECUTED:
            self._infeasible.update((int(self._planned), int(push["index"])))
            return
        self._infeasible.clear()
        if not push["contact_found"] or push["status"] != "ok" or push["measured_length"] <= 0:
            return
        delta = _relative_change(self._before, np.asarray(info["estimated_pose"]))
        self.map.update(push["index"], push["measured_length"], delta)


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
