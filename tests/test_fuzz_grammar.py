"""The grammar-aware fuzzer of issue 22 (``benchmarks/fuzz_grammar.py``) with a small budget in the suite: every
family's strategy builds cases from PARC's grammars, each runs in-process through ``parc.cli.main``, and each
outcome must keep its promise (exit 0, or exit 2 with a location; the family's oracle; a time limit). The large
campaign (10,000 cases in forked workers under a memory limit) is ``python benchmarks/fuzz_grammar.py``."""

from __future__ import annotations

import signal
import sys
import tempfile
import time
from pathlib import Path
from types import FrameType

import pytest
from hypothesis import HealthCheck, Phase, given, settings

from conftest import load_benchmark

fg = load_benchmark("fuzz_grammar")

#: Examples per family in the suite (a few seconds in all for the cheap ones); the campaign runs thousands.
BUDGET = {
    "grammar": 8, "dup_names": 6, "one_action_noise": 3, "huge_numbers": 4, "line_ends": 6, "deep_bodies": 4,
    "encodings": 6, "self_repetition": 4, "expansion": 2, "mutation": 6,
}
CASE_SECONDS = 20.0  # CPU seconds, in-process (the load of a shared machine inflates wall time, not CPU time);
# the campaign's limit is 10 CPU s in a forked worker


def _alarm(signum: int, frame: FrameType | None) -> None:
    raise TimeoutError("case ran too long")


def _check(case: object) -> None:
    d = Path(tempfile.mkdtemp(prefix="parc-fg-"))
    old = signal.signal(signal.SIGPROF, _alarm)
    limit = sys.getrecursionlimit()
    sys.setrecursionlimit(1000)  # Python's default (Hypothesis raises it while a test runs, hiding deep-nesting bugs)
    signal.setitimer(signal.ITIMER_PROF, CASE_SECONDS)  # CPU time (user + system) of this process
    try:
        out = fg.run_in_process(case, d)
    finally:
        signal.setitimer(signal.ITIMER_PROF, 0)
        signal.signal(signal.SIGPROF, old)
        sys.setrecursionlimit(limit)
    assert "TimeoutError" not in out.escaped, f"hang: parc {' '.join(case.argv)}"  # type: ignore[attr-defined]
    prob = fg.problem(case, out, d)
    assert prob is None, f"{prob}: parc {' '.join(a[:80] for a in case.argv)}\n{out.stderr[-1500:]}"  # type: ignore[attr-defined]


@pytest.mark.parametrize("family", sorted(BUDGET))
def test_family_keeps_its_promises(family: str) -> None:
    @settings(max_examples=BUDGET[family], deadline=None, database=None, derandomize=True,
              phases=[Phase.explicit, Phase.generate], suppress_health_check=list(HealthCheck))
    @given(fg.FAMILIES[family]())
    def run(case: object) -> None:
        _check(case)

    t0 = time.monotonic()
    run()
    assert time.monotonic() - t0 < 600


@pytest.mark.slow
@pytest.mark.parametrize("family", ["images", "sidecars", "aliases", "wide"])
def test_expensive_family_keeps_its_promises(family: str) -> None:
    pytest.importorskip("cv2")

    @settings(max_examples=2, deadline=None, database=None, derandomize=True, phases=[Phase.generate],
              suppress_health_check=list(HealthCheck))
    @given(fg.FAMILIES[family]())
    def run(case: object) -> None:
        _check(case)

    run()


# -- every failure the fuzzer found, kept as a regression (found on PARC 0.2 by the families named) --------
REGRESSIONS = [
    fg.Case("dup_names", ["library", "validate", "{d}/lib.yaml"],
            {"lib.yaml": b'terminals: [a, b]\ngoals: [G, H]\ngoal_prior: {G: 1, "G ": 0, H: 1}\nrules:\n  G: a\n  H: b\n'},
            oracle="refuse"),
    fg.Case("one_action_noise", ["library", "validate", "{d}/lib.yaml"],
            {"lib.yaml": b"terminals: [a]\ngoals: [G]\nrules:\n  G: a\nnoise: {mislabeled: 1.0}\n"}, oracle="refuse"),
    fg.Case("huge_numbers", ["library", "sample", "{d}/lib.yaml", "-n", "300", "--seed", "2"],
            {"lib.yaml": b"terminals: [t0, t1]\ngoals: {G0: 1.7e+308, G1: 1.7e+308}\nrules:\n  G0: t0\n  G1: t1\n"},
            oracle="goals=G0,G1"),
    fg.Case("line_ends", ["recognize", "--json", "{d}/lib.yaml"],
            {"lib.yaml": b"terminals: [a, b]\ngoals: [G, H]\nrules:\n  G: a, b\n  H: [b, a]\n"}, b"a\rb\r", oracle="lines=2"),
    fg.Case("deep_bodies", ["recognize", "{d}/lib.yaml"],
            {"lib.yaml": b'terminals: [a, b]\ngoals: [G]\nrules:\n  G: "' + b"(" * 450 + b"a" + b")" * 450 + b', b"\n'}, b"a\n"),
    fg.Case("encodings", ["recognize", "--encoding", "punycode", "{d}/lib.yaml"],
            {"lib.yaml": b"terminals: [a, b]\ngoals: [G]\nrules:\n  G: a, b\n"}, b"a\n"),
    fg.Case("self_repetition", ["recognize", "{d}/lib.yaml"],
            {"lib.yaml": b'terminals: [a, b]\ngoals: [G0, G1]\nrules:\n  G0: ["G0{1,3}", "a"]\n  G1: b\n'}, b"a\nb\na\n"),
    fg.Case("expansion", ["recognize", "{d}/lib.yaml"],
            {"lib.yaml": b'terminals: [a, b]\ngoals: [G]\nrules:\n  G: "((a{20}){20}){20}"\n'}, b"a\n"),
    # round 2 (issue 22), found on commit 85359fb by `fuzz_grammar.py --families expansion,wide --seed 5`:
    # parc sim rendered a 1,200-action plan (93,000 frames) for minutes; now refused by --max-frames
    fg.Case("expansion", ["sim", "{d}/lib.yaml", "-o", "{d}/out", "-n", "1", "--width", "64", "--height", "48"],
            {"lib.yaml": b'terminals: [a, b]\ngoals: [G]\nrules:\n  G: "(((a){15}){8}){10}"\n'}, b"a\nb\n"),
    # recognize on 10^5 terminals took 18.5 CPU s (building the recognizer's per-terminal tables); now refused
    fg.Case("wide", ["recognize", "{d}/lib.yaml"],
            {"lib.yaml": ("terminals: [" + ", ".join(f"t{k}" for k in range(100_000))
                          + "]\ngoals: [G, H]\nrules:\n  G: t0, t1\n  H: t2, t3\n").encode()}, b"t0\nt1\n"),
]


