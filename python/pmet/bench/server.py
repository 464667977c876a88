"""Load benchmark of the environment server (``pmet bench-server``): many concurrent clients
stepping their own instances over HTTP, against in-process stepping in the same run."""

from __future__ import annotations

import os
import threading
import time
from typing import Any, Dict, List, Optional

import gymnasium as gym
import numpy as np

from pmet._core import __version__ as pmet_version
from pmet.envs.remote import Client, ServerProcess


def _client_loop(url: str, index: int, steps: int, seed: int, token: Optional[str], out: List[Any]) -> None:
    rng = np.random.default_rng(seed + index)
    lat: List[float] = []
    errors: List[str] = []
    resets = 0
    c = Client(url, token=token)
    iid = None
    try:
        iid = c.request("POST", "/v1/envs/", {"env_id": "PMETPush-v0", "seed": seed + index})["instance_id"]
        c.request("POST", f"/v1/envs/{iid}/reset/", None)
        done = False
        for _ in range(steps):
            if done:
                c.request("POST", f"/v1/envs/{iid}/reset/", None)
                resets += 1
            a = rng.uniform(-1, 1, 2).tolist()
            t0 = time.perf_counter()
            r = c.request("POST", f"/v1/envs/{iid}/step/", {"action": a})
            lat.append(time.perf_counter() - t0)
            done = r["done"]
    except Exception as e:  # noqa: BLE001 - counted and reported
        errors.append(f"client {index}: {type(e).__name__}: {e}")
    finally:
        if iid is not None:
            try:
                c.request("POST", f"/v1/envs/{iid}/close/", None)
            except Exception as e:  # noqa: BLE001
                errors.append(f"client {index} close: {e}")
        c.close()
    out[index] = {"latencies": lat, "errors": errors, "resets": resets}


def load(url: str, clients: int = 32, steps: int = 200, seed: int = 0, token: Optional[str] = None) -> Dict[str, Any]:
    """``clients`` threads, each creating an instance and stepping it ``steps`` times with
    random actions (resetting when an episode ends). Returns counts, errors, wall time,
    throughput and step-latency percentiles."""
    out: List[Any] = [None] * clients
    threads = [threading.Thread(target=_client_loop, args=(url, i, steps, seed, token, out)) for i in range(clients)]
    t0 = time.perf_counter()
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    wall = time.perf_counter() - t0
    lat = np.array([x for o in out for x in o["latencies"]])
    errors = [e for o in out for e in o["errors"]]
    return {
        "clients": clients,
        "steps_per_client": steps,
        "steps": int(lat.size),
        "errors": errors,
        "resets": sum(o["resets"] for o in out),
        "wall_s": wall,
        "steps_per_s": lat.size / wall,
        "p50_ms": float(np.percentile(lat, 50) * 1e3) if lat.size else float("nan"),
        "p99_ms": float(np.percentile(lat, 99) * 1e3) if lat.size else float("nan"),
    }


def in_process(steps: int = 200, seed: int = 0) -> Dict[str, Any]:
    """The same random-action loop on a local env in this process (one thread)."""
    env = gym.make("PMETPush-v0")
    rng = np.random.default_rng(seed)
    env.reset(seed=seed)
    lat = []
    t0 = time.perf_counter()
    for _ in range(steps):
        t1 = time.perf_counter()
        _, _, term, trunc, _ = env.step(rng.uniform(-1, 1, 2).astype(np.float32))
        lat.append(time.perf_counter() - t1)
        if term or trunc:
            env.reset()
    wall = time.perf_counter() - t0
    env.close()
    lat = np.array(lat)
    return {
        "steps": steps,
        "wall_s": wall,
        "steps_per_s": steps / wall,
        "p50_ms": float(np.percentile(lat, 50) * 1e3),
        "p99_ms": float(np.percentile(lat, 99) * 1e3),
    }


def main(
    clients: int = 32, steps: int = 200, seed: int = 0, url: Optional[str] = None, token: Optional[str] = None
) -> int:
    print(f"pmet {pmet_version} server benchmark: {clients} clients × {steps} random-action steps on peanut")
    ref = in_process(steps, seed)
    print(
        f"in-process, 1 env, 1 thread:   {ref['steps_per_s']:7.1f} steps/s   "
        f"p50 {ref['p50_ms']:6.1f} ms  p99 {ref['p99_ms']:6.1f} ms"
    )
    srv = None
    if url is None:
        srv = ServerProcess().start()
        url = srv.url
    try:
        rss0 = srv.rss_bytes() if srv else None
        cpu0 = srv.cpu_seconds() if srv else None
        r = load(url, clients, steps, seed, token)
        cores = (srv.cpu_seconds() - cpu0) / r["wall_s"] if srv else float("nan")
        print(
            f"server, {clients} clients over HTTP:  {r['steps_per_s']:7.1f} steps/s   "
            f"p50 {r['p50_ms']:6.1f} ms  p99 {r['p99_ms']:6.1f} ms   ({r['steps']} steps, {r['resets']} resets, "
            f"{len(r['errors'])} errors, {r['wall_s']:.1f} s)"
        )
        print(
            f"server / in-process throughput: {r['steps_per_s'] / ref['steps_per_s']:.2f}×; the server used "
            f"{cores:.2f} of {os.cpu_count()} cores"
        )
        if srv:
            print(
                f"server RSS: {rss0 / 2**20:.1f} MiB at start, {srv.rss_bytes() / 2**20:.1f} MiB after the clients "
                "closed their instances"
            )
        for e in r["errors"][:10]:
            print("  error:", e)
        return 0 if not r["errors"] else 1
    finally:
        if srv:
            srv.stop()
