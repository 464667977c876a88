"""DAgger (Ross, Gordon and Bagnell, 2011): a policy network that learns to push from a teacher
agent, on the states its own pushes lead to.

Each round plays trials of a training split. Every push, the teacher (by default the forward
model with the lookahead, the best agent of docs/suite-agents.md) says what it would do; the
pair (the student's input, the teacher's action) joins the dataset; the push made is the
teacher's with probability β, else the student's. After each round the student is fitted to
everything gathered so far. Round 0 (β = 1) is behaviour cloning; later rounds teach it to
recover from its own mistakes, which plain cloning never sees (docs/learners.md: a clone of the
map "does not recover" where it misses).

The student is the network of :mod:`pmet.learn`'s PPO (an MLP, tanh) on the vector
observation with the outline (``shape_points``), the trial's last pushes (``history``), the
whole trial's pushes as the response along the outline (``evidence``,
:class:`~pmet.learn.models.PushEvidence`) and :func:`~pmet.learn.envs.relative_features`, normalized by statistics frozen after round 0. It
is saved as an SB3 PPO model with its normalization, so ``pmet eval --agent sb3:DIR`` evaluates
it as any other learner. The teacher reads only what an agent may (the evaluation's public
info): it never sees ground truth, and neither does the student.
"""

from __future__ import annotations

import json
import os
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from typing import Any, Dict, List, Optional, Sequence, Tuple

import gymnasium as gym
import numpy as np

from pmet import _core
from pmet.errors import InvalidArgumentError
from pmet.learn.envs import FEATURES, ITERATIONS_PER_TRIAL, OBS_SCALE, history_scale
from pmet.learn.models import write_meta

DEFAULT_TEACHER = "map_config:models/prior-forward-lookahead-suite.json"
"""The teacher: the forward-model prior with the lookahead, the agent with the fewest pushes to
goal on ``suite:validation`` (docs/suite-agents.md)."""

DEFAULT_ROUNDS = "400:1,200:0.5,200:0.25,200:0"
"""The rounds, ``TRIALS:β`` each: 400 trials of the teacher alone, then 200 trials each with
β = 0.5, 0.25 and 0 (the student pushes; the teacher only labels)."""

DAGGER_NET = [256, 256]
"""The student's hidden layers (tanh): wider than PPO's 2 × 64, since it fits a planner's
choices over the outline rather than a reward."""

COLLECT_SEED = 4000
"""The harness seed of round 0's trials; round r uses ``COLLECT_SEED + 100 · seed + r``, so the
student's training trials are its own and are never an evaluation's (seeds 0–1003)."""


@dataclass(frozen=True)
class Round:
    """One DAgger round: ``trials`` trials of the training split, the teacher pushing with
    probability ``beta`` (1: the teacher alone; 0: the student alone, the teacher labels)."""

    trials: int
    beta: float


def parse_rounds(text: str) -> List[Round]:
    """``"400:1,200:0.5,..."`` as :class:`Round` s; the first must have β = 1 (there is no
    student before it)."""
    rounds = []
    for part in str(text).split(","):
        try:
            n, b = part.split(":")
            r = Round(int(n), float(b))
        except ValueError:
            raise InvalidArgumentError(
                f"invalid argument `rounds` = {text!r}: {part!r} is not TRIALS:BETA (e.g. 400:1,200:0.5)"
            ) from None
        if r.trials < 1 or not (0.0 <= r.beta <= 1.0):
            raise InvalidArgumentError(
                f"invalid argument `rounds` = {text!r}: {part!r} needs trials >= 1 and beta in [0, 1]"
            )
        rounds.append(r)
    if not rounds or rounds[0].beta != 1.0:
        raise InvalidArgumentError(f"invalid argument `rounds` = {text!r}: the first round's beta must be 1")
    return rounds


def input_size(shape_points: int, history: int, evidence: int = 0) -> int:
    """The student's input length: the 12 observation items, the outline, the history slots, the
    evidence places' 4 numbers each and the features."""
    return len(OBS_SCALE) + 2 * int(shape_points) + len(history_scale()) * int(history) + 4 * int(evidence) + FEATURES


