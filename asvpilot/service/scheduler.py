"""Fixed-rate deadline scheduling on asyncio, measured.

Stock asyncio wakes late: Python 3.11's selector loop rounds epoll timeouts up to whole
milliseconds (and some values twice), so ``asyncio.sleep(deadline - now)`` at 100 Hz is ~1 ms
late on average and misses >10 % of ticks at 1 kHz on our machines. This module offers:

``timerfd`` (Linux, the default)
    A periodic CLOCK_MONOTONIC ``timerfd`` (created through libc with ctypes) registered
    with ``loop.add_reader``. The kernel's high-resolution timer makes the fd readable at the
    deadline, which wakes epoll at once whatever its own timeout; the read returns how many
    periods expired, so missed ticks are counted exactly and deadlines never drift. No
    spinning: CPU use is the work itself.
``hybrid``
    ``asyncio.sleep`` to 1.5 ms before the deadline, then spin: accurate everywhere, but the
    spin costs CPU (used where timerfd is not available).
``sleep``
    Plain ``asyncio.sleep(deadline - now)`` (the baseline in the benchmark).

Every mode records lateness (now - deadline at the callback) and missed ticks.
"""

from __future__ import annotations

import asyncio
import contextlib
import ctypes
import ctypes.util
import math
import os
import time
from collections import deque
from collections.abc import Callable
from typing import Literal

__all__ = ["DeadlineGrid", "DeadlineScheduler", "LatencyStats", "PhaseEstimator"]

Method = Literal["timerfd", "hybrid", "sleep"]


class LatencyStats:
    """Ring buffer of recent samples [s] with percentiles."""

    def __init__(self, size: int = 4096) -> None:
        self.samples: deque[float] = deque(maxlen=size)
        self.count = 0
        self.max = 0.0

    def record(self, x: float) -> None:
        self.samples.append(x)
        self.count += 1
        if x > self.max:
            self.max = x

    def percentile(self, q: float) -> float:
        """q in [0, 100]; nan when empty."""
        if not self.samples:
            return math.nan
        s = sorted(self.samples)
        k = min(len(s) - 1, max(0, round(q / 100.0 * (len(s) - 1))))
        return s[k]

    @property
    def p50(self) -> float:
        return self.percentile(50)

    @property
    def p99(self) -> float:
        return self.percentile(99)


class PhaseEstimator:
    """Where in the control period new pose pairs arrive (the phase lock's input).

    Keeps the last ``size`` arrival times; :meth:`target` is the tick phase (relative to an
    anchor deadline) that lies ``margin`` after the 90th percentile of the arrival phases, so
    that a tick nearly always finds a pose that has just arrived.
    """

    def __init__(self, size: int = 50) -> None:
        self.arrivals: deque[float] = deque(maxlen=size)

    def add(self, t: float) -> None:
        self.arrivals.append(t)

    def target(self, anchor: float, period: float, margin: float) -> float | None:
        """Tick phase in [0, period) after ``anchor``; None until enough arrivals."""
        if len(self.arrivals) < 10:
            return None
        ref = (self.arrivals[-1] - anchor) % period
        d = sorted(((t - anchor - ref + period / 2) % period) - period / 2 for t in self.arrivals)
        p90 = d[min(len(d) - 1, int(0.9 * len(d)))]
        return (ref + p90 + margin) % period


class _Timespec(ctypes.Structure):
    _fields_ = [("tv_sec", ctypes.c_long), ("tv_nsec", ctypes.c_long)]


class _Itimerspec(ctypes.Structure):
    _fields_ = [("it_interval", _Timespec), ("it_value", _Timespec)]


_CLOCK_MONOTONIC = 1
_TFD_NONBLOCK = 0o4000
_TFD_CLOEXEC = 0o2000000
_TFD_TIMER_ABSTIME = 1
_libc: ctypes.CDLL | None = None


