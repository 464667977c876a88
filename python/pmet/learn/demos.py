"""Demonstrations for a HER learner: the teacher's pushes on training trials, in the learner's
goal observation, which :class:`pmet.learn.tqcfd.DemoTQC` clones while it learns (Nair et al.,
"Overcoming Exploration in Reinforcement Learning with Demonstrations", ICRA 2018: a
behaviour-cloning term on the demonstrations, applied only where the critic rates the
demonstrated action above the actor's, the *Q filter*).

The demonstrations are collected as DAgger's round 0 is (:func:`pmet.learn.dagger.collect`,
β = 1): the teacher reads only the evaluation's public info, on trials of the training split
under harness seed :data:`DEMO_SEED` + the learner's seed, which no evaluation uses. Their pushes
count towards the learner's budget. This module imports no SB3; :func:`collect_demonstrations`
runs the teacher in the harness.
"""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass
from typing import Any, Dict

import numpy as np

from pmet.errors import InvalidArgumentError
from pmet.learn.envs import FEATURES, OBS_SCALE

DEMO_SEED = 4900
"""The harness seed of the demonstration trials of learner seed s: ``DEMO_SEED + s`` (DAgger's
rounds use 4000–4399; evaluations 0–1003)."""


@dataclass(frozen=True)
class DemoSettings:
    """How a HER learner learns from demonstrations (``pmet train-curriculum --demos``).

    Attributes:
        trials: the teacher's trials of the training split (10 iterations each); default 400,
            DAgger's round 0, about 17 000 pushes of the default teacher.
        teacher: the agent that pushes (an ``--agent``); default DAgger's teacher, the forward
            model with the lookahead.
        bc_weight: the weight λ of the cloning term against the actor's own loss, both stepped by
            the actor's optimizer (dimensionless); default 1.0 (chosen on validation against 10).
        q_filter: clone only where the critic rates the teacher's action above the actor's
            (Nair et al., to let the learner improve on the teacher); default False. Here the
            demonstrations are not in the critic's buffer, so it rates their actions by
            extrapolation: on validation the filtered learner never reached 1 mm, where without
            the filter it always did (docs/suite-agents.md).
    """

    trials: int = 400
    teacher: str = "map_config:models/prior-forward-lookahead-suite.json"
    bc_weight: float = 1.0
    q_filter: bool = False

    def __post_init__(self):
        if int(self.trials) < 1:
            raise InvalidArgumentError(f"invalid argument `demos` = {self.trials!r}: at least 1 trial")
        if not (np.isfinite(self.bc_weight) and self.bc_weight > 0):
            raise InvalidArgumentError(f"invalid argument `bc_weight` = {self.bc_weight!r}: a positive number")

    def doc(self) -> Dict[str, Any]:
        return asdict(self)


def goal_demonstrations(xs: np.ndarray, shape_points: int) -> Dict[str, np.ndarray]:
    """The goal observations of DAgger's vector inputs ``xs`` (no history, no evidence, the
    features last): ``observation`` is the scaled vector with the outline, and the goals are its
    first two poses, as :func:`pmet.learn.envs.goal_obs_from_vector` builds them (their scale is
    the vector's)."""
    n = len(OBS_SCALE) + 2 * int(shape_points)
    xs = np.asarray(xs, np.float32)
    if xs.ndim != 2 or xs.shape[1] != n + FEATURES:
        raise InvalidArgumentError(f"invalid argument `xs`: shape {xs.shape}, expected (N, {n + FEATURES})")
    o = np.ascontiguousarray(xs[:, :n])
    return {"observation": o, "achieved_goal": o[:, 0:4].copy(), "desired_goal": o[:, 4:8].copy()}


@dataclass(frozen=True)
class Demonstrations:
    """A teacher's pushes for :func:`pmet.learn.training.train_stages` (``demos``).

    Attributes:
        obs: the goal observations before each push (``observation``, ``achieved_goal``,
            ``desired_goal``, scaled as the env scales them), N rows each.
        actions: the teacher's pushes, (N, 2), in the env's action space.
        record: what a run's ``meta.json`` keeps of them: the :class:`DemoSettings`, the
            scenario, the harness seed, ``pushes`` (N), ``shape_points``, the trial seeds, the
            teacher's score on them and the collection's wall time (s).
    """

    obs: Dict[str, np.ndarray]
    actions: np.ndarray
    record: Dict[str, Any]


def collect_demonstrations(
    settings: DemoSettings, scenario: str, seed: int, shape_points: int, workers: int = 1
) -> Demonstrations:
    """The teacher's ``settings.trials`` trials of ``scenario`` under harness seed
    ``DEMO_SEED + seed`` (``seed``: the learner's), with ``shape_points`` outline points in the
    observations, each trial in its own process of ``workers`` (the same for any ``workers``)."""
    from pmet.learn.dagger import collect, summarize

    hseed = DEMO_SEED + int(seed)
    t0 = time.perf_counter()
    xs, ys, its, _, trial_seeds = collect(
        settings.teacher, None, scenario, hseed, range(int(settings.trials)), 1.0, (shape_points, 0, 0), workers
    )
    record = {
        **settings.doc(),
        "scenario": scenario,
        "harness_seed": hseed,
        "pushes": int(len(ys)),
        "shape_points": int(shape_points),
        "trial_seeds": [int(s) for s in trial_seeds],
        "teacher_score": summarize(its),
        "wall_time_s": round(time.perf_counter() - t0, 1),
    }
    return Demonstrations(goal_demonstrations(xs, shape_points), np.asarray(ys, np.float32), record)
