"""A trained model as an agent: loading, the policy, and the ``sb3:PATH`` factory."""

from __future__ import annotations

import io
import json
import os
import pickle
from typing import Any, Dict, List, Optional

import gymnasium as gym
import numpy as np

from pmet import _core
from pmet.agents import SB3Policy
from pmet.agents.base import push_length
from pmet.envs.args import REWARD_VERSION
from pmet.errors import InvalidArgumentError
from pmet.learn.algos import algo_class, require_sb3
from pmet.learn.envs import OBS_SCALE, goal_obs_from_vector, obs_scale, relative_features, scale_vector

MOVED_MODULES = {"pmet.rl_her": "pmet.learn.her"}
"""Where the modules that saved artifacts name now live: a HER run saved before the move names
its buffer class ``pmet.rl_her.PenaltyHerReplayBuffer``, in its ``model.zip`` (which the
loaders here override with ``custom_objects``) and in its ``replay_buffer.pkl``
(:func:`load_replay_buffer` reads it through this map). ``pmet.rl_her`` itself is gone."""


class _MovedUnpickler(pickle.Unpickler):
    """An unpickler that finds the classes of :data:`MOVED_MODULES` at their new paths."""

    def find_class(self, module: str, name: str) -> Any:
        return super().find_class(MOVED_MODULES.get(module, module), name)


def load_replay_buffer(model, path: str, truncate_last_traj: bool = False) -> None:
    """``model.load_replay_buffer(path)``, also for a buffer saved under a module path of
    :data:`MOVED_MODULES`: that one is read with the map and handed to SB3 as it is now."""
    try:
        model.load_replay_buffer(path, truncate_last_traj=truncate_last_traj)
    except ModuleNotFoundError as e:
        if e.name not in MOVED_MODULES:
            raise
        with open(path, "rb") as f:
            buffer = _MovedUnpickler(f).load()
        data = io.BytesIO(pickle.dumps(buffer, protocol=pickle.HIGHEST_PROTOCOL))
        model.load_replay_buffer(data, truncate_last_traj=truncate_last_traj)


_MODELS: Dict[Any, Any] = {}
"""Loaded models by file version, so that an evaluation loads a model once, not per trial."""


def model_paths(path: str):
    if os.path.isdir(path):
        d, z = path, os.path.join(path, "model.zip")
    else:
        z = path if path.endswith(".zip") else path + ".zip"
        d = os.path.dirname(z) or "."
    if not os.path.exists(z):
        raise InvalidArgumentError(f"invalid argument `agent` = 'sb3:{path}': no model at {z}")
    return z, os.path.join(d, "meta.json")


def write_meta(out: str, meta: Dict[str, Any]) -> None:
    """Write a run's ``meta.json`` into the directory ``out`` (indented, newline-terminated):
    what ``sb3:`` loads a model by and its card's source."""
    with open(os.path.join(out, "meta.json"), "w") as f:
        json.dump(meta, f, indent=1)
        f.write("\n")


def normalization_path(zip_path: str) -> str:
    """Where the observation statistics of ``model.zip`` (``model-<c>.zip``) are kept:
    ``obs_normalization.json`` (``obs_normalization-<c>.json``) beside it."""
    d, name = os.path.split(zip_path)
    stem = os.path.splitext(name)[0]
    suffix = stem[len("model") :] if stem.startswith("model") else f"-{stem}"
    return os.path.join(d, f"obs_normalization{suffix}.json")


def normalization_doc(venv) -> Optional[Dict[str, Any]]:
    """The running statistics of a ``VecNormalize`` (None for any other env) as plain numbers:
    the observations' mean and variance, their clip and epsilon (what inference applies), the
    returns' variance and the counts (what a continued run starts from)."""
    if not hasattr(venv, "obs_rms") or not hasattr(venv, "ret_rms"):
        return None
    return {
        "obs_mean": venv.obs_rms.mean.tolist(),
        "obs_var": venv.obs_rms.var.tolist(),
        "obs_count": float(venv.obs_rms.count),
        "ret_mean": float(np.asarray(venv.ret_rms.mean)),
        "ret_var": float(np.asarray(venv.ret_rms.var)),
        "ret_count": float(venv.ret_rms.count),
        "clip_obs": float(venv.clip_obs),
        "epsilon": float(venv.epsilon),
    }


