"""Issue 9: hostile and mistaken inputs. Each test asserts the exit status (or the
error type), that the one-line message names the culprit, and that nothing outside
the run's private folder was read or written: planted folders stay untouched and
unused, refused paths are never opened (a Python audit hook records every open),
nothing is left in $TMPDIR, and an existing result survives a failed write."""

import hashlib
import json
import os
import platform
import resource
import shutil
import signal
import stat
import subprocess
import sys
import tempfile
import time
import zipfile
from pathlib import Path

import numpy as np
import pytest
from fmpy.util import read_csv
from lxml import etree

from orchestrator import recording, ssp
from orchestrator.api import apply_overrides, run
from orchestrator.archive import ArchiveError, Limits, check_archive, private_folder, \
    safe_extract
from orchestrator.scenario import ScenarioError, load

from independent import orchestrator_cli

ROOT = Path(__file__).resolve().parent.parent
SCENARIOS = ROOT / "scenarios"

# -- helpers ---------------------------------------------------------------------------

_opened = []
_auditing = [False]


def _audit(event, args):
    if _auditing[0] and event == "open" and args and isinstance(args[0], (str, bytes,
                                                                           Path)):
        _opened.append(os.path.abspath(os.fsdecode(args[0])))


sys.addaudithook(_audit)


class opened:
    """``with opened() as paths:`` every file Python opened in the block."""

    def __enter__(self):
        _opened.clear()
        _auditing[0] = True
        return _opened

    def __exit__(self, *exc):
        _auditing[0] = False
        return False


def under(paths, folder):
    folder = os.path.abspath(folder)
    return [p for p in paths if p == folder or p.startswith(folder + os.sep)]


def cli(*args, cwd=None, tmpdir=None, preexec=None):
    """The command line; in a process of its own where the test looks at what that
    process leaves in its $TMPDIR (removed at its exit), or sets its limits."""
    if tmpdir is None and preexec is None:
        return orchestrator_cli(*args, cwd=cwd)
    env = dict(os.environ, TMPDIR=str(tmpdir)) if tmpdir is not None else None
    return orchestrator_cli(*args, process=True, cwd=cwd, env=env, preexec_fn=preexec)


def one_line(p, *words, code=1):
    """Exit status ``code``, no traceback, and one 'error:' line naming ``words``."""
    assert p.returncode == code, (p.returncode, p.stdout, p.stderr)
    assert "Traceback" not in p.stderr, p.stderr
    errors = [line for line in p.stderr.splitlines() if line.startswith("error:") or
              (code == 2 and ": error: " in line)]
    assert len(errors) == 1, p.stderr
    for word in words:
        assert str(word) in errors[0], (word, p.stderr)
    return errors[0]


def ours(folder):
    """What our SSP loads left in a $TMPDIR (the FMU extractions of this process's
    Slaves are removed at its exit)."""
    return sorted(p.name for p in Path(folder).iterdir()
                  if p.name.startswith("astftsmc-ssp-"))


def snapshot(folder):
    folder = Path(folder)
    return {str(p.relative_to(folder)): (p.read_bytes() if p.is_file() and
                                         not p.is_symlink() else None)
            for p in sorted(folder.rglob("*"))}


@pytest.fixture
def tmpdir_env(tmp_path, monkeypatch):
    """A $TMPDIR of this test's own, for this process (tempfile) and subprocesses."""
    folder = tmp_path / "TMPDIR"
    folder.mkdir()
    monkeypatch.setattr(tempfile, "tempdir", str(folder))
    return folder


@pytest.fixture(scope="module")
def plant_scenario(fmu_paths, tmp_path_factory):
    """The plant alone, theta0 = 0.1, 10 steps."""
    folder = tmp_path_factory.mktemp("plant")
    path = folder / "plant.toml"
    path.write_text(f'''
[experiment]
stop_time = 0.01
step = 0.001
[components.plant]
fmu = "{fmu_paths["QuadrotorAttitude"]}"
parameters = {{ theta0 = 0.1 }}
''')
    return path


@pytest.fixture(scope="module")
def plant_ssp(plant_scenario, tmp_path_factory):
    return ssp.export(load(plant_scenario), tmp_path_factory.mktemp("pssp") / "plant.ssp")


def ssd_of(ssp_path):
    with zipfile.ZipFile(ssp_path) as z:
        return etree.fromstring(z.read("SystemStructure.ssd"))


def rebuild(ssp_path, out, edit=None, extra=(), drop=()):
    """A copy of an SSP with the .ssd edited and members added ((ZipInfo|name, data))."""
    root = ssd_of(ssp_path)
    if edit:
        edit(root)
    with zipfile.ZipFile(ssp_path) as zin, zipfile.ZipFile(out, "w") as z:
        z.writestr("SystemStructure.ssd", etree.tostring(root, xml_declaration=True,
                                                         encoding="UTF-8"))
        for info in zin.infolist():
            if info.filename != "SystemStructure.ssd" and info.filename not in drop:
                z.writestr(info, zin.read(info))
        for info, data in extra:
            z.writestr(info, data)
    return out


def set_attr(xpath, attribute, value):
    def edit(root):
        root.find(xpath, ssp.NS).set(attribute, value)
    return edit


PLANT = ".//ssd:Component[@name='plant']"


def theta0(value):
    return set_attr(f"{PLANT}//ssv:Parameter[@name='theta0']/ssv:Real", "value", value)


def symlink_info(name, target="/"):
    info = zipfile.ZipInfo(name)
    info.create_system = 3
    info.external_attr = (stat.S_IFLNK | 0o777) << 16
    return info, target


# -- 1. unpacking: fresh private folders, checked members -------------------------------

def test_a_planted_folder_in_tmpdir_is_not_used(plant_ssp, tmp_path, tmpdir_env):
    """The old code unpacked to $TMPDIR/astftsmc-ssp-<hash> and used whatever was
    there: a planted copy with theta0 = 1.2 ran instead of the archive's 0.1."""
    digest = hashlib.sha256(plant_ssp.read_bytes()).hexdigest()[:16]
    planted = tmpdir_env / f"astftsmc-ssp-{digest}"
    with zipfile.ZipFile(plant_ssp) as z:
        z.extractall(planted)
    ssd = planted / "SystemStructure.ssd"
    tree = etree.parse(str(ssd))
    theta0("1.2")(tree.getroot())
    tree.write(str(ssd))
    before = snapshot(tmpdir_env)
    p = cli("run", plant_ssp, "--output-file", tmp_path / "o.csv", tmpdir=tmpdir_env)
    assert p.returncode == 0, p.stderr
    assert read_csv(str(tmp_path / "o.csv"))["plant.theta"][0] == 0.1
    assert snapshot(tmpdir_env) == before          # untouched, nothing else left


def test_each_load_has_its_own_private_folder_removed_on_every_path(plant_ssp,
                                                                    tmpdir_env,
                                                                    monkeypatch):
    a, b = ssp.load(plant_ssp), ssp.load(plant_ssp)
    folders = [Path(s.workspace.path) for s in (a, b)]
    assert folders[0] != folders[1]
    for f in folders:
        assert f.parent == tmpdir_env and stat.S_IMODE(f.stat().st_mode) == 0o700
        assert a.components["plant"].fmu.is_relative_to(folders[0])
    a.close(), b.close(), a.close()
    assert ours(tmpdir_env) == []
    # api.run: after success, after a refused override, and after Ctrl-C
    assert run(plant_ssp).error is None
    with pytest.raises(ScenarioError, match="stop-time"):
        run(plant_ssp, stop_time=float("nan"))
    assert ours(tmpdir_env) == []

    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt
    monkeypatch.setattr(ssp, "_load", interrupted)
    with pytest.raises(KeyboardInterrupt):
        ssp.load(plant_ssp)
    assert ours(tmpdir_env) == []


