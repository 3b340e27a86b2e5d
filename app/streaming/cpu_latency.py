"""Keep the CPUs out of their idle states while the server runs (opt-in).

``TIPFORCE_STREAM_CPU_LATENCY_US=0`` asks the kernel's PM QoS for a CPU wake-up latency of
0 µs for as long as the server runs, by holding ``/dev/cpu_dma_latency`` open with that
value written (the kernel's documented interface; tuned's ``latency-performance`` profile
and cyclictest do the same). The idle loop then polls instead of halting.

Why: the server's core is idle between frames (~50 % at 300 robots), and on the
hypervisor this project was measured on, an ONNX Runtime call right after the core had
halted for 2.5 ms cost 1.2–1.3 ms of CPU, against 0.8 ms back to back. With the request
held, server CPU per sample fell 19 % at 300 robots (docs/results/streaming.md). The
price: idle cores spin (power; on a VM the host sees the vCPUs busy), and it applies to
the whole machine, not just this process. The request ends when the process exits.
"""

from __future__ import annotations

import os
import struct
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

DEVICE = Path("/dev/cpu_dma_latency")


class CpuLatencyError(RuntimeError):
    """The CPU latency request could not be made."""


@contextmanager
def cpu_latency(us: int | None, device: Path = DEVICE) -> Iterator[None]:
    """Hold a PM QoS CPU latency request of ``us`` microseconds (None: do nothing)."""
    if us is None:
        yield
        return
    try:
        fd = os.open(device, os.O_WRONLY)
    except OSError as exc:
        raise CpuLatencyError(
            f"TIPFORCE_STREAM_CPU_LATENCY_US={us}: cannot open {device} ({exc.strerror}); "
            "it needs Linux and write access to the device (root, or a udev rule); unset the "
            "setting to run without it") from None
    try:
        os.write(fd, struct.pack("i", us))
        yield
    finally:
        os.close(fd)  # the kernel drops the request with the last open file


def current(device: Path = DEVICE) -> int:
    """Return the machine's effective CPU latency limit (µs), as the kernel reports it."""
    with open(device, "rb") as f:
        value: int = struct.unpack("i", f.read(4))[0]
        return value
