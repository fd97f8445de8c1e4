"""fmus/common/clib.py: C hot paths through ctypes (cache, prebuilt libraries, fallback) and
the FMU build's precompile step (cosim/builders/pyfmu.py stage)."""
import ctypes
import shutil
from pathlib import Path

import pytest

from cosim.builders.pyfmu import FMUS_DIR, precompile_clibs, stage
from fmus.common import clib

SRC = "double twice(double x) { return 2.0 * x; }\n"


@pytest.fixture
def pkg(tmp_path, monkeypatch):
    """A package root with one C source, and a private compile cache."""
    root = tmp_path / "pkg"
    (root / "m" / "csrc").mkdir(parents=True)
    (root / "m" / "csrc" / "twice.c").write_text(SRC)
    monkeypatch.setenv("FLEXPM_NATIVE_CACHE", str(tmp_path / "cache"))
    monkeypatch.delenv("FLEXPM_NATIVE", raising=False)
    return root


def _twice(lib, x):
    lib.twice.restype = ctypes.c_double
    lib.twice.argtypes = [ctypes.c_double]
    return lib.twice(x)


def test_compiles_into_the_cache_once_and_loads(pkg, tmp_path):
    lib = clib.load("m/csrc/twice.c", pkg)
    assert lib is not None, clib.reason("m/csrc/twice.c")
    assert _twice(lib, 1.25) == 2.5
    built = list((tmp_path / "cache").glob("twice-*" + clib.SUFFIX))
    assert len(built) == 1 and clib.reason("m/csrc/twice.c").startswith("compiled")
    assert clib.load("m/csrc/twice.c", pkg) is lib  # once per process
    assert not list((tmp_path / "cache").glob(".*"))  # no temporary left behind


def test_prebuilt_library_beside_the_source_is_used_and_needs_no_compiler(pkg, monkeypatch):
    libs, problems = clib.precompile(pkg)
    assert problems == [] and len(libs) == 1 and libs[0].parent == pkg / "m" / "csrc"
    monkeypatch.setenv("CC", "gcc -O0")  # the key ignores the compiler, and none is needed:
    key_name = libs[0].name
    monkeypatch.setattr(clib, "_compile", lambda *a: (_ for _ in ()).throw(OSError("no cc")))
    lib = clib.load("m/csrc/twice.c", pkg)
    assert lib is not None and _twice(lib, 3.0) == 6.0
    assert clib.reason("m/csrc/twice.c") == f"prebuilt {pkg / 'm' / 'csrc' / key_name}"


def test_a_changed_source_gets_a_new_key(pkg):
    src = pkg / "m" / "csrc" / "twice.c"
    k1 = clib.library_key(src)
    src.write_text(SRC.replace("2.0", "3.0"))
    assert clib.library_key(src) != k1
    libs, _ = clib.precompile(pkg)
    assert [p.name for p in (pkg / "m" / "csrc").glob("twice-*")] == [libs[0].name]


def test_no_compiler_gives_none_with_a_reason(pkg, monkeypatch, tmp_path):
    monkeypatch.setenv("CC", str(pkg / "no-such-compiler"))
    assert clib.load("m/csrc/twice.c", pkg) is None
    assert "cannot run the C compiler" in clib.reason("m/csrc/twice.c")
    assert "no-such-compiler" in clib.reason("m/csrc/twice.c")
    assert clib.precompile(pkg)[1]  # reported, not raised


def test_unwritable_cache_falls_back_to_a_temp_folder(pkg, monkeypatch, tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("")
    monkeypatch.setenv("FLEXPM_NATIVE_CACHE", str(blocker / "cache"))  # cannot be created
    monkeypatch.setattr(clib.tempfile, "gettempdir", lambda: str(tmp_path / "tmp"))
    lib = clib.load("m/csrc/twice.c", pkg)
    assert lib is not None and _twice(lib, 2.0) == 4.0
    assert str(tmp_path / "tmp" / "flexpm-native-") in clib.reason("m/csrc/twice.c")


def test_a_compile_error_gives_none_with_the_message(pkg):
    (pkg / "m" / "csrc" / "twice.c").write_text("this is not C\n")
    assert clib.load("m/csrc/twice.c", pkg) is None
    assert "failed on twice.c" in clib.reason("m/csrc/twice.c")


def test_disabled_by_environment(pkg, monkeypatch):
    monkeypatch.setenv("FLEXPM_NATIVE", "0")
    assert not clib.enabled()
    assert clib.load("m/csrc/twice.c", pkg) is None
    assert "FLEXPM_NATIVE=0" in clib.reason("m/csrc/twice.c")


def test_build_stage_precompiles_every_c_source(tmp_path):
    """The staged (renamed) package carries a prebuilt library beside each csrc/*.c whose key
    matches its source, so clib.load in the FMU finds it."""
    pkg = tmp_path / "fmus"
    shutil.copytree(FMUS_DIR, pkg, ignore=shutil.ignore_patterns("__pycache__", "*.so"))
    (pkg / "common" / "csrc").mkdir(exist_ok=True)
    (pkg / "common" / "csrc" / "twice.c").write_text(SRC)
    dest = tmp_path / "stage"
    dest.mkdir()
    _, name, _ = stage(FMUS_DIR / "plant" / "fpm_plant_slave.py", pkg, dest)
    sources = sorted((dest / name).rglob("csrc/*.c"))
    assert sources
    for src in sources:
        lib = src.parent / f"{src.stem}-{clib.library_key(src)}{clib.SUFFIX}"
        assert lib.is_file(), f"no prebuilt library for {src}"
    assert precompile_clibs(dest / name)  # idempotent: the libraries are kept