def set_normalization(venv, doc: Optional[Dict[str, Any]]) -> None:
    """Put the statistics of :func:`normalization_doc` into a ``VecNormalize`` (nothing if
    ``doc`` or the env has none)."""
    if doc is None or not hasattr(venv, "obs_rms"):
        return
    venv.obs_rms.mean = np.asarray(doc["obs_mean"], np.float64)
    venv.obs_rms.var = np.asarray(doc["obs_var"], np.float64)
    venv.obs_rms.count = float(doc["obs_count"])
    venv.ret_rms.mean = np.float64(doc["ret_mean"])
    venv.ret_rms.var = np.float64(doc["ret_var"])
    venv.ret_rms.count = float(doc["ret_count"])


def write_normalization(venv, zip_path: str) -> None:
    """Write the statistics of ``venv`` (a ``VecNormalize``) beside ``zip_path``, as JSON: the
    model's inference needs them, and JSON loads without running anything."""
    doc = normalization_doc(venv)
    if doc is not None:
        with open(normalization_path(zip_path), "w") as f:
            json.dump(doc, f)


def load_normalization(venv, zip_path: str) -> Optional[Dict[str, Any]]:
    """The statistics kept beside ``zip_path`` (None if there are none), put into ``venv`` if
    it normalizes."""
    p = normalization_path(zip_path)
    if not os.path.exists(p):
        return None
    with open(p) as f:
        doc = json.load(f)
    if venv is not None:
        set_normalization(venv, doc)
    return doc


def check_model_path(path: str) -> None:
    """Raise :class:`~pmet.errors.InvalidArgumentError` unless ``path`` (a training directory,
    its ``model.zip`` or a checkpoint ``model-<c>.zip``) holds a model; needs neither torch nor
    SB3."""
    model_paths(path)


def load_model(path: str):
    """Load a trained model (once per file version); the algorithm comes from ``meta.json``, or,
    without one, PPO then SAC is tried.

    Args:
        path: a training directory, its ``model.zip``, or a checkpoint ``model-<c>.zip`` beside
            the run's ``meta.json``.

    Returns:
        model: the SB3 model, on the CPU (a HER model without its replay buffer).
        meta: its ``meta.json`` (without one: the ``algo`` and ``obs_mode`` found).

    Raises:
        ImportError: without the ``rl`` extra, saying how to install it.
    """
    sb3 = require_sb3()
    from stable_baselines3.common.buffers import DictReplayBuffer

    z, m = model_paths(path)
    key = (os.path.abspath(z), os.path.getmtime(z))
    if key in _MODELS:
        return _MODELS[key]
    meta = json.load(open(m)) if os.path.exists(m) else {}
    algo = meta.get("algo")
    # HER needs an env to build its buffer; inference needs no buffer at all
    her_objects = {"replay_buffer_class": DictReplayBuffer, "replay_buffer_kwargs": {}, "buffer_size": 1}
    if algo in ("sac-her", "tqc-her"):
        model = algo_class(algo).load(z, device="cpu", custom_objects=her_objects)
    elif algo in ("ppo", "bc", "dagger"):  # bc, dagger: a PPO policy fitted to a teacher's actions (pmet.learn.bc,
        # pmet.learn.dagger)
        model = sb3.PPO.load(z, device="cpu")
    else:
        try:
            model = sb3.PPO.load(z, device="cpu")
        except Exception:
            model = sb3.SAC.load(z, device="cpu", custom_objects=her_objects)
    if not meta:
        meta = {
            "algo": "ppo" if isinstance(model, sb3.PPO) else "sac-her",
            "obs_mode": "goal" if isinstance(model.observation_space, gym.spaces.Dict) else "vector",
        }
    _MODELS[key] = (model, meta)
    return model, meta


