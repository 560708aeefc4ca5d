"""Run one function call in a forked child process with a hard wall-clock limit.

Why a child per geometry: a timeout passed to ``cuspcore.analyze`` bounds each msolve call, but
not the whole analysis, and cannot stop a hang inside compiled code; a segfault would take the
worker process down with it.  Here the child runs in its own process group, so on timeout the
parent kills it together with any msolve it started; a crash becomes an outcome, not an
exception; the child dies with its parent (Linux PDEATHSIG) so a killed study leaves no
orphans; its temporary files live in a directory the parent removes.  Forking a process that has
already imported cuspcore costs a few milliseconds, against seconds of analysis.
"""
from __future__ import annotations

import ctypes
import faulthandler
import os
import pickle
import select
import shutil
import signal
import sys
import tempfile
import time
from dataclasses import dataclass
from typing import Any, Callable

__all__ = ["Outcome", "call_in_child", "stream_in_child", "CAN_FORK", "die_with_parent"]

CAN_FORK = hasattr(os, "fork") and sys.platform != "darwin"
_PR_SET_PDEATHSIG = 1


@dataclass(frozen=True)
class Outcome:
    """``kind``: 'ok' (``value`` is the return value), 'raised' (``value`` is 'Type: message'),
    'timeout' (killed at the limit) or 'crashed' (``value`` says how the child died).
    ``items`` are the values a streaming call (``stream_in_child``) sent before it ended, with
    the seconds after the start at which each arrived (``times``)."""
    kind: str
    value: Any
    elapsed: float
    items: tuple = ()
    times: tuple = ()


def _prctl_deathsig(sig: int) -> bool:
    if not sys.platform.startswith("linux"):
        return False
    try:
        return ctypes.CDLL(None, use_errno=True).prctl(_PR_SET_PDEATHSIG, int(sig)) == 0
    except (OSError, AttributeError):
        return False


def die_with_parent():
    """For pool worker processes: be killed when the process that started us dies (Linux), so a
    study killed with SIGKILL leaves no idle workers behind."""
    parent = os.getppid()
    if _prctl_deathsig(signal.SIGKILL) and os.getppid() != parent:
        os._exit(1)


def _die_with_parent(parent: int):
    """Ask the kernel to SIGTERM us when our parent dies; SIGTERM then kills our whole group
    (the msolve processes of this analysis included)."""
    signal.signal(signal.SIGTERM, lambda *_: os.killpg(0, signal.SIGKILL))
    _prctl_deathsig(signal.SIGTERM)
    if os.getppid() != parent:        # the parent died before prctl took effect
        os.killpg(0, signal.SIGKILL)


def _send(fd: int, message):
    data = pickle.dumps(message, protocol=pickle.HIGHEST_PROTOCOL)
    view = memoryview(len(data).to_bytes(8, "little") + data)
    while view:
        view = view[os.write(fd, view):]


def _child(fn, args, write_fd: int, tmp: str, parent: int, stream: bool):
    code = 0
    try:
        os.setpgid(0, 0)
        _die_with_parent(parent)
        signal.signal(signal.SIGINT, signal.SIG_IGN)   # Ctrl-C is the parent's business
        faulthandler.disable()     # a crash is reported in the row, not dumped on the terminal
        tempfile.tempdir = tmp
        try:
            if stream:
                for item in fn(*args):
                    _send(write_fd, ("item", item))
                _send(write_fd, ("ok", None))
            else:
                _send(write_fd, ("ok", fn(*args)))
        except BaseException as exc:                   # noqa: BLE001 - reported, not hidden
            _send(write_fd, ("raised", f"{type(exc).__name__}: {exc}"))
    except BaseException:                               # noqa: BLE001
        code = 70
    finally:
        os._exit(code)


def _messages(buffer: bytearray):
    """Complete (length-prefixed) messages at the start of ``buffer``, removed from it."""
    while len(buffer) >= 8:
        size = int.from_bytes(buffer[:8], "little")
        if len(buffer) < 8 + size:
            return
        data = bytes(buffer[8:8 + size])
        del buffer[:8 + size]
        yield pickle.loads(data)