class Mixer:
    """One trial's collecting policy: the teacher labels every push, the student's input is
    recorded with it, and the push made is the teacher's with probability ``beta``."""

    def __init__(self, teacher, student, beta: float, rng: np.random.Generator):
        self.teacher, self.student, self.beta, self.rng = teacher, student, float(beta), rng
        self.xs: List[np.ndarray] = []
        self.ys: List[np.ndarray] = []
        self.student_pushes = 0

    def reset_trial(self, info: Dict[str, Any]) -> None:
        self.teacher.reset_trial(info)
        self.student.reset_trial(info)

    def act(self, obs: Any, info: Dict[str, Any]):
        label = np.asarray(self.teacher.act(obs, info), np.float32)
        x = self.student.inputs(obs)
        self.xs.append(np.asarray(x, np.float32))
        self.ys.append(label)
        action = label
        if self.rng.random() >= self.beta:
            action = np.asarray(self.student.action_for(x), np.float32)
            self.student_pushes += 1
        self.student.note_push(obs, action)
        return action

    def observe(self, obs: Any, reward: float, terminated: bool, info: Dict[str, Any]) -> None:
        self.teacher.observe(obs, reward, terminated, info)
        self.student.observe(obs, reward, terminated, info)


_WORKER: Dict[str, Any] = {}


def _init_worker(teacher: str, student_dir: Optional[str], shape_points: int, history: int, evidence: int) -> None:
    """A collecting process: torch on one thread, the teacher resolved and the student (the
    model file ``student_dir``, None in round 0) loaded once."""
    from pmet.agents.registry import resolve_agent
    from pmet.learn.models import SB3Agent

    try:
        import torch

        torch.set_num_threads(1)
    except ImportError:  # pragma: no cover - the rl extra brings torch
        pass
    _WORKER["teacher"] = resolve_agent(teacher)
    model, norm = None, None
    if student_dir is not None:  # the last round's student (round 0 has none: its inputs only)
        from stable_baselines3 import PPO

        from pmet.learn.models import load_normalization

        model, norm = PPO.load(student_dir, device="cpu"), load_normalization(None, student_dir)
    _WORKER["student"] = lambda: SB3Agent(
        model,
        "vector",
        shape_points=shape_points,
        normalization=norm,
        features=True,
        history=history,
        evidence=evidence,
    )
    _WORKER["size"] = input_size(shape_points, history, evidence)


def _collect_trial(job: Tuple[str, int, int, float, int]):
    """One trial (``scenario``, harness ``seed``, trial ``t``, ``beta``, rng ``draw``): its
    inputs, labels, iteration records and the pushes the student made."""
    from pmet.agents.registry import make_agent
    from pmet.evaluation.runner import run_trial

    scenario, seed, t, beta, draw = job
    teacher, student = _WORKER["teacher"], _WORKER["student"]()
    box: Dict[str, Mixer] = {}

    def factory(ctx):
        box["m"] = Mixer(make_agent(teacher, ctx), student, beta, np.random.default_rng(draw))
        return box["m"]

    record, _ = run_trial(factory, scenario, ITERATIONS_PER_TRIAL, _core.DEFAULT_MAX_PUSHES, "continuous", t, seed)
    m = box["m"]
    xs = np.stack(m.xs) if m.xs else np.zeros((0, _WORKER["size"]), np.float32)
    ys = np.stack(m.ys) if m.ys else np.zeros((0, 2), np.float32)
    return xs, ys, record["iterations"], m.student_pushes, int(record["seed"])


def collect(
    teacher: str,
    student_dir: Optional[str],
    scenario: str,
    seed: int,
    trials: Sequence[int],
    beta: float,
    inputs: Tuple[int, int, int],
    workers: int = 1,
):
    """The trials ``trials`` of ``scenario`` under harness ``seed``, each in its own process of
    ``workers`` (results in trial order, the same for any ``workers``), the student seeing
    ``inputs`` = (shape points, history, evidence places). Returns the inputs, the labels, the
    iterations' records, the student's pushes and the trial seeds."""
    jobs = [(scenario, int(seed), int(t), float(beta), int(seed) * 1_000_003 + int(t)) for t in trials]
    init = (teacher, student_dir, *(int(n) for n in inputs))
    if workers <= 1:
        _init_worker(*init)
        out = [_collect_trial(j) for j in jobs]
    else:
        with ProcessPoolExecutor(workers, initializer=_init_worker, initargs=init) as ex:
            out = list(ex.map(_collect_trial, jobs, chunksize=4))
    xs = np.concatenate([o[0] for o in out])
    ys = np.concatenate([o[1] for o in out])
    its = [it for o in out for it in o[2]]
    return xs, ys, its, sum(o[3] for o in out), [o[4] for o in out]