def test_private_folder_context_manager(tmpdir_env):
    with pytest.raises(RuntimeError):
        with private_folder() as path:
            (path / "x").write_text("x")
            assert stat.S_IMODE(path.stat().st_mode) == 0o700
            raise RuntimeError
    assert not path.exists()


@pytest.mark.parametrize("member, why", [
    ("../evil.txt", "'..'"), ("a/../../evil.txt", "'..'"), ("/tmp/evil.txt", "absolute"),
    ("C:/evil.txt", "absolute"), ("a\\..\\evil.txt", "backslash"),
])
def test_members_leaving_the_folder_are_refused(plant_ssp, tmp_path, tmpdir_env,
                                                member, why):
    bad = rebuild(plant_ssp, tmp_path / "bad.ssp", extra=[(member, "evil")])
    with pytest.raises(ScenarioError) as info:
        ssp.load(bad)
    assert repr(member) in str(info.value) and why in str(info.value)
    assert str(bad) in str(info.value)
    assert not list(tmp_path.rglob("evil.txt")) and ours(tmpdir_env) == []
    p = cli("run", bad, "--output-file", tmp_path / "o.csv", tmpdir=tmpdir_env)
    one_line(p, bad, repr(member))
    assert not (tmp_path / "o.csv").exists()


def test_a_symlink_member_is_refused_and_nothing_written_through_it(plant_ssp,
                                                                    tmp_path, tmpdir_env):
    outside = tmp_path / "outside"
    outside.mkdir()
    bad = rebuild(plant_ssp, tmp_path / "link.ssp",
                  extra=[symlink_info("resources/out", str(outside)),
                         ("resources/out/evil.fmu", "evil")])
    p = cli("run", bad, "--output-file", tmp_path / "o.csv", tmpdir=tmpdir_env)
    one_line(p, bad, "'resources/out'", "symbolic link")
    assert list(outside.iterdir()) == [] and list(tmpdir_env.iterdir()) == []


def test_the_size_caps(plant_ssp, tmp_path, tmpdir_env):
    """A 200 MB member of zeros (an archive under 1 MB) is refused by its header
    before anything is written; per-member, total and count caps name the member."""
    big = tmp_path / "big.ssp"
    rebuild(plant_ssp, big)
    with zipfile.ZipFile(big, "a", zipfile.ZIP_DEFLATED) as z:
        with z.open("resources/zeros.bin", "w", force_zip64=True) as f:
            chunk = bytes(1 << 20)
            for _ in range(200):
                f.write(chunk)
    assert big.stat().st_size < 2_000_000
    p = cli("run", big, "--output-file", tmp_path / "o.csv", tmpdir=tmpdir_env)
    one_line(p, big, "'resources/zeros.bin'", "cap", "ASTFTSMC_MAX_MEMBER_MB")
    assert list(tmpdir_env.iterdir()) == []

    small = tmp_path / "small.zip"
    with zipfile.ZipFile(small, "w") as z:
        for i in range(4):
            z.writestr(f"m{i}.bin", bytes(1000))
    into = tmp_path / "into"
    into.mkdir()
    for limits, words in ((Limits(max_member_bytes=999), ["'m0.bin'", "999 bytes"]),
                          (Limits(max_total_bytes=2500), ["'m2.bin'", "in all"]),
                          (Limits(max_members=3), ["4 members", "cap of 3"])):
        with pytest.raises(ArchiveError) as info:
            safe_extract(small, into, limits)
        assert all(w in str(info.value) for w in words), str(info.value)
        assert list(into.iterdir()) == []
    safe_extract(small, into, Limits(max_members=4, max_member_bytes=1000,
                                     max_total_bytes=4000))
    assert sorted(p.name for p in into.iterdir()) == [f"m{i}.bin" for i in range(4)]
    with pytest.raises(ArchiveError, match="already there"):   # never overwrites
        safe_extract(small, into)


def _declaring(path, members, declared):
    """A zip at ``path`` of ``members`` (name -> bytes, deflated) whose central
    directory declares the sizes ``declared`` (name -> bytes) instead: the CRC and
    the data stay those of the real contents, only the size fields lie."""
    with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED) as z:
        for name, data in members.items():
            z.writestr(name, data)
    raw = bytearray(path.read_bytes())
    end = raw.rindex(b"PK\x05\x06")                 # end of central directory record
    count = int.from_bytes(raw[end + 10:end + 12], "little")
    at = int.from_bytes(raw[end + 16:end + 20], "little")
    for _ in range(count):
        assert raw[at:at + 4] == b"PK\x01\x02"
        n, m, k = (int.from_bytes(raw[at + o:at + o + 2], "little") for o in (28, 30, 32))
        name = raw[at + 46:at + 46 + n].decode()
        if name in declared:
            raw[at + 24:at + 28] = declared[name].to_bytes(4, "little")
        at += 46 + n + m + k
    path.write_bytes(raw)
    return path


def test_the_default_caps_are_the_documented_ones(tmp_path, monkeypatch):
    """docs/robustness.md: at most 10 000 members, 100 MB per member and 500 MB in
    all, with no environment variable set. Each cap is met exactly by one archive and
    exceeded by one byte (or one member) by the next; the sizes are those the central
    directory declares, so nothing needs unpacking to be refused."""
    for name in ("ASTFTSMC_MAX_MEMBERS", "ASTFTSMC_MAX_MEMBER_MB", "ASTFTSMC_MAX_TOTAL_MB"):
        monkeypatch.delenv(name, raising=False)
    mb = 1024 * 1024
    cases = (([100 * mb], None),
             ([100 * mb + 1], "member 'm0.bin' unpacks to 100 MB, more than the cap of "
                              "100 MB (ASTFTSMC_MAX_MEMBER_MB)"),
             ([100 * mb] * 5, None),
             ([100 * mb] * 5 + [1], "unpacks to more than the cap of 500 MB in all (at "
                                    "member 'm5.bin'; ASTFTSMC_MAX_TOTAL_MB)"))
    for k, (sizes, refused) in enumerate(cases):
        names = [f"m{i}.bin" for i in range(len(sizes))]
        path = _declaring(tmp_path / f"d{k}.zip", dict.fromkeys(names, b"x"),
                          dict(zip(names, sizes)))
        if refused is None:
            assert check_archive(path) == names
        else:
            with pytest.raises(ArchiveError) as info:
                check_archive(path)
            assert str(info.value) == f"{path}: {refused}"
    path = tmp_path / "many.zip"
    with zipfile.ZipFile(path, "w") as z:
        for i in range(10_000):
            z.writestr(str(i), b"")
    assert len(check_archive(path)) == 10_000
    with zipfile.ZipFile(path, "a") as z:
        z.writestr("one more", b"")
    with pytest.raises(ArchiveError) as info:
        check_archive(path)
    assert str(info.value) == (f"{path}: 10001 members, more than the cap of 10000 "
                               f"(ASTFTSMC_MAX_MEMBERS)")


@pytest.fixture
def believing_reader(monkeypatch):
    """zipfile that reads a member to the end of its compressed data, whatever size
    the central directory declares. CPython's stops at the declared size (then the
    CRC fails), so with it a lying header never gets past the caps whether or not
    safe_extract counts; this reader, as a zip library that believes the data would
    be, leaves the count of bytes actually decompressed as the only guard."""
    opened_member = zipfile.ZipFile.open

    def open_member(self, name, mode="r", **kwargs):
        stream = opened_member(self, name, mode, **kwargs)
        if mode == "r":
            assert hasattr(stream, "_left"), "zipfile changed: this fixture needs work"
            stream._left = 1 << 62
        return stream
    monkeypatch.setattr(zipfile.ZipFile, "open", open_member)


