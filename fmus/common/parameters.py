"""One declaration per parameter: what each FMU parameter is and which values it takes.

Each FMU kind declares its parameters once, in ``fmus/<kind>/parameters.py``, as a tuple of
``Param`` (name, FMI type, unit, default, description, rule) and a tuple of ``Cross`` rules
between two parameters. From that one declaration:

- the PythonFMU slave registers its parameters (``SlaveBase.add_parameters``: units, start
  values and descriptions of the model description) and checks them at the exit of
  initialisation mode (``check``, called by SlaveBase before the model's ``setup()``);
- the native build generates ``params_check.h`` (``c_header``), the same checks in C with
  the same messages, which ``fmus/glue/fmu_core.c`` runs at the same point;
- the parameter test (tests/builders/test_parameter_declarations.py) sets hostile values in
  both builds and holds them to ``verdict``.

A bad value's message is "parameter <name> = <value> <unit>: it must be <rule>", the value
as Python's repr() prints it. Non-finite Real values are refused before any rule, by the
slave base and fmu_core.c alike ("... is not finite; it must be a finite number").

A rule here is what a value means on its own (or against one other parameter); what only
the model can tell (a pose the arm cannot reach, a force the beam cannot carry) stays in
the model and is named by ``Param.model_rule``, so the test knows the model may refuse more.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Dict, Optional, Sequence, Tuple

__all__ = ["Param", "Rule", "Cross", "finite", "positive", "nonnegative", "between", "length", "position",
           "integer", "one_of", "flag", "text", "check", "verdict", "message", "c_header",
           "declaration", "INT32_MIN", "INT32_MAX"]

INT32_MIN, INT32_MAX = -2 ** 31, 2 ** 31 - 1


@dataclass(frozen=True)
class Rule:
    """Which values a parameter takes. kind: "finite", "gt", "ge", "range", "int", "one_of",
    "any"; lo/hi the bounds (inclusive), choices for "one_of"; text ends "it must be ..."."""

    kind: str
    text: str
    lo: Optional[float] = None
    hi: Optional[float] = None
    choices: Tuple[str, ...] = ()
    hi_open: bool = False  # "range": v < hi rather than v <= hi
    lo_open: bool = False  # "range": v > lo rather than v >= lo

    def ok(self, v) -> bool:
        k = self.kind
        if k == "any":
            return True
        if k == "one_of":
            return v in self.choices
        if k == "int":
            return self.lo <= v <= self.hi
        if not math.isfinite(v):
            return False
        if k == "gt":
            return v > self.lo
        if k == "ge":
            return v >= self.lo
        if k == "range":
            return ((v > self.lo if self.lo_open else v >= self.lo)
                    and (v < self.hi if self.hi_open else v <= self.hi))
        return True  # finite

    def c_ok(self, expr: str) -> str:
        """The C condition that the value `expr` (a double, or a string for one_of) passes."""
        k = self.kind
        if k == "any" or k == "finite":
            return "1"  # (fmu_core.c refused non-finite values before)
        if k == "one_of":
            return "(" + " || ".join(f"strcmp({expr}, {_c_str(c)}) == 0"
                                     for c in self.choices) + ")"
        if k == "gt":
            return f"({expr} > {_c_num(self.lo)})"
        if k == "ge":
            return f"({expr} >= {_c_num(self.lo)})"
        lo = ">" if self.lo_open else ">="
        hi = "<" if self.hi_open else "<="
        return f"({expr} {lo} {_c_num(self.lo)} && {expr} {hi} {_c_num(self.hi)})"  # range, int


def finite() -> Rule:
    return Rule("finite", "finite")


def positive() -> Rule:
    return Rule("gt", "a finite number > 0", lo=0.0)


def nonnegative() -> Rule:
    return Rule("ge", "a finite number >= 0", lo=0.0)


def between(lo: float, hi: float, text: Optional[str] = None, *, lo_open: bool = False,
            hi_open: bool = False) -> Rule:
    text = text or f"in {'(' if lo_open else '['}{lo:g}, {hi:g}{')' if hi_open else ']'}"
    return Rule("range", text, lo=float(lo), hi=float(hi), lo_open=lo_open, hi_open=hi_open)


#: a link length: the models take L^3 and 1 / L^3 (tip stiffness 3 E I / L^3), which stay
#: finite and non-zero in a double only within this span; no manipulator of this kind is
#: shorter than a micrometre or longer than a kilometre
LENGTH_MIN, LENGTH_MAX = 1e-6, 1e3


def length() -> Rule:
    return between(LENGTH_MIN, LENGTH_MAX, "a length from 1e-06 to 1000 m")


#: a position in the plane [m]: as far from the base as a tip input may be (the
#: environments refuse a tip farther, fmus/environment/slave_base.py INPUT_LIMIT); beyond,
#: squares overflow and printed coordinates run to hundreds of digits
POSITION_MAX = 1e6


def position() -> Rule:
    return between(-POSITION_MAX, POSITION_MAX, "a coordinate from -1e+06 to 1e+06 m")


def integer(lo: int, hi: int = INT32_MAX, text: Optional[str] = None) -> Rule:
    if text is None:
        text = (f"an integer >= {lo}" if hi == INT32_MAX else f"an integer from {lo} to {hi}")
    return Rule("int", text, lo=int(lo), hi=int(hi))


def one_of(*choices: str) -> Rule:
    return Rule("one_of", f"one of {tuple(choices)!r}", choices=tuple(choices))


def flag() -> Rule:
    return Rule("any", "true or false")


def text() -> Rule:
    """Any string: what it must say, the model parses (and names in its message)."""
    return Rule("any", "any text")


@dataclass(frozen=True)
class Param:
    """One FMU parameter. type: float (FMI Real), int (Integer), bool (Boolean) or str
    (String); why: appended to the rule in the message; model_rule: what the model refuses
    beyond the rule (None: nothing, every value the rule takes runs); native_default_only:
    the native build lacks the feature and refuses any other value (by its own message)."""

    name: str
    type: type
    unit: Optional[str]
    default: Any
    description: str
    rule: Rule
    why: str = ""
    model_rule: Optional[str] = None
    native_default_only: bool = False


@dataclass(frozen=True)
class Cross:
    """a < b (op "<") or a <= b (op "<="), both Real parameters, checked after each alone."""

    a: str
    op: str
    b: str
    why: str = ""

    @property
    def text(self) -> str:
        return "less than" if self.op == "<" else "at most"


def _fmt(p: Param, v) -> str:
    if p.type is float:
        return repr(float(v))
    if p.type is bool:
        return repr(bool(v))
    if p.type is int:
        return str(int(v))
    return repr(str(v))


def _unit(p: Param) -> str:
    return f" {p.unit}" if p.unit and p.unit != "1" else ""


def message(p: Param, v) -> str:
    """The message for the bad value v of p."""
    return f"parameter {p.name} = {_fmt(p, v)}{_unit(p)}: it must be {p.rule.text}{p.why}"


def cross_message(c: Cross, pa: Param, va, pb: Param, vb) -> str:
    return (f"parameter {c.a} = {_fmt(pa, va)}{_unit(pa)}: it must be {c.text} "
            f"{c.b} = {_fmt(pb, vb)}{_unit(pb)}{c.why}")


def verdict(params: Sequence[Param], cross: Sequence[Cross], values: Dict[str, Any]
            ) -> Optional[str]:
    """None if `values` (name -> value, every declared parameter) pass the declaration, else
    the message of the first that does not: non-finite Reals first (in declaration order),
    then each rule in declaration order, then the cross rules."""
    for p in params:
        if p.type is float and not math.isfinite(values[p.name]):
            return (f"parameter {p.name} = {values[p.name]!r} is not finite; it must be a "
                    f"finite number")
    for p in params:
        if not p.rule.ok(values[p.name]):
            return message(p, values[p.name])
    by_name = {p.name: p for p in params}
    for c in cross:
        va, vb = values[c.a], values[c.b]
        if not (va < vb if c.op == "<" else va <= vb):
            return cross_message(c, by_name[c.a], va, by_name[c.b], vb)
    return None


def check(params: Sequence[Param], cross: Sequence[Cross], values: Dict[str, Any]) -> None:
    """Raise ModelError with verdict()'s message if `values` break the declaration."""
    why = verdict(params, cross, values)
    if why is not None:
        from .fmi_slave import ModelError
        raise ModelError(why)


