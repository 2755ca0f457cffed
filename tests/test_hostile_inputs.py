"""Issue 9: hostile and mistaken inputs. Each test asserts the exit status (or the
error type), that the one-line message names the culprit, and that nothing outside
the run's private folder was read or written: planted folders stay untouched and
unused, refused paths are never opened (a Python audit hook records every open),
nothing is left in $TMPDIR, and an existing result survives a failed write."""

import hashlib
import json
import os
import resource
import shutil
import signal
import stat
import subprocess
import sys
import tempfile
import zipfile
from pathlib import Path

import numpy as np
import pytest
from fmpy.util import read_csv
from lxml import etree

from orchestrator import recording, ssp
from orchestrator.api import apply_overrides, run
from orchestrator.archive import ArchiveError, Limits, private_folder, safe_extract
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
    env = dict(os.environ)
    if tmpdir is not None:
        env["TMPDIR"] = str(tmpdir)
    return orchestrator_cli(*args, cwd=cwd, env=env, preexec_fn=preexec)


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
    ("me", lambda d: d.replace(b"<CoSimulation", b"<ModelExchange"), None,
     ["model-exchange-only FMU"]),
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