def test_a_header_lying_about_a_size_is_stopped_by_the_bytes_decompressed(
        tmp_path, believing_reader):
    """A member declaring 10 bytes that holds 2000: refused by the per-member cap of
    1000 bytes counted on what comes out (the total cap far away); two declaring 10
    that hold 600 each: by the total cap of 1000. Nothing past a cap is written."""
    liar = _declaring(tmp_path / "liar.zip", {"big.bin": bytes(2000)}, {"big.bin": 10})
    into = tmp_path / "one"
    into.mkdir()
    with pytest.raises(ArchiveError) as info:
        safe_extract(liar, into, Limits(max_member_bytes=1000, max_total_bytes=10**9))
    assert str(info.value) == (f"{liar}: member 'big.bin' unpacks to more than the cap "
                               f"of 1000 bytes (ASTFTSMC_MAX_MEMBER_MB)")
    assert (into / "big.bin").stat().st_size == 0
    pair = _declaring(tmp_path / "pair.zip", {"a.bin": bytes(600), "b.bin": bytes(600)},
                      {"a.bin": 10, "b.bin": 10})
    into = tmp_path / "two"
    into.mkdir()
    with pytest.raises(ArchiveError) as info:
        safe_extract(pair, into, Limits(max_member_bytes=1000, max_total_bytes=1000))
    assert str(info.value) == (f"{pair}: unpacks to more than the cap of 1000 bytes in "
                               f"all (at member 'b.bin'; ASTFTSMC_MAX_TOTAL_MB)")
    assert (into / "a.bin").stat().st_size == 600 and (into / "b.bin").stat().st_size == 0
    # the reader is the only change: the same archive's members, honestly declared,
    # come out whole
    honest = tmp_path / "honest.zip"
    with zipfile.ZipFile(honest, "w", zipfile.ZIP_DEFLATED) as z:
        z.writestr("big.bin", bytes(2000))
    into = tmp_path / "three"
    into.mkdir()
    safe_extract(honest, into, Limits(max_member_bytes=2000))
    assert (into / "big.bin").read_bytes() == bytes(2000)


def test_a_header_lying_about_a_size_is_refused_by_cpythons_zipfile_too(tmp_path):
    """Without the fixture: CPython stops reading at the declared 10 bytes, the CRC
    of those is not the header's, and the archive is refused in one line."""
    liar = _declaring(tmp_path / "liar.zip", {"big.bin": bytes(2000)}, {"big.bin": 10})
    into = tmp_path / "into"
    into.mkdir()
    with pytest.raises(ArchiveError) as info:
        safe_extract(liar, into, Limits(max_member_bytes=1000, max_total_bytes=10**9))
    assert str(info.value).startswith(f"{liar}: not a readable zip archive: Bad CRC-32")
    assert (into / "big.bin").stat().st_size <= 10


def test_safe_extract_refuses_a_planted_symlink_in_the_target(tmp_path):
    small = tmp_path / "s.zip"
    with zipfile.ZipFile(small, "w") as z:
        z.writestr("d/f.txt", "x")
    outside, into = tmp_path / "outside", tmp_path / "into"
    outside.mkdir(), into.mkdir()
    (into / "d").symlink_to(outside)
    with pytest.raises(ArchiveError, match="'d/f.txt'"):
        safe_extract(small, into)
    assert list(outside.iterdir()) == []


# -- 2. paths the .ssd names must stay inside the archive ------------------------------

@pytest.fixture
def outside(tmp_path, fmu_paths):
    """A folder beside the test's archives with a real FMU and a valid .ssv."""
    folder = tmp_path / "outside"
    folder.mkdir()
    shutil.copy(fmu_paths["QuadrotorAttitude"], folder / "evil.fmu")
    (folder / "evil.ssv").write_text(
        '<?xml version="1.0" encoding="UTF-8"?>\n<ssv:ParameterSet xmlns:ssv="'
        f'{ssp.SSV}" version="1.0" name="p"><ssv:Parameters><ssv:Parameter '
        'name="theta0"><ssv:Real value="1.2"/></ssv:Parameter></ssv:Parameters>'
        '</ssv:ParameterSet>')
    return folder


def _source_cases(outside):
    return {"relative": ("../../outside/evil.fmu", "../../outside/missing.fmu"),
            "absolute": (str(outside / "evil.fmu"), str(outside / "missing.fmu")),
            "uri": (f"file://{outside}/evil.fmu", f"file://{outside}/missing.fmu")}


@pytest.mark.parametrize("case", ["relative", "absolute", "uri"])
def test_a_component_source_outside_the_archive_is_refused(plant_ssp, tmp_path,
                                                           outside, tmpdir_env, case):
    existing, missing = _source_cases(outside)[case]
    messages = []
    for n, source in enumerate((existing, missing)):
        bad = rebuild(plant_ssp, tmp_path / f"a{n}.ssp",
                      set_attr(PLANT, "source", source))
        with opened() as paths, pytest.raises(ScenarioError) as info:
            ssp.load(bad)
        assert under(paths, outside) == []
        messages.append(str(info.value).replace(str(bad), "ARCHIVE")
                        .replace(source, "SOURCE"))
        assert "'plant'" in str(info.value) and repr(source) in str(info.value)
    assert messages[0] == messages[1]        # nothing said about what exists outside
    p = cli("run", bad, "--output-file", tmp_path / "o.csv", tmpdir=tmpdir_env)
    one_line(p, "'plant'", "inside the archive")
    assert list(tmpdir_env.iterdir()) == []


def _ssv_binding(source):
    def edit(root):
        plant = root.find(PLANT, ssp.NS)
        bindings = plant.find("ssd:ParameterBindings", ssp.NS)
        for b in list(bindings):
            bindings.remove(b)
        etree.SubElement(bindings, f"{{{ssp.SSD}}}ParameterBinding", source=source)
    return edit


@pytest.mark.parametrize("source", ["../../etc/passwd", "/etc/passwd",
                                    "../../outside/evil.ssv", "OUTSIDE/evil.ssv"])
def test_a_parameter_file_outside_the_archive_is_refused_unopened(
        plant_ssp, tmp_path, outside, tmpdir_env, source):
    source = source.replace("OUTSIDE", str(outside))
    bad = rebuild(plant_ssp, tmp_path / "ssv.ssp", _ssv_binding(source))
    with opened() as paths, pytest.raises(ScenarioError) as info:
        ssp.load(bad)
    assert under(paths, outside) == [] and under(paths, "/etc") == []
    assert repr(source) in str(info.value) and "parameter file" in str(info.value)
    p = cli("run", bad, "--output-file", tmp_path / "o.csv", tmpdir=tmpdir_env)
    one_line(p, repr(source), "inside the archive")


def test_a_parameter_file_inside_the_archive_is_applied(plant_ssp, tmp_path, outside):
    good = rebuild(plant_ssp, tmp_path / "in.ssp", _ssv_binding("params/p.ssv"),
                   extra=[("params/p.ssv", (outside / "evil.ssv").read_text())])
    with ssp.load(good) as system:
        assert system.components["plant"].values == {"theta0": 1.2}
    broken = rebuild(plant_ssp, tmp_path / "broken.ssp", _ssv_binding("p.ssv"),
                     extra=[("p.ssv", "root:x:0:0:root:/root:/bin/bash\n")])
    with pytest.raises(ScenarioError, match="p.ssv: not well-formed XML"):
        ssp.load(broken)


