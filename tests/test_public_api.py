"""What users rely on, pinned: ``gymnasium.make``'s arguments and the env's spec, pickling and
state, the top-level names, the shipped models, a results file written before, and the ``pmet``
command's subcommands and flags. A change here is a change of the public API: say it in the
CHANGELOG."""

import argparse
import copy
import json
import os
import pickle

import gymnasium as gym
import numpy as np
import pmet
import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))

ENV_ARGUMENTS = (
    "scenario",
    "action_mode",
    "obs_mode",
    "reward_mode",
    "privileged",
    "point_bins",
    "success_tolerance",
    "shape_points",
    "history",
    "push_angles",
    "trial_iterations",
    "max_pushes",
    "failure_penalty",
    "shaping_gamma",
    "num_tables",
)
"""``gymnasium.make("PMETPush-v0", ...)``'s task arguments, in order (besides ``render_mode``,
``width`` and ``height``)."""

ENV_DEFAULTS = dict(
    scenario="peanut",
    action_mode="continuous",
    obs_mode="vector",
    reward_mode="sparse",
    privileged=False,
    point_bins=None,
    success_tolerance=None,
    shape_points=0,
    history=0,
    push_angles=False,
    trial_iterations=None,
    max_pushes=50,
    failure_penalty=True,
    shaping_gamma=1.0,
    num_tables=None,
)

TOP_LEVEL = [
    "Sim",
    "PushResult",
    "ForceSummary",
    "scenarios",
    "load_scenario",
    "errors",
    "perception",
    "agents",
    "evaluate",
    "RemoteEnv",
    "__version__",
]

COMMANDS = {
    "eval": "--act-timeout --action-mode --agent --in-process --iterations --map-plot --max-pushes --output --plot "
    "--push-angles --quiet --ray --remote --sandbox --scenario --secret --seed --sign --tables --token --trials "
    "--workers",
    "compare": "--act-timeout --action-mode --in-process --iterations --max-pushes --push-angles --quiet --sandbox "
    "--scenario --secret --seed --sign --tables --trials <a> <b>",
    "compare-results": "--early --json --late --minus --seed <results>",
    "leaderboard": "--docs --out --trust <results>",
    "keygen": "--signing <path>",
    "verify": "--quiet --secret <file>",
    "sweep": "--act-timeout --action-mode --agents --in-process --iterations --max-pushes --out --push-angles --quiet "
    "--ray --sandbox --scenarios --secret --seeds --sign --trials --workers",
    "bench-sweep": "--agents --iterations --rounds --scenarios --seeds --tasks --trials",
    "collect": "--action-mode --agent --author --data-format --dataset --iterations --max-pushes --quiet "
    "--reference-trials --scenario --seed --trials",
    "train-bc": "--batch-size --dataset --epochs --learning-rate --out --quiet --seed --threads",
    "demo": "--output --pushes --scenario --seed",
    "bench": "--memory-steps --ratio-seeds --repeats --scenario --steps",
    "perception": "--poses --seeds",
    "serve": "--body-limit --clients --evaluate --host --idle-timeout --iterations --label --log --max-envs "
    "--max-pushes --out --port --push-angles --request-timeout --secret --seed --sign --tables --token --tokens-file "
    "--trials --truth-log --withhold-truth --workers",
    "bench-server": "--clients --seed --steps --url",
    "bench-sealed": "--agent --calls --iterations --repeats --scenario --trials",
    "train-prior": "--bandwidth --bandwidths --explore --hidden --iterations --kind --output --quiet --scenario "
    "--scenarios --seed --steps --trials --validation-scenarios --validation-trials --weights",
    "benchmark-agents": "--iterations --models --out --scenarios --seeds --trials --validation-seed",
    "train": "--checkpoints --history --hyperparams --init-from --num-envs --num-tables --out --privileged "
    "--push-angles --pushes --scenario --seed --shape-points --shaping-gamma --success-tolerance --threads <algo>",
    "train-curriculum": "--bc-weight --demos --history --num-envs --num-tables --out --push-angles --q-filter "
    "--scenario --seed --shape-points --stages --teacher --threads --workers <algo>",
    "train-dagger": "--batch-size --epochs --evidence --evidence-dropout --history --learning-rate --out --rounds "
    "--scenario --seed --shape-points --teacher --workers",
    "ship-model": "--checkpoint --name --out --results <run>",
    "bench-train": "--chunk --num-envs --pushes --scenario --seed --threads",
    "benchmark-learners": "--docs --eval-seed --her-algo --her-budgets --her-tolerance --iterations --num-envs --out "
    "--ppo-budgets --privileged-budgets --quiet --reuse-models --scenario --seed --seeds --threads --trained-only "
    "--trials",
    "benchmark-suite": "--agents --iterations --out --quiet --seed --splits --stats-tables --tables",
    "benchmark-suite-learners": "--algo --board --checkpoints --docs --eval-seed --iterations --num-envs --out "
    "--pushes --quiet --seeds --shape-points --tables --threads --tolerance --trained-only --validation-seed",
    "choose-lookahead": "--iterations --output --prior --scenarios --seed --trials",
    "scenarios": "",
    "scenario": "<name>",
}
"""``pmet --help``'s subcommands, in order, and each one's flags and positional arguments."""


