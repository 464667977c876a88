"""The evaluation server and its clients: ``pmet serve --evaluate`` and ``pmet eval --remote``.

**The server** (:func:`serve_evaluation`) draws an evaluation's trials exactly as ``pmet eval``
does (:func:`pmet.evaluation.runner.plan_trial`: public seeds, or under the evaluator's key
private seeds and tables), hands them to the Rust server's evaluation mode
(``pmet_server::evaluation``), which fixes every setting, seed and table, gives each client
token only its own instances and withholds the truth, and waits for every trial to end. Then it
rebuilds the results from the truth log: each trial is replayed here, from its seed and the
actions the client sent, through :func:`pmet.evaluation.runner.run_trial` (the code of ``pmet
eval``), each replayed step checked against the truth the server logged, and the results file is
written (and signed) as ``pmet eval`` writes it.

**A client** (:func:`run_remote`, ``pmet eval --agent A --remote URL --token T``, or any
gym-http-api client in any language) creates an instance per trial with ``{"env_id":
"PMETPush-v0"}``, resets it the trial's number of iterations (no seed, no options) and steps it;
the create's reply names the trial, the iterations, the agent seed and the scenario's name.
"""

from __future__ import annotations

import copy
import json
import os
import secrets
import sys
from typing import Any, Dict, List, Optional, Sequence, Tuple

import numpy as np

from pmet import _core
from pmet.agents import AgentContext
from pmet.agents.registry import ResolvedAgent, make_agent
from pmet.errors import InternalError, InvalidArgumentError, PermissionDeniedError, ServerError
from pmet.evaluation.keys import EvaluatorKey
from pmet.evaluation.protocol import RunSpec, check_protocol
from pmet.evaluation.runner import LoadedAgent, Sealing, TrialPlan, load_agent, plan_trial, run_document, run_trial
from pmet.evaluation.sealed import AgentFault

TOKEN_BYTES = 24
"""Bytes of a generated bearer token (hex: 48 characters)."""


def evaluation_plan(
    scenario: str,
    trials: int,
    iterations: int,
    seed: int,
    max_pushes: int,
    action_mode: str,
    key: Optional[EvaluatorKey],
    client_tokens: Sequence[str],
    push_angles: bool = False,
) -> Tuple[Dict[str, Any], List[TrialPlan]]:
    """The Rust server's evaluation plan (``pmet_server::evaluation::EvaluationPlan``) and the
    trials' plans, drawn as :func:`~pmet.evaluation.runner.plan_trial` draws them; with
    ``push_angles`` every instance has the angled action (the kwarg ``push_angles: true``)."""
    plans = [plan_trial(scenario, seed, t, key) for t in range(trials)]
    kwargs: Dict[str, Any] = {"action_mode": action_mode, "max_episode_steps": int(max_pushes)}
    if push_angles:
        kwargs["push_angles"] = True
    plan = {
        "scenario_name": scenario,
        "kwargs": kwargs,
        "trials": [{"scenario": p.where, "seed": int(p.seed), "agent_seed": int(p.agent_seed)} for p in plans],
        "iterations": int(iterations),
        "client_tokens": list(client_tokens),
    }
    return plan, plans


class Replay:
    """A trial's policy that plays back the actions a remote client sent, iteration by
    iteration; an iteration the client left before the env ended it is a fault (``exited``)."""

    def __init__(self, iterations: List[List[Any]]):
        self.iterations, self.i, self.k = iterations, -1, 0

    def reset_trial(self, info: Dict[str, Any], **_: Any) -> None:
        pass

    def act(self, obs: Any, info: Dict[str, Any], **_: Any) -> np.ndarray:
        if int(info["pushes"]) == 0 and self.k != 0 or self.i < 0:
            self.i, self.k = self.i + 1, 0
        steps = self.iterations[self.i] if self.i < len(self.iterations) else []
        if self.k >= len(steps):
            raise AgentFault("exited", "act", detail="the client left the iteration before it ended")
        self.k += 1
        return np.asarray(steps[self.k - 1], np.float64)

    def observe(self, *args: Any, **kwargs: Any) -> None:
        pass

    map = None
    """A replay has no map to plot."""

    def end(self, want_map: bool = False) -> None:
        """The trial's end (a sealed proxy's last call): nothing to collect."""

    def close(self, killed: bool = False) -> None:
        """No process to end."""


