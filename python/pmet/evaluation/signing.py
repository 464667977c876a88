"""Signatures of results files: an Ed25519 signature over a file's canonical bytes (the file as
pmet writes it, without its ``signature``), with the ``cryptography`` package (pyca's, the
maintained binding of OpenSSL's Ed25519). A consistent forgery (a file rebuilt with pmet's own
code from made-up records) passes :func:`pmet.evaluation.verify.check_document`; only a
signature by a key the reader trusts tells it apart.

This module sits below both the runner (which signs what it writes) and
:mod:`pmet.evaluation.verify` (which checks and re-runs files), so neither imports the other
for it.
"""

from __future__ import annotations

import os
from typing import Any, Dict, Optional, Tuple

from pmet.errors import InvalidArgumentError
from pmet.evaluation.results import dumps

SIGNATURE_ALGORITHM = "ed25519"
"""The one signature algorithm a results file may carry."""


def _crypto():
    try:
        from cryptography.hazmat.primitives import serialization
        from cryptography.hazmat.primitives.asymmetric import ed25519
    except ImportError as e:  # pragma: no cover - a dependency of pmet
        raise ImportError(f"signing results needs the cryptography package ({e}): pip install cryptography") from e
    return serialization, ed25519


def canonical_bytes(doc: Dict[str, Any]) -> bytes:
    """What a signature covers: the file's bytes as :func:`~pmet.evaluation.results.write_document`
    writes them, without ``signature`` (the other provenance fields included)."""
    return dumps({k: v for k, v in doc.items() if k != "signature"})


def write_signing_key(path: str) -> str:
    """Write a new Ed25519 key pair: the private key to ``path`` (PEM, readable by its owner only,
    never overwritten) and the public key to ``path.pub`` (hex); returns the public key's hex."""
    serialization, ed25519 = _crypto()
    key = ed25519.Ed25519PrivateKey.generate()
    pem = key.private_bytes(serialization.Encoding.PEM, serialization.PrivateFormat.PKCS8, serialization.NoEncryption())
    try:
        fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
    except FileExistsError:
        raise InvalidArgumentError(f"invalid argument `path` = {path!r}: the file exists; a key is never overwritten")
    with os.fdopen(fd, "wb") as f:
        f.write(pem)
    pub = public_hex(key)
    with open(path + ".pub", "w") as f:
        f.write(pub + "\n")
    return pub


def public_hex(key: Any) -> str:
    serialization, _ = _crypto()
    return key.public_key().public_bytes(serialization.Encoding.Raw, serialization.PublicFormat.Raw).hex()


def load_signing_key(path: str) -> Any:
    """The private key written by :func:`write_signing_key`."""
    serialization, ed25519 = _crypto()
    try:
        with open(path, "rb") as f:
            key = serialization.load_pem_private_key(f.read(), password=None)
    except (OSError, ValueError, TypeError) as e:
        raise InvalidArgumentError(f"invalid argument `sign` = {path!r}: not a signing key ({e})") from None
    if not isinstance(key, ed25519.Ed25519PrivateKey):
        raise InvalidArgumentError(f"invalid argument `sign` = {path!r}: not an Ed25519 key")
    return key


def load_public_key(text: str) -> str:
    """A trusted public key given as its hex or as a ``.pub`` file holding it; returns the hex."""
    value = text
    if os.path.isfile(text):
        with open(text) as f:
            value = f.read().strip()
    try:
        if len(bytes.fromhex(value)) != 32:
            raise ValueError
    except ValueError:
        raise InvalidArgumentError(
            f"invalid argument `trust` = {text!r}: an Ed25519 public key (64 hex digits) or its .pub file"
        ) from None
    return value.lower()


def sign_document(doc: Dict[str, Any], key: Any) -> Dict[str, Any]:
    """``doc`` with its ``signature``: ``{"algorithm": "ed25519", "public_key", "value"}`` (hex)
    over :func:`canonical_bytes`."""
    out = {k: v for k, v in doc.items() if k != "signature"}
    sig = key.sign(canonical_bytes(out))
    out["signature"] = {"algorithm": SIGNATURE_ALGORITHM, "public_key": public_hex(key), "value": sig.hex()}
    return out


def verify_signature(doc: Dict[str, Any]) -> Tuple[bool, Optional[str]]:
    """Whether ``doc`` carries a valid signature, and by which public key (hex; None unsigned)."""
    serialization, ed25519 = _crypto()
    sig = doc.get("signature")
    if not isinstance(sig, dict):
        return False, None
    try:
        if sig.get("algorithm") != SIGNATURE_ALGORITHM:
            return False, None
        pub = ed25519.Ed25519PublicKey.from_public_bytes(bytes.fromhex(sig["public_key"]))
        pub.verify(bytes.fromhex(sig["value"]), canonical_bytes(doc))
    except Exception:  # noqa: BLE001 - any malformed or wrong signature is simply not valid
        return False, str(sig.get("public_key")) if isinstance(sig.get("public_key"), str) else None
    return True, str(sig["public_key"]).lower()