class _PushRecorder:
    """What :class:`PushHistory` and :class:`PushEvidence` share: each of the agent's pushes as
    its action and the pose change of C it produced, from the observation before the push and
    the one after it (the change in C at the start pose: x, y in m, θ in rad)."""

    def __init__(self):
        self._pending: Optional[tuple] = None

    def before(self, obs: Any, action: Any) -> None:
        """Note the observation a push starts from and the action that makes it."""
        o = np.asarray(obs["observation"] if isinstance(obs, dict) else obs, np.float32)
        self._pending = (o[:4].astype(np.float64), np.asarray(action, np.float32).astype(np.float64).ravel())

    def after(self, obs: Any) -> None:
        """Record the push just made, from the observation that follows it."""
        if self._pending is None:
            return
        (x0, y0, c0, s0), action = self._pending
        o = np.asarray(obs["observation"] if isinstance(obs, dict) else obs, np.float32)
        x1, y1, c1, s1 = o[:4].astype(np.float64)
        dx, dy = x1 - x0, y1 - y0
        change = [c0 * dx + s0 * dy, -s0 * dx + c0 * dy, np.arctan2(s1 * c0 - c1 * s0, c1 * c0 + s1 * s0)]
        self._pending = None
        self._record(action, np.asarray(change))

    def _record(self, action: np.ndarray, change: np.ndarray) -> None:  # pragma: no cover (each defines it)
        raise NotImplementedError


class PushHistory(_PushRecorder):
    """The env's ``history`` observation rebuilt by an agent from what it sees: the pose of C in
    the observation before each of its pushes and after it, and its own action, newest first
    (``pmet_env::task::history``; equal to the env's items to float32 rounding, as
    ``tests/test_history.py`` checks).

    Args:
        capacity: the slots (the training env's ``history``).
        push_angles: the angled action (``PMETPushAngles-v0``): a slot holds its three
            components, one number wider than ``_core.HISTORY_WIDTH``. Default false.
    """

    def __init__(self, capacity: int, push_angles: bool = False):
        super().__init__()
        self.capacity = int(capacity)
        self.width = _core.HISTORY_WIDTH + int(bool(push_angles))
        self.size = self.capacity * self.width
        self._slots: List[np.ndarray] = []

    def clear(self) -> None:
        """Forget every push (a new trial)."""
        self._slots, self._pending = [], None

    def _record(self, action: np.ndarray, change: np.ndarray) -> None:
        if not self.capacity:
            return
        self._slots.insert(0, np.concatenate([action, change, [1.0]]))
        del self._slots[self.capacity :]

    def observation(self) -> np.ndarray:
        """The history items, ``capacity × width`` float32, empty slots zero."""
        out = np.zeros(self.size, np.float32)
        for k, slot in enumerate(self._slots):
            out[k * self.width : (k + 1) * self.width] = slot
        return out


EVIDENCE_PRIOR_LENGTH = 0.005
"""m: the push length of no evidence that :class:`PushEvidence` adds to a place's total, so that
a place first pushed for 5 mm is half believed (its response halfway from 0 to the measured one,
its evidence 0.5). About two of the map's first pushes (``MapConfig``'s 2–3 mm)."""


EVIDENCE_RADIUS = 0.05
"""m: the lever that turns :class:`PushEvidence`'s turn per metre into a number of the order of
its translations per metre (the suite's objects are about 10 cm across)."""


