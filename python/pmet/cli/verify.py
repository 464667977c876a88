"""``pmet verify FILE [--secret KEY]``: check a results file against its own records and its
signature, then run its evaluation again and say whether it gives the same bytes, apart from
the provenance fields (:mod:`pmet.evaluation.verify`)."""

from __future__ import annotations

import argparse

HELP = "check a results file and re-run its evaluation for the same bytes"


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("file", help="the results file (pmet eval)")
    p.add_argument("--secret", default=None, metavar="KEYFILE", help="the evaluator key of a private file, revealed")
    p.add_argument("--quiet", action="store_true", help="no progress bar")


def run(args: argparse.Namespace) -> int:
    import json

    from pmet.evaluation.keys import load_key
    from pmet.evaluation.verify import check_document, reevaluate, verify_signature

    with open(args.file) as f:
        doc = json.load(f)
    check_document(doc, args.file)
    ok, pub = verify_signature(doc)
    sig = f"signed by {pub}" if ok else "unsigned" if pub is None else "a signature that does not verify"
    print(f"{args.file}: its records, summary, seeds and tables agree; {sig}")
    key = load_key(args.secret) if args.secret else None
    r = reevaluate(doc, key, progress=not args.quiet)
    if r["same"]:
        print(f"re-ran {doc['agent']} on {doc['scenario']}: the same bytes, apart from the provenance fields")
        return 0 if ok or pub is None else 1
    print(f"re-ran {doc['agent']} on {doc['scenario']}: DIFFERENT, first at {r['difference']}")
    return 1