def test_a_variant_source_and_a_folder_symlink_outside_are_refused(plant_ssp, tmp_path,
                                                                   outside):
    def variant(root):
        master = root.find(".//m:Master", ssp.NS)
        etree.SubElement(master, f"{{{ssp.MASTER}}}Variant", label="V",
                         component="plant", source="../outside/evil.fmu")
    bad = rebuild(plant_ssp, tmp_path / "v.ssp", variant)
    with opened() as paths, pytest.raises(ScenarioError, match="variant 'V'.*inside"):
        ssp.load(bad)
    assert under(paths, outside) == []
    # an .ssd in a folder: a symbolic link in it pointing outside is refused too
    folder = tmp_path / "unpacked"
    with zipfile.ZipFile(plant_ssp) as z:
        z.extractall(folder)
    (folder / "resources" / "link.fmu").symlink_to(outside / "evil.fmu")
    ssd = folder / "SystemStructure.ssd"
    tree = etree.parse(str(ssd))
    set_attr(PLANT, "source", "resources/link.fmu")(tree.getroot())
    tree.write(str(ssd))
    with pytest.raises(ScenarioError, match="'resources/link.fmu' is not a relative "
                                            "path inside"):
        ssp.load(ssd)


# -- 4. results never lost or clobbered -------------------------------------------------

@pytest.fixture
def workdir(tmp_path, plant_scenario):
    """A working folder with the plant scenario as a.toml (default output results/)."""
    folder = tmp_path / "work"
    folder.mkdir()
    shutil.copy(plant_scenario, folder / "a.toml")
    return folder


def test_an_output_that_is_a_folder_or_unwritable_is_refused_before_the_run(workdir):
    (workdir / "dir.csv").mkdir()
    (workdir / "file").write_text("x")
    for out, words in (("dir.csv", ["dir.csv", "is a folder"]),
                       ("file/o.csv", ["file", "not a folder"]),
                       ("x.json", ["x.json", "its own metadata"]),
                       ("a.toml", ["a.toml", "is the scenario"])):
        p = cli("run", "a.toml", "--output-file", out, cwd=workdir)
        one_line(p, *words)
        assert "wrote" not in p.stdout
    p = cli("run", "a.toml", "--output-file", "a.csv", "--plot", "a.json", cwd=workdir)
    one_line(p, "--plot a.json", "an output of this run")
    assert "[experiment]" in (workdir / "a.toml").read_text()
    assert not (workdir / "x.json").exists() and not (workdir / "a.csv").exists()


def test_an_fmu_as_the_output_is_refused(workdir, tmp_path, fmu_paths):
    fmu = tmp_path / "QuadrotorAttitude.fmu"
    shutil.copy(fmu_paths["QuadrotorAttitude"], fmu)
    scenario = workdir / "b.toml"
    scenario.write_text((workdir / "a.toml").read_text().replace(
        str(fmu_paths["QuadrotorAttitude"]), str(fmu)))
    before = fmu.read_bytes()
    p = cli("run", "b.toml", "--output-file", fmu.with_suffix(".json"), cwd=workdir)
    one_line(p, "QuadrotorAttitude.json", "its own metadata")
    p = cli("run", "b.toml", "--output-file", fmu.with_suffix(".csv"), cwd=workdir)
    assert p.returncode == 0      # beside it, with other suffixes: fine
    fmu_as_csv = tmp_path / "plant.csv"
    fmu_as_csv.symlink_to(fmu)
    p = cli("run", "b.toml", "--output-file", fmu_as_csv, cwd=workdir)
    one_line(p, "plant.csv", "the FMU of component plant")
    assert fmu.read_bytes() == before


@pytest.mark.skipif(os.geteuid() == 0, reason="root writes into read-only folders")
def test_a_read_only_folder_is_refused(workdir):
    (workdir / "ro").mkdir(mode=0o500)
    one_line(cli("run", "a.toml", "--output-file", "ro/o.csv", cwd=workdir),
             "ro/o.csv", "cannot write")


def _fsize_limit(n):
    def limit():
        resource.setrlimit(resource.RLIMIT_FSIZE, (n, n))
    return limit


def test_a_file_size_limit_is_refused_up_front_and_a_failed_write_keeps_the_old(
        workdir):
    """20001 rows of 10 columns take at least 800 kB: refused before the run under a
    400 kB limit (above the FMU's 346 kB binary, which must unpack); a write that
    fails halfway (the limit hit) leaves the old file."""
    (workdir / "results").mkdir()
    (workdir / "results" / "a.csv").write_text("old")
    p = cli("run", "a.toml", "--stop-time", "20", "--output-file", "results/a.csv",
            cwd=workdir, preexec=_fsize_limit(409600))
    one_line(p, "results/a.csv", "at least 800040 bytes", "file-size limit of 409600")
    assert (workdir / "results" / "a.csv").read_text() == "old"
    script = ("import numpy as np, sys\nfrom orchestrator import recording\n"
              "r = np.zeros(5000, dtype=[('time', float), ('x', float)])\n"
              "r['x'] = np.pi\n"
              "try:\n    recording.write('results/a.csv', r, {})\n"
              "except recording.OutputError as e:\n    print(e); sys.exit(1)\n")
    p = subprocess.run([sys.executable, "-c", script], cwd=workdir, capture_output=True,
                       text=True, preexec_fn=_fsize_limit(20000))
    assert p.returncode == 1 and "results/a.csv: cannot write the result: File too " \
        "large; nothing there was replaced" in p.stdout, p.stdout + p.stderr
    assert sorted(os.listdir(workdir / "results")) == ["a.csv"]
    assert (workdir / "results" / "a.csv").read_text() == "old"


def test_a_write_failing_mid_run_stops_the_run_and_keeps_the_old_file(tmp_path,
                                                                     fmu_dir):
    """Case 2 over 30 s: 30001 rows of 46 columns, at least 5.5 MB, under an 8 MB
    limit; the first chunk's text (11397 rows, about 10 MB) passes it as it is
    streamed: the run stops at that chunk's last point, the old file stays, no
    temporary file is left."""
    from orchestrator.recording import chunk_rows
    (tmp_path / "results").mkdir()
    (tmp_path / "results" / "a.csv").write_text("old")
    p = cli("run", SCENARIOS / "case2.toml", "--fmu-dir", fmu_dir, "--stop-time", "30",
            "--output-file", "results/a.csv", cwd=tmp_path, preexec=_fsize_limit(8 << 20))
    t = (chunk_rows(46) - 1) / 1000
    line = one_line(p, "results/a.csv: cannot write the result: File too large; "
                       f"nothing there was replaced (the run stopped at t={t:.9g} s)")
    assert line.endswith(f"(the run stopped at t={t:.9g} s)"), line
    assert sorted(os.listdir(tmp_path / "results")) == ["a.csv"]
    assert (tmp_path / "results" / "a.csv").read_text() == "old"


def test_another_scenario_with_the_same_stem_does_not_replace_the_result(workdir):
    assert cli("run", "a.toml", cwd=workdir).returncode == 0
    first = (workdir / "results" / "a.csv").read_bytes()
    other = workdir / "other"
    other.mkdir()
    (other / "a.toml").write_text((workdir / "a.toml").read_text().replace(
        "theta0 = 0.1", "theta0 = 0.3"))
    one_line(cli("run", "other/a.toml", cwd=workdir), "results/a.csv",
             str(workdir / "a.toml"), "--force")
    assert (workdir / "results" / "a.csv").read_bytes() == first
    assert cli("run", "a.toml", cwd=workdir).returncode == 0      # its own: replaced
    p = cli("run", "other/a.toml", "--force", cwd=workdir)
    assert p.returncode == 0, p.stderr
    assert read_csv(str(workdir / "results" / "a.csv"))["plant.theta"][0] == 0.3
    meta = json.loads((workdir / "results" / "a.json").read_text())
    assert meta["scenario"] == str(other / "a.toml")


