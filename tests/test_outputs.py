"""Output folders never delete what the tool did not create (issue 10's data-loss defect and its relatives)."""

from __future__ import annotations

import os
import stat
import subprocess
import sys

import pytest

from deadlock_cbf.cli import main
from deadlock_cbf.outputs import MARKER

RUN = ["run", "head-on", "--method", "clf-cbf", "--steps", "3"]


def _hidden(folder):
    return [p.name for p in folder.iterdir() if p.name.startswith(".")]


@pytest.mark.parametrize("out", [".", "..", "./", "sub/..", "~"])
def test_current_parent_and_home_are_refused(tmp_path, monkeypatch, capsys, out):
    work = tmp_path / "work"
    work.mkdir()
    (work / "mine.txt").write_text("user data")
    (tmp_path / "sibling.txt").write_text("user data")
    monkeypatch.chdir(work)
    monkeypatch.setenv("HOME", str(work))
    assert main([*RUN, "--out", out, "--overwrite"]) == 2
    assert "error" in capsys.readouterr().err
    assert (work / "mine.txt").read_text() == "user data"
    assert (tmp_path / "sibling.txt").read_text() == "user data"
    assert _hidden(work) == [] and _hidden(tmp_path) == []


def test_overwrite_refuses_a_folder_of_user_files(tmp_path, capsys):
    out = tmp_path / "data"
    out.mkdir()
    (out / "notes.txt").write_text("keep me")
    assert main([*RUN, "--out", str(out), "--overwrite"]) == 2
    assert "did not write" in capsys.readouterr().err
    assert (out / "notes.txt").read_text() == "keep me"


def test_overwrite_replaces_a_previous_output(tmp_path):
    out = tmp_path / "run"
    assert main([*RUN, "--out", str(out)]) == 0
    assert (out / MARKER).is_file()
    (out / "metrics.json").write_text("old")
    assert main([*RUN, "--out", str(out), "--overwrite"]) == 0
    assert (out / "metrics.json").read_text() != "old"
    assert _hidden(tmp_path) == []


def test_symlink_target_is_followed_and_kept(tmp_path):
    real = tmp_path / "real"
    real.mkdir()
    link = tmp_path / "link"
    link.symlink_to(real)
    assert main([*RUN, "--out", str(link)]) == 0
    assert link.is_symlink() and (real / "metrics.json").is_file()
    assert _hidden(tmp_path) == []


def test_out_under_a_file_is_a_clear_error(tmp_path, capsys):
    f = tmp_path / "file"
    f.write_text("x")
    assert main([*RUN, "--out", str(f / "sub")]) == 2
    err = capsys.readouterr().err
    assert "is a file" in err and err.count("\n") == 1


def test_permissions_follow_the_umask(tmp_path):
    old = os.umask(0o022)
    try:
        assert main([*RUN, "--out", str(tmp_path / "run")]) == 0
    finally:
        os.umask(old)
    assert stat.S_IMODE((tmp_path / "run").stat().st_mode) == 0o755


def test_broken_pipe_exits_cleanly(tmp_path):
    cmd = [sys.executable, "-m", "deadlock_cbf.cli", *RUN, "--out", str(tmp_path / "run")]
    proc = subprocess.run(f"{' '.join(cmd)} | head -c 5", shell=True, capture_output=True, text=True, timeout=300)
    assert "Broken pipe" not in proc.stderr and "Traceback" not in proc.stderr


def test_sigterm_leaves_nothing(tmp_path):
    import signal
    import time

    out = tmp_path / "run"
    cmd = [sys.executable, "-m", "deadlock_cbf.cli", "run", "circle-swap", "--agents", "30", "--steps", "20000",
           "--method", "adaptive", "--out", str(out)]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.time() + 240  # bounded; a slow start (compiling) must not be taken for a hang
        while time.time() < deadline and not any(p.name.startswith(".run.tmp") for p in tmp_path.iterdir()):
            time.sleep(0.1)  # until the run has started writing into its temporary folder
        assert any(p.name.startswith(".run.tmp") for p in tmp_path.iterdir()), "the run never started writing"
        proc.send_signal(signal.SIGTERM)
        _, err = proc.communicate(timeout=60)
    finally:
        proc.kill()
    assert proc.returncode == 130 and "interrupted" in err, err[-2000:]
    assert list(tmp_path.iterdir()) == []


def test_interrupt_inside_compiled_code_is_an_interrupt(tmp_path, monkeypatch, capsys):
    """Ctrl-C or SIGTERM while compiled code calls back into Python reaches the command line as a SystemError
    caused by the KeyboardInterrupt (seen in CI): it is an interruption (130), not an internal error (3), and the
    temporary folder is removed."""
    from deadlock_cbf import simulator

    real, calls = simulator.gather, []

    def gather(*args, **kwargs):
        calls.append(1)
        if len(calls) == 3:  # mid-run, after the temporary folder exists
            try:
                raise KeyboardInterrupt
            except KeyboardInterrupt as exc:
                raise SystemError("CPUDispatcher(<function _gather>) returned a result with an exception set") from exc
        return real(*args, **kwargs)

    monkeypatch.setattr(simulator, "gather", gather)
    rc = main(["run", "head-on", "--method", "clf-cbf", "--steps", "20", "--out", str(tmp_path / "run")])
    assert rc == 130 and "interrupted" in capsys.readouterr().err
    assert list(tmp_path.iterdir()) == [] and len(calls) == 3


@pytest.mark.parametrize("steps", [4, 4000])
def test_swallowed_sigterm_still_ends_the_run(tmp_path, monkeypatch, capsys, steps):
    """A SIGTERM whose KeyboardInterrupt is swallowed (as inside a ctypes callback of the compiler) still ends the
    run as interrupted and leaves nothing: the interrupt is raised again, and a run that completes anyway is not
    committed."""
    import signal

    from deadlock_cbf import simulator

    real, calls = simulator.gather, []

    def gather(*args, **kwargs):
        calls.append(1)
        if len(calls) == 2:
            try:
                os.kill(os.getpid(), signal.SIGTERM)  # the handler raises at the next bytecode, here
            except KeyboardInterrupt:
                pass  # swallowed
        return real(*args, **kwargs)

    monkeypatch.setattr(simulator, "gather", gather)
    before = signal.getsignal(signal.SIGTERM), signal.getsignal(signal.SIGALRM)
    rc = main(["run", "head-on", "--method", "clf-cbf", "--steps", str(steps), "--out", str(tmp_path / "run")])
    assert rc == 130 and "interrupted" in capsys.readouterr().err
    assert list(tmp_path.iterdir()) == [] and len(calls) >= 2
    assert (signal.getsignal(signal.SIGTERM), signal.getsignal(signal.SIGALRM)) == before  # handlers restored