class PushEvidence(_PushRecorder):
    """What the whole trial's pushes say about the object's response at each place of its
    outline: the statistics of the manipulation map, for a network. Why: the map adapts within
    a trial because every push updates its estimate of the pose change that a push at that place
    makes (paper eqs. 6–7); a policy of the current observation only, or of a window of the last
    pushes, cannot. This keeps every push of the trial (across its iterations: the same object
    on the same table) and regresses their pose changes on the outline.

    At the outline positions ``u_j = j / points`` (the places of the ``shape_points`` outline,
    from C's start), with a circular Gaussian kernel ``k`` of one spacing (σ = 1 / points) over
    the push's position ``u_i = (a₀ + 1) / 2`` and its length ``ℓ_i`` (m, from ``a₁`` as the env
    decodes it):

    - the response per metre of push, ``q_j = Σ k Δ_i / (Σ k ℓ_i + ℓ₀)``, Δ the pose change in C
      at the push's start (x, y in m; θ in rad, times :data:`EVIDENCE_RADIUS`), and
    - the evidence ``e_j = Σ k ℓ_i / (Σ k ℓ_i + ℓ₀)`` in [0, 1), ℓ₀ = :data:`EVIDENCE_PRIOR_LENGTH`:
      the weighted least-squares fit of ``Δ ≈ q ℓ`` shrunk to 0 where little was pushed.

    Args:
        points: the places (0: none); ``4 × points`` numbers, ``[q_x, q_y, q_θ, e]`` per place.
    """

    def __init__(self, points: int):
        super().__init__()
        self.points = int(points)
        self.size = 4 * self.points
        self._pushes: List[np.ndarray] = []

    def clear(self) -> None:
        """Forget every push (a new trial)."""
        self._pushes, self._pending = [], None

    def _record(self, action: np.ndarray, change: np.ndarray) -> None:
        self._pushes.append(np.array([(float(action[0]) + 1.0) / 2.0, push_length(action[1]), *change]))

    def observation(self) -> np.ndarray:
        """The evidence, ``points × 4`` float32 (all zero before the trial's first push)."""
        if not self.points:
            return np.zeros(0, np.float32)
        if not self._pushes:
            return np.zeros(self.size, np.float32)
        p = np.stack(self._pushes)
        d = p[None, :, 0] - np.arange(self.points)[:, None] / self.points
        d -= np.round(d)  # around the outline: u and u ± 1 are one place
        k = np.exp(-0.5 * (d * self.points) ** 2)
        total = k @ p[:, 1] + EVIDENCE_PRIOR_LENGTH
        q = (k @ p[:, 2:5]) / total[:, None]
        q[:, 2] *= EVIDENCE_RADIUS
        return np.column_stack([q, 1.0 - EVIDENCE_PRIOR_LENGTH / total]).ravel().astype(np.float32)


