"""Campaigns at scale (issue 23): grids counted before they are expanded, run indices
generated as they run, and an output folder that is the campaign's own: a user's
files are never overwritten, two campaigns never share a folder, and a part of
another campaign, with other columns, or unreadable is refused by name."""

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest

from orchestrator.cli import main
from studies.campaign import Spaced, load_campaign, run_campaign
from studies.campaign_folder import campaign_hash

ROOT = Path(__file__).resolve().parent.parent
SCENARIO = ROOT / "scenarios" / "robustness.toml"
SMALL = f"""
scenario = "{SCENARIO}"
metrics = ["peak"]
[experiment]
stop_time = 0.01
[grid]
"controller.lam" = [4.0, 8.0]
"""


@pytest.mark.parametrize("n", [1, 2, 3, 7, 50, 1001])
@pytest.mark.parametrize("kind, start, stop", [
    ("linear", 0.2, 1.0), ("linear", -3.0, 1e-3), ("linear", 5.0, 5.0),
    ("linear", 1e-300, 2e-300), ("log", 1e-3, 1e3), ("log", 7.0, 0.02)])
def test_a_spaced_grid_is_numpys_point_for_point(kind, start, stop, n):
    """Each point as numpy's linspace / geomspace computes it, bit for bit, without
    the array."""
    truth = (np.linspace if kind == "linear" else np.geomspace)(start, stop, n)
    grid = Spaced(kind, start, stop, n)
    assert len(grid) == n
    assert [np.float64(x).tobytes() for x in grid] == [x.tobytes() for x in truth]
    assert grid[-1] == truth[-1]


def _campaign(tmp_path, text=SMALL):
    path = tmp_path / "c.toml"
    path.write_text(text)
    return path


def _cli(capsys, *args):
    code = main(["campaign", *map(str, args)])
    return code, capsys.readouterr().err


def test_a_billion_runs_start_at_once_and_keep_what_ran(tmp_path, fmu_dir):
    """1e9 runs (a linear grid, counted): the first rows come straight away, as the
    indices are generated while they run, and Ctrl-C keeps them."""
    path = _campaign(tmp_path, SMALL.replace(
        '"controller.lam" = [4.0, 8.0]',
        '"controller.lam" = { linear = [4.0, 8.0, 1_000_000_000] }'))
    campaign = load_campaign(path, fmu_dir)
    assert campaign.n_runs == 10 ** 9
    rows = []

    def stop_after_three(row):
        rows.append(row)
        if len(rows) == 3:
            raise KeyboardInterrupt
    with pytest.raises(KeyboardInterrupt):
        run_campaign(campaign, tmp_path / "out", workers=1, progress=stop_after_three,
                     announce=lambda text: None)
    kept = pq.read_table(next((tmp_path / "out" / "parts").glob("part-*.parquet")))
    assert kept["index"].to_pylist() == [0, 1, 2]
    assert kept["controller.lam"].to_pylist() == [4.0, 4.0 + 4.0 / (10 ** 9 - 1),
                                                  4.0 + 2 * (4.0 / (10 ** 9 - 1))]


def test_a_folder_with_the_users_own_files_is_refused_and_left_as_it_is(
        tmp_path, fmu_dir, capsys):
    out = tmp_path / "mine"
    out.mkdir()
    (out / "campaign.toml").write_text("my notes\n")
    (out / "summary.md").write_text("my summary\n")
    code, err = _cli(capsys, _campaign(tmp_path), "--output", out, "--workers", 1,
                     "--fmu-dir", fmu_dir)
    assert (code, err) == (1, f"error: {out}: holds files no campaign wrote "
                              f"(campaign.toml, summary.md): use an empty or new "
                              f"--output\n")
    assert (out / "campaign.toml").read_text() == "my notes\n"
    assert (out / "summary.md").read_text() == "my summary\n"


