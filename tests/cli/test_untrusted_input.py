"""Limits on untrusted input (stand-in FMUs): an Integer outside 32 bits, an archive member
beyond the size limit or named outside its folder, a bad SSP unit, TOML nested a thousand
deep, a bad --out for export, compare and design: each a one-line error with exit 2, no
traceback, nothing left in the cache."""
import os
import re
import subprocess
import sys
import zipfile

import pytest

from cosim.formats import archives
from cosim.formats.ssp import SCENARIO_ENTRY, SSD_NAME
from fixtures.master.standins import scenario_file
from fixtures.processes import HANG, one_line

pytestmark = pytest.mark.fmu


@pytest.fixture
def limit_1_5m(monkeypatch):
    monkeypatch.setenv("COSIM_ARCHIVE_LIMIT", "1.5M")


@pytest.fixture
def cache(tmp_path, monkeypatch):
    d = tmp_path / "cache"
    monkeypatch.setenv("XDG_CACHE_HOME", str(d))
    return d


def _files(folder):
    return [p for p in folder.rglob("*") if p.is_file()] if folder.exists() else []


# ---------------------------------------------------------------- Integers
@pytest.mark.parametrize("value", ["4294967300", "100000000000000000000000", "-2147483649"])
def test_an_integer_outside_32_bits_is_an_error_naming_it_not_a_wrap(fmus, tmp_path, cosim,
                                                                       value):
    code, out, err = cosim("run", scenario_file(tmp_path, fmus), "--set",
                           f"plant.substeps={value}", "--out", tmp_path / "o")
    line = one_line(err)
    assert code == 2 and out == "" and not (tmp_path / "o").exists()
    assert f"plant.substeps = {value}: outside the range of an FMI Integer (a 32-bit " \
           "integer, -2147483648 to 2147483647)" in line
    assert "--set plant.substeps" in line  # blamed on the option that set it


def test_a_real_given_an_integer_beyond_a_double_is_an_error(fmus, tmp_path, cosim):
    big = "1" + "0" * 400
    code, _, err = cosim("run", scenario_file(tmp_path, fmus), "--set",
                         f"controller.duration={big}", "--out", tmp_path / "o")
    assert code == 2 and "beyond the range of an FMI Real (a 64-bit float)" in one_line(err)


def test_the_32_bit_limits_themselves_pass_the_check(fmus, tmp_path, cosim):
    from cosim.engine.system import build_system
    from cosim.formats import scenario as S
    sc = S.load(scenario_file(tmp_path, fmus)).with_parameters({"plant.substeps": 2 ** 31 - 1})
    params = dict((p.key, v) for p, v in build_system(sc).parameters["plant"])
    assert params["plant.substeps"] == 2 ** 31 - 1


def test_an_ssp_integer_outside_32_bits_is_an_error(fmus, tmp_path, cosim, cache):
    ssp = _export(fmus, tmp_path, cosim, sets=["plant.substeps=3"])
    bad = _variant(ssp, tmp_path / "big.ssp", ssd=lambda t: _replace(
        t, '<ssv:Integer value="3"', '<ssv:Integer value="4294967300"'))
    code, _, err = cosim("run", bad, "--out", tmp_path / "o", "-q")
    assert code == 2 and "plant.substeps = 4294967300: outside the range" in one_line(err)


# ---------------------------------------------------------------- FMU archives
def _copy_fmu(src, dst, extra=(), drop=()):
    with zipfile.ZipFile(src) as zi, zipfile.ZipFile(dst, "w", zipfile.ZIP_DEFLATED) as zo:
        for item in zi.infolist():
            if item.filename not in drop:
                zo.writestr(item, zi.read(item.filename))
        for name, data in extra:
            zo.writestr(zipfile.ZipInfo(name), data, compress_type=zipfile.ZIP_DEFLATED)
    return dst


@pytest.mark.parametrize("name, problem", [
    ("/tmp/cosim-escape.txt", "is an absolute path"),
    ("resources\\evil.txt", "has a backslash"),
    ("resources/../../cosim-escape.txt", "points outside the archive's folder"),
])
def test_an_fmu_member_named_outside_its_folder_is_a_one_line_error(fmus, tmp_path, cosim,
                                                                     name, problem):
    bad = _copy_fmu(fmus["StandInWall"], tmp_path / "wall.fmu", extra=[(name, b"x")])
    code, _, err = cosim("run", scenario_file(tmp_path, fmus), "--environment", bad, "--out",
                         tmp_path / "o")
    line = one_line(err)
    assert code == 2 and f"{bad}: {name}: the member name {problem}" in line
    assert not os.path.exists("/tmp/cosim-escape.txt")


def test_an_fmu_member_beyond_the_limit_is_refused_before_reading(fmus, tmp_path, cosim,
                                                                   limit_1_5m):
    bad = _copy_fmu(fmus["StandInWall"], tmp_path / "wall.fmu",
                    extra=[("resources/zeros.bin", bytes(2 * 2 ** 20))])
    assert bad.stat().st_size - fmus["StandInWall"].stat().st_size < 100_000  # compressed
    code, _, err = cosim("run", scenario_file(tmp_path, fmus), "--environment", bad, "--out",
                         tmp_path / "o")
    assert code == 2 and (f"{bad}: resources/zeros.bin: 2 MiB uncompressed, beyond the limit "
                          "of 1.5 MiB per member (COSIM_ARCHIVE_LIMIT)") in one_line(err)


