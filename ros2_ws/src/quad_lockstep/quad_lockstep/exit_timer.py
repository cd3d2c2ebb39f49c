"""A timer that ends this process with a given exit code without running any Python (ours).

A thread of Python cannot end a process whose main thread holds the GIL in C++ (rclpy's teardown
can, docs/reliability.md, "Known issues"). This timer is the C library's own: ``timer_create`` with
``SIGEV_THREAD`` starts a thread of libc at expiry that calls ``_exit(code)`` directly (the code
travels as the timer's ``sigval``, which the C calling convention of x86-64 and AArch64 hands to
``_exit`` as its integer argument). Nothing is flushed: the caller flushes its outputs first.
"""
from __future__ import annotations

import ctypes
import ctypes.util

CLOCK_MONOTONIC = 1  # <time.h>
SIGEV_THREAD = 2  # <signal.h>: the notification runs a function in a new thread


class _Timespec(ctypes.Structure):
    _fields_ = [("tv_sec", ctypes.c_long), ("tv_nsec", ctypes.c_long)]


class _Itimerspec(ctypes.Structure):
    _fields_ = [("it_interval", _Timespec), ("it_value", _Timespec)]


class _Sigevent(ctypes.Structure):
    """glibc's ``struct sigevent`` (64 bytes on a 64-bit Linux), with the SIGEV_THREAD member."""
    _fields_ = [("sigev_value", ctypes.c_void_p), ("sigev_signo", ctypes.c_int), ("sigev_notify", ctypes.c_int),
                ("sigev_notify_function", ctypes.c_void_p), ("sigev_notify_attributes", ctypes.c_void_p),
                ("_pad", ctypes.c_int * 8)]


_libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6", use_errno=True)
_libc.timer_create.argtypes = [ctypes.c_int, ctypes.POINTER(_Sigevent), ctypes.POINTER(ctypes.c_void_p)]
_libc.timer_settime.argtypes = [ctypes.c_void_p, ctypes.c_int, ctypes.POINTER(_Itimerspec), ctypes.c_void_p]
_libc.timer_delete.argtypes = [ctypes.c_void_p]


class ExitTimer:
    """``_exit(code)`` ``delay`` s from now (CLOCK_MONOTONIC) unless :meth:`cancel` comes first."""

    def __init__(self, delay: float, code: int) -> None:
        event = _Sigevent(sigev_value=code & 0xFF, sigev_notify=SIGEV_THREAD,
                          sigev_notify_function=ctypes.cast(_libc._exit, ctypes.c_void_p).value)
        self._timer: ctypes.c_void_p | None = ctypes.c_void_p()
        if _libc.timer_create(CLOCK_MONOTONIC, ctypes.byref(event), ctypes.byref(self._timer)) != 0:
            raise OSError(ctypes.get_errno(), "timer_create failed")
        ns = max(round(delay * 1e9), 1)  # an it_value of zero would disarm the timer
        expiry = _Itimerspec(it_value=_Timespec(ns // 1_000_000_000, ns % 1_000_000_000))
        if _libc.timer_settime(self._timer, 0, ctypes.byref(expiry), None) != 0:
            self.cancel()
            raise OSError(ctypes.get_errno(), "timer_settime failed")

    def cancel(self) -> None:
        if self._timer is not None:
            _libc.timer_delete(self._timer)
            self._timer = None