def _describe(status: int) -> str:
    if os.WIFSIGNALED(status):
        sig = os.WTERMSIG(status)
        try:
            name = signal.Signals(sig).name
        except ValueError:
            name = str(sig)
        return f"analysis process killed by signal {sig} ({name})"
    return f"analysis process exited with status {os.WEXITSTATUS(status)} without a result"


def call_in_child(fn: Callable, *args, timeout: float | None = None) -> Outcome:
    """``fn(*args)`` in a forked child, killed (with its process group) after ``timeout``
    seconds.  Never raises for what happens in the child.  Without fork: runs in-process."""
    return _run(fn, args, timeout, stream=False)


def stream_in_child(fn: Callable, *args, timeout: float | None = None) -> Outcome:
    """Like ``call_in_child`` for a function returning an iterable: each item is sent to the
    parent as soon as the child produces it, so that the items produced before a timeout or a
    crash are kept (``Outcome.items``); ``kind`` is 'ok' when the iteration ended normally."""
    return _run(fn, args, timeout, stream=True)


_swept = False


def _sweep_orphans() -> None:
    """Once per process: remove the sandbox directories (``explore-<pid>-*`` in the temporary
    directory, ours) whose process is gone: a worker killed with SIGKILL cannot remove its own
    (a live process's directories, or a reused pid's, are left alone)."""
    global _swept
    if _swept:
        return
    _swept = True
    root = tempfile.gettempdir()
    try:
        names = os.listdir(root)
    except OSError:
        return
    for name in names:
        parts = name.split("-")
        if len(parts) < 3 or parts[0] != "explore" or not parts[1].isdigit():
            continue
        path = os.path.join(root, name)
        try:
            if os.stat(path).st_uid != os.getuid():
                continue
            os.kill(int(parts[1]), 0)
        except ProcessLookupError:
            shutil.rmtree(path, ignore_errors=True)
        except (OSError, PermissionError):
            continue


def _run(fn, args, timeout, stream: bool) -> Outcome:
    t0 = time.monotonic()
    if not CAN_FORK:
        items, times = [], []
        try:
            if not stream:
                return Outcome("ok", fn(*args), time.monotonic() - t0)
            for item in fn(*args):
                items.append(item)
                times.append(time.monotonic() - t0)
            return Outcome("ok", None, time.monotonic() - t0, tuple(items), tuple(times))
        except Exception as exc:                        # noqa: BLE001
            return Outcome("raised", f"{type(exc).__name__}: {exc}", time.monotonic() - t0,
                           tuple(items), tuple(times))
    parent = os.getpid()
    _sweep_orphans()
    tmp = tempfile.mkdtemp(prefix=f"explore-{parent}-")
    read_fd, write_fd = os.pipe()
    pid = os.fork()
    if pid == 0:
        os.close(read_fd)
        _child(fn, args, write_fd, tmp, parent, stream)
    os.close(write_fd)
    try:
        os.setpgid(pid, pid)      # also from here: no window where killpg would miss the child
    except OSError:
        pass
    buffer, items, times, end, timed_out = bytearray(), [], [], None, False
    try:
        while end is None:
            left = None if timeout is None else timeout - (time.monotonic() - t0)
            if left is not None and left <= 0:
                timed_out = True
                break
            ready, _, _ = select.select([read_fd], [], [], left)
            if ready:
                chunk = os.read(read_fd, 1 << 16)
                if not chunk:
                    break
                buffer += chunk
                try:
                    for kind, value in _messages(buffer):
                        if kind == "item":
                            items.append(value)
                            times.append(time.monotonic() - t0)
                        else:
                            end = (kind, value)
                except Exception:                       # noqa: BLE001 - garbled: a crash
                    break
    finally:
        # the child is not reaped yet, so its pid (= group id) cannot have been reused
        try:
            os.killpg(pid, signal.SIGKILL)
        except (ProcessLookupError, PermissionError):
            pass
        _, status = os.waitpid(pid, 0)
        os.close(read_fd)
        shutil.rmtree(tmp, ignore_errors=True)
    elapsed = time.monotonic() - t0
    done = tuple(items), tuple(times)
    if timed_out:
        return Outcome("timeout", f"exceeded the per-geometry timeout of {timeout:g} s",
                       elapsed, *done)
    if end is None:
        return Outcome("crashed", _describe(status), elapsed, *done)
    return Outcome(end[0], end[1], elapsed, *done)