class SB3Agent(SB3Policy):
    """A trained model of :mod:`pmet.learn` as a :class:`~pmet.agents.Policy`: the env's vector
    observation, scaled (and turned into the goal ``Dict`` for a goal-mode model), deterministic
    actions. Works in a vector- or goal-mode env. A model trained with ``privileged=True`` is a
    privileged agent: it gets its ground-truth observations (the true pose of C) from the
    evaluation's ``truth`` argument and the trial's frame, so that it runs in the same env as
    every other agent, and it is ranked apart. A model trained with ``shape_points`` = n gets
    its outline points from the trial's ``info["model"]`` (:meth:`TrialModel.shape_points`),
    for the same reason; one trained with ``history`` = k rebuilds the trial's last k pushes
    from its own actions and the observations before and after each (:class:`PushHistory`),
    and one trained with ``evidence`` = m keeps the whole trial's pushes as the response at m
    places of the outline (:class:`PushEvidence`, after the scaled observation, before the
    features). One trained with ``push_angles`` acts with three components and needs
    ``PMETPushAngles-v0`` (``pmet eval --push-angles``)."""

    def __init__(
        self,
        model,
        obs_mode: str,
        deterministic: bool = True,
        privileged: bool = False,
        shape_points: int = 0,
        normalization: Optional[Dict[str, Any]] = None,
        features: bool = False,
        history: int = 0,
        push_angles: bool = False,
        evidence: int = 0,
    ):
        super().__init__(model, deterministic)
        if int(evidence) and (obs_mode == "goal" or push_angles):
            raise InvalidArgumentError(
                f"invalid argument `evidence` = {evidence!r}: it is built for the vector observation and the "
                f"two-component action, not obs_mode={obs_mode!r} with push_angles={bool(push_angles)}"
            )
        self.obs_mode, self.privileged, self.shape_points = obs_mode, privileged, int(shape_points)
        self.push_angles = bool(push_angles)
        self.history = PushHistory(int(history), self.push_angles)
        self.evidence = PushEvidence(int(evidence))
        n = len(OBS_SCALE) + (4 if privileged else 0) + 2 * self.shape_points + self.history.size
        self.scale = obs_scale(n, privileged, int(history), self.push_angles)
        self.features = bool(features)
        self.norm = None
        if normalization is not None:  # VecNormalize's observation statistics, frozen
            n = normalization
            self.norm = (
                np.asarray(n["obs_mean"], np.float64),
                np.sqrt(np.asarray(n["obs_var"], np.float64) + n["epsilon"]),
                float(n["clip_obs"]),
            )
        self._frame = np.zeros(3)
        self._shape = np.zeros(2 * self.shape_points, np.float32)

    def reset_trial(self, info: Dict[str, Any], truth: Optional[Dict[str, Any]] = None) -> None:
        self._frame = np.asarray(info["model"].frame, dtype=float)
        self.history.clear()
        self.evidence.clear()
        if self.shape_points:  # the trial's outline, as the training env's shape_points gave it
            self._shape = info["model"].shape_points(self.shape_points).ravel().astype(np.float32)

    def inputs(self, obs: Any, truth: Optional[Dict[str, Any]] = None):
        """The model's input for ``obs``, before the frozen normalization: the scaled vector (or
        goal ``Dict``) with the privileged items, the outline, the history and the features the
        model was trained with. ``truth``: a privileged model's ground truth."""
        o = np.asarray(obs["observation"] if isinstance(obs, dict) else obs, np.float32)[: len(OBS_SCALE)]
        if self.privileged:
            if truth is None:
                raise InvalidArgumentError(
                    "this model was trained with privileged=True: it needs the ground truth, which only a "
                    "privileged evaluation hands it (pmet.evaluate does, for sb3:PATH)"
                )
            x, y, th = truth["true_pose"]  # privileged: ground truth by design
            fx, fy, fth = self._frame
            c, s = np.cos(th), np.sin(th)
            o = np.concatenate(
                [
                    o,
                    np.array(
                        [x + c * fx - s * fy, y + s * fx + c * fy, np.cos(th + fth), np.sin(th + fth)], np.float32
                    ),
                ]
            )
        if self.shape_points:
            o = np.concatenate([o, self._shape])
        if self.history.capacity:
            o = np.concatenate([o, self.history.observation()])
        x = goal_obs_from_vector(o, self.scale) if self.obs_mode == "goal" else scale_vector(o, self.scale)
        if self.evidence.points:
            x = np.concatenate([x, self.evidence.observation()])
        if self.features:
            x = relative_features(x)
        return x

    def action_for(self, x: Any):
        """The model's action for the input ``x`` of :meth:`inputs` (normalized here)."""
        if self.norm is not None:
            mean, std, clip = self.norm
            x = np.clip((x - mean) / std, -clip, clip).astype(np.float32)
        action, _ = self.model.predict(x, deterministic=self.deterministic)
        return action

    def act(self, obs: Any, info: Dict[str, Any], truth: Optional[Dict[str, Any]] = None):
        action = self.action_for(self.inputs(obs, truth))
        self.note_push(obs, action)
        return action

    def note_push(self, obs: Any, action: Any) -> None:
        """Note the push ``action`` about to be made from ``obs`` (its history and evidence
        record it when :meth:`observe` gives the observation after it)."""
        self.history.before(obs, action)
        self.evidence.before(obs, action)

    def observe(
        self, obs: Any, reward: float, terminated: bool, info: Dict[str, Any], truth: Optional[Dict[str, Any]] = None
    ) -> None:
        self.history.after(obs)
        self.evidence.after(obs)


