"""``parc recognize LIB [INPUT]``: goal recognition over a stream of observed symbols.

Input (a file, or standard input when INPUT is absent or ``-``; INPUT may come before or after the options),
read line by line as it arrives:

- plain text: one observed symbol per line (blank lines and lines starting with ``#`` are skipped);
- JSON lines (the first non-blank line starts with ``{``): scenario records as written by
  :func:`parc.synth.scenarios.save_scenarios` — each record is recognised from a fresh belief over its
  ``observed`` list, and its true ``goal`` is reported next to the estimate
  (read by :func:`parc.traces.read_observations`).

Input is read as bytes and decoded with ``--encoding`` (default UTF-8, whatever the locale); a bad byte, a
line over the input limit (``PARC_MAX_INPUT_BYTES``) or a malformed JSON line is exit 2 naming
``file:line`` or ``<stdin>:line`` (and the byte offset), after the observations before it were printed.

Output, per observation: the top goals with their probabilities and the most probable next actions;
a table with bars on a terminal, one plain line otherwise; with ``--json`` the event records of
:mod:`parc.events` (the same as ``parc run --json`` and ``events.jsonl``, docs/schema/events.schema.json): a
``header`` (schema version, PARC version, input, library name and sha256, recognizer), then per observation an
``observation`` record (``symbol``; ``frame`` and the time fields null) and a ``belief`` record
(``GoalBelief.to_dict()``), both with ``scenario`` and ``true_goal`` for scenario input; ``explanations`` is
empty without ``--explain`` (and not computed). Unknown symbols are uninformative
(a warning on standard error, flag ``unknown_symbol``); an empty input prints nothing.

Long inputs: memory is flat (observations are streamed, never held); standard input is answered observation by
observation; a file is read in blocks of 256 observations, each recognised in one call (the exact recognizer's
compiled step, :mod:`parc.recognition.exact_kernel`: the same numbers) and written at once, its output flushed
every 0.1 s; on a terminal, a progress line on standard error. The cost per observation is in docs/benchmarks.md
("Long inputs").
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Sequence
from typing import Any, TextIO

from parc.cli._args import positive_float, probability, seed_number, text_encoding, whole_number
from parc.defaults import PARTICLES, RECOGNIZER
from parc.recognition.base import GoalRecognizer
from parc.recognition.belief import GoalBelief
from parc.traces import open_observations, read_observations

__all__ = ["register"]

_positive_int = whole_number(1)
_particles = whole_number(1, 10_000_000)  # 10**7 particles are ~2 GB of beliefs
_budget = positive_float("budget in milliseconds")
_probability = probability


class _RecognizeParser(argparse.ArgumentParser):
    """Accepts INPUT after the options too (``parc recognize exp2 --exact --json traces.jsonl``).

    argparse matches the optional INPUT positional together with LIB, before any option, so a file named
    after the options is left over as "unrecognized"; a single leftover that is not an option becomes INPUT
    when INPUT was not given before the options.
    """

    def parse_known_args(  # type: ignore[override]
        self, args: Sequence[str] | None = None, namespace: argparse.Namespace | None = None
    ) -> tuple[argparse.Namespace, list[str]]:
        ns, extras = super().parse_known_args(args, namespace)
        if getattr(ns, "input", "-") is None:
            if len(extras) == 1 and (extras[0] == "-" or not extras[0].startswith("-")):
                ns.input, extras = extras[0], []
            else:
                ns.input = "-"
        return ns, extras


def register(subparsers: Any) -> None:
    p = subparsers.add_parser(
        "recognize",
        help="recognise goals and predict next actions from observed symbols (one per line, or a scenario file)",
        description="Goal recognition (paper §III-B) over observed symbols read one per line, or over the "
        "scenarios of a JSON lines file from the sampler. Prints, per observation, the top goals and the next "
        "actions. See docs/recognition.md.",
    )
    p.add_argument("library", metavar="LIB", help="plan library: a .yaml file, a PARC-PR .txt file or an example name")
    p.__class__ = _RecognizeParser  # INPUT may follow the options (see _RecognizeParser)
    p.add_argument("input", metavar="INPUT", nargs="?", default=None, help="input file (default: standard input)")
    which = p.add_mutually_exclusive_group()
    which.add_argument(
        "--recognizer",
        "-r",
        default=None,
        metavar="SPEC",
        help="auto (default: exact when the state space is small, else the particle filter), exact, or "
        "pf:N[:proposal[:resampling]] (e.g. pf:1000, pf:1000:bootstrap)",
    )
    which.add_argument(
        "--particles", "-n", type=_particles, default=None, metavar="N", help="the particle filter with N particles"
    )
    which.add_argument("--exact", action="store_true", help="use the exact Bayesian recognizer")
    p.add_argument("--budget-ms", type=_budget, metavar="B", help="per-observation time budget in ms (auto: its choice of exact or pruned step, default 1; pf: adapts the particles)")
    p.add_argument("--seed", type=seed_number, default=None, metavar="S", help="random seed (particle filter)")
    p.add_argument(
        "--proposal",
        choices=("bootstrap", "adapted"),
        default=None,
        help="particle-filter proposal: adapted (default; exact wherever it fits) or bootstrap (the paper's)",
    )
    p.add_argument(
        "--resampling",
        choices=("optimal", "systematic", "multinomial"),
        default=None,
        help="particle-filter resampling (adapted proposal): optimal (default), systematic or multinomial",
    )
    p.add_argument(
        "--after-end",
        type=_probability,
        default=None,
        metavar="P",
        help="probability that a finished plan emits one more observation (default: the library's, else 0.01)",
    )
    p.add_argument(
        "--mode",
        choices=("authors", "uniform"),
        default=None,
        help="next-action law: authors (default: uniform over the allowed children) or uniform "
        "(uniform over the next terminals, OR probabilities honoured)",
    )
    p.add_argument("--top", type=_positive_int, default=3, metavar="K", help="goals and next actions shown (3)")
    p.add_argument("--sequential", action="store_true", help="sequential goals: a new plan may follow a finished one")
    p.add_argument(
        "--concurrent",
        type=_positive_int,
        default=None,
        metavar="N",
        help="at most N goals under way at once (default: the library's max_concurrent, else 1): prints the "
        "active goals, the attribution of each observation and the next actions of every plan "
        "(docs/time-and-concurrency.md)",
    )
    p.add_argument(
        "--durations",
        action=argparse.BooleanOptionalAction,
        default=None,
        help="use the library's duration laws on timed input (t_start/t_end JSON lines); default: when it has them",
    )
    p.add_argument("--explain", action="store_true", help="also print the most probable partial plan trees")
    p.add_argument(
        "--json",
        action="store_true",
        help="the event records as JSON lines: a header, then an observation and a belief record per observation",
    )
    p.add_argument(
        "--encoding",
        type=text_encoding,
        default="utf-8",
        metavar="ENC",
        help="text encoding of INPUT and standard input (default utf-8, whatever the locale; e.g. latin-1, utf-16)",
    )
    p.set_defaults(func=run)


def _build(args: argparse.Namespace) -> GoalRecognizer:
    from parc.corpus import load_library
    from parc.recognition.factory import choice_message, create_recognizer

    lib = load_library(args.library)
    args.loaded_library = lib  # for the --json header
    if args.exact:
        spec = "exact"
    elif args.particles is not None:
        spec = f"pf:{args.particles}"
    elif args.recognizer:
        spec = args.recognizer
    else:  # a particle-filter option alone asks for the particle filter
        spec = f"pf:{PARTICLES}" if args.proposal or args.resampling else RECOGNIZER
    extra: dict[str, Any] = {}
    if args.proposal is not None:
        extra["proposal"] = args.proposal
    if args.resampling is not None:
        extra["resampling"] = args.resampling
    if args.concurrent is not None:
        extra["concurrent"] = args.concurrent
    if args.durations is not None:
        extra["durations"] = args.durations
    rec = create_recognizer(
        lib,
        spec,
        seed=args.seed,
        budget_ms=args.budget_ms,
        after_end=args.after_end,
        mode=args.mode,
        sequential_goals=args.sequential,
        top_k=args.top,
        explain=args.explain,  # explanations are only printed with --explain: not computed without it
        **extra,
    )
    message = choice_message(rec)
    if message:
        print(f"parc recognize: {message}", file=sys.stderr)
    return rec


def _header(args: argparse.Namespace, rec: GoalRecognizer, where: str) -> dict[str, Any]:
    from parc.events import header_record
    from parc.launch import library_digest

    lib = args.loaded_library
    info = rec.belief.info
    return header_record(
        source=where,
        library={"name": lib.name, "sha256": library_digest(lib)},
        recognizer={"type": str(info.get("recognizer", type(rec).__name__)), "seed": args.seed},
    )


def _write_json(out: TextIO, record: dict[str, Any]) -> None:
    out.write(json.dumps(record, ensure_ascii=False, allow_nan=False, separators=(",", ":")) + "\n")


def _fmt_pairs(pairs: list[tuple[str, float]] | tuple[tuple[str, float], ...]) -> str:
    return ", ".join(f"{s} {p:.3f}" for s, p in pairs) or "-"


def _plain(b: GoalBelief, symbol: str, scenario: int | None, truth: str | None, k: int) -> str:
    head = f"t={b.n_observations}" if scenario is None else f"#{scenario} t={b.n_observations}"
    flags = f"  [{', '.join(sorted(b.flags))}]" if b.flags else ""
    true = f"  (true {truth})" if truth is not None else ""
    nxt = _fmt_pairs(b.next_actions) + _end_note(b)
    if "goal_set" in b.info:
        from parc.cli.recognize_concurrent import concurrent_line

        return concurrent_line(b, head, symbol, k) + true + flags
    return f"{head}  {symbol or '-'}  goals: {_fmt_pairs(b.ranking()[:k])}{true}  next: {nxt}{flags}"


def _end_note(b: GoalBelief) -> str:
    """Next actions are conditional on the plan going on; say how likely it is over."""
    p = float(b.info.get("p_end", 0.0))
    return f"  (plan over: {p:.2f})" if p >= 0.05 else ""


def _table(b: GoalBelief, symbol: str, scenario: int | None, truth: str | None, k: int) -> str:
    head = f"observation {b.n_observations}: {symbol or '-'}"
    if scenario is not None:
        head = f"scenario {scenario}, " + head + (f"   (true goal: {truth})" if truth else "")
    if b.flags:
        head += f"   [{', '.join(sorted(b.flags))}]"
    rank = b.ranking()[:k]
    w = max([len(g) for g, _ in rank] + [len(s) for s, _ in b.next_actions] + [4])
    lines = [head, "  goal" + " " * (w - 2) + "P"]
    for g, p in rank:
        lines.append(f"  {g:<{w}}  {p:6.3f}  {'█' * round(p * 30)}")
    lines.append("  next action" + " " * max(1, w - 9) + "P" + _end_note(b))
    for s, p in b.next_actions:
        lines.append(f"  {s:<{w}}  {p:6.3f}  {'█' * round(p * 30)}")
    return "\n".join(lines)


def run(args: argparse.Namespace) -> int:
    rec = _build(args)
    from parc.cli.recognize_concurrent import is_timed, run_timed

    if is_timed(args.input):
        return run_timed(rec, args)
    out: TextIO = sys.stdout
    tty = out.isatty() and not args.json
    live = tty and not sys.stdin.isatty()  # redraw one table in place (input is not typed on this terminal)
    current: int | None = None
    with open_observations(args.input, encoding=args.encoding) as (stream, where):
        if args.json:
            _write_json(out, _header(args, rec, where))
        bar = _Progress(stream, where) if sys.stderr.isatty() and not live else None
        # a stream (standard input) is answered observation by observation; a file's output is flushed
        # every 0.1 s (a write per observation costs more than the recognition on a long trace)
        live_input = where == "<stdin>"
        flush = _Every(0.1)
        items = read_observations(stream, where, encoding=args.encoding, total_limit=not live_input)
        # a file is read in blocks of observations, each recognised in one call (the exact recognizer's compiled
        # step) and written at once; standard input is answered observation by observation
        block = 1 if live_input else _BLOCK
        pending: list[tuple[int | None, str | None, str]] = []
        state: dict[str, Any] = {"current": None, "drawn": 0}
        it = iter(items)
        while True:
            try:
                item = next(it)
            except StopIteration:
                break
            except BaseException:  # bad input (or a stop) while reading: what was read before it is answered
                if pending:
                    out.write(_answer(rec, pending, args, state, tty, live))
                    out.flush()
                raise
            if bar is not None:
                bar.tick()
            pending.append(item)
            if len(pending) >= block:
                out.write(_answer(rec, pending, args, state, tty, live))
                pending.clear()
                if live_input or flush.due():
                    out.flush()
        if pending:
            out.write(_answer(rec, pending, args, state, tty, live))
        current = state["current"]
        out.flush()
        if bar is not None:
            bar.finish()
    if current is None and hasattr(rec, "attribution"):  # a plain stream with concurrent goals
        from parc.cli.recognize_concurrent import print_attribution

        print_attribution(rec, args.json, out)
    return 0


_BLOCK = 256  # observations of a file recognised per call (about 10 ms of work: the output still flows)


def _answer(
    rec: GoalRecognizer,
    items: list[tuple[int | None, str | None, str]],
    args: argparse.Namespace,
    state: dict[str, Any],
    tty: bool,
    live: bool,
) -> str:
    """The output of a block of observations (scenario, true goal, symbol): each run of observations of one
    scenario recognised by one ``observe_many`` where the recognizer has it (the same beliefs as one by one),
    a new scenario starting from a fresh belief."""
    from parc.events import block_lines

    parts: list[str] = []
    many = getattr(rec, "observe_block", None) or getattr(rec, "observe_many", None)
    i, n = 0, len(items)
    while i < n:
        scenario, truth, symbol = items[i]
        if scenario != state["current"]:
            rec.reset()
            state["current"] = scenario
        j = i + 1
        if symbol:
            while j < n and items[j][0] == scenario and items[j][2]:
                j += 1
            symbols = [it[2] for it in items[i:j]]
            beliefs = many(symbols) if many is not None and j - i > 1 else [rec.observe(s) for s in symbols]
        else:
            symbols, beliefs = [symbol], [rec.belief]
        if args.json:
            extra: dict[str, Any] = {"scenario": scenario, "true_goal": truth} if scenario is not None else {}
            parts.append(block_lines(symbols, beliefs, explanations=args.explain, **extra))
        else:
            k = args.top
            for sym, b in zip(symbols, beliefs, strict=True):
                text = _table(b, sym, scenario, truth, k) if tty else _plain(b, sym, scenario, truth, k)
                if args.explain:
                    text += "\n" + "\n".join("    " + line for line in b.explain().splitlines())
                if live and state["drawn"]:
                    parts.append(f"\x1b[{state['drawn']}F\x1b[J")  # back to the table's first line, clear below
                parts.append(text + ("\n" if live else "\n\n" if tty else "\n"))
                state["drawn"] = text.count("\n") + 1
        i = j
    return "".join(parts)


class _Every:
    """``due()`` is true at most once per ``seconds``."""

    def __init__(self, seconds: float) -> None:
        import time

        self.seconds, self.clock = seconds, time.monotonic
        self.last = self.clock()

    def due(self) -> bool:
        now = self.clock()
        if now - self.last < self.seconds:
            return False
        self.last = now
        return True


class _Progress:
    """A one-line progress report on standard error (a terminal only): observations read, the share of the input
    file, the rate; redrawn at most twice a second, so it costs nothing per observation."""

    def __init__(self, stream: Any, where: str) -> None:
        import os
        import time

        self.stream, self.where, self.n = stream, where, 0
        self.t0 = self.last = time.monotonic()
        try:
            self.size = os.fstat(stream.fileno()).st_size if where != "<stdin>" else 0
        except (OSError, AttributeError, ValueError):
            self.size = 0
        self.drawn = False

    def tick(self) -> None:
        self.n += 1
        if self.n & 255:
            return
        import time

        now = time.monotonic()
        if now - self.last < 0.5:
            return
        self.last = now
        share = ""
        if self.size:
            try:
                share = f", {100 * self.stream.tell() / self.size:.0f}% of {self.where}"
            except (OSError, ValueError):
                share = ""
        rate = self.n / max(now - self.t0, 1e-9)
        print(f"\rparc recognize: {self.n:,} observations{share} ({rate:,.0f}/s)", end="", file=sys.stderr, flush=True)
        self.drawn = True

    def finish(self) -> None:
        if self.drawn:
            print(file=sys.stderr)