def test_a_whole_archive_beyond_the_limit_is_refused(fmus, tmp_path, cosim, monkeypatch):
    monkeypatch.setattr(archives, "LIMIT", 600_000)
    bad = _copy_fmu(fmus["StandInWall"], tmp_path / "wall.fmu",
                    extra=[(f"resources/z{i}.bin", bytes(500_000)) for i in range(2)])
    code, _, err = cosim("run", scenario_file(tmp_path, fmus), "--environment", bad, "--out",
                         tmp_path / "o")
    assert code == 2 and "the archive: " in one_line(err) and "in all, beyond the limit" in err


def test_the_limit_is_512_mib_unless_configured(monkeypatch):
    monkeypatch.delenv("COSIM_ARCHIVE_LIMIT", raising=False)
    assert archives.limit() == 512 * 2 ** 20
    monkeypatch.setenv("COSIM_ARCHIVE_LIMIT", "2G")
    assert archives.limit() == 2 * 2 ** 30
    monkeypatch.setenv("COSIM_ARCHIVE_LIMIT", "lots")
    with pytest.raises(ValueError, match="COSIM_ARCHIVE_LIMIT='lots'"):
        archives.limit()


# ---------------------------------------------------------------- SSP archives
def _export(fmus, tmp_path, cosim, sets=()):
    f = scenario_file(tmp_path, fmus, stop=0.2)
    args = [a for s in sets for a in ("--set", s)]
    code, _, err = cosim("export", f, "--out", tmp_path / "exp", *args)
    assert code == 0, err
    return tmp_path / "exp" / "s.ssp"


def _replace(text, old, new):
    assert old in text, old
    return text.replace(old, new, 1)


def _variant(src, dst, ssd=None, extra=(), replace=None):
    with zipfile.ZipFile(src) as zi, zipfile.ZipFile(dst, "w", zipfile.ZIP_DEFLATED) as zo:
        for info in zi.infolist():
            data = zi.read(info.filename)
            if info.filename == SSD_NAME and ssd is not None:
                data = ssd(data.decode()).encode()
            if replace and info.filename in replace:
                data = replace[info.filename]
            zo.writestr(info, data, compress_type=zipfile.ZIP_DEFLATED)
        for name, data in extra:
            zo.writestr(name, data, compress_type=zipfile.ZIP_DEFLATED)
    return dst


@pytest.mark.parametrize("member", ["fmu", "ssd", "toml"])
def test_an_ssp_member_beyond_the_limit_is_refused_and_nothing_is_cached(
        fmus, tmp_path, cosim, cache, limit_1_5m, member):
    ssp = _export(fmus, tmp_path, cosim)
    zeros = bytes(3 * 2 ** 20)
    entry = {"fmu": "resources/StandInWall.fmu", "ssd": SSD_NAME, "toml": SCENARIO_ENTRY}[member]
    bad = _variant(ssp, tmp_path / f"{member}.ssp", replace={entry: zeros})
    code, _, err = cosim("run", bad, "--out", tmp_path / "o", "-q")
    line = one_line(err)
    assert code == 2 and f"{bad}: {entry}: 3 MiB uncompressed, beyond the limit" in line
    assert _files(cache) == []


def test_an_fmu_inside_an_ssp_is_checked_as_an_archive_too(fmus, tmp_path, cosim, cache,
                                                            monkeypatch):
    ssp = _export(fmus, tmp_path, cosim)
    bomb = _copy_fmu(fmus["StandInWall"], tmp_path / "wall.fmu",
                     extra=[("resources/zeros.bin", bytes(8 * 2 ** 20))])
    bad = _variant(ssp, tmp_path / "inner.ssp",
                   replace={"resources/StandInWall.fmu": bomb.read_bytes()})
    monkeypatch.setattr(archives, "LIMIT", 4 * 2 ** 20)  # the SSP fits, the FMU's member not
    code, _, err = cosim("run", bad, "--out", tmp_path / "o", "-q")
    assert code == 2 and "resources/zeros.bin: 8 MiB uncompressed, beyond the limit" in \
        one_line(err)
    assert _files(cache) == [] or all("StandInWall" not in str(p) for p in _files(cache))


@pytest.mark.parametrize("attrs, bad", [('kg="one"', "kg='one'"), ('factor="zz"', "factor='zz'"),
                                        ('factor="inf"', "factor=inf")])
