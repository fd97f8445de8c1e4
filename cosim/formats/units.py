"""FMI/Modelica unit strings ("N.m", "N.s/m", "m/s2") as a factor and SI base exponents:
the one parser behind the units that the builders write into model descriptions and the
SSP export writes as ssc:BaseUnit."""
from __future__ import annotations

import math
import re

from cosim.errors import BuildError

__all__ = ["unit_base"]

# symbol -> (factor, exponents of kg m s A K mol cd rad)
_BASE = ("kg", "m", "s", "A", "K", "mol", "cd", "rad")
_SYMBOLS = {
    "1": (1.0, {}), "kg": (1.0, {"kg": 1}), "g": (1e-3, {"kg": 1}), "m": (1.0, {"m": 1}),
    "mm": (1e-3, {"m": 1}), "s": (1.0, {"s": 1}), "ms": (1e-3, {"s": 1}),
    "A": (1.0, {"A": 1}), "K": (1.0, {"K": 1}), "mol": (1.0, {"mol": 1}),
    "cd": (1.0, {"cd": 1}), "rad": (1.0, {"rad": 1}), "deg": (math.pi / 180, {"rad": 1}),
    "N": (1.0, {"kg": 1, "m": 1, "s": -2}), "J": (1.0, {"kg": 1, "m": 2, "s": -2}),
    "W": (1.0, {"kg": 1, "m": 2, "s": -3}), "Pa": (1.0, {"kg": 1, "m": -1, "s": -2}),
    "Hz": (1.0, {"s": -1}), "V": (1.0, {"kg": 1, "m": 2, "s": -3, "A": -1}),
}
_TOKEN = re.compile(r"^([A-Za-z]+|1)(-?\d+)?\Z")


def unit_base(unit: str):
    """Parse an FMI/Modelica unit string such as "N.m", "N.s/m", "m/s2", "kg.m2",
    "N.m/(rad.s)" into (factor, {base: exponent}); raise BuildError if it is malformed or
    uses an unknown symbol."""
    tokens = re.findall(r"[A-Za-z]+-?\d*|1|[./()]|\S", unit)
    pos = 0

    def fail(why):
        raise BuildError(f"unit {unit!r}: {why}; known symbols: {', '.join(sorted(_SYMBOLS))} "
                         f"(joined with . and /, integer powers, parentheses)")

    def factor():  # symbol with power, or a parenthesised expression
        nonlocal pos
        if pos >= len(tokens):
            fail("unexpected end")
        tok = tokens[pos]
        pos += 1
        if tok == "(":
            f, e = expression()
            if pos >= len(tokens) or tokens[pos] != ")":
                fail("missing )")
            pos += 1
            return f, e
        m = _TOKEN.match(tok)
        if not m or m.group(1) not in _SYMBOLS:
            fail(f"unknown symbol {tok!r}")
        f, e = _SYMBOLS[m.group(1)]
        p = int(m.group(2) or 1)
        return f ** p, {b: x * p for b, x in e.items()}

    def expression():  # factor { ("." | "/") factor }
        nonlocal pos
        f, e = factor()
        e = dict(e)
        while pos < len(tokens) and tokens[pos] in "./":
            sign = 1 if tokens[pos] == "." else -1
            pos += 1
            f2, e2 = factor()
            f *= f2 ** sign
            for b, x in e2.items():
                e[b] = e.get(b, 0) + sign * x
        return f, e

    f, e = expression()
    if pos != len(tokens):
        fail(f"unexpected {tokens[pos]!r}")
    return f, {b: x for b, x in e.items() if x}