def test_the_env_is_registered_with_its_spec():
    env = gym.make("PMETPush-v0")
    assert env.spec.id == "PMETPush-v0" and env.spec.entry_point == "pmet.envs:make_env"
    assert env.spec.max_episode_steps == 50 and env.spec.kwargs == {}
    assert gym.spec("PMETPush-v0").vector_entry_point == "pmet.envs:PMETPushVectorEnv"
    assert gym.spec("PMETPushRemote-v0").entry_point == "pmet.envs.remote:RemoteEnv"
    assert type(env.unwrapped).__name__ == "PMETPushEnv"
    assert type(gym.make("PMETPush-v0", obs_mode="goal").unwrapped).__name__ == "PMETPushGoalEnv"
    env.close()


def test_make_takes_the_env_arguments_and_keeps_them_in_the_spec():
    from pmet.envs.args import EnvArgs

    assert EnvArgs.names() == ENV_ARGUMENTS and EnvArgs().kwargs() == ENV_DEFAULTS
    env = gym.make("PMETPush-v0", **ENV_DEFAULTS, render_mode="rgb_array", width=64, height=48)
    assert env.spec.kwargs == {**ENV_DEFAULTS, "render_mode": "rgb_array", "width": 64, "height": 48}
    assert sorted(env.unwrapped._kwargs) == sorted((*ENV_ARGUMENTS, "render_mode", "width", "height"))
    again = gym.make(env.spec)  # a spec rebuilds the same env
    a, _ = env.reset(seed=3)
    b, _ = again.reset(seed=3)
    assert np.array_equal(a, b)
    with pytest.raises(pmet.errors.InvalidArgumentError, match="`scenery`"):
        gym.make("PMETPush-v0", scenery="peanut")


def test_the_env_pickles_copies_and_restores_its_state():
    env = gym.make("PMETPush-v0", scenario="kidney")
    env.reset(seed=5)
    for a in ([0.2, -0.4], [0.9, 0.1]):
        env.step(np.array(a, np.float32))
    state = env.unwrapped.get_state()
    twins = [pickle.loads(pickle.dumps(env)), copy.deepcopy(env)]
    step = np.array([-0.3, 0.5], np.float32)
    want = env.step(step)
    for twin in twins:
        got = twin.step(step)
        assert np.array_equal(got[0], want[0]) and got[1:4] == want[1:4]
    env.unwrapped.set_state(state)
    again = env.step(step)
    assert np.array_equal(again[0], want[0]) and again[1:4] == want[1:4]


def test_the_top_level_names():
    assert pmet.__all__ == TOP_LEVEL
    assert all(n in dir(pmet) for n in TOP_LEVEL) and isinstance(pmet.__version__, str)
    assert pmet.Sim("peanut", seed=0).mass > 0 and "peanut" in pmet.scenarios()
    assert pmet.evaluate.__module__ == "pmet.evaluation.runner"


def test_the_shipped_models_load():
    from pmet.agents.prior import load_map_config, load_prior
    from pmet.agents.registry import parse_agent

    names = sorted(os.listdir(os.path.join(ROOT, "models")))
    assert names, "no shipped models"
    for name in names:
        path = os.path.join(ROOT, "models", name)
        if os.path.isdir(path):  # a trained learner (pmet ship-model): loaded by tests/test_rl.py
            from pmet.envs.args import REWARD_VERSION

            assert {"model.zip", "meta.json", "README.md"} <= set(os.listdir(path)), name
            meta = json.load(open(os.path.join(path, "meta.json")))
            # a student of a teacher (behaviour cloning, DAgger) learnt under no reward
            want = None if meta["algo"] in ("bc", "dagger") else REWARD_VERSION
            assert meta["reward_version"] == want, name
            # a 128×128 TQC is 1.2 MB, 1.5 MB with the 8-push history's 48 more inputs
            assert os.path.getsize(os.path.join(path, "model.zip")) < 1.6e6, name
        elif name.endswith(".md"):  # the card of the JSON model beside it
            assert os.path.isfile(path[: -len(".md")] + ".json"), name
        elif "lookahead" in json.load(open(path)):  # a map configuration (pmet choose-lookahead)
            assert set(load_map_config(path)) == {"lookahead", "prior"}, name
            parse_agent(f"map_config:{path}")
        else:  # a map prior (pmet train-prior)
            assert load_prior(path) is not None, name
            parse_agent(f"map_prior:{path}")


def test_a_results_file_written_before_still_loads_and_checks():
    """A results file of an earlier commit (the leaderboard's, signed): it parses, passes the
    document checks, and is current for comparison as it is."""
    from pmet.evaluation.results import upgrade
    from pmet.evaluation.verify import check_document

    path = os.path.join(ROOT, "leaderboard", "results", "test-manipulation_map-seed0.json")
    doc = json.load(open(path))
    check_document(doc, path)
    assert upgrade(doc) is doc and doc["schema_version"] == 4


def test_the_commands_and_their_flags():
    from pmet.cli import build_parser

    parser, _ = build_parser()
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    have = {}
    for name, p in sub.choices.items():
        flags = sorted(o for a in p._actions for o in a.option_strings if o.startswith("--") and o != "--help")
        have[name] = " ".join(flags + [f"<{a.dest}>" for a in p._actions if not a.option_strings])
    assert list(have) == list(COMMANDS)
    assert have == COMMANDS