def load_agent(path: str, env=None) -> SB3Agent:
    """A trained model as a policy (``pmet eval --agent sb3:PATH``).

    Args:
        path: a training directory (or a model file, as :func:`load_model` takes).
        env: None, or an env or :class:`~pmet.agents.AgentContext` to check: it must have the
            action mode the model needs.

    Returns:
        The :class:`SB3Agent`, with ``trained_trial_seeds``.

    Raises:
        InvalidArgumentError: a model of another reward version, or an env of another action
            mode.
    """
    model, meta = load_model(path)
    # behaviour cloning and DAgger learn from a teacher's actions, under no reward (their meta says None)
    version = meta.get("reward_version", 1) if meta.get("algo") not in ("bc", "dagger") else REWARD_VERSION
    if version != REWARD_VERSION:
        raise InvalidArgumentError(
            f"invalid argument `agent` = 'sb3:{path}': the model was trained under reward version {version}, and "
            f"this pmet's env has reward version {REWARD_VERSION}; retrain it (docs/learners.md)"
        )
    kwargs = meta.get("env_kwargs", {})
    angles = bool(kwargs.get("push_angles", False))
    if env is not None:
        mode = getattr(env, "action_mode", None) or env.unwrapped.action_mode
        if mode != meta.get("action_mode", "continuous"):
            raise InvalidArgumentError(
                f"the model at {path!r} needs action_mode='continuous', the env has action_mode={mode!r}"
            )
        space = getattr(env, "action_space", None)
        width = None if space is None else int(np.prod(space.shape))
        if width is not None and width != 2 + int(angles):
            need, has = ("PMETPushAngles-v0", "PMETPush-v0") if angles else ("PMETPush-v0", "PMETPushAngles-v0")
            raise InvalidArgumentError(
                f"invalid argument `agent` = 'sb3:{path}': the model was trained with push_angles={angles} and acts "
                f"in {need}, but the env is {has} (an action of {width} components)"
                + ("; evaluate it with --push-angles" if angles else "; evaluate it without --push-angles")
            )
    agent = SB3Agent(
        model,
        meta.get("obs_mode", "vector"),
        privileged=bool(meta.get("privileged", False)),
        shape_points=int(kwargs.get("shape_points", 0)),
        normalization=load_normalization(None, model_paths(path)[0]),
        features=bool(meta.get("features", False)),
        history=int(kwargs.get("history", 0)),
        push_angles=angles,
        evidence=int(meta.get("evidence", 0)),
    )
    agent.trained_trial_seeds = model_trial_seeds(meta)
    return agent


def _model_meta(path: str) -> Dict[str, Any]:
    _, m = model_paths(path)
    if not os.path.exists(m):
        return {}
    try:
        with open(m) as f:
            return json.load(f)
    except (OSError, ValueError) as e:
        raise InvalidArgumentError(f"invalid argument `agent` = 'sb3:{path}': cannot read {m}: {e}") from None


def sb3_factory(path: str):
    """The ``sb3:PATH`` agent factory (the model is loaded once per path, here).

    Args:
        path: a training directory.

    Returns:
        A factory ``(ctx) -> SB3Agent``: privileged if the model was trained with
        ``privileged=True``, declaring the trial seeds its training envs started from
        (``trained_trial_seeds``).

    Raises:
        ImportError: without the ``rl`` extra, saying how to install it.
        InvalidArgumentError: an unreadable ``meta.json``, or a model of another reward version.
    """
    require_sb3()
    meta = _model_meta(path)
    load_agent(path)  # loaded (and its reward version checked) once: a sealed agent's children share it

    def make(ctx):
        return load_agent(path, ctx)

    if meta.get("privileged"):
        make.privileged = True
    make.trained_trial_seeds = model_trial_seeds(meta)
    make.action_components = 2 + int(bool(meta.get("env_kwargs", {}).get("push_angles", False)))
    return make


def model_trial_seeds(meta: Dict[str, Any]) -> frozenset:
    """The trial seeds a model learned from.

    Args:
        meta: the model's ``meta.json``.

    Returns:
        Its ``trained_trial_seeds``, or for a model that did not record them, its training envs'
        first seeds (``train_env_seed`` + i) or a behaviour clone's dataset trials.
    """
    seeds = meta.get("trained_trial_seeds")
    if seeds is None and "train_env_seed" in meta:
        seeds = [int(meta["train_env_seed"]) + i for i in range(int(meta.get("num_envs", 1)))]
    if seeds is None:
        seeds = meta.get("dataset_trial_seeds")
    return frozenset(int(x) for x in seeds or ())


def sb3_agent(path: str, ctx) -> SB3Agent:
    """One trial's policy of the ``sb3:PATH`` agent (see :func:`sb3_factory`).

    Args:
        path: a training directory.
        ctx: the trial's :class:`~pmet.agents.AgentContext`.

    Returns:
        The :class:`SB3Agent`.
    """
    return sb3_factory(path)(ctx)
