"""The default thread count fits the CPUs this process may use: its affinity mask, capped by a
cgroup CPU quota (v2 cpu.max, v1 cfs quota/period), not the machine's CPU count; set before numba
is imported, and the user's NUMBA_NUM_THREADS wins; idle OpenMP threads do not spin by default."""
import os
import subprocess
import sys
from pathlib import Path

from rasterizer.core import env as _env

ROOT = Path(__file__).resolve().parent.parent


def _v2(tmp_path, quotas):
    """A fake cgroup v2 tree: /a/b with cpu.max per level (None = no file)."""
    import tempfile
    tmp_path = Path(tempfile.mkdtemp(dir=tmp_path))
    (tmp_path / "proc").write_text("0::/a/b\n")
    root = tmp_path / "cg"
    for rel, q in quotas.items():
        d = root / rel
        d.mkdir(parents=True, exist_ok=True)
        if q is not None:
            (d / "cpu.max").write_text(q + "\n")
    return str(tmp_path / "proc"), str(root)


def test_cgroup_v2_quota_smallest_on_the_path(tmp_path):
    proc, root = _v2(tmp_path, {"": "max 100000", "a": "300000 100000", "a/b": "150000 100000"})
    assert _env.cgroup_quota(proc, root) == 1.5
    proc, root = _v2(tmp_path, {"": None, "a": "max 100000", "a/b": None})
    assert _env.cgroup_quota(proc, root) is None


def test_cgroup_v1_quota(tmp_path):
    (tmp_path / "proc").write_text("5:memory:/x\n4:cpu,cpuacct:/x\n")
    d = tmp_path / "cg" / "cpu,cpuacct" / "x"
    d.mkdir(parents=True)
    (d / "cpu.cfs_quota_us").write_text("50000\n")
    (d / "cpu.cfs_period_us").write_text("100000\n")
    assert _env.cgroup_quota(str(tmp_path / "proc"), str(tmp_path / "cg")) == 0.5
    (d / "cpu.cfs_quota_us").write_text("-1\n")
    assert _env.cgroup_quota(str(tmp_path / "proc"), str(tmp_path / "cg")) is None


def test_usable_cpus_is_the_affinity_capped_by_the_quota(tmp_path, monkeypatch):
    monkeypatch.setattr(os, "sched_getaffinity", lambda pid: {0, 1, 2, 3})
    proc, root = _v2(tmp_path, {"": "250000 100000"})
    assert _env.usable_cpus(proc, root) == 3          # 2.5 CPUs of quota -> 3 threads
    proc, root = _v2(tmp_path, {"": "max 100000"})
    assert _env.usable_cpus(proc, root) == 4
    monkeypatch.setattr(os, "sched_getaffinity", lambda pid: {3})
    assert _env.usable_cpus(proc, root) == 1


_PROBE = ("import os, rasterizer.frame.renderer, numba; from rasterizer import _env; "
          "print(numba.config.NUMBA_NUM_THREADS, _env.DEFAULT_THREADS, os.environ['OMP_WAIT_POLICY'])")


def _probe(env_extra, cpus=None):
    env = {k: v for k, v in os.environ.items() if k not in ("NUMBA_NUM_THREADS", "OMP_WAIT_POLICY")}
    env.update(env_extra, PYTHONPATH=str(ROOT))
    cmd = [sys.executable, "-c", _PROBE]
    if cpus is not None:
        cmd = ["taskset", "-c", cpus] + cmd
    return subprocess.run(cmd, capture_output=True, text=True, env=env, check=True).stdout.split()


def test_defaults_set_before_numba_and_the_users_environment_wins():
    n = str(len(os.sched_getaffinity(0)))
    assert _probe({}) == [n, n, "PASSIVE"]
    assert _probe({"NUMBA_NUM_THREADS": "1", "OMP_WAIT_POLICY": "ACTIVE"}) == ["1", "1", "ACTIVE"]


def test_affinity_mask_limits_the_default(tmp_path):
    import shutil
    if shutil.which("taskset") is None:
        import pytest
        pytest.skip("no taskset")
    assert _probe({}, cpus="0") == ["1", "1", "PASSIVE"]
