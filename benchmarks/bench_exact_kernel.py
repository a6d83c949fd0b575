"""The exact recognizer's compiled step against its numpy step (issue 22): the same beliefs, and the CPU per observation.

For each shipped library (own noise; with and without sequential goals) one stream of sampled scenarios is
filtered twice in this process, with ``PARC_KERNELS=numpy`` and with the compiled step in blocks of 64
(``ExactRecognizer.observe_many``); every belief must be equal (dataclass equality: every float bit for bit),
and the CPU time per observation of each is printed (interleaved, twice; the better of the two). Needs numba (the ``fast`` extra) and
the shipped libraries' files (``PARC_ASSET_MIRROR`` for the PARC-PR ones). Run::

    PARC_ASSET_MIRROR=../shared/data python benchmarks/bench_exact_kernel.py [--observations 300]
"""

from __future__ import annotations

import argparse
import os
import sys
import time
import warnings

LIBRARIES = ("teadomain", "kitchen-coco", "exp2", "exp2-raw", "paper-exp2")


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n", 1)[0])
    p.add_argument("--observations", type=int, default=300, help="observations per stream (300)")
    p.add_argument("--libraries", default=",".join(LIBRARIES))
    a = p.parse_args()
    warnings.simplefilter("ignore")
    from parc.corpus import load_library
    from parc.recognition import exact_kernel
    from parc.recognition.exact import ExactRecognizer
    from parc.synth.scenarios import sample_scenarios

    if not exact_kernel.enabled():
        print(f"the compiled step is off: {exact_kernel.why_not()}")
        return 1
    print(f"load average {os.getloadavg()[0]:.1f} at the start")
    print(f"{'library':<14} {'seq':>5} {'states':>7} {'obs':>5} {'beliefs':>10} {'numpy µs/obs':>14} {'compiled µs/obs':>16}")
    bad = 0
    for name in [x for x in a.libraries.split(",") if x]:
        lib = load_library(name)
        stream = [s for sc in sample_scenarios(lib, max(10, a.observations // 3), seed=7) for s in sc.observed]
        stream = stream[: a.observations]
        for seq in (False, True):
            cost: dict[str, list[float]] = {"numpy": [], "numba": []}
            got: dict[str, list[object]] = {}
            n_states = 0
            for mode in ("numpy", "numba", "numpy", "numba"):
                os.environ["PARC_KERNELS"] = mode
                rec = ExactRecognizer(lib, explain_k=0, sequential_goals=seq, max_states=60_000)
                n_states = rec.stats["n_reachable"]
                t0 = time.process_time()
                out = []
                for i in range(0, len(stream), 64):
                    out += rec.observe_many(stream[i : i + 64])
                cost[mode].append(1e6 * (time.process_time() - t0) / max(len(stream), 1))
                got.setdefault(mode, out)
            same = got["numpy"] == got["numba"]
            bad += not same
            med = {m: min(v) for m, v in cost.items()}  # the better of two (the first pays loading)
            print(f"{name:<14} {seq!s:>5} {n_states:>7} {len(stream):>5} {'identical' if same else 'DIFFERENT':>10} "
                  f"{med['numpy']:>14.0f} {med['numba']:>16.0f}", flush=True)  # fmt: skip
    os.environ.pop("PARC_KERNELS", None)
    print(f"load average {os.getloadavg()[0]:.1f} at the end")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