def wrapped_loss(pred, target):
    """The fitting loss of a batch: the outline position ``a₀`` compared around the outline (its
    ±1 ends are the same point, so the difference is taken modulo 2), the length ``a₁`` as it is,
    each squared, plus the squared excess of the prediction beyond ±1 (where the env clips)."""
    import torch

    d0 = pred[:, 0] - target[:, 0]
    d0 = d0 - 2.0 * torch.round(d0 / 2.0)
    d1 = pred[:, 1:] - target[:, 1:]
    excess = torch.relu(pred.abs() - 1.0)
    return torch.mean(d0**2) + torch.mean(torch.sum(d1**2, dim=1)) + torch.mean(torch.sum(excess**2, dim=1))


@dataclass(frozen=True)
class Dropout:
    """Evidence dropout: in every minibatch each input's evidence columns ``start:stop`` are, with
    probability ``p``, replaced by the trial's start (no push yet: raw zeros), so that the student
    keeps the policy it would have without the evidence and learns the evidence as a correction."""

    start: int
    stop: int
    p: float


def evidence_columns(shape_points: int, history: int, evidence: int) -> Tuple[int, int]:
    """Where the evidence sits in the student's input (after the outline and the history, before
    the features; :meth:`~pmet.learn.models.SB3Agent.inputs`): ``(start, stop)``."""
    start = input_size(shape_points, history, 0) - FEATURES
    return start, start + 4 * int(evidence)


def fit(policy, x: np.ndarray, y: np.ndarray, norm, epochs: int, batch_size: int, lr: float, rng, dropout=None):
    """Fit ``policy``'s mean action to ``y`` on the normalized ``x`` (``norm`` = mean, std) by
    :func:`wrapped_loss`, ``epochs`` passes in minibatches drawn from ``rng`` (Adam), with the
    evidence dropout ``dropout`` (a :class:`Dropout`, or None). Returns the last epoch's mean loss."""
    import torch

    mean, std = norm
    xt = torch.as_tensor(np.clip((x - mean) / std, -10.0, 10.0).astype(np.float32))
    yt = torch.as_tensor(y.astype(np.float32))
    opt = torch.optim.Adam(policy.parameters(), lr=lr)
    n, last = len(xt), float("nan")
    if dropout is not None:  # the normalized trial start of the evidence columns
        lo, hi = dropout.start, dropout.stop
        start = torch.as_tensor(np.clip(-mean[lo:hi] / std[lo:hi], -10.0, 10.0).astype(np.float32))
    for _ in range(int(epochs)):
        order = torch.as_tensor(rng.permutation(n))
        total = 0.0
        for k in range(0, n, batch_size):
            b = order[k : k + batch_size]
            xb = xt[b]
            if dropout is not None:
                xb = xb.clone()
                xb[torch.as_tensor(rng.random(len(b)) < dropout.p), lo:hi] = start
            loss = wrapped_loss(policy.get_distribution(xb).distribution.mean, yt[b])
            opt.zero_grad()
            loss.backward()
            opt.step()
            total += loss.item() * len(b)
        last = total / n
    return last


def _student_model(d: int, seed: int, net: Sequence[int]):
    """A fresh PPO model whose policy is the student (its spaces: ``d`` inputs, the action)."""
    from stable_baselines3 import PPO

    class _Spaces(gym.Env):
        observation_space = gym.spaces.Box(-np.inf, np.inf, (d,), np.float32)
        action_space = gym.spaces.Box(-1.0, 1.0, (2,), np.float32)

    return PPO("MlpPolicy", _Spaces(), seed=seed, device="cpu", verbose=0, policy_kwargs=dict(net_arch=list(net)))


def _save(out: str, name: str, model, norm_doc: Dict[str, Any]) -> str:
    """Save the student as ``out/NAME.zip`` with its normalization beside it; returns the path."""
    from pmet.learn.models import normalization_path

    z = os.path.join(out, name + ".zip")
    model.save(z)
    with open(normalization_path(z), "w") as f:
        json.dump(norm_doc, f)
    return z


def summarize(its: Sequence[Dict[str, Any]]) -> Dict[str, Any]:
    """Pushes to goal and the 1 mm rate of a round's iterations (mixed pushes: not an evaluation)."""
    ptg = [float(i["pushes_to_goal"]) for i in its]
    ok = [bool(i["success"]) for i in its]
    return {"pushes_to_goal": round(float(np.mean(ptg)), 3), "success": round(float(np.mean(ok)), 4)}


