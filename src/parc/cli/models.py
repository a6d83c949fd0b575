"""``parc models list | fetch NAME | path NAME``: model weights and data assets (docs/assets.md).

Assets are downloaded once into the user cache directory and checked against their sha256;
``PARC_ASSET_MIRROR`` points at a local folder instead (no download).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from parc import assets
from parc.cli._shared import add_group
from parc.errors import AssetError

__all__ = ["register"]


def register(subparsers: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    sub = add_group(
        subparsers,
        "models",
        help="list, fetch and locate model weights and data assets",
        description="Model weights and third-party data PARC downloads instead of shipping (each file pinned by "
        "URL and sha256, cached in the user cache directory; PARC_ASSET_MIRROR=DIR uses a local folder instead).",
        dest="models_command",
    )

    s = sub.add_parser("list", help="every asset, its licence, size and whether it is present here")
    s.add_argument("--json", action="store_true", help="one JSON object per asset on stdout")
    s.set_defaults(func=_list)

    s = sub.add_parser("fetch", help="download assets into the cache (or check the mirror's copies)")
    s.add_argument("names", metavar="NAME", nargs="+", help="asset names (see 'parc models list'), or 'all'")
    s.add_argument("--json", action="store_true", help="print {asset: {file: path}} as JSON on stdout")
    s.set_defaults(func=_fetch)

    s = sub.add_parser("path", help="print the local path of an asset's files (fetching them when needed)")
    s.add_argument("name", metavar="NAME", help="asset name")
    s.add_argument("file", metavar="FILE", nargs="?", help="one file of the asset (default: every file)")
    s.add_argument("--no-fetch", action="store_true", help="fail instead of downloading a missing file")
    s.add_argument("--json", action="store_true", help="print {file: path} as JSON on stdout")
    s.set_defaults(func=_path)


def _list(args: argparse.Namespace) -> int:
    for name, a in sorted(assets.ASSETS.items()):
        st = assets.status(name)
        present = all(p is not None for p in st.values())
        if args.json:
            row = {
                "name": name,
                "description": a.description,
                "licence": a.licence,
                "homepage": a.homepage,
                "size": a.size,
                "present": present,
                "files": {f.name: {"url": f.url, "sha256": f.sha256, "path": str(st[f.name] or "")} for f in a.files},
            }
            print(json.dumps(row))
        else:
            mark = "present" if present else "missing"
            print(f"{name:<22} {mark:<8} {a.size / 1e6:5.1f} MB  {a.description}")
            print(f"{'':<22} licence: {a.licence}")
    if not args.json:
        print(f"cache: {assets.cache_root()}", file=sys.stderr)
        mirror = assets.mirror_root()
        if mirror is not None:
            print(f"mirror (PARC_ASSET_MIRROR): {mirror}", file=sys.stderr)
    return 0


def _fetch(args: argparse.Namespace) -> int:
    names = sorted(assets.ASSETS) if "all" in args.names else list(args.names)
    got: dict[str, dict[str, str]] = {}
    for name in names:
        files = assets.fetch(name)
        got[name] = {fname: str(path) for fname, path in files.items()}
        for fname, path in files.items():
            print(f"{name}: {fname} -> {path}", file=sys.stderr)
    if args.json:
        print(json.dumps(got))
    return 0


def _path(args: argparse.Namespace) -> int:
    if args.no_fetch:
        st = assets.status(args.name)
        wanted = [args.file] if args.file else list(st)
        found: dict[str, Path] = {}
        for fname in wanted:
            if fname not in st:
                assets.ASSETS[args.name].file(fname)  # raises the "no such file" error
            path = st[fname]
            if path is None:
                msg = f"asset {args.name!r} file {fname!r} is not present here (run `parc models fetch {args.name}`)"
                raise AssetError(msg)
            found[fname] = path
    elif args.file:
        found = {args.file: assets.fetch_file(args.name, args.file)}
    else:
        found = assets.fetch(args.name)
    if args.json:
        print(json.dumps({f: str(p) for f, p in found.items()}))
    else:
        for p in found.values():
            print(p)
    return 0