def _trials_of_log(lines: List[Dict[str, Any]], n: int) -> List[Optional[Dict[str, Any]]]:
    """Per planned trial, its instance's log: ``{"seed", "iterations": [[action, ...], ...],
    "truth": [true_max_error after each step]}``, or None for a trial no client played."""
    by_instance: Dict[str, Dict[str, Any]] = {}
    out: List[Optional[Dict[str, Any]]] = [None] * n
    for line in lines:
        iid, event = line.get("instance_id"), line.get("event")
        if event == "create" and isinstance(line.get("trial_index"), int) and 0 <= line["trial_index"] < n:
            t = {"seed": line["seed"], "iterations": [], "truth": []}
            by_instance[iid] = t
            out[line["trial_index"]] = t
        elif iid in by_instance:
            t = by_instance[iid]
            if event == "reset":
                t["iterations"].append([])
            elif event == "step" and t["iterations"]:
                t["iterations"][-1].append(line["action"])
                t["truth"].append(line.get("true_max_error"))
    return out


def results_from_log(log: str, spec: RunSpec, plans: Sequence[TrialPlan], label: str, url: str = "") -> Dict[str, Any]:
    """The results document of an evaluation server's run: each trial replayed from its seed
    and the client's actions through :func:`~pmet.evaluation.runner.run_trial`, each replayed
    push's truth checked against the server's log (an :class:`~pmet.errors.InternalError` if
    they differ: the same seed and actions give the same bits); a trial no client played, or
    left unfinished, is scored as misses."""
    with open(log) as f:
        lines = [json.loads(x) for x in f if x.strip()]
    logged = _trials_of_log(lines, spec.trials)
    runs = []
    for t, (plan, tl) in enumerate(zip(plans, logged)):
        iterations = tl["iterations"] if tl is not None else []
        replay = Replay(iterations)
        agent = LoadedAgent(label, False, frozenset(), True, resolved=ResolvedAgent(label, lambda ctx, r=replay: r))
        agent.artifact = {"kind": "remote", "url": url, "sha256": None}
        record, _ = run_trial(
            agent,
            spec.scenario,
            spec.iterations,
            spec.max_pushes,
            spec.action_mode,
            t,
            spec.seed,
            key=spec.key,
            push_angles=spec.push_angles,
        )
        if tl is None:
            record["agent_error"] = {"iteration": 1, "reason": "no client played this trial", "timed_out": False}
        _check_replay(record, tl, t)
        runs.append(record)
    agent = LoadedAgent(label, False, frozenset(), True)
    agent.artifact = {"kind": "remote", "url": url, "sha256": None}
    return run_document(spec, agent, runs)


def _check_replay(record: Dict[str, Any], tl: Optional[Dict[str, Any]], t: int) -> None:
    """The replayed pushes made as many pushes as the log, ending where the log says."""
    if tl is None:
        return
    made = sum(i["pushes"] for i in record["iterations"] if i["outcome"] != "agent_error" or i["pushes"])
    if made > len(tl["truth"]):
        raise InternalError(f"trial {t + 1}: the replay made {made} pushes, the server logged {len(tl['truth'])}")
    played = [i for i in record["iterations"] if i["pushes"]]
    k = 0
    for it in played:
        k += it["pushes"]
        want = tl["truth"][k - 1]
        if want is not None and round(float(want) * 1e3, 6) != it["final_error_mm"]:
            raise InternalError(
                f"trial {t + 1}, iteration {it['iteration']}: the replay ended {it['final_error_mm']} mm from the goal, "
                f"the server logged {round(float(want) * 1e3, 6)} mm"
            )