def test_four_concurrent_runs_to_one_output(workdir):
    """Each run writes its pair under the folder's lock by renaming complete files:
    the survivor is one run's CSV with that run's metadata, nothing half-written."""
    values = (0.11, 0.12, 0.13, 0.14)
    procs = [subprocess.Popen([sys.executable, "-m", "orchestrator", "run", "a.toml",
                               "--stop-time", "0.3", "--set", f"plant.theta0={v}"],
                              cwd=workdir, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                              text=True) for v in values]
    outs = [(p.wait(), p.stdout.read(), p.stderr.read()) for p in procs]
    for code, stdout, stderr in outs:
        assert code == 0 and "wrote results/a.csv" in stdout, stderr
    rows = read_csv(str(workdir / "results" / "a.csv"))
    meta = json.loads((workdir / "results" / "a.json").read_text())
    assert len(rows) == 301 and np.all(np.isfinite(rows["plant.theta"]))
    assert rows["plant.theta"][0] == meta["overrides"]["set"]["plant.theta0"]
    assert sorted(os.listdir(workdir / "results")) == ["a.csv", "a.json"]


def test_a_conflict_at_write_time_keeps_both_results(tmp_path):
    r = np.zeros(3, dtype=[("time", float), ("x", float)])
    out = tmp_path / "r.csv"
    recording.write(out, r, {"scenario": "/a.toml"})
    r["x"] = 1
    with pytest.raises(recording.WriteConflict) as info:
        recording.write(out, r, {"scenario": "/b.toml"}, replace_other=False)
    moved, _ = info.value.written
    assert "/a.toml" in str(info.value) and str(moved) in str(info.value)
    assert read_csv(str(out))["x"][0] == 0 and read_csv(str(moved))["x"][0] == 1


def test_write_is_atomic_and_finishes_through_a_second_signal(tmp_path, monkeypatch):
    r = np.zeros(3, dtype=[("time", float), ("x", float)])
    out = tmp_path / "r.csv"
    recording.write(out, r, {"n": 1})
    before = out.read_bytes(), out.with_suffix(".json").read_bytes()
    original = recording._CsvFormat.write

    def failing(self, result):
        self.file.write("0.0,")
        raise OSError(28, "No space left on device")
    monkeypatch.setattr(recording._CsvFormat, "write", failing)
    with pytest.raises(recording.OutputError, match="r.csv: cannot write the result: "
                                                    "No space left"):
        recording.write(out, r, {"n": 2})
    assert (out.read_bytes(), out.with_suffix(".json").read_bytes()) == before
    assert sorted(os.listdir(tmp_path)) == ["r.csv", "r.json"]

    def interrupted(self, result):
        os.kill(os.getpid(), signal.SIGINT)     # held back until the pair is in place
        original(self, result)
    monkeypatch.setattr(recording._CsvFormat, "write", interrupted)
    r["x"] = 7
    # Python's own SIGINT handler, whatever this process inherited: a shell starts a
    # background job (`pytest &`) with SIGINT ignored, and Python then keeps SIG_IGN
    inherited = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        with pytest.raises(KeyboardInterrupt):
            recording.write(out, r, {"n": 3})
    finally:
        signal.signal(signal.SIGINT, inherited)
    assert read_csv(str(out))["x"][0] == 7
    assert json.loads(out.with_suffix(".json").read_text())["n"] == 3
    assert sorted(os.listdir(tmp_path)) == ["r.csv", "r.json"]


def test_no_header_only_csv_when_initialization_fails(workdir, fmu_paths):
    p = cli("run", SCENARIOS / "case1.toml", "--fmu-dir", fmu_paths["ASTFTSMC"].parent,
            "--set", "controller.rho1=2.0", "--output-file", "o.csv", cwd=workdir)
    one_line(p, "controller", "no result written")
    assert not (workdir / "o.csv").exists() and not (workdir / "o.json").exists()


# -- 5. non-finite values -------------------------------------------------------------

def _scenario(folder, fmu_paths, experiment="stop_time = 0.01\nstep = 0.001",
              plant="theta0 = 0.1", extra=""):
    path = folder / "s.toml"
    path.write_text(f'{extra}\n[experiment]\n{experiment}\n[components.plant]\n'
                    f'fmu = "{fmu_paths["QuadrotorAttitude"]}"\n'
                    f'[components.plant.parameters]\n{plant}\n')
    return path


@pytest.mark.parametrize("experiment, plant, words", [
    ("stop_time = inf\nstep = 0.001", "", ["[experiment] stop_time = inf", "finite"]),
    ("stop_time = 1.0\nstep = nan", "", ["step = nan", "finite"]),
    ("start_time = -inf\nstop_time = 1.0\nstep = 0.001", "", ["start_time = -inf"]),
    ("stop_time = 1.0\nstep = 0.001", "theta0 = nan", ["[components.plant]",
                                                       "theta0 = nan", "finite"]),
    ("stop_time = 1.0\nstep = 0.001", "theta0 = -inf", ["theta0 = -inf"]),
    ("stop_time = 1e300\nstep = 1e-300", "", ["[experiment] step 1e-300",
                                              "too many steps"]),
    ("stop_time = 1e7\nstep = 1e-3", "", ["10000000000 steps", "more than 1e+09"]),
])
def test_non_finite_values_in_a_scenario_are_named(tmp_path, fmu_paths, experiment,
                                                   plant, words):
    path = _scenario(tmp_path, fmu_paths, experiment, plant)
    with pytest.raises(ScenarioError) as info:
        load(path)
    assert str(path) in str(info.value)
    for w in words:
        assert w in str(info.value), str(info.value)


def test_non_finite_overrides_are_named(tmp_path, fmu_paths):
    path = _scenario(tmp_path, fmu_paths)
    one_line(cli("run", path, "--stop-time", "inf"), "--stop-time", "'inf'", code=2)
    one_line(cli("run", path, "--step", "nan"), "--step", "'nan'", code=2)
    for value in ("nan", "inf", "1e999"):
        one_line(cli("run", path, "--set", f"plant.theta0={value}", "--output-file",
                     tmp_path / "o.csv"), "--set plant.theta0", "not a finite number")
    system = load(path)
    for kwargs, word in ((dict(stop_time=float("inf")), "--stop-time"),
                         (dict(step="1e-3"), "--step"),
                         (dict(values={"plant.theta0": float("nan")}), "theta0"),
                         (dict(values={"plant.theta0": "0.1"}), "theta0 is Real"),
                         (dict(algorithm="euler"), "--algorithm")):
        with pytest.raises(ScenarioError, match=word):
            apply_overrides(system, **kwargs)


@pytest.mark.parametrize("edit, words", [
    (theta0("INF"), ["'theta0'", "'INF' is not a finite"]),
    (theta0("NaN"), ["'theta0'", "'NaN'"]),
    (set_attr("ssd:DefaultExperiment", "stopTime", "INF"), ["stopTime", "'INF'"]),
    (set_attr(".//m:Master", "step", "nan"), ["step", "'nan'"]),
    (set_attr(".//m:Master", "feedthrough", "yes"), ["feedthrough", "'yes'"]),
    (set_attr(".//m:Master", "step", "1e-3x"), ["step", "'1e-3x'"]),
])
def test_non_finite_and_malformed_values_in_an_ssp_are_named(plant_ssp, tmp_path,
                                                             tmpdir_env, edit, words):
    bad = rebuild(plant_ssp, tmp_path / "bad.ssp", edit)
    with pytest.raises(ScenarioError) as info:
        ssp.load(bad)
    for w in words + [str(bad)]:
        assert w in str(info.value), str(info.value)
    assert ours(tmpdir_env) == []


