"""A real object store: moto's S3 server on 127.0.0.1, started and stopped by the fixture,
with s3fs as the client. A sweep on a Dask LocalCluster writes into it with no shared disk,
is killed midway, resumes against the store, and ends with the summary of a local run."""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import time
import urllib.request
from pathlib import Path

import pandas as pd
import pytest

from studies.batch.spec import TIMING_METRICS, SweepSpec
from studies.batch.store import LOCK, FolderStore
from studies.batch.sweep import load_summary, run_sweep
from studies.dataset import read_study
from studies.errors import ScenarioError
from studies.location import Location
from studies.loop.result import SimulationResult

s3fs = pytest.importorskip("s3fs")
pytest.importorskip("moto.server")

ROOT = Path(__file__).resolve().parent.parent
BUCKET = "squadlift-test"
SPEC = """
allocators = ["pinv", "qp:backend=daqp"]
seeds = [0, 1, 2]
[overrides]
simulation.duration = 2.0
[grid]
wind.amplitude = [[1, 1, 1], [3, 3, 3]]
"""
TOTAL = 12


def _free_port() -> int:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return sock.getsockname()[1]


@pytest.fixture(scope="module")
def s3_server():
    """moto's S3 server in its own process on 127.0.0.1; the AWS variables that point s3fs
    (and every process started with them) at it."""
    port = _free_port()
    endpoint = f"http://127.0.0.1:{port}"
    proc = subprocess.Popen([sys.executable, "-m", "moto.server", "-H", "127.0.0.1", "-p",
                             str(port)], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                            start_new_session=True)
    try:
        deadline = time.monotonic() + 60
        while True:
            try:
                urllib.request.urlopen(f"{endpoint}/moto-api/", timeout=1).close()
                break
            except OSError:
                if proc.poll() is not None or time.monotonic() > deadline:
                    raise RuntimeError("moto's S3 server did not start") from None
                time.sleep(0.1)
        yield {"AWS_ENDPOINT_URL": endpoint, "AWS_ACCESS_KEY_ID": "testing",
               "AWS_SECRET_ACCESS_KEY": "testing", "AWS_DEFAULT_REGION": "us-east-1",
               "NO_PROXY": "127.0.0.1,localhost", "no_proxy": "127.0.0.1,localhost"}
    finally:
        proc.terminate()
        try:
            proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()


@pytest.fixture
def s3(s3_server, monkeypatch):
    """An empty bucket on the server; returns the s3fs filesystem."""
    for key, value in s3_server.items():
        monkeypatch.setenv(key, value)
    s3fs.S3FileSystem.clear_instance_cache()
    fs = s3fs.S3FileSystem()
    if fs.exists(BUCKET):
        fs.rm(BUCKET, recursive=True)
    fs.mkdir(BUCKET)
    fs.invalidate_cache()
    return fs


def _markers(fs, prefix: str) -> dict[str, bytes]:
    fs.invalidate_cache()
    return {p.split("/")[-2]: fs.cat_file(p) for p in fs.glob(f"{prefix}/runs/*/done.json")}


def test_a_dask_sweep_killed_midway_resumes_in_s3_to_the_local_summary(s3, s3_server,
                                                                      tmp_path):
    spec = tmp_path / "spec.toml"
    spec.write_text(SPEC)
    url = f"s3://{BUCKET}/study"
    cmd = [sys.executable, "-W", "ignore", "-m", "studies.cli", "sweep", str(spec), "--dask",
           "local", "--jobs", "2", "--quiet", "--out", url]
    env = {**os.environ, **s3_server, "MPLBACKEND": "Agg"}
    proc = subprocess.Popen(cmd, cwd=tmp_path, env=env, start_new_session=True,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        deadline = time.monotonic() + 180
        while len(_markers(s3, f"{BUCKET}/study")) < 2 and proc.poll() is None \
                and time.monotonic() < deadline:
            time.sleep(0.2)
    finally:
        os.killpg(proc.pid, signal.SIGKILL)  # the sweep, its scheduler and its dask workers
        proc.wait()
    done = _markers(s3, f"{BUCKET}/study")
    assert 2 <= len(done) < TOTAL, f"{len(done)} runs finished before the kill"
    assert not list(tmp_path.glob("**/done.json")), "a run was written to the local disk"
    assert s3.exists(f"{BUCKET}/study/{LOCK}")  # the killed batch's lease is still there

    resumed = run_sweep(SweepSpec.from_toml(spec), url, dask="local", jobs=2, progress=False)
    assert (resumed.computed, resumed.skipped, resumed.failed) == (TOTAL - len(done),
                                                                   len(done), 0)
    after = _markers(s3, f"{BUCKET}/study")
    assert {k: after[k] for k in done} == done  # nothing finished was lost or redone
    assert len(after) == TOTAL
    assert not s3.exists(f"{BUCKET}/study/{LOCK}")  # released at the end
    assert s3.glob(f"{BUCKET}/study/figures/*.png")

    local = run_sweep(SweepSpec.from_toml(spec), tmp_path / "local", jobs=1, progress=False,
                      figures=False)
    keep = [c for c in local.summary.columns if c not in TIMING_METRICS]
    pd.testing.assert_frame_equal(resumed.summary[keep], local.summary[keep],
                                  check_exact=True)
    pd.testing.assert_frame_equal(load_summary(url)[keep],  # summary.csv as stored
                                  load_summary(tmp_path / "local")[keep], check_exact=True)

    remote = read_study(url, columns=["t", "load_pos_err"], where={"allocator": "pinv"})
    here = read_study(tmp_path / "local", columns=["t", "load_pos_err"],
                      where={"allocator": "pinv"})
    pd.testing.assert_frame_equal(remote, here, check_exact=True)
    rid = local.summary.run_id[0]
    run = SimulationResult.load(f"{url}/runs/{rid}")
    assert run.summary["load_pos_rms"] == local.summary.load_pos_rms[0]


def test_a_batch_holding_the_store_refuses_a_second_one_naming_it(s3, tmp_path):
    url = f"s3://{BUCKET}/held"
    spec = SweepSpec.from_toml(SPEC.replace("seeds = [0, 1, 2]", "seeds = [0]")
                               .replace("simulation.duration = 2.0",
                                        "simulation.duration = 0.2"))
    with FolderStore(url, ()).lock():
        with pytest.raises(ScenarioError, match="in use by another batch"):
            run_sweep(spec, url, progress=False, figures=False)
    again = run_sweep(spec, url, progress=False, figures=False)  # free once released
    assert again.computed == 4 and isinstance(again.out, Location)


def test_a_stale_lease_is_taken_over_and_a_fresh_one_of_another_host_is_not(s3):
    import json

    lock = Location.of(f"s3://{BUCKET}/lease") / LOCK
    lock.write_text(json.dumps({"owner": "x", "host": "elsewhere", "pid": 1,
                                "renewed": time.time(), "lease": 60.0}))
    with pytest.raises(ScenarioError, match="pid 1 on elsewhere"):
        with FolderStore(f"s3://{BUCKET}/lease", ()).lock():
            pass
    lock.write_text(json.dumps({"owner": "x", "host": "elsewhere", "pid": 1,
                                "renewed": time.time() - 61.0, "lease": 60.0}))
    with FolderStore(f"s3://{BUCKET}/lease", ()).lock():
        assert json.loads(lock.read_text())["pid"] == os.getpid()
    assert not lock.exists()