def _get_libc() -> ctypes.CDLL | None:
    global _libc
    if _libc is None:
        name = ctypes.util.find_library("c")
        if name is None:
            return None
        try:
            lib = ctypes.CDLL(name, use_errno=True)
            lib.timerfd_create.argtypes = [ctypes.c_int, ctypes.c_int]
            lib.timerfd_settime.argtypes = [
                ctypes.c_int,
                ctypes.c_int,
                ctypes.POINTER(_Itimerspec),
                ctypes.c_void_p,
            ]
        except (OSError, AttributeError):
            return None
        _libc = lib
    return _libc


def _ts(t: float) -> _Timespec:
    sec = math.floor(t)
    return _Timespec(int(sec), round((t - sec) * 1e9))


class DeadlineGrid:
    """The deadline grid ``t0 + k * period``: which deadline a wake-up serves, how many were
    missed, and phase shifts. Pure: every method takes the time it needs.

    The scheduler below drives it from the real clock; tests drive it in virtual time.
    """

    def __init__(self, period: float) -> None:
        self.period = period
        self.t0 = 0.0
        self.k = 0
        """Index of the deadline the next call serves."""
        self.rephases = 0
        self.pending_shift = 0.0

    def start(self, now: float) -> None:
        """The first deadline is one period after ``now``."""
        self.t0 = now + self.period
        self.k = 0

    def deadline(self) -> float:
        """The deadline the next call serves."""
        return self.t0 + self.k * self.period

    def serve_late(self, now: float) -> int:
        """A wake-up at ``now``: skip the deadlines that passed without a call; their count."""
        missed = max(0, int((now - self.deadline()) / self.period))
        self.k += missed
        return missed

    def serve_expirations(self, expirations: int) -> int:
        """A timerfd read of ``expirations`` (>= 1): the latest is served; the missed count."""
        self.k += expirations - 1
        return expirations - 1

    def advance(self) -> None:
        """The call for the current deadline is done."""
        self.k += 1

    def rephase(self, shift_s: float) -> None:
        """Move the grid later by ``shift_s`` (modulo the period: never a double tick, one
        interval grows by less than a period). Applied by :meth:`apply_shift`."""
        shift = shift_s % self.period
        if shift > 0.0:
            self.pending_shift = shift

    def set_period(self, period: float, now: float) -> None:
        """A new rate: the next deadline is one new period after ``now`` (no double tick;
        a pending phase shift is dropped, the phase lock measures again)."""
        self.period = period
        self.pending_shift = 0.0
        self.start(now)

    def apply_shift(self, now: float) -> bool:
        """Apply a pending shift after a call (``k``: the next deadline); True if applied."""
        shift, self.pending_shift = self.pending_shift, 0.0
        if shift <= 0.0:
            return False
        self.t0 += shift
        self.rephases += 1
        while self.deadline() <= now:
            self.k += 1
        return True


