"""``regen-mj presets``: list the shipped vehicle, weights and generator files by name."""

from __future__ import annotations

import argparse

from .output import dumps


def add_parser(sub) -> None:
    presets = sub.add_parser("presets", help="list the shipped vehicle, weights and generator files by name")
    presets.add_argument("--json", action="store_true", help="print one JSON object (name, description, path)")


def cmd(args: argparse.Namespace) -> int:
    from ..presets import KINDS, available, describe, packaged

    table = {kind: {name: {"description": describe(kind, name), "path": str(packaged(kind, name))}
                    for name in available(kind)} for kind in KINDS}
    if args.json:
        print(dumps(table))
        return 0
    for kind, entries in table.items():
        print(f"{kind} (--{kind} NAME): {KINDS[kind][3]}")
        width = max(map(len, entries), default=0)
        for name, entry in entries.items():
            print(f"  {name:<{width}}  {entry['description']}")
        if not entries:
            print("  (none shipped)")
    return 0
