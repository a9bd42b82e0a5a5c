import os
import subprocess
import sys

from acteach import cpu
from acteach.progress import interactive, progress_bar


def test_pinned_environment_is_set_inside_and_restored_after(monkeypatch):
    monkeypatch.delenv("MKL_NUM_THREADS", raising=False)
    monkeypatch.setenv("OMP_NUM_THREADS", "7")
    with cpu.pinned_environment():
        assert all(os.environ[name] == value for name, value in cpu.PINNED_ENVIRONMENT.items())
    assert os.environ["OMP_NUM_THREADS"] == "7" and "MKL_NUM_THREADS" not in os.environ


def test_this_process_is_pinned():
    assert cpu.is_pinned() == cpu.has_pinned_path()
    if cpu.has_pinned_path():
        assert cpu.math_path() == cpu.PINNED_PATH


def test_a_process_whose_libraries_loaded_unpinned_is_refused():
    """MKL reads its mode at its first call: a product before acteach is imported leaves it off, on any CPU,
    and the worker's check must see that in what MKL reports, although the variables are set by then."""
    env = {name: value for name, value in os.environ.items() if name not in cpu.PINNED_ENVIRONMENT}
    script = ("import torch; torch.bmm(torch.ones(2, 8, 8), torch.ones(2, 8, 8))\n"
              "import os, acteach.cpu as c\n"
              "assert os.environ['MKL_CBWR'] == 'COMPATIBLE'\n"
              "print(c.math_path()['mkl'])\n"
              "c.check_pinned()")
    done = subprocess.run([sys.executable, "-c", script], env=env, capture_output=True, text=True)
    if cpu.has_pinned_path():
        assert done.stdout.strip() == "OFF"  # MKL's conditional reproducibility was never switched on
        assert done.returncode != 0 and "not on the pinned CPU math path" in done.stderr
        assert "mkl OFF (pinned: COMPATIBLE)" in done.stderr
    else:  # nothing to pin on this CPU: the check lets it train
        assert done.returncode == 0, done.stderr


def test_the_pinned_path_needs_avx2_and_fma(monkeypatch, tmp_path):
    cpu.has_pinned_path.cache_clear()
    try:
        info = tmp_path / "cpuinfo"
        monkeypatch.setattr(cpu, "CPUINFO", info)
        info.write_text("processor : 0\nflags : fpu sse2 avx\n")
        assert not cpu.has_pinned_path() and cpu.worker_environment() == cpu.THREADS
        cpu.has_pinned_path.cache_clear()
        info.write_text("processor : 0\nflags : fpu sse2 avx avx2 fma\n")
        assert cpu.has_pinned_path() == (sys.platform == "linux" and cpu.platform.machine() in ("x86_64", "AMD64"))
    finally:
        cpu.has_pinned_path.cache_clear()


def test_progress_follows_acteach_progress(monkeypatch, capsys):
    monkeypatch.setenv("ACTEACH_PROGRESS", "0")
    assert not interactive()
    bar = progress_bar(total=3)
    bar.update(3)
    bar.close()
    assert capsys.readouterr().err == ""
    monkeypatch.setenv("ACTEACH_PROGRESS", "1")
    assert interactive()
    bar = progress_bar(total=2, desc="demo")
    bar.update(2)
    bar.close()
    assert "demo" in capsys.readouterr().err


def test_a_notebook_without_ipywidgets_gets_a_text_bar(monkeypatch):
    from tqdm import tqdm as text_bar

    from acteach import progress

    monkeypatch.setenv("ACTEACH_PROGRESS", "1")
    monkeypatch.setattr(progress, "_in_notebook", lambda: True)
    monkeypatch.setattr(progress.importlib.util, "find_spec", lambda name: None)
    bar = progress_bar(total=1)
    assert type(bar) is text_bar
    bar.close()
