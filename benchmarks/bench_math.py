"""The FMUs' own math functions (fmus/vendor/musl/fpm_math.h): accuracy and cost.

    python benchmarks/bench_math.py                      # all parts, 5 repetitions
    python benchmarks/bench_math.py --out docs/bench     # and write bench_math.json

1. Accuracy: each function on a few thousand inputs over the ranges the models use and
   beyond (large arguments, subnormals, the edges of acos's domain), against mpmath at
   160 bits: the largest error in ulp, the share of results equal to the correctly rounded
   one, and the share equal to this machine's libm.
2. Each function's time per call, own against the platform's libm (fpm_math.h compiled
   with -DFPM_SYSTEM_LIBM), in one C program (tests/fixtures/fpm_math_vectors.c), the two
   builds alternating, median over repetitions.
3. The coupled native run (rigid-30s) in the bare C loop (cosim.engine.baseline), the
   native FMUs built both ways, alternating: median real-time factor, and how far the
   final exchange values of the two builds are apart.
"""
from __future__ import annotations

import argparse
import ctypes
import ctypes.util
import dataclasses
import json
import math
import random
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

INCLUDE = REPO / "fmus" / "vendor" / "musl"
VECTORS = REPO / "tests" / "fixtures" / "fpm_math_vectors.c"
CFLAGS = ["-O2", "-std=c11", "-ffp-contract=off"]
ONE = ("sin", "cos", "acos", "exp", "tanh")
TWO = ("atan2", "hypot", "pow")
FUNCTIONS = ONE + TWO

_WRAP = "#include \"fpm_math.h\"\n" + "".join(
    f"double w_{n}(double x) {{ return fpm_{n}(x); }}\n" for n in ONE) + "".join(
    f"double w_{n}(double x, double y) {{ return fpm_{n}(x, y); }}\n" for n in TWO)


def compile_c(source: Path, dest: Path, extra=()) -> Path:
    cmd = ["cc", *CFLAGS, *extra, "-I", str(INCLUDE), "-o", str(dest), str(source), "-lm"]
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    if r.returncode != 0:
        raise RuntimeError(f"{' '.join(cmd)}: {r.stderr.strip()}")
    return dest


def own_library(work: Path):
    """fpm_math.h's functions through ctypes: {name: callable}."""
    src = work / "fpm_wrap.c"
    src.write_text(_WRAP)
    lib = ctypes.CDLL(str(compile_c(src, work / "fpm_wrap.so", ["-shared", "-fPIC"])))
    return _bind(lib, "w_")


def system_library():
    return _bind(ctypes.CDLL(ctypes.util.find_library("m")), "")


def _bind(lib, prefix):
    d = ctypes.c_double
    out = {}
    for n in FUNCTIONS:
        f = getattr(lib, prefix + n)
        f.restype, f.argtypes = d, [d] * (1 if n in ONE else 2)
        out[n] = f
    return out