@pytest.mark.parametrize("case", REGRESSIONS, ids=lambda c: c.family)
def test_found_failures_stay_fixed(case: object) -> None:
    _check(case)


# -- found by the round-2 campaign (seed 42, commit 66f2504): `recognize` (auto) on small grammar libraries whose
# reachable state space is just under the auto bound (28,945 of 60,000 states) spent 14 CPU s building the exact
# recognizer before the first observation. Fixed by issue 21's batched state compilation (CompiledModel.
# _compile_many) and the cheaper exact step: 6.3 and 3.9 CPU s on the merged code (the machine under load).
# Slow (each case costs its seconds).
KNOWN_SLOW = {
    "seed42-437": b'terminals: ["mpt", "e(xoDb, rJWW1d)", "ITZ4jD(DAu, zqg)"]\ngoals: {G0: 2, G1: 1.7e+308}\nrules:\n  G0: ["ITZ4jD(DAu, zqg), [[ITZ4jD(DAu, zqg)]], <[<e(xoDb, rJWW1d), ITZ4jD(DAu, zqg), ITZ4jD(DAu, zqg)>], [(e(xoDb, rJWW1d), e(xoDb, rJWW1d))], (ITZ4jD(DAu, zqg))?, [ITZ4jD(DAu, zqg){1,3}]>, [[(<ITZ4jD(DAu, zqg), ITZ4jD(DAu, zqg), S0, S0>){3,5}]]", "ITZ4jD(DAu, zqg), (<e(xoDb, rJWW1d)+, S0>, [e(xoDb, rJWW1d)], (ITZ4jD(DAu, zqg)){20}, [<S0, ITZ4jD(DAu, zqg), mpt>]){3,5}", "S0, [(S0, mpt){1,20}], [<e(xoDb, rJWW1d), mpt, ITZ4jD(DAu, zqg)>]", "mpt"]\n  G1: ["S0, [[[<ITZ4jD(DAu, zqg), mpt, mpt, e(xoDb, rJWW1d)>]]]", "mpt"]\n  S0:\n    - {body: "e(xoDb, rJWW1d), [ITZ4jD(DAu, zqg)]", probability: 1.0e-05}\n    - {body: "mpt", probability: 0.7089932315040112}\n    - {body: "ITZ4jD(DAu, zqg)", probability: 1.7e+308}\n',
    "seed42-362": b'terminals: ["eZ(Z7q, GPx)", "LVR(i, eGz)"]\ngoals: {G0: 4.109548865451926e-297}\nrules:\n  G0:\n    - {body: "S0, [LVR(i, eGz){20}], ((LVR(i, eGz)+, (LVR(i, eGz), LVR(i, eGz), S1), eZ(Z7q, GPx), S0){20}, (S1, S0)), [(S1, eZ(Z7q, GPx))*]", probability: 3}\n    - {body: "LVR(i, eGz), LVR(i, eGz), (S0, eZ(Z7q, GPx), S0), [[(S0, S0, LVR(i, eGz), S0)*]]", probability: 1.7e+308}\n  S0: ["LVR(i, eGz)", "eZ(Z7q, GPx)"]\n  S1:\n    - {body: "eZ(Z7q, GPx), [(LVR(i, eGz)*, LVR(i, eGz))], eZ(Z7q, GPx){1,3}", probability: 1.7e+308}\n    - {body: "LVR(i, eGz), [[(eZ(Z7q, GPx), LVR(i, eGz)){20}]], [[[(LVR(i, eGz), eZ(Z7q, GPx)){2}]]]", probability: 1}\n    - {body: "eZ(Z7q, GPx)", probability: 2}\nnoise: {mislabeled: 0.0, missing: 0.03, extraneous: 0.221229454515601}\n',
}


@pytest.mark.slow
@pytest.mark.parametrize("name", sorted(KNOWN_SLOW))
def test_known_slow_auto_recognition(name: str) -> None:
    d = Path(tempfile.mkdtemp(prefix="parc-fg-"))
    out = fg.run_in_process(fg.Case("grammar", ["recognize", "--json", "{d}/lib.yaml"], {"lib.yaml": KNOWN_SLOW[name]}, b"\n"), d)
    assert out.code == 0 and out.cpu < 10.0, f"{out.cpu:.1f} CPU s"