# -- 6. strict loaders ------------------------------------------------------------------

@pytest.mark.parametrize("experiment, plant, extra, words", [
    ('stop_time = 0.01\nstep = "1e-3"', "", "", ["step must be a number",
                                                 "a string ('1e-3')"]),
    ("stop_time = 0.01\nstep = 0.001\nfeedthrough = \"false\"", "", "",
     ["feedthrough must be true or false", "a string ('false')"]),
    ("stop_time = 0.01\nstep = 0.001\norder = \"plant\"", "", "",
     ["order must be an array of strings"]),
    ("stop_time = true\nstep = 0.001", "", "", ["stop_time must be a number",
                                                "a boolean"]),
    ("stop_time = 0.01\nstep = 0.001", "theta0 = [1, 2]", "",
     ["parameters.theta0 must be", "an array"]),
    ("stop_time = 0.01\nstep = 0.001", "theta0 = 1979-05-27", "", ["a date/time"]),
    ("stop_time = 0.01\nstep = 0.001", "theta0 = \"0.1\"", "",
     ["theta0 is Real, not a string"]),
    ("stop_time = 0.01\nstep = 0.001", "", "connections = 5",
     ["connections must be an array"]),
    ("stop_time = 0.01\nstep = 0.001", "", "name = 5", ["name must be a string"]),
])
def test_wrong_types_in_a_scenario_are_named(tmp_path, fmu_paths, experiment, plant,
                                             extra, words):
    path = _scenario(tmp_path, fmu_paths, experiment, plant, extra)
    with pytest.raises(ScenarioError) as info:
        load(path)
    for w in words + [str(path)]:
        assert w in str(info.value), str(info.value)


@pytest.mark.parametrize("text, words", [
    ("components = 5\n[experiment]\nstop_time = 1.0\nstep = 0.1\n",
     ["[components] must be a table", "a number (5)"]),
    ("[experiment]\nstop_time = 1.0\nstep = 0.1\n[components.plant]\nfmu = 5\n",
     ["[components.plant] fmu must be a string", "a number (5)"]),
    ("[experiment]\nstop_time = 1.0\nstep = 0.1\n[components]\nplant = 5\n",
     ["[components.plant] must be a table"]),
    ("experiment = 5\n", ["[experiment] must be a table"]),
    ("[experiment]\nstop_time = 1.0\nstep = 0.1\n[components.plant]\n"
     "fmu = \"QuadrotorAttitude.fmu\"\nstep_multiple = true\n", ["step_multiple"]),
    ("[experiment]\nstop_time = 1.0\nstep = 0.1\n[components.\"a.b\"]\n"
     "fmu = \"QuadrotorAttitude.fmu\"\n", ["'a.b'", "without '.'"]),
    ("[experiment]\nstop_time = 1.0\nstep = 0.1\n[components.plant]\n"
     "fmu = \"QuadrotorAttitude.fmu\"\n[recording]\nvariables = 5\n",
     ["[recording]"]),
])
def test_wrong_shapes_in_a_scenario_are_one_line(tmp_path, fmu_paths, text, words):
    path = tmp_path / "s.toml"
    path.write_text(text)
    p = cli("run", path, "--fmu-dir", fmu_paths["ASTFTSMC"].parent)
    one_line(p, str(path), *words)


def test_a_scenario_that_is_not_a_scenario_is_one_line(tmp_path, fmu_paths):
    (tmp_path / "bin.toml").write_bytes(b"name = \"\xff\xfe\"\n")
    for path, words in ((tmp_path, ["is a folder"]),
                        (tmp_path / "bin.toml", ["not a UTF-8 text file"]),
                        (fmu_paths["ASTFTSMC"], ["zip archive (an FMU or SSP?)"]),
                        (tmp_path / "missing.toml", ["no such scenario file"])):
        one_line(cli("run", path, "--output-file", tmp_path / "o.csv"), path, *words)
        if path != fmu_paths["ASTFTSMC"]:      # describe takes an FMU: it lists it
            one_line(cli("describe", path), path, *words)


def _rewrite_fmu(src, dst, edit=None, drop=None):
    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(dst, "w") as z:
        for info in zin.infolist():
            if drop and info.filename.startswith(drop):
                continue
            data = zin.read(info)
            if info.filename == "modelDescription.xml" and edit:
                data = edit(data)
            z.writestr(info, data)
    return dst


@pytest.mark.parametrize("name, edit, drop, words", [
    ("fmi4", lambda d: d.replace(b'fmiVersion="2.0"', b'fmiVersion="4.0"'), None,
     ["FMI 4.0 FMU", "FMI 2.0 and 3.0 co-simulation"]),
    ("fmi3", lambda d: d.replace(b'fmiVersion="2.0"', b'fmiVersion="3.0"'), None,
     ["invalid modelDescription.xml"]),           # FMI 2.0 elements under FMI 3.0
    ("fmi1", lambda d: d.replace(b'fmiVersion="2.0"', b'fmiVersion="1.0"'), None,
     ["FMI 1.0 FMU"]),
    # (model exchange runs: tests/test_model_exchange.py; a co-simulation element
    # renamed is not a valid one)
    ("me", lambda d: d.replace(b"<CoSimulation", b"<ModelExchange"), None,
     ["invalid modelDescription.xml", "'canInterpolateInputs' is not allowed"]),
    ("nobin", None, "binaries/linux64", ["no binary for this platform",
                                         "binaries/linux64/QuadrotorAttitude.so",
                                         "it has win64"]),
    ("notfmu", None, "modelDescription.xml", ["no modelDescription.xml"]),
])
def test_fmus_we_cannot_run_are_refused_by_name(tmp_path, fmu_paths, name, edit, drop,
                                                words):
    fmu = _rewrite_fmu(fmu_paths["QuadrotorAttitude"], tmp_path / f"{name}.fmu", edit,
                       drop)
    path = tmp_path / "s.toml"
    path.write_text(f'[experiment]\nstop_time = 0.01\nstep = 0.001\n'
                    f'[components.plant]\nfmu = "{fmu}"\n')
    one_line(cli("run", path, "--output-file", tmp_path / "o.csv"),
             "[components.plant]", fmu, *words)


def test_compare_with_a_failing_run_reports_it(tmp_path, fmu_dir):
    scenario = tmp_path / "c.toml"
    scenario.write_text((SCENARIOS / "case1.toml").read_text()
                        + '\n[variants.Broken]\ncomponent = "controller"\n'
                          'parameters = { rho1 = 2.0 }\n')
    p = cli("compare", scenario, "--controllers", "ASTFTSMC,Broken", "--workers", "1",
            "--stop-time", "0.05", "--output-dir", tmp_path / "cmp", "--fmu-dir", fmu_dir)
    one_line(p, "Broken", "rho1")
    table = (tmp_path / "cmp" / "metrics.md").read_text()
    assert "| Broken | failed |" in table and "| ASTFTSMC | " in table


def test_debug_shows_the_traceback(tmp_path):
    p = cli("--debug", "run", tmp_path)
    assert p.returncode == 1 and "Traceback" in p.stderr and "is a folder" in p.stderr
    p = cli("run", tmp_path, "--debug")
    assert p.returncode == 1 and "Traceback" in p.stderr
    one_line(cli("run", tmp_path), "is a folder")


# -- issue 23: FMU binaries that cannot load here, named before they are loaded --------

def _with_member(src, dst, member, data, new_name=None):
    """A copy of the FMU ``src`` with ``member`` replaced by ``data`` (bytes, or a
    function of the old bytes), stored as ``new_name`` if given."""
    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(dst, "w") as z:
        for info in zin.infolist():
            if info.filename != member:
                z.writestr(info, zin.read(info))
                continue
            body = data(zin.read(info)) if callable(data) else data
            out = zipfile.ZipInfo(new_name or member, info.date_time)
            out.external_attr = info.external_attr
            z.writestr(out, body)
    return dst


