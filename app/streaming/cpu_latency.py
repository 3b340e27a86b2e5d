"""Keep the CPUs out of their idle states while the server runs (opt-in).

``TIPFORCE_STREAM_CPU_LATENCY_US=0`` asks the kernel's PM QoS for a CPU wake-up latency of
0 µs for as long as the server runs, by holding ``/dev/cpu_dma_latency`` open with that
value written (the kernel's documented interface; tuned's ``latency-performance`` profile
and cyclictest do the same). The idle loop then polls instead of halting.

Why: the server's core is idle between frames (~50 % at 300 robots), and on the
hypervisor this project was measured on, an ONNX Runtime call right after the core had
halted for a few ms cost ~1.5× its CPU back to back (docs/results/streaming.md).

Only a cpuidle driver reads the request. Without one (``/sys/devices/system/cpu/cpuidle/
current_driver`` is ``none``, as on the Firecracker VMs this project is measured on) the
kernel idles with HLT whatever is asked, so the request changes nothing; ``cpu_latency``
logs a warning then. An earlier measurement of a 19 % gain on such a VM was the host's
drift, not this setting (docs/results/streaming.md, sixth session). Where it works, the
price is that idle cores spin (power; on a VM the host sees the vCPUs busy), machine-wide.
The request ends when the process exits.
"""

from __future__ import annotations

import logging
import os
import struct
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

DEVICE = Path("/dev/cpu_dma_latency")
IDLE_DRIVER = Path("/sys/devices/system/cpu/cpuidle/current_driver")
log = logging.getLogger(__name__)


class CpuLatencyError(RuntimeError):
    """The CPU latency request could not be made."""


@contextmanager
def cpu_latency(us: int | None, device: Path = DEVICE,
                idle_driver_file: Path = IDLE_DRIVER) -> Iterator[None]:
    """Hold a PM QoS CPU latency request of ``us`` microseconds (None: do nothing).

    Warns when the machine has no cpuidle driver, which is what would honour it.
    """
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
    driver = idle_driver(idle_driver_file)
    if driver in (None, "none"):
        log.warning("TIPFORCE_STREAM_CPU_LATENCY_US=%d has no effect here: no cpuidle driver "
                    "(%s: %s), so idle CPUs halt whatever the request", us, idle_driver_file,
                    driver or "missing")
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


def idle_driver(path: Path = IDLE_DRIVER) -> str | None:
    """Return the kernel's cpuidle driver (``none`` if it has none; None: no such file)."""
    try:
        return path.read_text().strip()
    except OSError:
        return None
