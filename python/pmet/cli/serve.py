"""``pmet serve``: the HTTP/JSON environment server in Rust (gym-http-api v1 compatible), run
until interrupted."""

from __future__ import annotations

import argparse
import os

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
        default="pmet-truth.jsonl",
        help="the JSON-lines file the withheld truth goes to, one line per reset and step (--withhold-truth only)",
    )


def run(args: argparse.Namespace) -> int:
    import pmet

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
        "truth_log": args.truth_log,
    }
    try:
        pmet._core.serve(cfg)
    except KeyboardInterrupt:
        pass
    print("pmet serve: stopped", flush=True)
    return 0
