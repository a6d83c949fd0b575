"""``parc library show | validate | draw | convert | sample | generate | list``: plan libraries (docs/plan-library-format.md).

LIB is a YAML file (``.yaml``/``.yml``), a PARC-PR integer file (``.txt``) or an example name
(``parc library list``). Bad input exits with code 2 and a ``file:line`` message.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
import warnings
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Any

from parc.cli._args import (
    add_json,
    add_out,
    add_overwrite,
    message,
    print_json,
    probability,
    refuse_existing,
    seed_number,
    whole_number,
)
from parc.cli._shared import LIB_HELP, add_group
from parc.cli.fit import register as register_fit
from parc.errors import ConfigError, PlanLibraryError
from parc.plan.library import PlanLibrary

if TYPE_CHECKING:
    from parc.cli._shared import SubParsers

__all__ = ["register"]

_count = whole_number(0)
_dimension = whole_number(0)  # 0 reaches the generator, which names the parameter (n_actions: expected …)


def _command(
    sub: SubParsers, name: str, func: Callable[[argparse.Namespace], int], *, help: str, description: str
) -> argparse.ArgumentParser:
    s = sub.add_parser(name, help=help, description=description)
    s.set_defaults(func=func)
    return s


def _output(s: argparse.ArgumentParser, help: str, **kw: Any) -> None:
    """``-o/--out`` (``--output`` its older spelling) and ``--overwrite``."""
    add_out(s, help, aliases=("--output",), **kw)
    add_overwrite(s)


def register(subparsers: SubParsers) -> None:
    sub = add_group(
        subparsers,
        "library",
        help="show, validate, draw, convert, sample and generate plan libraries",
        description="Work with plan libraries. LIB is " + LIB_HELP + ". The file format is documented in "
        "docs/plan-library-format.md.",
        dest="library_command",
    )

    s = _command(
        sub,
        "show",
        _show,
        help="print a library's goals, actions, rules and noise model",
        description="Print a library.",
    )
    s.add_argument("lib", metavar="LIB", help=LIB_HELP)
    s.add_argument("--yaml", action="store_true", help="print the library in the YAML format instead of a summary")
    add_json(s, "print the library as JSON (the YAML format's structure)")

    s = _command(
        sub,
        "validate",
        _validate,
        help="check a library file; errors and warnings name file:line",
        description="Check plan library files. Exit 0 when valid, 2 otherwise (each problem names file:line).",
    )
    s.add_argument("files", metavar="FILE", nargs="+", help=LIB_HELP)
    s.add_argument(
        "--strict", action="store_true", help="treat warnings (normalised probabilities, unreachable symbols) as errors"
    )
    add_json(s, "one JSON object per file on standard output (ok, counts, errors, warnings)")

    s = _command(
        sub,
        "draw",
        _draw,
        help="draw the AND/OR trees (DOT; SVG/PNG/PDF with Graphviz)",
        description="Draw a library's AND/OR trees as in the paper's Fig. 3. The DOT source is always written; "
        ".svg, .png and .pdf need the Graphviz program 'dot'.",
    )
    s.add_argument("lib", metavar="LIB", help=LIB_HELP)
    _output(s, "output file: .dot, .gv, .svg, .png or .pdf", required=True, metavar="FILE")
    s.add_argument(
        "--layout",
        choices=("auto", "tree", "graph"),
        default="auto",
        help="tree per goal, shared graph, or auto (default)",
    )

    s = _command(
        sub,
        "convert",
        _convert,
        help="convert between formats (YAML, PARC-PR .txt)",
        description="Read IN (any LIB) and write -o OUT in the format its suffix names (.yaml/.yml, PARC-PR .txt).",
    )
    s.add_argument("input", metavar="IN", help=LIB_HELP)
    s.add_argument(
        "output", metavar="OUT", type=Path, nargs="?", help="(deprecated: use -o OUT) output file, positional"
    )
    _output(s, "output file (.yaml, .yml or .txt)", metavar="OUT")

    s = _command(
        sub,
        "sample",
        _sample,
        help="sample scenarios (goal, true actions, noisy observations) as JSON lines",
        description="Sample executions of a library with its noise model (docs/plan-library-format.md, 'Scenario sampler').",
    )
    s.add_argument("lib", metavar="LIB", help=LIB_HELP)
    s.add_argument("-n", type=_count, default=10, help="number of scenarios (default 10)")
    s.add_argument("--seed", type=seed_number, default=0, help="random seed (default 0)")
    _output(s, "write JSON lines here (default: standard output)", metavar="FILE")
    s.add_argument(
        "--mode",
        choices=("authors", "uniform"),
        default=None,
        help="execution model (default: the library's 'mode:' field, else authors)",
    )
    s.add_argument("--clean", action="store_true", help="ignore the library's noise model (perfect observations)")
    s.add_argument(
        "--interleave",
        type=_count,
        default=None,
        metavar="K",
        help="K plans of distinct goals merged in random order, written as timed JSON lines with the goal of each "
        "observation (docs/time-and-concurrency.md)",
    )
    add_json(s, "JSON lines on standard output (the default output format; accepted for uniformity)")

    from parc.synth.generator import PRESETS

    s = _command(
        sub,
        "generate",
        _generate,
        help="generate a random library (Massardi et al.'s generator or alternating AND/OR trees)",
        description="Generate a random plan library from a preset and/or explicit parameters. Presets: "
        + "; ".join(f"{k} ({v.describe()})" for k, v in PRESETS.items()),
    )
    s.add_argument("--preset", choices=sorted(PRESETS), help="start from a named parameter set")
    s.add_argument("--seed", type=seed_number, default=0, help="random seed (default 0)")
    _output(s, "output file (.yaml or .txt; default: YAML on standard output)", metavar="FILE")
    s.add_argument(
        "--actions", type=_dimension, dest="n_actions", help="number of terminal actions (symbols per level)"
    )
    s.add_argument("--goals", type=_dimension, dest="n_goals", help="number of goals")
    s.add_argument(
        "--depth", type=_dimension, help="levels counting root, goal, sub-goals and actions (4 = 9-action plans)"
    )
    s.add_argument("--and", type=_dimension, dest="and_branching", help="AND branching (children per rule)")
    s.add_argument("--or", type=_dimension, dest="or_branching", help="OR branching (rules per non-terminal)")
    s.add_argument(
        "--order-probability", type=probability, help="probability that two siblings are ordered (default 1/3)"
    )
    s.add_argument("--family", choices=("massardi", "alternating"), help="generator family (default massardi)")
    s.add_argument("--name", help="library name (default: the preset's name)")
    add_json(s, "print the library as JSON (the YAML format's structure) instead of YAML")

    s = _command(sub, "list", _list, help="list the example libraries", description="List the example library names.")
    add_json(s, "a JSON list of {name, description} on standard output")
    register_fit(sub)  # parc library fit (parc.cli.fit)


def _load(spec: str) -> PlanLibrary:
    from parc.corpus import load_library

    return load_library(spec)


def _show(args: argparse.Namespace) -> int:
    lib = _load(args.lib)
    if args.json or args.yaml:
        _print_library(lib, as_json=args.json)
    else:
        print(lib.summary())
    return 0


def _print_library(lib: PlanLibrary, *, as_json: bool) -> None:
    """The library in the YAML format on standard output, or its structure as JSON."""
    from parc.plan.io import dump_library

    if as_json:
        import yaml

        print_json(yaml.safe_load(dump_library(lib)))
    else:
        sys.stdout.write(dump_library(lib))


def _write_library(lib: PlanLibrary, out: Path, overwrite: bool) -> None:
    """Write ``lib`` to ``out`` in the format its suffix names (an existing file only with --overwrite)."""
    from parc.corpus import save_library

    refuse_existing(out, overwrite)
    message(f"wrote {save_library(lib, out)}")


def _validate(args: argparse.Namespace) -> int:
    from parc.corpus import load_library
    from parc.plan.library import PlanLibraryWarning

    bad = 0
    for f in args.files:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always", PlanLibraryWarning)
            try:
                lib = load_library(f)
            except PlanLibraryError as err:
                print(f"parc: error: {err}", file=sys.stderr)
                bad += 1
                if args.json:
                    print_json({"file": f, "ok": False, "errors": [str(err)], "warnings": []})
                continue
        for w in caught:
            print(f"parc: warning: {w.message}", file=sys.stderr)
        ok = not (caught and args.strict)
        bad += not ok
        counts = {
            "goals": len(lib.goals),
            "nonterminals": len(lib.nonterminals),
            "actions": len(lib.terminals),
            "rules": len(lib.rules),
        }
        if args.json:
            print_json({"file": f, "ok": ok, **counts, "errors": [], "warnings": [str(w.message) for w in caught]})
        elif ok:
            print(
                f"{f}: ok ({counts['goals']} goals, {counts['nonterminals']} non-terminals, "
                f"{counts['actions']} actions, {counts['rules']} rules)"
            )
    return 2 if bad else 0


def _draw(args: argparse.Namespace) -> int:
    from parc.plan.draw import draw

    lib = _load(args.lib)
    refuse_existing(args.out, args.overwrite)
    for p in draw(lib, args.out, layout=args.layout):
        message(f"wrote {p}")
    return 0


def _convert(args: argparse.Namespace) -> int:
    if args.output is not None and args.out is not None:
        msg = f"convert: give the output once (-o {args.out}), not also as the positional OUT {args.output}"
        raise ConfigError(msg)
    if args.output is not None:
        message("warning: the positional OUT of 'parc library convert' is deprecated; use -o OUT")
    out = args.out if args.out is not None else args.output
    if out is None:
        msg = "convert: expected the output file (-o OUT, e.g. -o library.yaml)"
        raise ConfigError(msg)
    _write_library(_load(args.input), out, args.overwrite)
    return 0


def _sample(args: argparse.Namespace) -> int:
    import json

    from parc.plan.execution import ExecutionModel
    from parc.plan.noise import NoiseModel
    from parc.synth.scenarios import sample_scenarios, save_scenarios, scenario_to_dict

    lib = _load(args.lib)
    if args.clean:  # keep the extraneous distribution: it declares distractor actions (no rates: no effect)
        lib = lib.with_noise(NoiseModel(extraneous_distribution=lib.noise.extraneous_distribution))
    if args.interleave:
        return _sample_interleaved(args, lib)
    scen = sample_scenarios(
        lib,
        args.n,
        seed=args.seed,
        execution=ExecutionModel(lib, mode="uniform" if (args.mode or lib.mode) == "uniform" else "authors"),
    )
    if args.out is None:
        for s in scen:
            sys.stdout.write(json.dumps(scenario_to_dict(s), ensure_ascii=False, separators=(", ", ": ")) + "\n")
    else:
        refuse_existing(args.out, args.overwrite)
        save_scenarios(args.out, scen)
        message(f"wrote {len(scen)} scenarios to {args.out}")
    return 0


def _sample_interleaved(args: argparse.Namespace, lib: Any) -> int:
    import json

    from parc.synth.interleave import interleaved_records, sample_interleaved

    try:
        scen = sample_interleaved(lib, args.n, k=args.interleave, seed=args.seed)
    except ValueError as err:
        raise ConfigError(f"--interleave {args.interleave}: {err}") from err
    lines = [json.dumps(r, ensure_ascii=False) + "\n" for r in interleaved_records(scen)]
    if args.out is None:
        sys.stdout.writelines(lines)
    else:
        refuse_existing(args.out, args.overwrite)
        args.out.write_text("".join(lines), encoding="utf-8")
        message(f"wrote {len(scen)} interleaved scenarios to {args.out}")
    return 0


def _generate(args: argparse.Namespace) -> int:
    from parc.synth.generator import generate_library, generate_preset

    keys = ("n_actions", "n_goals", "depth", "and_branching", "or_branching", "order_probability", "family")
    given = {k: getattr(args, k) for k in keys if getattr(args, k) is not None}
    if args.preset:
        lib = generate_preset(args.preset, seed=args.seed, **given)
        if args.name:
            lib = dataclasses.replace(lib, name=args.name)
    else:
        missing = [f"--{k.removeprefix('n_')}" for k in ("n_actions", "n_goals") if k not in given]
        if missing:
            msg = f"generate: expected --preset or both --actions and --goals; missing {' and '.join(missing)}"
            raise ConfigError(msg)
        lib = generate_library(seed=args.seed, name=args.name or "", **given)
    if args.out is None:
        _print_library(lib, as_json=args.json)
    else:
        _write_library(lib, args.out, args.overwrite)
    return 0


def _list(args: argparse.Namespace) -> int:
    from parc.assets import is_present
    from parc.corpus import example_description, list_examples
    from parc.corpus.named import required_asset

    names = list_examples()
    if args.json:
        rows = []
        for n in names:
            asset = required_asset(n)
            rows.append(
                {
                    "name": n,
                    "description": example_description(n),
                    "asset": asset,
                    "asset_present": None if asset is None else is_present(asset),
                }
            )
        print_json(rows)
        return 0
    width = max(len(n) for n in names)
    for n in names:
        asset = required_asset(n)
        need = ""
        if asset is not None:
            state = "present" if is_present(asset) else "not fetched yet: parc models fetch " + asset
            need = f"  [needs asset {asset}: {state}]"
        print(f"{n:<{width}}  {example_description(n)}{need}")
    return 0