def train_dagger(
    out: str,
    scenario: str = "suite:train",
    teacher: str = DEFAULT_TEACHER,
    rounds: str = DEFAULT_ROUNDS,
    shape_points: int = 16,
    history: int = 8,
    seed: int = 0,
    epochs: int = 40,
    batch_size: int = 256,
    learning_rate: float = 1e-3,
    net: Sequence[int] = tuple(DAGGER_NET),
    workers: int = 1,
    progress: bool = True,
    evidence: int = 0,
    evidence_dropout: float = 0.0,
) -> Dict[str, Any]:
    """Train a student by DAgger and write it to ``out``.

    Args:
        out: the run directory: ``model.zip`` (the last round's student, an SB3 PPO model),
            ``obs_normalization.json``, ``model-rR.zip`` for every round R, and ``meta.json``
            (the rounds, their pushes and losses, the trial seeds, versions, wall time).
        scenario: the training split (or scenario) of the trials; default ``suite:train``.
        teacher: the agent that labels every push (an ``--agent``); default :data:`DEFAULT_TEACHER`.
        rounds: ``TRIALS:β,...`` (:func:`parse_rounds`); default :data:`DEFAULT_ROUNDS`.
        shape_points: the outline points the student sees (the env's ``shape_points``); default 16.
        history: the trial's last pushes it sees (the env's ``history``); default 8, 0 for none.
        seed: the network's seed, the minibatches' and the rounds' harness seeds (from
            :data:`COLLECT_SEED`).
        epochs: passes over the whole dataset after each round; default 40.
        batch_size: inputs per gradient step; default 256.
        learning_rate: Adam's step size; default 1e-3.
        net: the hidden layers; default :data:`DAGGER_NET`.
        workers: processes collecting trials (the result is the same for any number).
        progress: print a line per round to stderr.
        evidence: the outline places where the student sees the whole trial's pushes as the
            response (:class:`~pmet.learn.models.PushEvidence`); default 0, none.
        evidence_dropout: the probability that a fitted input's evidence is the trial's start
            instead (:class:`Dropout`), in [0, 1); default 0, none. It needs ``evidence``.

    Returns:
        The metadata written to ``meta.json``.
    """
    from pmet.learn.algos import require_sb3

    require_sb3()
    plan = _check_args(teacher, rounds, shape_points, history, seed, epochs, batch_size, workers, evidence)
    dropout = check_dropout(evidence_dropout, shape_points, history, evidence)
    rng = _seeded(seed)
    os.makedirs(out, exist_ok=True)
    t0 = time.perf_counter()
    inputs = (shape_points, history, evidence)
    model = _student_model(input_size(*inputs), seed, net)
    xs, ys, log, trial_seeds, student_dir, norm = [], [], [], [], None, None
    start, fitting = 0, (epochs, batch_size, learning_rate)
    for r, rd in enumerate(plan):
        h = COLLECT_SEED + 100 * int(seed) + r
        trials = range(start, start + rd.trials)
        x, y, its, student_pushes, seeds = collect(teacher, student_dir, scenario, h, trials, rd.beta, inputs, workers)
        start += rd.trials
        trial_seeds += seeds
        xs.append(x)
        ys.append(y)
        if norm is None:  # frozen after round 0: later rounds' inputs are normalized as the first's
            norm, norm_doc = _normalization(x)
        loss = fit(model.policy, np.concatenate(xs), np.concatenate(ys), norm, *fitting, rng, dropout)
        student_dir = _save(out, f"model-r{r}", model, norm_doc)
        log.append(_row(r, rd, h, x, xs, student_pushes, loss, its, t0))
        if progress:
            print(f"dagger round {r}: {json.dumps(log[-1])}", file=sys.stderr)
    _save(out, "model", model, norm_doc)
    settings = dict(teacher=teacher, scenario=scenario, shape_points=shape_points, history=history, net=net)
    settings |= dict(evidence=evidence, evidence_dropout=evidence_dropout, seed=seed)
    settings |= dict(epochs=epochs, batch_size=batch_size, learning_rate=learning_rate)
    return _write_meta(out, log, trial_seeds, settings, time.perf_counter() - t0)


def _seeded(seed: int) -> np.random.Generator:
    """Seed torch (on one thread, so that the fit is the same on any machine) and SB3 with
    ``seed``; returns the run's minibatch generator."""
    import torch
    from stable_baselines3.common.utils import set_random_seed

    torch.set_num_threads(1)
    set_random_seed(seed)
    return np.random.default_rng(seed)


