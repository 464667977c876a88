"""``pmet serve``: the HTTP/JSON environment server in Rust (gym-http-api v1 compatible), run
until interrupted; with ``--evaluate``, an evaluation server that fixes every setting, seed and
table of one evaluation and writes its results file when the trials are done
(:mod:`pmet.evaluation.served`)."""

from __future__ import annotations

import argparse
import os

from pmet._core import DEFAULT_MAX_PUSHES
from pmet.cli._args import UsageError, positive, scenario, seed
from pmet.errors import PmetError

HELP = "run the HTTP/JSON environment server (gym-http-api v1 compatible)"


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--host", default="127.0.0.1", help="bind address (default loopback; others need --token)")
    p.add_argument("--port", type=int, default=5000, help="TCP port (0: a free one; the address is printed)")
    p.add_argument(
        "--token",
        default=os.environ.get("PMET_TOKEN"),
        help="bearer token required of every request (default: $PMET_TOKEN)",
    )
    p.add_argument("--max-envs", type=int, default=64, help="live instance limit")
    p.add_argument("--idle-timeout", type=float, default=600.0, help="close instances idle this long, s")
    p.add_argument("--request-timeout", type=float, default=60.0, help="per-request time limit, s")
    p.add_argument("--body-limit", type=int, default=1 << 20, help="request body limit, bytes")
    p.add_argument("--workers", type=int, default=0, help="env computations at once (0: the number of cores)")
    p.add_argument("--log", action="store_true", help="log every request to stderr")
    p.add_argument(
        "--withhold-truth",
        action="store_true",
        help="keep the ground truth from the clients: no ground-truth key in any reply's info, privileged envs "
        "and rendering refused (403), the truth appended to --truth-log for whoever runs the server",
    )
    p.add_argument(
        "--truth-log",
        default=None,
        help="the JSON-lines file the withheld truth goes to, one line per reset and step (default pmet-truth.jsonl; "
        "with --evaluate, OUT.truth.jsonl)",
    )
    g = p.add_argument_group(
        "evaluation server",
        "with --evaluate the server fixes every setting, seed and table of one evaluation (drawn from --secret), "
        "gives each client token only its own instances, withholds the truth, and writes --out when every trial "
        "has ended",
    )
    g.add_argument("--evaluate", default=None, type=scenario, metavar="SCENARIO", help="a scenario or suite:SPLIT")
    g.add_argument("--trials", type=positive, default=10, help="trials (on a suite split: use --tables)")
    g.add_argument("--tables", type=positive, default=None, help="on a suite split: its trials, one table each")
    g.add_argument("--iterations", type=positive, default=10, help="iterations per trial")
    g.add_argument("--seed", type=seed, default=0, help="evaluation seed")
    g.add_argument("--max-pushes", type=positive, default=DEFAULT_MAX_PUSHES, help="the push budget of an iteration")
    g.add_argument("--secret", default=None, metavar="KEYFILE", help="the evaluator key (pmet keygen): required")
    g.add_argument("--out", default=None, help="the results file to write (required)")
    g.add_argument("--sign", default=None, metavar="SIGNING_KEY", help="sign the results file (pmet keygen --signing)")
    g.add_argument("--clients", type=positive, default=1, help="client tokens to make (each sees its own instances)")
    g.add_argument("--tokens-file", default=None, help="also write the tokens here (readable by its owner only)")
    g.add_argument("--label", default="remote", help="the agent's name in the results file")
    g.add_argument(
        "--push-angles",
        action="store_true",
        help="evaluate the angled action (PMETPushAngles-v0's track): every instance takes a third component",
    )


def prepare(args: argparse.Namespace) -> None:
    if args.evaluate is None:
        if args.push_angles:
            raise UsageError(
                "argument --push-angles: only with --evaluate (an ordinary server's clients choose the action "
                'space: {"kwargs": {"push_angles": true}})'
            )
        return
    from pmet.evaluation.keys import load_key
    from pmet.suite import split_of

    if not args.secret or not args.out:
        raise UsageError("--evaluate needs --secret KEYFILE (private seeds and tables) and --out RESULTS")
    if split_of(args.evaluate) is not None:
        if args.tables is None:
            raise UsageError(f"--evaluate {args.evaluate} is a suite split: give --tables N")
        args.trials = args.tables
    try:
        args.key = load_key(args.secret)
    except PmetError as e:
        raise UsageError(f"argument --secret: {e}") from None
    args.signer = None
    if args.sign:
        from pmet.evaluation.signing import load_signing_key

        try:
            args.signer = load_signing_key(args.sign)
        except PmetError as e:
            raise UsageError(f"argument --sign: {e}") from None


def run(args: argparse.Namespace) -> int:
    from pmet import _core

    if args.evaluate is not None:
        from pmet.evaluation.served import serve_evaluation

        serve_evaluation(
            args.evaluate,
            args.trials,
            args.iterations,
            args.seed,
            args.out,
            key=args.key,
            max_pushes=args.max_pushes,
            host=args.host,
            port=args.port,
            clients=args.clients,
            label=args.label,
            signer=args.signer,
            truth_log=args.truth_log,
            tokens_file=args.tokens_file,
            idle_timeout=args.idle_timeout,
            push_angles=args.push_angles,
        )
        return 0

    cfg = {
        "host": args.host,
        "port": args.port,
        "token": args.token or None,
        "max_envs": args.max_envs,
        "idle_timeout_s": args.idle_timeout,
        "request_timeout_s": args.request_timeout,
        "body_limit_bytes": args.body_limit,
        "workers": args.workers,
        "log_requests": args.log,
        "withhold_truth": args.withhold_truth,
        "truth_log": args.truth_log or "pmet-truth.jsonl",
    }
    try:
        _core.serve(cfg)
    except KeyboardInterrupt:
        pass
    print("pmet serve: stopped", flush=True)
    return 0
