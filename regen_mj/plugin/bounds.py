"""The accepted range of every numeric config key of the native plugins (config_bounds.toml).

One table for both sides: `setup.py` writes it into ``config_bounds.h`` for the plugins' init
(elemrd.c refuses a key outside its range, naming it), and `check_config` holds every config the
Python side writes to the same ranges, with the same words, before MuJoCo compiles it. This
module imports only the standard library (setup.py loads it from its file, before the package
exists); `check_config` imports the package's `ParameterError` when it raises.
"""

from __future__ import annotations

import math
import re
import sys
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Mapping

TABLE = Path(__file__).resolve().parent / "config_bounds.toml"
SMALLEST_NORMAL = sys.float_info.min  # 2.2e-308: a nonzero number below it is subnormal
# One number as both sides parse it (config.c scan_number): sign, digits with an optional point and
# exponent, or inf / infinity / nan in any case; no hex, underscores or non-ASCII digits.
NUMBER = re.compile(r"[+-]?(?:infinity|inf|nan|(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?)", re.IGNORECASE | re.ASCII)
LIST_SEPARATORS = re.compile(r"[ \t\n,]+")  # config.c read_list


@dataclass(frozen=True)
class Bound:
    """One config key's accepted values: [low, high] (open where marked), +inf where ``inf``,
    whole numbers where ``integer``, every element where ``list``; never NaN or subnormal."""

    plugin: str
    key: str
    unit: str
    low: float
    high: float
    param: str
    low_open: bool = False
    high_open: bool = False
    inf: bool = False
    integer: bool = False
    list: bool = False
    source: str = ""

    def text(self) -> str:
        """The accepted range in words, e.g. "accepted range is above 0 to 1e+09 ohm, or inf"."""
        low = f"{'above ' if self.low_open else ''}{self.low:g}"
        high = f"{'below ' if self.high_open else ''}{self.high:g}"
        what = "a whole number " if self.integer else ""
        each = "each value " if self.list else ""
        unit = "" if self.unit == "-" else f" {self.unit}"
        return f"accepted range is {each}{what}{low} to {high}{unit}{', or inf' if self.inf else ''}"

    def accepts(self, value: float) -> bool:
        if math.isnan(value):
            return False
        if math.isinf(value):
            return self.inf and value > 0
        if value != 0 and abs(value) < SMALLEST_NORMAL:
            return False
        if self.integer and value != math.floor(value):
            return False
        above = value > self.low if self.low_open else value >= self.low
        below = value < self.high if self.high_open else value <= self.high
        return above and below


def load(path: Path = TABLE) -> dict[str, Bound]:
    """Every bound by key (the keys are distinct across the plugins: the C looks them up by key)."""
    table: dict[str, Bound] = {}
    for plugin, keys in tomllib.loads(path.read_text()).items():
        for key, fields in keys.items():
            if key in table:
                raise ValueError(f"{path.name}: key {key!r} appears for two plugins")
            table[key] = Bound(plugin=plugin, key=key, **fields)
    return table


_table: dict[str, Bound] | None = None


def bounds() -> dict[str, Bound]:
    """The shipped table (read once)."""
    global _table
    if _table is None:
        _table = load()
    return _table


def message(bound: Bound, text: str) -> str:
    """What both sides say for a refused value (elemrd.c prints the same words)."""
    return f"regen_mj.{bound.plugin}: config {bound.key} = '{text}' ({bound.param}): {bound.text()}"


def refusal(key: str, text: str) -> str | None:
    """The message for config ``key`` = ``text`` if its table refuses it, else None (a key the
    table does not bound)."""
    bound = bounds().get(key)
    if bound is None or text == "":  # "" is an absent key to MuJoCo's config API (and to the C)
        return None
    parts = [p for p in LIST_SEPARATORS.split(text) if p] if bound.list else [text.strip(" ")]
    for part in parts:
        if not NUMBER.fullmatch(part) or not bound.accepts(float(part)):
            return message(bound, text)
    return None


def check_config(config: Mapping[str, str]) -> None:
    """ParameterError (one line: key, value, parameter, range) for the first refused key of a
    plugin ``config`` (an instance's key -> value text)."""
    for key, text in config.items():
        problem = refusal(key, text)
        if problem is not None:
            from ..errors import ParameterError

            raise ParameterError(problem)


def c_header(table: Mapping[str, Bound]) -> str:
    """config_bounds.h: the table as a C array (setup.py writes it before compiling the plugin)."""

    def number(x: float) -> str:
        return repr(float(x)) if math.isfinite(x) else "INFINITY"

    def string(s: str) -> str:
        return '"' + s.replace("\\", "\\\\").replace('"', '\\"') + '"'

    rows = [f"  {{{string(b.key)}, {string(b.plugin)}, {string(b.param)}, {string(b.text())}, {number(b.low)}, "
            f"{number(b.high)}, {int(b.low_open)}, {int(b.high_open)}, {int(b.inf)}, {int(b.integer)}}},"
            for b in table.values()]
    return "\n".join([
        "// Generated by setup.py from regen_mj/plugin/config_bounds.toml (regen_mj/plugin/bounds.py). Do not edit.",
        "#include <math.h>",
        "typedef struct {",
        "  const char* key; const char* plugin; const char* param; const char* text;",
        "  double low, high; int low_open, high_open, inf, integer;",
        "} ConfigBound;",
        "static const ConfigBound kConfigBounds[] = {",
        *rows,
        "};",
        f"#define NCONFIGBOUND {len(rows)}",
        "",
    ])