def test_a_second_campaign_into_a_running_ones_folder_is_refused(tmp_path, fmu_dir,
                                                                 capsys):
    """The folder of a campaign running in another process (it holds the lock):
    refused, naming that process."""
    path = _campaign(tmp_path)
    out = tmp_path / "out"
    holder = subprocess.Popen(
        [sys.executable, "-c", f"""
import sys
from studies.campaign import load_campaign, schema
from studies.campaign_folder import CampaignFolder
c = load_campaign({str(path)!r}, {str(fmu_dir)!r})
folder = CampaignFolder({str(out)!r}, c.text, schema(c), False)
folder.prepare()
print("locked", flush=True)
sys.stdin.read()
"""], cwd=ROOT, stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline() == "locked\n"
        code, err = _cli(capsys, path, "--output", out, "--workers", 1, "--resume",
                         "--fmu-dir", fmu_dir)
    finally:
        holder.stdin.close()
        holder.wait(timeout=60)
    assert (code, err) == (1, f"error: {out}: another campaign is writing there now "
                              f"(pid {holder.pid}): wait for it to end, or use another "
                              f"--output\n")
    code, err = _cli(capsys, path, "--output", out, "--workers", 1, "--resume",
                     "--fmu-dir", fmu_dir)        # the lock went with its process
    assert code == 0, err


def _finished(tmp_path, fmu_dir, name="out", text=SMALL):
    """A campaign run to its end in tmp_path/name/out: (campaign, its folder)."""
    (tmp_path / name).mkdir()
    path = _campaign(tmp_path / name, text)
    campaign = load_campaign(path, fmu_dir)
    out = tmp_path / name / "out"
    run_campaign(campaign, out, workers=1, announce=lambda text: None)
    return campaign, out


def test_parts_of_another_campaign_other_columns_or_corrupt_are_refused_by_name(
        tmp_path, fmu_dir, capsys):
    campaign, out = _finished(tmp_path, fmu_dir)
    other, other_out = _finished(tmp_path, fmu_dir, "other",
                                 SMALL.replace("[4.0, 8.0]", "[2.0, 3.0]"))
    part = out / "parts" / "part-00007.parquet"
    # a part of the other campaign (same columns, other hash)
    os.replace(other_out / "results.parquet", part)
    code, err = _cli(capsys, campaign.path, "--output", out, "--resume", "--workers", 1,
                     "--fmu-dir", fmu_dir)
    assert (code, err) == (1, f"error: {part}: rows of another campaign (hash "
                              f"{campaign_hash(other.text)[:12]}, this campaign's "
                              f"{campaign_hash(campaign.text)[:12]}): move it out of "
                              f"{part.parent} (or use another --output)\n")
    # this campaign's hash, a column missing
    table = pq.read_table(part).drop_columns(["peak"]).replace_schema_metadata(
        pq.read_table(out / "results.parquet").schema.metadata)
    pq.write_table(table, part)
    code, err = _cli(capsys, campaign.path, "--output", out, "--resume", "--workers", 1,
                     "--fmu-dir", fmu_dir)
    assert (code, err) == (1, f"error: {part}: its columns are not this campaign's "
                              f"(missing peak): move it out of {part.parent} (or use "
                              f"another --output)\n")
    # not Parquet at all
    part.write_bytes(b"PAR1 half a file")
    code, err = _cli(capsys, campaign.path, "--output", out, "--resume", "--workers", 1,
                     "--fmu-dir", fmu_dir)
    assert code == 1 and err.startswith(f"error: {part}: not a readable Parquet file (")
    assert err.endswith("): remove it and --resume to run its runs again\n")
    assert err.count("\n") == 1
    part.unlink()           # as the message says: the campaign goes on
    code, err = _cli(capsys, campaign.path, "--output", out, "--resume", "--workers", 1,
                     "--fmu-dir", fmu_dir)
    assert code == 0, err
    assert pq.read_table(out / "results.parquet")["index"].to_pylist() == [0, 1]


def test_a_folder_of_another_campaign_file_is_refused(tmp_path, fmu_dir, capsys):
    campaign, out = _finished(tmp_path, fmu_dir)
    other = _campaign(tmp_path, SMALL.replace("[4.0, 8.0]", "[2.0, 3.0]"))
    code, err = _cli(capsys, other, "--output", out, "--resume", "--workers", 1,
                     "--fmu-dir", fmu_dir)
    assert (code, err) == (1, f"error: {out}: was made by another campaign file (its "
                              f"campaign.toml differs from this one); use another "
                              f"--output\n")


def test_the_merged_table_carries_the_campaigns_hash(tmp_path, fmu_dir):
    from studies.campaign_folder import HASH_KEY
    campaign, out = _finished(tmp_path, fmu_dir)
    metadata = pq.read_table(out / "results.parquet").schema.metadata
    assert metadata[HASH_KEY] == campaign_hash(campaign.text).encode()