class DeadlineScheduler:
    """Calls ``tick(now, missed)`` at a fixed rate on the running loop.

    ``now`` is ``time.monotonic()`` at the call; ``missed`` is how many deadlines passed
    without a call since the previous one (0 normally). Lateness and missed ticks are in
    :attr:`lateness` and :attr:`missed`.
    """

    def __init__(
        self,
        rate_hz: float,
        tick: Callable[[float, int], None],
        *,
        method: Method = "timerfd",
        spin_margin_s: float = 0.0015,
    ) -> None:
        if not rate_hz > 0:
            raise ValueError("rate_hz must be > 0")
        if method == "timerfd" and _get_libc() is None:
            method = "hybrid"
        self.period = 1.0 / rate_hz
        self.tick = tick
        self.method: Method = method
        self.spin_margin = spin_margin_s
        self.lateness = LatencyStats()
        self.ticks = 0
        self.missed = 0
        self._task: asyncio.Task[None] | None = None
        self._fd: int | None = None
        self.grid = DeadlineGrid(self.period)
        self._new_rate: float | None = None

    @property
    def rephases(self) -> int:
        return self.grid.rephases

    def _fire(self, missed: int) -> None:
        now = time.monotonic()
        self.lateness.record(now - self.grid.deadline())
        self.ticks += 1
        self.missed += missed
        self.tick(now, missed)

    # ---------------------------------------------------------------- timerfd
    def _start_timerfd(self) -> None:
        lib = _get_libc()
        assert lib is not None
        fd = lib.timerfd_create(_CLOCK_MONOTONIC, _TFD_NONBLOCK | _TFD_CLOEXEC)
        if fd < 0:
            raise OSError(ctypes.get_errno(), "timerfd_create failed")
        self.grid.start(time.monotonic())
        spec = _Itimerspec(_ts(self.period), _ts(self.grid.deadline()))
        if lib.timerfd_settime(fd, _TFD_TIMER_ABSTIME, ctypes.byref(spec), None) != 0:
            os.close(fd)
            raise OSError(ctypes.get_errno(), "timerfd_settime failed")
        self._fd = fd
        asyncio.get_running_loop().add_reader(fd, self._on_timerfd)

    def _on_timerfd(self) -> None:
        assert self._fd is not None
        try:
            data = os.read(self._fd, 8)
        except BlockingIOError:
            return
        expirations = int.from_bytes(data, "little")
        if expirations <= 0:
            return
        self._fire(self.grid.serve_expirations(expirations))
        self.grid.advance()
        self._apply_shift()

    # ---------------------------------------------------------------- sleep / hybrid
    async def _run_sleep(self) -> None:
        self.grid.start(time.monotonic())
        spin = self.method == "hybrid"  # picked once, not per tick
        while True:
            deadline = self.grid.deadline()
            now = time.monotonic()
            if spin:
                wait = deadline - now - self.spin_margin
                if wait > 0:
                    await asyncio.sleep(wait)
                while time.monotonic() < deadline:
                    pass
            else:
                wait = deadline - now
                if wait > 0:
                    await asyncio.sleep(wait)
            self._fire(self.grid.serve_late(time.monotonic()))
            self.grid.advance()
            self._apply_shift()

    # ---------------------------------------------------------------- phase
    @property
    def anchor(self) -> float:
        """A deadline of the grid (the grid is ``anchor + k * period``)."""
        return self.grid.t0

    def rephase(self, shift_s: float) -> None:
        """Move the deadline grid later by ``shift_s`` (:meth:`DeadlineGrid.rephase`); applied
        after the current tick returns (it may be called from inside the tick)."""
        self.grid.rephase(shift_s)

    def set_rate(self, rate_hz: float) -> None:
        """Tick at ``rate_hz`` from the next period on; applied after the current tick
        returns (it may be called from inside the tick)."""
        if not rate_hz > 0:
            raise ValueError("rate_hz must be > 0")
        self._new_rate = rate_hz

    def _apply_shift(self) -> None:
        if self._new_rate is not None:
            self.period = 1.0 / self._new_rate
            self._new_rate = None
            self.grid.set_period(self.period, time.monotonic())
        elif not self.grid.apply_shift(time.monotonic()):
            return
        if self._fd is None:
            return
        lib = _get_libc()
        assert lib is not None
        spec = _Itimerspec(_ts(self.period), _ts(self.grid.deadline()))
        lib.timerfd_settime(self._fd, _TFD_TIMER_ABSTIME, ctypes.byref(spec), None)

    # ---------------------------------------------------------------- control
    def start(self) -> None:
        """Begin ticking (the first tick is one period from now)."""
        if self.method == "timerfd":
            self._start_timerfd()
        else:
            self._task = asyncio.get_running_loop().create_task(self._run_sleep())

    async def stop(self) -> None:
        if self._fd is not None:
            with contextlib.suppress(Exception):
                asyncio.get_running_loop().remove_reader(self._fd)
            os.close(self._fd)
            self._fd = None
        if self._task is not None:
            self._task.cancel()
            with contextlib.suppress(asyncio.CancelledError):
                await self._task
            self._task = None