def _plant_toml(folder, fmu, extra=""):
    path = folder / "s.toml"
    path.write_text(f'[experiment]\nstop_time = 0.01\nstep = 0.001\n'
                    f'[components.plant]\nfmu = "{fmu}"\n{extra}')
    return path


PLANT_SO = "binaries/linux64/QuadrotorAttitude.so"
_OTHER = 183 if platform.machine() != "aarch64" else 62     # aarch64 / x86_64
_OTHER_NAME = {183: "aarch64", 62: "x86_64"}[_OTHER]


@pytest.mark.parametrize("case", ["truncated", "machine", "class", "pe", "mach-o"])
def test_a_binary_that_cannot_load_here_is_named_before_loading(tmp_path, fmu_paths,
                                                                 case):
    """Loading them killed the process with SIGBUS and no word (truncated) or gave
    glibc's "No such file or directory" (another machine) as an internal error."""
    original = fmu_paths["QuadrotorAttitude"]
    with zipfile.ZipFile(original) as z:
        size = z.getinfo(PLANT_SO).file_size     # its section headers end the file
    edit, expected = {
        "truncated": (lambda d: d[:12000], f"truncated: 12 kB of a {size / 1000:.0f} kB "
                                           f"ELF (12000 of {size} bytes)"),
        "machine": (lambda d: d[:18] + _OTHER.to_bytes(2, "little") + d[20:],
                    f"built for {_OTHER_NAME}, this is {platform.machine()}"),
        "class": (lambda d: d[:4] + b"\x01" + d[5:],
                  f"a 32-bit ELF, this is a 64-bit {platform.machine()} process"),
        "pe": (lambda d: b"MZ\x90\x00" + d[4:],
               "is a Windows PE (DLL) binary, not a Linux ELF shared library"),
        "mach-o": (lambda d: b"\xcf\xfa\xed\xfe" + d[4:],
                   "is a macOS Mach-O binary, not a Linux ELF shared library"),
    }[case]
    fmu = _with_member(original, tmp_path / "broken.fmu", PLANT_SO, edit)
    p = cli("run", _plant_toml(tmp_path, fmu), "--output-file", tmp_path / "o.csv")
    assert one_line(p) == f"error: plant: {fmu}: {PLANT_SO}: {expected}"
    assert not (tmp_path / "o.csv").exists()


@pytest.fixture(scope="module")
def counter3(tmp_path_factory):
    """The FMI 3.0 C FMU of tests/fmus/c/fmi3.c."""
    import typed_fmus
    return typed_fmus.build_counter3(tmp_path_factory.mktemp("c3"))


def test_an_fmi2_binary_under_an_fmi3_description_is_named(tmp_path, fmu_paths,
                                                           counter3):
    """It gave 'internal error: AttributeError' (FMPy looking up an fmi3 function).
    FMI 2.0 co-simulation has 34 functions, FMI 3.0 75 (FMPy binds every one)."""
    with zipfile.ZipFile(fmu_paths["QuadrotorAttitude"]) as z:
        fmi2 = z.read(PLANT_SO)
    so = "binaries/x86_64-linux/Counter3.so"
    fmu = _with_member(counter3, tmp_path / "swapped.fmu", so, fmi2)
    p = cli("run", _plant_toml(tmp_path, fmu), "--output-file", tmp_path / "o.csv")
    assert one_line(p) == (
        f"error: plant: {fmu}: {so}: an FMI 2.0 binary under an FMI 3.0 "
        "modelDescription.xml: it exports 34 fmi2* functions and no fmi3 one "
        "(fmi3InstantiateCoSimulation and 74 more missing)")


def test_an_fmi3_binary_under_an_fmi2_description_is_named(tmp_path, fmu_paths,
                                                           counter3):
    with zipfile.ZipFile(counter3) as z:
        fmi3 = z.read("binaries/x86_64-linux/Counter3.so")
    fmu = _with_member(fmu_paths["QuadrotorAttitude"], tmp_path / "swapped.fmu",
                       PLANT_SO, fmi3)
    with pytest.raises(ScenarioError) as e:
        run(_plant_toml(tmp_path, fmu))
    assert str(e.value) == (
        f"plant: {fmu}: {PLANT_SO}: an FMI 3.0 binary under an FMI 2.0 "
        "modelDescription.xml: it exports 75 fmi3* functions and no fmi2 one "
        "(fmi2Instantiate and 33 more missing)")


# -- issue 23: an SSD with a DTD or entities ---------------------------------------------

def _with_doctype(ssp_path, out, doctype, body_text=""):
    """A copy of the SSP whose .ssd has ``doctype`` after its XML declaration and
    ``body_text`` as the text of its Elements."""
    with zipfile.ZipFile(ssp_path) as z:
        text = z.read("SystemStructure.ssd").decode()
    declaration, rest = text.split("\n", 1)
    text = (f"{declaration}\n{doctype}\n" +
            rest.replace("<ssd:Elements>", f"<ssd:Elements>{body_text}", 1))
    data = text.encode()
    with zipfile.ZipFile(ssp_path) as zin, zipfile.ZipFile(out, "w") as z:
        for info in zin.infolist():
            z.writestr(info, data if info.filename == "SystemStructure.ssd"
                       else zin.read(info))
    return out


SSD_REFUSED = "SSP files need no DTD or entities: refused (nothing expanded or read)"


@pytest.mark.parametrize("doctype, body, expected", [
    ('<!DOCTYPE x [<!ENTITY xxe SYSTEM "file:///etc/passwd">]>', "&xxe;",
     f"its DOCTYPE declares the external entity 'xxe' (SYSTEM 'file:///etc/passwd'); "
     f"{SSD_REFUSED}"),
    ('<!DOCTYPE x [<!ENTITY lol "lol"><!ENTITY lol2 "&lol;&lol;">]>', "&lol2;",
     f"its DOCTYPE declares the entity 'lol'; {SSD_REFUSED}"),
    ('<!DOCTYPE x SYSTEM "http://example.invalid/ssd.dtd">', "",
     "its DOCTYPE refers to the external DTD 'http://example.invalid/ssd.dtd'; SSP "
     "files need no DTD: refused (never fetched)"),
])
def test_an_ssd_with_a_dtd_or_entity_names_it(plant_ssp, tmp_path, tmpdir_env, doctype,
                                              body, expected):
    """It gave 'internal error: XMLSchemaValidateError'; /etc/passwd stays unread."""
    evil = _with_doctype(plant_ssp, tmp_path / "evil.ssp", doctype, body)
    with opened() as paths, pytest.raises(ScenarioError) as e:
        ssp.load(evil)
    assert str(e.value) == f"{evil}: SystemStructure.ssd: {expected}"
    assert "/etc/passwd" not in paths
    assert ours(tmpdir_env) == []
    p = cli("run", evil, "--output-file", tmp_path / "o.csv", tmpdir=tmpdir_env)
    assert one_line(p) == f"error: {evil}: SystemStructure.ssd: {expected}"



def test_a_parameter_file_with_an_entity_names_it(plant_ssp, tmp_path, outside):
    text = (outside / "evil.ssv").read_text()
    declaration, rest = text.split("\n", 1) if text.startswith("<?xml") else ("", text)
    evil = (f'{declaration}\n<!DOCTYPE x [<!ENTITY xxe SYSTEM "file:///etc/passwd">]>\n'
            + rest.replace("<ssv:Parameters>", "<ssv:Parameters>&xxe;", 1))
    bad = rebuild(plant_ssp, tmp_path / "ssv.ssp", _ssv_binding("p.ssv"),
                  extra=[("p.ssv", evil)])
    with opened() as paths, pytest.raises(ScenarioError) as e:
        ssp.load(bad)
    assert "/etc/passwd" not in paths
    assert str(e.value) == (f"{bad}: p.ssv: its DOCTYPE declares the external entity "
                            f"'xxe' (SYSTEM 'file:///etc/passwd'); {SSD_REFUSED}")