# ---------------------------------------------------------------------------- C
def _c_str(s: str) -> str:
    out = []
    for b in s.encode("utf-8"):
        c = chr(b)
        if c in '"\\':
            out.append("\\" + c)
        elif 32 <= b < 127 and c != "?":  # (no trigraphs)
            out.append(c)
        else:
            out.append(f"\\{b:03o}")
    return '"' + "".join(out) + '"'


def _c_fmt_literal(s: str) -> str:
    """A C string literal usable as a printf format: % doubled."""
    return _c_str(s.replace("%", "%%"))


def _c_num(x: float) -> str:
    r = repr(float(x))
    if r in ("nan", "inf", "-inf"):
        raise ValueError(f"bound {r} cannot be a C constant")
    return r


def _c_value(p: Param, buf: str) -> Tuple[str, str]:
    """(printf conversion, argument) printing p's value as _fmt does."""
    v = f"inst->v[VR_{p.name}]"
    if p.type is float:
        return "%s", f"py_repr({v}, {buf})"
    if p.type is int:
        return "%d", f"(int){v}"
    if p.type is bool:
        return "%s", f'({v} != 0.0 ? "True" : "False")'
    return "%s", f"(py_str_repr(inst->s[VR_{p.name}], {buf}, sizeof {buf}), {buf})"


