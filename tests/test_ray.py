"""Training on Ray: a local cluster on this machine computes what the local workers compute, and a cluster that is
missing, unreachable or dies is a one-line error that loses no finished run."""

import os
import re
import secrets
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

from acteach.cache import cache_path, cache_run, load_cached
from acteach.cli import main
from acteach.cluster import ClusterError
from acteach.runner import run_many
from acteach.settings import RAY_ADDRESS
from acteach.experiments import get_spec
from acteach.sweeps import one_at_a_time
from tests.fakes import fake_result

ONLINE = get_spec("OSPL-A").replace(max_epoch=2, stage_size=5)
BATCH = get_spec("BBSPL-A").replace(max_epoch=3, batch_size=200, critic_steps=5)


def _free_ports(count):
    sockets = [socket.socket() for _ in range(count)]
    for each in sockets:
        each.bind(("127.0.0.1", 0))
    ports = [each.getsockname()[1] for each in sockets]
    for each in sockets:
        each.close()
    return ports


class HeadNode:
    """A Ray head node with 2 CPUs on this machine, with a token of its own (nothing is read from or written to
    ~/.ray), and the environment that reaches it. Its directory's path must be short: Ray puts its sockets there."""

    def __init__(self, directory):
        port, client, dashboard, agent = _free_ports(4)
        self.address = f"127.0.0.1:{port}"
        self.environment = dict(os.environ, RAY_AUTH_TOKEN=secrets.token_hex(16))
        self.process = subprocess.Popen(
            [str(Path(sys.executable).with_name("ray")), "start", "--head", "--block", f"--port={port}",
             "--num-cpus=2", f"--ray-client-server-port={client}", f"--dashboard-port={dashboard}",
             f"--dashboard-agent-listen-port={agent}", "--include-dashboard=false", "--disable-usage-stats",
             f"--temp-dir={directory}"],
            env=self.environment, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
        deadline = time.monotonic() + 60
        while True:
            try:
                socket.create_connection(("127.0.0.1", port), timeout=1).close()
                return
            except OSError:
                if self.process.poll() is not None or time.monotonic() > deadline:
                    self.kill()
                    pytest.fail("the Ray head node did not start")
                time.sleep(0.2)

    def kill(self):
        """Kill the head node and every process it started, which share its session (Ray's workers have process
        groups of their own), and wait until they are gone."""
        for pid in self._members():
            try:
                os.kill(pid, signal.SIGKILL)
            except OSError:
                continue
        self.process.wait(60)
        deadline = time.monotonic() + 30
        while self._members() and time.monotonic() < deadline:
            time.sleep(0.2)

    def _members(self):
        found = []
        for entry in Path("/proc").iterdir():
            try:
                if entry.name.isdigit() and os.getsid(int(entry.name)) == self.process.pid:
                    found.append(int(entry.name))
            except OSError:  # the process has gone
                continue
        return found


@pytest.fixture(scope="module")
def cluster(tmp_path_factory):
    """The address of a head node for this module's tests, which this process reaches."""
    ray = pytest.importorskip("ray")
    head = HeadNode(tmp_path_factory.mktemp("ray"))
    saved = os.environ.get("RAY_AUTH_TOKEN")
    os.environ["RAY_AUTH_TOKEN"] = head.environment["RAY_AUTH_TOKEN"]
    try:
        yield head.address
    finally:
        if ray.is_initialized():
            ray.shutdown()
        head.kill()
        if saved is None:
            os.environ.pop("RAY_AUTH_TOKEN", None)
        else:
            os.environ["RAY_AUTH_TOKEN"] = saved


def test_a_sweep_on_a_ray_cluster_computes_what_the_local_workers_compute(cluster, tmp_path, monkeypatch):
    sweep = one_at_a_time(ONLINE, {"actor_lr": [ONLINE.actor_lr, 1e-3]}, seeds=[0, 1, 2])
    specs = sweep.specs + [BATCH]
    monkeypatch.setenv("ACTEACH_CACHE", str(tmp_path / "local"))
    here = run_many(specs, sweep.seeds, workers=2, progress=False)
    monkeypatch.setenv("ACTEACH_CACHE", str(tmp_path / "ray"))
    monkeypatch.setenv(RAY_ADDRESS, cluster)  # the variable alone sends the runs to the cluster
    finished = []
    there = run_many(specs, sweep.seeds, progress=False, on_task=lambda spec, seeds, _: finished.append(seeds))
    assert sorted(seed for seeds in finished for seed in seeds) == sorted(list(sweep.seeds) * len(specs))
    for spec in specs:
        hashes = [run.result_hash() for run in here[spec.tag].runs]
        assert [run.result_hash() for run in there[spec.tag].runs] == hashes
        assert [load_cached(spec, seed).result_hash() for seed in sweep.seeds] == hashes


def test_workers_of_another_code_version_are_refused(cluster, tmp_path, monkeypatch):
    monkeypatch.setenv("ACTEACH_CACHE", str(tmp_path))
    monkeypatch.setattr("acteach.cluster.code_version", lambda: "elsewhere")  # this machine, not the workers, changes
    with pytest.raises(ClusterError, match="compute with other code or libraries .*here elsewhere"):
        run_many([ONLINE], [0, 1], ray_address=cluster, progress=False)
    assert not list(tmp_path.rglob("*.json"))


def test_a_cluster_that_dies_loses_only_the_runs_it_was_training(tmp_path, tmp_path_factory):
    pytest.importorskip("ray")
    cache = tmp_path / "cache"
    head = HeadNode(tmp_path_factory.mktemp("ray"))
    try:
        sweep = subprocess.Popen([sys.executable, "-m", "acteach", "sweep", "OSPL-A", "actor_lr=1e-4,2e-4,3e-4,4e-4",
                                  "--seeds", "0", "1", "--ray", head.address], stdout=subprocess.PIPE,
                                 stderr=subprocess.PIPE, text=True,
                                 env=dict(head.environment, ACTEACH_CACHE=str(cache), ACTEACH_QUICK="1"))
        deadline = time.monotonic() + 120
        while not list(cache.rglob("*.json")) and sweep.poll() is None and time.monotonic() < deadline:
            time.sleep(0.05)
    finally:
        head.kill()
    _, err = sweep.communicate(timeout=120)
    assert sweep.returncode == 2 and 0 < len(list(cache.rglob("*.json"))) < 8, err
    assert re.fullmatch(r"acteach: error: the Ray cluster at \S+ failed \(.+\); the runs that finished are cached, "
                        r"run the same command again to train the rest\n", err)
    assert not [path for path in cache.rglob("*") if path.is_file() and path.suffix != ".json"]


def test_an_unreachable_cluster_is_a_one_line_error_and_finished_runs_stay_cached(cache):
    pytest.importorskip("ray")
    cache_run(ONLINE, fake_result(ONLINE, 0))
    (closed,) = _free_ports(1)
    start = time.monotonic()
    with pytest.raises(ClusterError, match=f"no Ray cluster answers at 127.0.0.1:{closed} .*ray start --head"):
        run_many([ONLINE], [0, 1], ray_address=f"127.0.0.1:{closed}", progress=False)
    assert time.monotonic() - start < 30
    assert load_cached(ONLINE, 0).parameter_hash == "fake" and not cache_path(ONLINE, 1).exists()


def test_ray_not_installed_is_a_one_line_error_naming_the_extra(cache, monkeypatch):
    monkeypatch.setitem(sys.modules, "ray", None)  # import ray now fails, as without the extra
    with pytest.raises(ClusterError, match=r"needs Ray: pip install -e '\.\[ray\]'"):
        run_many([ONLINE], [0], ray_address="127.0.0.1:6379", progress=False)


def test_a_bad_address_is_named(cache):
    pytest.importorskip("ray")
    with pytest.raises(ClusterError, match="a Ray address is HOST:PORT"):
        run_many([ONLINE], [0], ray_address="somewhere", progress=False)


def test_cli_ray_errors_are_one_line_with_status_2(cache, capsys):
    pytest.importorskip("ray")
    (closed,) = _free_ports(1)
    assert main(["run", "OSPL-A", "--seeds", "0", "--ray", f"127.0.0.1:{closed}"]) == 2
    out, err = capsys.readouterr()
    assert out == "" and re.fullmatch(f"acteach: error: no Ray cluster answers at 127.0.0.1:{closed} .*\n", err)