def test_a_bad_ssp_base_unit_is_a_one_line_error(fmus, tmp_path, cosim, cache, attrs, bad):
    ssp = _export(fmus, tmp_path, cosim)
    with zipfile.ZipFile(ssp) as z:
        ssd = z.read(SSD_NAME).decode()
    start = ssd.index("<ssc:BaseUnit ")
    end = ssd.index(">", start)
    key = attrs.split("=")[0]
    tag = re.sub(rf'\s{key}="[^"]*"', "", ssd[start:end])  # no duplicate attribute
    edited = ssd[:start] + tag.replace("<ssc:BaseUnit ", f"<ssc:BaseUnit {attrs} ") + ssd[end:]
    broken = _variant(ssp, tmp_path / "unit.ssp", ssd=lambda t: edited)
    code, _, err = cosim("run", broken, "--out", tmp_path / "o", "-q")
    line = one_line(err)
    assert code == 2 and "ssc:BaseUnit" in line and bad in line, line


def test_a_carried_toml_nested_a_thousand_deep_is_a_one_line_error(fmus, tmp_path, cosim,
                                                                    cache):
    ssp = _export(fmus, tmp_path, cosim)
    deep = ("description = " + "[" * 1000 + "]" * 1000 + "\n").encode()
    bad = _variant(ssp, tmp_path / "deep.ssp", replace={SCENARIO_ENTRY: deep})
    code, _, err = cosim("run", bad, "--out", tmp_path / "o", "-q")
    assert code == 2 and "nested too deeply" in one_line(err)


# ---------------------------------------------------------------- TOML nested deep
@pytest.mark.parametrize("command", ["run", "check"])
@pytest.mark.parametrize("nest", ["array", "table", "dotted"])
def test_a_scenario_nested_a_thousand_deep_is_a_one_line_error(fmus, tmp_path, cosim, command,
                                                               nest):
    text = scenario_file(tmp_path, fmus).read_text()
    deep = {"array": "x = " + "[" * 1000 + "]" * 1000,
            "table": "x = " + "{a = " * 1000 + "1" + "}" * 1000,
            "dotted": "[fmus.plant.parameters." + ".".join(["a"] * 1000) + "]\nx = 1"}[nest]
    f = tmp_path / "deep.toml"
    f.write_text(text + "\n" + deep + "\n" if nest == "dotted" else deep + "\n" + text)
    code, _, err = cosim(command, f, "--out", tmp_path / "o", "-q")
    line = one_line(err)
    assert code == 2 and str(f) in line and "nested too deeply" in line


def test_a_study_nested_a_thousand_deep_is_a_one_line_error(tmp_path, cosim):
    f = tmp_path / "deep.toml"
    f.write_text("x = " + "[" * 1000 + "]" * 1000 + "\n")
    code, _, err = cosim("sweep", f, "--out", tmp_path / "o")
    assert code == 2 and f"{f}: malformed TOML: nested too deeply" in one_line(err)


# ---------------------------------------------------------------- --out of other commands
@pytest.mark.parametrize("command", ["export", "compare", "design"])
@pytest.mark.parametrize("kind, words", [("file", "exists and is not a folder"),
                                         ("locked", "cannot write in the results folder"),
                                         ("proc", "cannot create the results folder")])
def test_a_bad_out_is_a_one_line_error_before_any_work(fmus, tmp_path, cosim, locked_dir,
                                                       command, kind, words):
    out = {"file": tmp_path / "taken", "locked": locked_dir,
           "proc": "/proc/cosim-results"}[kind]
    (tmp_path / "taken").write_text("mine")
    args = ["design", "--quick"] if command == "design" else [command, scenario_file(tmp_path,
                                                                                    fmus)]
    code, stdout, err = cosim(*args, "--out", out)
    line = one_line(err)
    assert code == 2 and f"cosim {command}: error: --out {out}: {words}" in line
    assert stdout == "" and (tmp_path / "taken").read_text() == "mine"


# ---------------------------------------------------------------- --environment ""
def test_an_empty_environment_is_an_error_not_ignored(fmus, tmp_path, cosim):
    code, _, err = cosim("run", scenario_file(tmp_path, fmus), "--environment", "", "--out",
                         tmp_path / "o")
    assert code == 2 and "--environment '': expected one of rigid" in one_line(err)


# ---------------------------------------------------------------- the real plant's n_s
@pytest.mark.parametrize("n_s", [0, 201, 20000])
def test_the_pythonfmu_plant_refuses_n_s_outside_1_to_200_before_allocating(built_fmus,
                                                                            tmp_path, n_s):
    """A subprocess with 3 GB of address space: n_s = 20000 asked for 10 GB."""
    plant = built_fmus.path("FlexibleManipulator")
    code = (f"import resource, sys; resource.setrlimit(resource.RLIMIT_AS, (3 * 2 ** 30,) * 2);"
            f"from cosim import cli; sys.exit(cli.main(['run', 'rigid-30s', '--fmus', "
            f"{str(plant.parent)!r}, '--set', 'plant.n_s={n_s}', '--stop', '0.01', '--out', "
            f"{str(tmp_path / 'o')!r}, '-q']))")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                       timeout=HANG)
    line = one_line(r.stderr)
    assert r.returncode == 2, r.stderr
    # the declared rule (fmus/plant/parameters.py), checked before the plant is built
    assert (f"parameter n_s = {n_s}: it must be an integer from 1 to 200" in line
            and "MemoryError" not in line)