def c_header(ident: str, params: Sequence[Param], cross: Sequence[Cross],
             origin: Optional[str] = None) -> str:
    """params_check.h: ``params_check(inst, err, n)``, the declaration's rules in C; 0 if
    every parameter passes, else 1 with the message in err. fmu_core.c calls it after the
    finite check of the Real parameters and before model_setup(). origin: where the
    declaration comes from, for the header's comment (default: the project's FMUs')."""
    origin = origin or ("cosim/builders/native.py from the parameter declaration of "
                        f"{ident}\n * (fmus/common/parameters.py, fmus/<kind>/parameters.py)")
    lines = [
        f"/* Generated by {origin}: do not edit. */",
        "#ifndef FLEXPM_PARAMS_CHECK_H", "#define FLEXPM_PARAMS_CHECK_H",
        "#include <string.h>",
        "static int params_check(const Instance *inst, char *err, size_t n) {",
        "    char b[400], b2[400];  /* (a bad string value is shown up to 400 bytes) */",
        "    (void)inst; (void)b; (void)b2;",
    ]
    for p in params:
        if p.rule.kind in ("any", "finite"):
            continue
        expr = f"inst->s[VR_{p.name}]" if p.type is str else f"inst->v[VR_{p.name}]"
        conv, arg = _c_value(p, "b")
        head = f"parameter {p.name} = "
        tail = f"{_unit(p)}: it must be {p.rule.text}{p.why}"
        lines += [f"    if (!{p.rule.c_ok(expr)}) {{",
                  f"        snprintf(err, n, {_c_fmt_literal(head)} \"{conv}\" "
                  f"{_c_fmt_literal(tail)}, {arg});",
                  "        return 1;", "    }"]
    by_name = {p.name: p for p in params}
    for c in cross:
        pa, pb = by_name[c.a], by_name[c.b]
        ca, aa = _c_value(pa, "b")
        cb, ab = _c_value(pb, "b2")
        op = "<" if c.op == "<" else "<="
        fmt = (_c_fmt_literal(f"parameter {c.a} = ") + f' "{ca}" '
               + _c_fmt_literal(f"{_unit(pa)}: it must be {c.text} {c.b} = ") + f' "{cb}" '
               + _c_fmt_literal(f"{_unit(pb)}{c.why}"))
        lines += [f"    if (!(inst->v[VR_{c.a}] {op} inst->v[VR_{c.b}])) {{",
                  f"        snprintf(err, n, {fmt}, {aa}, {ab});",
                  "        return 1;", "    }"]
    lines += ["    return 0;", "}", "#endif", ""]
    return "\n".join(lines)


# ---------------------------------------------------------------------------- lookup
def declaration(ident: str) -> Tuple[Tuple[Param, ...], Tuple[Cross, ...]]:
    """(parameters, cross rules) of the FMU `ident` (its model identifier)."""
    if ident == "FlexibleManipulator":
        from ..plant import parameters as mod
    elif ident == "HybridController":
        from ..controller import parameters as mod
    elif ident in ("RigidEnvironment", "DeformableEnvironment", "NonuniformEnvironment"):
        from ..environment import parameters as mod
        return mod.DECLARATIONS[ident]
    else:
        raise KeyError(f"no parameter declaration for {ident!r}")
    return mod.PARAMETERS, mod.CROSS


# ---------------------------------------------------------------------------- docs
IDENTIFIERS = ("FlexibleManipulator", "HybridController", "RigidEnvironment",
               "DeformableEnvironment", "NonuniformEnvironment")
_TYPE_NAMES = {float: "Real", int: "Integer", bool: "Boolean", str: "String"}


def _takes(p: Param) -> str:
    text = {"any": "any" if p.type is bool else "any text"}.get(p.rule.kind, p.rule.text)
    if p.model_rule:
        text += f"; {p.model_rule}"
    if p.native_default_only:
        text += "; PythonFMU build only (the native build refuses any other value)"
    return text


def markdown_table() -> str:
    """docs/fmus.md's parameter tables (``python -m fmus.common.parameters``): for each FMU
    every declared parameter, its type, unit, default and the values it takes."""
    out = []
    for ident in IDENTIFIERS:
        params, cross = declaration(ident)
        out += [f"`{ident}`:", "", "| parameter | type | unit | default | takes |",
                "|---|---|---|---|---|"]
        for p in params:
            unit = p.unit if p.unit and p.unit != "1" else ""
            default = _fmt(p, p.default)
            out.append(f"| `{p.name}` | {_TYPE_NAMES[p.type]} | {unit} | `{default}` | "
                       f"{_takes(p)} |")
        for c in cross:
            out.append(f"| `{c.a}`, `{c.b}` | | | | `{c.a}` {c.op} `{c.b}` |")
        out.append("")
    return "\n".join(out).rstrip("\n")


if __name__ == "__main__":
    print(markdown_table())