def inputs(name: str, n: int, seed: int = 21) -> list:
    """Argument tuples for `name`: the models' ranges, wide ranges, and the edges."""
    rnd = random.Random(f"{name}-{seed}")
    u = lambda a, b, k: [rnd.uniform(a, b) for _ in range(k)]  # noqa: E731
    tiny = [rnd.uniform(-1, 1) * 2.0 ** rnd.randint(-1074, -1000) for _ in range(n // 10)]
    edges = [0.0, -0.0, 5e-324, -5e-324, 2.2250738585072014e-308]
    if name in ("sin", "cos"):
        xs = u(-4, 4, n) + u(-1e3, 1e3, n // 2) + [rnd.uniform(-1, 1) * 10.0 ** rnd.uniform(3, 300)
                                                   for _ in range(n // 2)] + tiny + edges
    elif name == "acos":
        xs = u(-1, 1, n) + u(0.999, 1, n // 4) + u(-1, -0.999, n // 4) + tiny + edges + [
            1.0, -1.0, math.nextafter(1.0, 0.0), math.nextafter(-1.0, 0.0), 0.5, -0.5]
    elif name == "exp":
        xs = u(-2, 2, n) + u(-745, 709.7, n) + tiny + edges
    elif name == "tanh":
        xs = u(-0.6, 0.6, n) + u(-3, 3, n) + u(-25, 25, n // 2) + tiny + edges
    else:
        xs = None
    if xs is not None:
        return [(x,) for x in xs]
    if name == "atan2":
        pts = [(rnd.uniform(-1, 1), rnd.uniform(-1, 1)) for _ in range(2 * n)]
        pts += [(rnd.uniform(-1, 1) * 1e-200, rnd.uniform(-1, 1)) for _ in range(n // 4)]
    elif name == "hypot":
        pts = [(rnd.uniform(-1, 1), rnd.uniform(-1, 1)) for _ in range(2 * n)]
        pts += [(rnd.uniform(-1, 1) * 10.0 ** rnd.uniform(-300, 300),
                 rnd.uniform(-1, 1) * 10.0 ** rnd.uniform(-300, 300)) for _ in range(n // 2)]
    else:  # pow
        pts = [(rnd.uniform(0, 10), rnd.uniform(-4, 4)) for _ in range(n)]
        pts += [(rnd.uniform(1e-6, 1e3), rnd.uniform(-1, 3)) for _ in range(n)]
        pts += [(rnd.uniform(0.5, 2), rnd.uniform(-700, 700)) for _ in range(n // 4)]
        pts += [(x, 2.0) for x in u(-100, 100, n // 10)] + [(x, 3.0) for x in u(-10, 10, n // 10)]
    return pts + [(a, b) for a in edges[:3] for b in (0.0, 1.0, 2.0)]


def _exact(name, args):
    import mpmath
    a = [mpmath.mpf(v) for v in args]
    return {"sin": mpmath.sin, "cos": mpmath.cos, "acos": mpmath.acos, "exp": mpmath.exp,
            "tanh": mpmath.tanh, "atan2": mpmath.atan2, "hypot": mpmath.hypot,
            "pow": mpmath.power}[name](*a)


def ulp_error(got: float, exact) -> float:
    """|got - exact| in ulps of the exact value (the subnormal ulp below 2^-1022)."""
    import mpmath
    if math.isnan(got) or math.isinf(got):
        return 0.0 if float(exact) == got else math.inf
    if exact == 0:
        return 0.0 if got == 0 else math.inf
    _, e = mpmath.frexp(abs(exact))
    return float(abs(mpmath.mpf(got) - exact) / mpmath.ldexp(1, max(int(e) - 53, -1074)))


def accuracy(n: int = 2000, own=None, system=None) -> dict:
    """Part 1: {name: {inputs, max_ulp, worst, correctly_rounded, equal_to_libm}}."""
    import mpmath
    from mpmath.libmp import to_float
    mpmath.mp.prec = 160
    out = {}
    with tempfile.TemporaryDirectory() as td:
        own = own or own_library(Path(td))
        system = system or system_library()
        for name in FUNCTIONS:
            args = inputs(name, n)
            worst, cr, same = (0.0, None), 0, 0
            for a in args:
                exact = _exact(name, a)
                got = own[name](*a)
                err = ulp_error(got, exact)
                if err > worst[0]:
                    worst = (err, a)
                rounded = to_float(mpmath.mpf(exact)._mpf_, rnd="n")
                cr += got == rounded or (math.isnan(got) and math.isnan(rounded))
                lib = system[name](*a)
                same += got == lib or (math.isnan(got) and math.isnan(lib))
            out[name] = {"inputs": len(args), "max_ulp": worst[0],
                         "worst": [repr(v) for v in worst[1]] if worst[1] else [],
                         "correctly_rounded": cr / len(args), "equal_to_libm": same / len(args)}
    return out


def function_times(repeat: int, calls: int = 2_000_000) -> dict:
    """Part 2: {name: {own_ns, libm_ns, ratio}}, medians over `repeat` alternating runs."""
    with tempfile.TemporaryDirectory() as td:
        exes = {"own": compile_c(VECTORS, Path(td) / "own"),
                "libm": compile_c(VECTORS, Path(td) / "libm", ["-DFPM_SYSTEM_LIBM"])}
        runs = {k: {n: [] for n in FUNCTIONS} for k in exes}
        for _ in range(repeat):
            for key, exe in exes.items():
                r = subprocess.run([str(exe), str(calls)], capture_output=True, text=True,
                                   timeout=600, check=True)
                for line in r.stdout.splitlines():
                    name, ns = line.split()
                    runs[key][name].append(float(ns))
    out = {}
    for n in FUNCTIONS:
        own, lib = statistics.median(runs["own"][n]), statistics.median(runs["libm"][n])
        out[n] = {"own_ns": own, "libm_ns": lib, "ratio": own / lib}
    return out


def coupled_run(repeat: int, scenario: str = "rigid-30s") -> dict:
    """Part 3: the native set built with the own functions and with libm's, in the bare loop."""
    from cosim.builders import pyfmu as pybuild
    from cosim.builders.native import NATIVE_MODELS, build_native_fmu
    from cosim.engine.baseline import run_bare_loop
    from cosim.engine.master import Master
    from cosim.engine.system import build_system
    from cosim.formats import scenario as S
    import numpy as np
    sc = S.resolve(scenario)
    names = sorted({i.fmu for i in sc.instances if not i.is_path and i.fmu in NATIVE_MODELS})
    py = pybuild.ensure_built(names)
    with tempfile.TemporaryDirectory() as td:
        sets = {}
        for key, flags in (("own", ()), ("libm", ("-DFPM_SYSTEM_LIBM",))):
            built = {n: build_native_fmu(n, py[n], Path(td) / key, flags) for n in names}
            sets[key] = dataclasses.replace(sc, instances=tuple(
                dataclasses.replace(i, fmu=str(built[i.fmu])) if i.fmu in built else i
                for i in sc.instances))
        rtf = {k: [] for k in sets}
        last = {}
        for _ in range(repeat):
            for key, s in sets.items():
                b = run_bare_loop(Master(build_system(s)))
                rtf[key].append(b.real_time_factor)
                last[key] = np.asarray(b.y, dtype=float)
    a, b = last["own"], last["libm"]
    scale = np.maximum(np.abs(a), np.abs(b))
    rel = np.where(scale > 0, np.abs(a - b) / np.where(scale > 0, scale, 1.0), 0.0)
    own, lib = statistics.median(rtf["own"]), statistics.median(rtf["libm"])
    return {"scenario": scenario, "own_real_time_factor": own, "libm_real_time_factor": lib,
            "ratio": own / lib, "final_values": int(a.size),
            "final_values_different": int(np.count_nonzero(a != b)),
            "final_max_relative_difference": float(rel.max()) if rel.size else 0.0}


def table(d: dict) -> str:
    """The page's table: accuracy and time per call, per function."""
    rows = ["| function | inputs | max error (ulp) | correctly rounded | equal to glibc "
            "| own (ns/call) | glibc (ns/call) | ratio |", "|---|---|---|---|---|---|---|---|"]
    for n in FUNCTIONS:
        a, t = d["accuracy"][n], d["times"][n]
        rows.append(f"| `{n}` | {a['inputs']} | {a['max_ulp']:.3f} | "
                    f"{100 * a['correctly_rounded']:.1f}% | {100 * a['equal_to_libm']:.1f}% | "
                    f"{t['own_ns']:.1f} | {t['libm_ns']:.1f} | {t['ratio']:.2f} |")
    return "\n".join(rows)


def accuracy_table(d: dict) -> str:
    """The accuracy part alone (docs/fmus.md)."""
    rows = ["| function | inputs | max error (ulp) | correctly rounded | equal to glibc |",
            "|---|---|---|---|---|"]
    for n in FUNCTIONS:
        a = d["accuracy"][n]
        rows.append(f"| `{n}` | {a['inputs']} | {a['max_ulp']:.3f} | "
                    f"{100 * a['correctly_rounded']:.1f}% | {100 * a['equal_to_libm']:.1f}% |")
    return "\n".join(rows)


def prose(d: dict) -> str:
    c = d["coupled"]
    return (f"The coupled `{c['scenario']}` run of the native FMUs in the bare C loop: "
            f"{c['own_real_time_factor']:.0f}x real time with the own functions, "
            f"{c['libm_real_time_factor']:.0f}x with {d['libm']}'s (ratio {c['ratio']:.2f}, "
            f"medians of {d['repeat']} alternating runs); at the end "
            f"{c['final_values_different']} of the {c['final_values']} exchanged values "
            f"differ between the two builds (by up to "
            f"{c['final_max_relative_difference']:.2g} relative, near zero): the records part "
            f"where the two libms round differently, and the quantised encoders grow that.")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--inputs", type=int, default=2000, help="base inputs per function")
    ap.add_argument("--out", help="write DIR/bench_math.json")
    args = ap.parse_args(argv)
    import platform
    d = {"machine": platform.machine(), "libm": "glibc " + platform.libc_ver()[1],
         "repeat": args.repeat}
    d["accuracy"] = accuracy(args.inputs)
    d["times"] = function_times(args.repeat)
    d["coupled"] = coupled_run(args.repeat)
    print(table(d))
    print()
    print(prose(d))
    if args.out:
        out = Path(args.out)
        out.mkdir(parents=True, exist_ok=True)
        (out / "bench_math.json").write_text(json.dumps(d, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
