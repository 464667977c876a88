"""Evaluator keys: private trial seeds, agent seeds and suite tables (``pmet keygen``, ``pmet
eval --secret``).

Without a key an evaluation is public and reproducible by anyone: trial ``t`` of seed ``s`` has
the trial seed ``s·10007 + t``, the agent seed is an unkeyed SHA-256 of it, and on a suite split
it runs on table ``t``. An agent can then invert its seed (a search over small ``s``), replay
the trial in an env of its own, or look its table up.

Under a key ``K`` (32 random bytes) every draw is an HMAC-SHA256 under ``K``:

- trial seed: ``HMAC(K, "pmet-trial-seed:s:t")`` (its first 63 bits);
- agent seed: ``HMAC(K, "pmet-agent-seed:s:t")``, unrelated to the trial seed without ``K``;
- on a suite split, the table: ``pmet_env::suite::generate_private(split, HMAC(K,
  "pmet-table:SPLIT:s:t"))``, a table drawn exactly as the split's own are (the same
  distribution) from a 64-bit key on a stream no public index reaches.

**One submission per (key, seed).** The private trials of a key and an evaluation seed are the
same every time, so a submitter who saw one file's per-trial scores could pick its best variant
per trial for the next; a ledger beside the key (:func:`check_ledger`) refuses a second
submitted agent on a used seed (the built-in reference agents may share it, for paired
comparisons). And an agent's own text never reaches a file (a fault is recorded as one of a
fixed few sentences), so it cannot publish what it learned there.

**Commit, then reveal.** A results file records ``key_commitment``, the SHA-256 of ``K``, never
``K``; it lists no trial seed and no table. Publishing ``K`` later lets anyone re-run the
evaluation and check it (``pmet verify FILE --secret KEY``); it also spends the key, since every
trial made under it can then be replayed, so no further private evaluation should use it.
"""

from __future__ import annotations

import hashlib
import hmac
import json
import os
import secrets
from dataclasses import dataclass, field
from typing import Any, Dict

from pmet.errors import InvalidArgumentError

KEY_BYTES = 32
"""Length of an evaluator key, bytes (256 bits)."""

KEY_KIND = "pmet-evaluator-key"
"""The ``kind`` of a key file."""


@dataclass(frozen=True)
class EvaluatorKey:
    """An evaluator's secret key and the draws derived from it. Its ``repr`` shows only the
    commitment."""

    key: bytes = field(repr=False)
    """The secret, :data:`KEY_BYTES` bytes."""
    path: str = ""
    """The file it was read from (empty if made in memory)."""

    def __post_init__(self) -> None:
        if not isinstance(self.key, bytes) or len(self.key) != KEY_BYTES:
            raise InvalidArgumentError(f"invalid evaluator key: must be {KEY_BYTES} bytes")

    @property
    def commitment(self) -> str:
        """SHA-256 of the key, hex: what a results file records."""
        return hashlib.sha256(self.key).hexdigest()

    def _digest(self, label: str) -> bytes:
        return hmac.new(self.key, label.encode(), hashlib.sha256).digest()

    def trial_seed(self, seed: int, t: int) -> int:
        """The private trial seed of trial ``t`` of evaluation seed ``seed`` (63 bits)."""
        return int.from_bytes(self._digest(f"pmet-trial-seed:{int(seed)}:{int(t)}")[:8], "little") >> 1

    def agent_seed(self, seed: int, t: int) -> int:
        """The private agent seed of trial ``t`` of evaluation seed ``seed`` (63 bits)."""
        return int.from_bytes(self._digest(f"pmet-agent-seed:{int(seed)}:{int(t)}")[:8], "little") >> 1

    def table_key(self, split: str, seed: int, t: int, version: int = 1) -> int:
        """The 64-bit key of the private table of trial ``t`` on suite ``split`` of suite
        ``version`` (each version's keys its own; version 1's as they were published)."""
        tag = "pmet-table" if version == 1 else f"pmet-table@{int(version)}"
        return int.from_bytes(self._digest(f"{tag}:{split}:{int(seed)}:{int(t)}")[:8], "little")