# -- issue 23: a step_multiple that does not divide the run -------------------------------

def test_a_step_multiple_that_does_not_divide_the_run_is_refused(tmp_path, fmu_paths,
                                                                 plant_ssp):
    """10 steps in macro steps of 3: the plant would take no step over the last row,
    its outputs there those of t = 9 ms."""
    path = _plant_toml(tmp_path, fmu_paths["QuadrotorAttitude"], "step_multiple = 3\n")
    p = cli("run", path, "--output-file", tmp_path / "o.csv")
    assert one_line(p) == (
        f"error: {path}: [components.plant] step_multiple = 3 does not divide the run: "
        "10 steps of 0.001 s to stop_time 0.01 s are not a whole number of its 3-step "
        "macro steps (its outputs would go stale for the last row); make "
        "step_multiple divide 10 or change the stop time")
    # a run it divides goes; a --stop-time it does not divide is refused the same way
    path = _plant_toml(tmp_path, fmu_paths["QuadrotorAttitude"], "step_multiple = 5\n")
    assert len(run(path).rows) == 11
    with pytest.raises(ScenarioError, match=r"step_multiple = 5 does not divide the run: "
                       r"12 steps .* the last 2 rows\)"):
        run(path, stop_time=0.012)
    # and in an SSP, through our annotation's stepMultiple (plant.ssp: 10 steps)
    def multiple(root):
        master = root.find(".//m:Master", ssp.NS)
        etree.SubElement(master, f"{{{ssp.MASTER}}}Component", name="plant",
                         stepMultiple="4")
    bad = rebuild(plant_ssp, tmp_path / "m.ssp", multiple)
    p = cli("run", bad, "--output-file", tmp_path / "o.csv")
    assert one_line(p) == (
        f"error: {bad}: [components.plant] step_multiple = 4 does not divide the run: "
        "10 steps of 0.001 s to stop_time 0.01 s are not a whole number of its 4-step "
        "macro steps (its outputs would go stale for the last 2 rows); make "
        "step_multiple divide 10 or change the stop time")


# -- issue 23: what killed runs leave behind is removed at the next start --------------

_LEAVER = r"""
import sys
from orchestrator import recording, slave
slave.extracted(sys.argv[1])            # $TMPDIR/astftsmc-fmus-PID-START-XXXXXXXX

def fill(tmp):                          # killed here: in the middle of the write
    print("writing", flush=True)
    sys.stdin.readline()
recording._write_temporary(sys.argv[2], "a.csv", fill)
"""


def _start_ticks(pid):
    """Field 22 of /proc/PID/stat (after the parenthesised name)."""
    text = Path(f"/proc/{pid}/stat").read_text()
    return int(text[text.rindex(")") + 2:].split()[19])


def _leaver(fmu, out, tmpdir):
    """A process stopped in the middle of writing a result in ``out``, with an FMU
    unpacked in ``tmpdir``."""
    env = dict(os.environ, TMPDIR=str(tmpdir))
    p = subprocess.Popen([sys.executable, "-c", _LEAVER, str(fmu), str(out)],
                         stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True,
                         env=env)
    assert p.stdout.readline() == "writing\n"
    return p


def _old(path):
    os.utime(path, (1e9, 1e9), follow_symlinks=False)       # 2001
    return path


@pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="needs /proc")
def test_leftovers_of_killed_runs_are_removed_at_the_next_run(plant_scenario, fmu_paths,
                                                             tmp_path, tmpdir_env):
    """A run SIGKILLed while writing leaves its .a.csv.PID-START.*.tmp and its
    $TMPDIR/astftsmc-fmus-PID-START-* folder; the next run removes them and says so.
    A live run's, a reused pid's (another start time: removed), and whatever is not
    ours or is newer than the run stay."""
    out = tmp_path / "results"
    out.mkdir()
    fmu = fmu_paths["QuadrotorAttitude"]
    dead, live = _leaver(fmu, out, tmpdir_env), _leaver(fmu, out, tmpdir_env)
    try:
        dead.kill()
        dead.wait(timeout=60)
        def of(pid, folder, prefix):
            return sorted(p for p in folder.iterdir()
                          if p.name.startswith(f"{prefix}{pid}-"))
        killed = of(dead.pid, tmpdir_env, "astftsmc-fmus-") + of(dead.pid, out, ".a.csv.")
        alive = of(live.pid, tmpdir_env, "astftsmc-fmus-") + of(live.pid, out, ".a.csv.")
        assert len(killed) == 2 and len(alive) == 2
        me, start = os.getpid(), _start_ticks(os.getpid())
        reused = tmpdir_env / f"astftsmc-ssp-{me}-{start + 1}-abcdefgh"   # pid reused
        reused.mkdir()
        (reused / "f").write_text("x")
        _old(reused)
        outside = tmp_path / "outside"
        outside.mkdir()
        stay = [tmpdir_env / f"astftsmc-ssp-{me}-{start}-abcdefgh",        # alive
                tmpdir_env / "astftsmc-ssp-0123456789abcdef",              # not ours
                tmpdir_env / f"astftsmc-fmus-{dead.pid}-1-newer123",       # newer
                tmpdir_env / f"astftsmc-fmus-{dead.pid}-1-symlink1",       # a link
                out / ".a.csv.abcdefgh.tmp"]                               # no owner
        for p in stay[:3]:
            p.mkdir()
        stay[3].symlink_to(outside)
        stay[4].write_text("x")
        for p in stay[:2] + stay[3:]:
            _old(p)
        future = time.time() + 3600                 # changed after the run started
        os.utime(stay[2], (future, future))
        p = cli("run", plant_scenario, "--output-file", out / "a.csv",
                tmpdir=tmpdir_env)
        assert p.returncode == 0, p.stderr
        removed = [tmpdir_env / n for n in sorted(
            [killed[0].name, reused.name])] + [killed[1]]
        assert p.stderr.splitlines() == [
            f"removed 3 leftovers of dead runs: {', '.join(map(str, removed))}"]
        assert not any(os.path.lexists(r) for r in removed)
        assert all(os.path.lexists(s) for s in alive + stay) and outside.is_dir()
        assert (out / "a.csv").is_file()
        again = cli("run", plant_scenario, "--output-file", out / "a.csv",
                    tmpdir=tmpdir_env)
        assert again.returncode == 0 and again.stderr == ""
    finally:
        for child in (dead, live):
            child.kill()
            child.wait(timeout=60)


@pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="needs /proc")
def test_api_run_removes_dead_leftovers_once_per_process(plant_scenario, tmpdir_env,
                                                         capsys):
    gone = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"],
                          capture_output=True, text=True, check=True)
    pid = int(gone.stdout)                   # a process that has ended
    first = tmpdir_env / f"astftsmc-fmus-{pid}-4242-abcdefgh"
    first.mkdir()
    _old(first)
    assert run(plant_scenario).error is None
    assert capsys.readouterr().err == \
        f"removed 1 leftover of dead runs: {first}\n"
    assert not first.exists()
    second = tmpdir_env / f"astftsmc-ssp-{pid}-4242-abcdefgh"
    second.mkdir()
    _old(second)
    assert run(plant_scenario).error is None     # this process swept this $TMPDIR
    assert capsys.readouterr().err == "" and second.is_dir()
