"""Bit-identity check of the exact recognizer: every belief of a fixed set of runs, written as ``repr`` lines.

Run it on two versions of the code and compare the files (``cmp``): a change to the exact recognizer's hot path
(issue 22: faster, the same numbers) must leave them byte-identical. The set: the shipped libraries
(teadomain, kitchen-coco, exp2, exp2-raw, paper-exp2), each with its own noise and with the paper's
experiment-2 noise, with and without sequential goals; one long trace of six sampled scenarios (with one unknown
symbol) and three scenarios from a fresh belief each. ``--small`` writes the golden file of the test suite
(teadomain and kitchen-coco, JSON lines, ``tests/recognition/data/exact_golden.jsonl``). Run::

    PYTHONPATH=OLD/src python benchmarks/exact_bits.py /tmp/old.txt
    PYTHONPATH=NEW/src python benchmarks/exact_bits.py /tmp/new.txt && cmp /tmp/old.txt /tmp/new.txt
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import sys
import warnings
from collections.abc import Iterator
from pathlib import Path
from typing import Any

LIBRARIES = ("teadomain", "kitchen-coco", "exp2", "exp2-raw", "paper-exp2")
SMALL = ("teadomain", "kitchen-coco")


def beliefs(names: tuple[str, ...], n_scenarios: int = 6) -> Iterator[tuple[str, Any]]:
    """(run name, belief or state list) for every step of the fixed set of runs over ``names``."""
    from parc.corpus import load_library
    from parc.corpus.named import EXP2_NOISE
    from parc.recognition.exact import ExactRecognizer
    from parc.synth.scenarios import sample_scenarios

    for name in names:
        base = load_library(name)
        for tag, lib in (("own", base), ("paper", base.with_noise(EXP2_NOISE))):
            for seq in (False, True):
                run = f"{name} {tag} seq={seq}"
                rec = ExactRecognizer(lib, sequential_goals=seq, max_states=60000)
                scs = sample_scenarios(lib, n_scenarios, seed=3)
                stream = [s for sc in scs for s in sc.observed]
                stream.insert(3, "NotAnAction")
                yield run, rec.belief
                for s in stream:  # one long trace
                    yield run, rec.observe(s)
                for sc in scs[:3]:  # a fresh belief per scenario
                    rec.reset()
                    yield run, rec.belief
                    for s in sc.observed:
                        yield run, rec.observe(s)
                yield run, rec.state_distribution()[:5]


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n", 1)[0])
    p.add_argument("out", help="file to write")
    p.add_argument("--small", action="store_true", help="the test suite's golden file (JSON) instead")
    a = p.parse_args()
    os.environ.setdefault("PARC_ASSET_MIRROR", str(Path(__file__).resolve().parents[2] / "shared" / "data"))
    warnings.simplefilter("ignore")
    out = Path(a.out)
    with out.open("w", encoding="utf-8") as fh:
        if a.small:
            rows = [
                [run, b.n_observations, list(b.probabilities), b.next_actions, b.next_symbols, sorted(b.flags),
                 b.info["log_evidence"], b.info["p_end"]]
                for run, b in beliefs(SMALL, 2)
                if not isinstance(b, list)
            ]
            fh.writelines(json.dumps(r) + "\n" for r in rows)
        else:
            last = ""
            for run, b in beliefs(LIBRARIES):
                if run != last:
                    fh.write(f"== {run}\n")
                    last = run
                if isinstance(b, list):
                    fh.write(repr(b) + "\n")
                else:
                    fh.write(repr((b.n_observations, b.probabilities, b.next_actions, b.next_symbols,
                                   sorted(b.flags), b.explanations, sorted(b.info.items()))) + "\n")
    print(hashlib.sha256(out.read_bytes()).hexdigest(), a.out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