def write_key(path: str) -> EvaluatorKey:
    """Write a new random evaluator key to ``path`` (readable by its owner only; an existing file
    is never overwritten) and return it."""
    key = EvaluatorKey(secrets.token_bytes(KEY_BYTES), os.path.abspath(path))
    try:
        fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
    except FileExistsError:
        raise InvalidArgumentError(f"invalid argument `path` = {path!r}: the file exists; a key is never overwritten")
    with os.fdopen(fd, "w") as f:
        json.dump({"kind": KEY_KIND, "key": key.key.hex(), "commitment": key.commitment}, f, indent=1)
        f.write("\n")
    return key


def load_key(path: str) -> EvaluatorKey:
    """The evaluator key in the file ``path`` (as :func:`write_key` writes it)."""
    try:
        with open(path) as f:
            doc = json.load(f)
        if doc.get("kind") != KEY_KIND:
            raise ValueError(f"its kind is {doc.get('kind')!r}, not {KEY_KIND!r}")
        key = bytes.fromhex(doc["key"])
        if len(key) != KEY_BYTES:
            raise ValueError(f"the key has {len(key)} bytes, not {KEY_BYTES}")
    except (OSError, ValueError, KeyError, TypeError, AttributeError) as e:
        raise InvalidArgumentError(f"invalid argument `secret` = {path!r}: not an evaluator key file ({e})") from None
    return EvaluatorKey(key, os.path.abspath(path))


def ledger_path(key: EvaluatorKey) -> str:
    """The ledger of the evaluations made under ``key``: ``KEYFILE.ledger.json`` beside it."""
    return key.path + ".ledger.json"


def _read_ledger(key: EvaluatorKey) -> Dict[str, Any]:
    try:
        with open(ledger_path(key)) as f:
            doc = json.load(f)
    except FileNotFoundError:
        return {"commitment": key.commitment, "seeds": {}}
    except (OSError, ValueError) as e:
        raise InvalidArgumentError(
            f"invalid argument `secret` = {key.path!r}: its ledger is unreadable ({e})"
        ) from None
    if doc.get("commitment") != key.commitment:
        raise InvalidArgumentError(
            f"invalid argument `secret` = {key.path!r}: its ledger {ledger_path(key)} is another key's"
        )
    return doc


def check_ledger(key: EvaluatorKey, seed: int, artifact: Dict[str, Any], label: str) -> None:
    """Refuse to evaluate a submitted agent on an evaluation ``seed`` under ``key`` that another
    agent's artifact was evaluated on: the private trials of a (key, seed) are the same every
    time, and a submitter who saw one file's per-trial scores (or had an agent write its seed
    into it) could pick its best variant per trial for the next. A built-in agent (pmet's own
    code, the reference) may be evaluated on any seed, for paired comparisons. A key made in
    memory (no file) keeps no ledger."""
    if not key.path or artifact.get("kind") == "builtin":
        return
    used = _read_ledger(key)["seeds"].get(str(int(seed)))
    if used is not None and used["sha256"] != artifact.get("sha256"):
        raise InvalidArgumentError(
            f"invalid argument `seed` = {seed}: under the key {key.path} it was used to evaluate {used['agent']!r} "
            f"(artifact {str(used['sha256'])[:12]}); evaluate another submission on a fresh seed"
        )


def record_ledger(key: EvaluatorKey, seed: int, artifact: Dict[str, Any], label: str) -> None:
    """Record that a submitted agent's artifact was evaluated on ``seed`` under ``key``."""
    if not key.path or artifact.get("kind") == "builtin":
        return
    doc = _read_ledger(key)
    doc["seeds"].setdefault(str(int(seed)), {"agent": label, "sha256": artifact.get("sha256")})
    tmp = ledger_path(key) + ".tmp"
    fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
    with os.fdopen(fd, "w") as f:
        json.dump(doc, f, indent=1, sort_keys=True)
        f.write("\n")
    os.replace(tmp, ledger_path(key))