def _row(r: int, rd: Round, h: int, x, xs, student_pushes: int, loss: float, its, t0: float) -> Dict[str, Any]:
    """Round ``r``'s line of ``meta.json``: its plan, harness seed ``h``, pushes (``x``), dataset
    (``xs``), fitting loss, its trials' summary and the wall time since ``t0``."""
    row = {"round": r, "trials": rd.trials, "beta": rd.beta, "harness_seed": h, "pushes": int(len(x))}
    row |= {"student_pushes": int(student_pushes), "dataset": int(sum(len(a) for a in xs))}
    return row | {"loss": round(loss, 6), "collected": summarize(its), "wall_s": round(time.perf_counter() - t0, 1)}


def _check_args(teacher, rounds, shape_points, history, seed, epochs, batch_size, workers, evidence) -> List[Round]:
    """The rounds of :func:`train_dagger`, after checking every argument (the teacher resolved
    once, so that a bad one fails before any trial)."""
    from pmet.agents.registry import resolve_agent

    plan = parse_rounds(rounds)
    for name, v, low in (
        ("shape_points", shape_points, 0),
        ("history", history, 0),
        ("seed", seed, 0),
        ("epochs", epochs, 1),
        ("batch_size", batch_size, 1),
        ("workers", workers, 1),
        ("evidence", evidence, 0),
    ):
        if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < low:
            raise InvalidArgumentError(f"invalid argument `{name}` = {v!r}: must be an int >= {low}")
    resolve_agent(teacher)
    return plan


def check_dropout(p, shape_points: int, history: int, evidence: int) -> Optional[Dropout]:
    """The :class:`Dropout` of ``evidence_dropout`` = ``p`` (None for 0), after checking it."""
    if isinstance(p, bool) or not isinstance(p, (int, float, np.floating)) or not (0.0 <= float(p) < 1.0):
        raise InvalidArgumentError(f"invalid argument `evidence_dropout` = {p!r}: must be a number in [0, 1)")
    if float(p) == 0.0:
        return None
    if evidence < 1:
        raise InvalidArgumentError(
            f"invalid argument `evidence_dropout` = {p!r}: it drops the evidence, and `evidence` = {evidence!r}"
        )
    return Dropout(*evidence_columns(shape_points, history, evidence), float(p))


def _normalization(x: np.ndarray):
    """The frozen input normalization of round 0's inputs ``x``: (mean, std) and its JSON document
    (as ``obs_normalization.json`` holds a ``VecNormalize``'s, which :class:`SB3Agent` applies)."""
    mean, var = x.astype(np.float64).mean(axis=0), x.astype(np.float64).var(axis=0)
    doc = {"obs_mean": mean.tolist(), "obs_var": var.tolist(), "epsilon": 1e-8, "clip_obs": 10.0}
    return (mean, np.sqrt(var + 1e-8)), doc


def _write_meta(out: str, log, trial_seeds, st: Dict[str, Any], wall: float) -> Dict[str, Any]:
    """Write the run's ``meta.json`` (what ``sb3:`` loads the student by, and its model card's
    source) and return it."""
    from pmet.evaluation.provenance import command
    from pmet.learn.training import library_versions, machine_info

    meta = {
        "algo": "dagger",
        "command": command(),
        "reward_version": None,  # learnt from the teacher's actions, under no reward
        "teacher": st["teacher"],
        "scenario": st["scenario"],
        "rounds": log,
        "pushes_total": int(sum(row["pushes"] for row in log)),
        "trained_trial_seeds": trial_seeds,
        "env_kwargs": {"shape_points": int(st["shape_points"]), "history": int(st["history"]), "push_angles": False},
        "features": True,
        "evidence": int(st["evidence"]),
        "evidence_dropout": float(st["evidence_dropout"]),
        "obs_mode": "vector",
        "action_mode": "continuous",
        "privileged": False,
        "net_arch": list(st["net"]),
        "epochs": int(st["epochs"]),
        "batch_size": int(st["batch_size"]),
        "learning_rate": float(st["learning_rate"]),
        "seed": int(st["seed"]),
        "torch_threads": 1,
        "wall_time_s": round(wall, 1),
        "versions": library_versions(),
        "machine": machine_info(),
    }
    write_meta(out, meta)
    return meta
