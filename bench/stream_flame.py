"""Total py-spy's collapsed stacks of the stream server into where its time goes.

``python bench/stream_load.py ... --profile DIR --profile-format raw`` writes collapsed
stacks (one ``frame;frame;... count`` line per distinct stack); this prints, for every
sampled thread kind, the share of samples under each stage of the frame path, found by
the innermost Python frame of a known stage on the stack (native frames below it count
towards it). The stages are listed in order of precedence: a stack is counted once.

    python bench/stream_flame.py docs/results/streaming/profile_uvicorn.txt
"""

from __future__ import annotations

import argparse
import re
from collections import Counter
from pathlib import Path

# (stage, regex on a frame "function (file:line)"), innermost match wins.
STAGES: list[tuple[str, str]] = [
    ("socket syscalls (read, send, epoll)", r"^(read|send|write|writev|recv|epoll_pwait|"
                                            r"epoll_wait|accept4) \(libc"),
    ("ONNX Runtime step call", r"InferenceSession\.run|onnxruntime"),
    ("engine: gather/scatter/finish (numpy)", r"_steps \(|_finish \(|gather_state|"
                                              r"scatter_state|context_rows"),
    ("prometheus metrics", r"prometheus_client"),
    ("live board ring", r"LiveStream\.record|live\.py"),
    ("frame check (isfinite)", r"check_frame"),
    ("binary codec (client/wire.py)", r"decode_binary|encode_estimates|wire\.py"),
    ("websockets frame parse/serialise", r"websockets/(frames|protocol|server|streams)"),
    ("uvicorn ws protocol", r"uvicorn/protocols/websockets"),
    ("starlette/fastapi websocket", r"starlette/websockets|fastapi/"),
    ("session coroutine", r"streaming/(session|opening|callbacks)\.py"),
    ("engine submit/tick loop", r"streaming/(engine|kernels|frames)\.py"),
    ("fast stream path", r"streaming/(fast|wsfast|picows)"),
    ("picows", r"picows"),
    ("granian", r"granian"),
    ("asyncio/uvloop scheduling", r"asyncio/|loop\.c|uvloop"),
]
_COMPILED = [(name, re.compile(rx)) for name, rx in STAGES]


def classify(frames: list[str]) -> str:
    """Return the stage of one stack (innermost known frame), or 'other'."""
    if frames and _COMPILED[0][1].search(frames[-1]):  # the leaf is a socket syscall
        return _COMPILED[0][0]
    for frame in reversed(frames):
        for name, rx in _COMPILED:
            if rx.search(frame):
                return name
    return "other"


_IDLE = re.compile(r"epoll_p?wait|_queue_SimpleQueue_get|_wait_for_tstate_lock|"
                   r"wait \(threading")
_GIL = re.compile(r"take_gil|pthread_cond_wait|PyThread_acquire_lock")


def idle(frames: list[str]) -> str | None:
    """Return why a stack is not computing: 'idle' (waiting for work) or 'GIL', else None.

    The worker thread waits in a queue, the event loop in epoll, ONNX Runtime's pool
    threads on a condition; a Python frame right above a lock/condition wait is waiting
    for the GIL.
    """
    tail = frames[-6:]
    if any(_IDLE.search(f) for f in tail):
        return "idle"
    if any("pthread_cond_timedwait" in f for f in tail[-2:]) and any(
            "onnxruntime" in f for f in tail):
        return "idle"
    if any(_GIL.search(f) for f in tail[-3:]):
        return "GIL"
    return None


def thread_of(frames: list[str]) -> str:
    """Return which thread a stack is on: the event loop, the ONNX Runtime worker, other."""
    joined = ";".join(frames)
    if "uv_run" in joined or "run_forever" in joined:
        return "event loop"
    if "VersionEngine._compute" in joined:
        return "ORT worker thread"
    return "other threads"


def summarise(path: Path) -> Counter[tuple[str, str]]:
    """Return samples by (thread, stage) of a collapsed-stack file; stage may be idle/GIL."""
    by: Counter[tuple[str, str]] = Counter()
    for line in path.read_text().splitlines():
        stack, _, count = line.rpartition(" ")
        if not stack:
            continue
        frames = stack.split(";")[1:]  # the first entry names the process
        why = idle(frames)
        by[(thread_of(frames), f"({why})" if why else classify(frames))] += int(count)
    return by


def main() -> None:
    """Print, per thread, the share of its samples in each stage, for each file."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("files", nargs="+", type=Path)
    args = ap.parse_args()
    for path in args.files:
        by = summarise(path)
        print(f"\n{path}\n\n| thread | stage | samples | share of the thread's busy samples |"
              "\n|---|---|---|---|")
        for thread in ("event loop", "ORT worker thread", "other threads"):
            rows = [(st, n) for (t, st), n in by.items() if t == thread]
            busy = sum(n for st, n in rows if not st.startswith("("))
            for st, n in sorted(rows, key=lambda r: -r[1]):
                share = "" if st.startswith("(") else f"{100 * n / max(busy, 1):.1f} %"
                print(f"| {thread} | {st} | {n} | {share} |")


if __name__ == "__main__":
    main()