def serve_evaluation(
    scenario: str,
    trials: int,
    iterations: int,
    seed: int,
    out: str,
    key: Optional[EvaluatorKey] = None,
    max_pushes: int = _core.DEFAULT_MAX_PUSHES,
    action_mode: str = "continuous",
    host: str = "127.0.0.1",
    port: int = 0,
    clients: int = 1,
    label: str = "remote",
    signer: Any = None,
    truth_log: Optional[str] = None,
    tokens_file: Optional[str] = None,
    idle_timeout: float = 600.0,
    push_angles: bool = False,
) -> Dict[str, Any]:
    """Run an evaluation server until every trial has ended (or the operator shuts it down),
    then write the results file ``out`` (signed by ``signer``) and return its document. The
    operator's token and ``clients`` client tokens are generated and printed (and written to
    ``tokens_file``, readable by its owner only). ``push_angles``: the evaluation is of the
    angled action (``PMETPushAngles-v0``'s track; the results file says ``push_angles: true``),
    default false."""
    from pmet.evaluation.results import write_document

    check_protocol(trials, iterations, seed, max_pushes)
    if not (isinstance(clients, int) and clients >= 1):
        raise InvalidArgumentError(f"invalid argument `clients` = {clients!r}: must be a positive int")
    operator = secrets.token_hex(TOKEN_BYTES)
    client_tokens = [secrets.token_hex(TOKEN_BYTES) for _ in range(clients)]
    plan, plans = evaluation_plan(
        scenario, trials, iterations, seed, max_pushes, action_mode, key, client_tokens, push_angles
    )
    log = truth_log or os.path.splitext(out)[0] + ".truth.jsonl"
    if os.path.exists(log):
        os.remove(log)
    tokens = {"operator": operator, "clients": client_tokens}
    if tokens_file:
        fd = os.open(tokens_file, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
        with os.fdopen(fd, "w") as f:
            json.dump(tokens, f, indent=1)
    print(
        f"pmet serve: evaluating {trials} trial(s) x {iterations} on {scenario}"
        + (" with the angled action" if push_angles else "")
        + f"; operator token {operator}",
        flush=True,
    )
    for k, t in enumerate(client_tokens):
        print(f"pmet serve: client {k + 1} token {t}", flush=True)
    cfg = {
        "host": host,
        "port": port,
        "token": operator,
        "withhold_truth": True,
        "truth_log": log,
        "idle_timeout_s": idle_timeout,
        "evaluation": plan,
    }
    try:
        _core.serve(cfg)
    except KeyboardInterrupt:
        pass
    spec = RunSpec(label, scenario, trials, iterations, seed, max_pushes, action_mode, key, bool(push_angles))
    doc = results_from_log(log, spec, plans, label, f"http://{host}")
    if signer is not None:
        from pmet.evaluation.signing import sign_document

        doc = sign_document(doc, signer)
    write_document(doc, out)
    print(f"pmet serve: wrote {out} (pushes to goal {doc['summary']['pushes_to_goal']:.2f})", flush=True)
    return doc


def run_remote(agent: Any, url: str, token: str, progress: bool = True) -> int:
    """Play an evaluation server's trials with ``agent`` (anything :func:`pmet.evaluate` takes,
    run in this process: the server holds the truth), one trial per instance until the server
    has none left; returns the trials played."""
    from pmet.envs.remote import RemoteEnv

    loaded = load_agent(agent, Sealing("in-process"))
    played = 0
    while True:
        try:
            env = RemoteEnv(url, "PMETPush-v0", token=token)
        except PermissionDeniedError as e:
            if "handed out" in str(e):
                break
            raise
        except ServerError as e:
            if played and "connection failed" in str(e):
                break  # the server stopped: every trial (some played by other clients) has ended
            raise
        try:
            c = env.created
            kw = c.get("kwargs", {})
            ctx = AgentContext(
                observation_space=env.observation_space,
                action_space=copy.deepcopy(env.action_space),
                action_mode=kw.get("action_mode", "continuous"),
                scenario=str(c.get("scenario", "")),
                seed=int(c.get("agent_seed", 0)),
                max_pushes=int(kw.get("max_episode_steps", _core.DEFAULT_MAX_PUSHES)),
            )
            pol = make_agent(loaded.resolved, ctx)
            for _ in range(int(c.get("iterations", 1))):
                obs, info = env.reset()
                if "model" in info:
                    pol.reset_trial(info)
                done = False
                while not done:
                    obs, r, term, trunc, info = env.step(pol.act(obs, info))
                    pol.observe(obs, r, term, info)
                    done = term or trunc
            played += 1
            if progress:
                print(f"pmet eval --remote: trial {c.get('trial')} of {c.get('trials')} played", file=sys.stderr)
        finally:
            env.close()
        if c.get("trial") == c.get("trials"):
            break  # the last trial was handed out: the server stops once it ends
    return played
