"""SIGINT and SIGTERM sent to real rtplan processes at several points: one line on stderr,
exit 130 / 143, and the output folder holds the previous complete set or nothing, with no
temporary files.

Each process runs with its stderr on a pseudo-terminal, so that it draws its progress bar;
the test waits for the bar to show the phase it wants to interrupt (Q-learning, the drawn
models, the figures after the bar is full), then sends the signal."""

import hashlib
import os
import pty
import re
import select
import signal
import subprocess
import sys
import time

import pytest

pytestmark = pytest.mark.skipif(sys.platform != "linux", reason="pseudo-terminals: Linux")


def snapshot(folder):
    """{name: digest} of every file under ``folder`` (hidden ones included)."""
    if not folder.exists():
        return None
    return {str(p.relative_to(folder)): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(folder.rglob("*")) if p.is_file()}


def interrupt(argv, when: str, sig: int, timeout: float = 120.0):
    """Run ``rtplan argv`` until its stderr matches the regex ``when``, send ``sig``; return
    (exit code, everything it wrote on stderr)."""
    main_fd, child_fd = pty.openpty()
    proc = subprocess.Popen([sys.executable, "-m", "rtplan", *argv], stdin=subprocess.DEVNULL,
                            stdout=subprocess.DEVNULL, stderr=child_fd)
    os.close(child_fd)
    seen, sent = b"", False
    deadline = time.monotonic() + timeout
    try:
        while time.monotonic() < deadline:
            ready, _, _ = select.select([main_fd], [], [], 0.05)
            if ready:
                try:
                    chunk = os.read(main_fd, 4096)
                except OSError:            # the child closed the terminal
                    break
                if not chunk:
                    break
                seen += chunk
            if not sent and re.search(when.encode(), seen):
                proc.send_signal(sig)
                sent = True
            if proc.poll() is not None and not ready:
                break
        code = proc.wait(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
        os.close(main_fd)
    assert sent, f"never saw {when!r} in {seen[-300:]!r}"
    return code, seen.decode(errors="replace")


def assert_interrupted(code, err, sig):
    assert code == (130 if sig == signal.SIGINT else 143), err[-500:]
    lines = [line for line in err.replace("\r", "\n").splitlines() if line.strip()]
    assert lines[-1] == "rtplan: interrupted", err[-500:]
    assert "Traceback" not in err and "Error" not in err


@pytest.fixture(scope="module")
def previous(tmp_path_factory):
    """A complete compare-ql set from a short run: what an interrupted run must leave."""
    out = tmp_path_factory.mktemp("cq") / "out"
    proc = subprocess.run([sys.executable, "-m", "rtplan", "compare-ql", "--epochs", "20",
                           "--seeds", "1", "--out", str(out), "--quiet"],
                          capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    return out, snapshot(out)


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_during_q_learning(previous, sig):
    out, before = previous
    code, err = interrupt(["compare-ql", "--seeds", "6", "--out", str(out)],
                          r"Q-learning runs and exact curves \[#*\.+\] [1-5]/", sig)
    assert_interrupted(code, err, sig)
    assert snapshot(out) == before


def test_while_the_figures_are_written(previous):
    out, before = previous
    # the bar ends (its last frame 4/4, then a new line) and the figures are drawn after it
    code, err = interrupt(["compare-ql", "--seeds", "2", "--variant", "revised",
                           "--out", str(out)], r"4/4[^\r]*\r?\n", signal.SIGINT)
    assert_interrupted(code, err, signal.SIGINT)
    assert snapshot(out) == before


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_while_models_are_drawn(tmp_path, sig):
    out = tmp_path / "fresh"
    code, err = interrupt(["sensitivity", "--samples", "20000", "--no-switching",
                           "--out", str(out)], r"sensitivity \[#*\.*\] [1-9]\d*%", sig)
    assert_interrupted(code, err, sig)
    assert not out.exists()                          # a first run leaves nothing
    assert [p.name for p in tmp_path.iterdir()] == []
