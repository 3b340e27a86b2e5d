# cython: language_level=3, boundscheck=False, wraparound=False, cdivision=True
"""The per-frame work of the stream socket, compiled: take a binary frame, write its answer.

Why by hand and in Cython: at 300 robots the server handles 9,000 frames a second, and
after the model the largest item of its CPU was the Python that runs once per frame in
picows' callback (route the frame, check its header, queue it for the tick) and once per
answer in the tick (write the estimates, note the stream's sequence number, keep the
samples for the dashboard): ~25 µs a frame on a slow machine of this kind, against ~45
µs for the model's step (docs/results/streaming.md). No library does this part: it is our
protocol's header and our engine's queue. picows ships its Cython declarations
(``picows.pxd``), so the callback is a C call on picows' own frame and transport.

The fields these functions read per frame are C struct members of the app's own objects:
``FastStream`` (the open stream), ``FastSocket`` (the base of ``PicowsSocket``) and
``FastConn`` (the base of ``StreamConnection``'s callbacks). Each field lives only there,
and Python code reads and writes it as an attribute, so nothing is mirrored and nothing
can drift out of sync with the coroutine's path. A struct field is read at a fixed
offset; a Python attribute was a dict lookup on an object gone cold in the cache since
the stream's previous frame.

* ``FastListener.on_ws_frame``: picows' callback. The plain binary frame of an open
  stream goes to the engine's queue (``_take``: check the header, copy the message, queue
  ``(slot, bytes, seq, owner, t0)``, wake the tick if the queue was empty); every other
  frame goes to ``on_other_frame`` (Python, app/streaming/fastws.py).
* ``fast_frame`` (``FastCallbacks.fast_frame``): the same for a message the socket held
  back while its previous frame was in flight.
* ``answer_frames``: the tick's answers (``VersionEngine._answer_raw``). Each message is
  sent from the tick's one buffer of them (app/streaming/_tick.pyx ``answer_rows``):
  picows writes the WebSocket header into the free bytes in front of it and sends it
  where it is, so no Python object is made per answer. ``fast_answer``
  (``FastCallbacks.fast_answer``) does the same for one message from Python. The tick
  itself wrote the estimates to the dashboard's rows (``LiveRows.record_many``).
* ``group_raw``: the per-frame loop of ``VersionEngine._compute_raw``: each frame's rows
  copied once into the tick's input array.

``tests/app/test_stream_fastlane.py`` checks them against the protocol's rules, and
tests/app/test_stream_fastws.py the whole path over real sockets.
"""

from cpython.buffer cimport PyBUF_READ
from cpython.bytes cimport PyBytes_FromStringAndSize
from cpython.memoryview cimport PyMemoryView_FromMemory
from libc.stdint cimport int64_t, uint8_t, uint32_t, uint64_t
from libc.string cimport memcmp, memcpy
from picows.picows cimport WSFrame, WSListener, WSMsgType, WSTransport

from client.wire import FRAME_MAGIC, HEADER_BYTES, KIND_SAMPLES


cdef extern from "<time.h>" nogil:
    ctypedef long time_t
    cdef struct timespec:
        time_t tv_sec
        long tv_nsec
    int clock_gettime(int clk, timespec* tp)
    int CLOCK_MONOTONIC


cdef const char* _MAGIC = b"TFS1"
cdef Py_ssize_t _HEAD = 20
cdef uint8_t _KIND = 1
assert FRAME_MAGIC == b"TFS1" and HEADER_BYTES == _HEAD and KIND_SAMPLES == _KIND
cdef str _STATEFUL = "stateful"


cdef inline double _now() noexcept:
    # time.monotonic() and time.perf_counter() on Linux: both read CLOCK_MONOTONIC
    cdef timespec ts
    clock_gettime(CLOCK_MONOTONIC, &ts)
    return <double>ts.tv_sec + <double>ts.tv_nsec * 1e-9


def now() -> float:
    """CLOCK_MONOTONIC, the clock of time.monotonic() and time.perf_counter() on Linux."""
    return _now()


cdef inline uint32_t _u32(const uint8_t* p) noexcept:
    return <uint32_t>p[0] | (<uint32_t>p[1] << 8) | (<uint32_t>p[2] << 16) | (<uint32_t>p[3] << 24)


cdef inline uint64_t _u64(const uint8_t* p) noexcept:
    return <uint64_t>_u32(p) | (<uint64_t>_u32(p + 4) << 32)


cdef class FastStream:
    """An opened stream (``opening._Open``): its model, engine slot, mode, live-board entry.

    A C struct, not a Python object with a dict: ``_take`` and ``fast_answer`` read
    several of its fields on every frame, and at 300 robots each stream's object is cold
    in the cache by its next frame, so every dict lookup was a cache miss
    (docs/results/streaming.md). Python code reads and writes the same fields as
    attributes; they live here only.
    """

    cdef public object model, engine, live, frames, mode, last_seq
    cdef public Py_ssize_t slot, window_t, n_features

    def __init__(self, *, model, engine, Py_ssize_t slot, mode, Py_ssize_t window_t, live,
                 frames, Py_ssize_t n_features=0, last_seq=-1):
        self.model, self.engine, self.slot, self.mode = model, engine, slot, mode
        self.window_t, self.live, self.frames = window_t, live, frames
        self.n_features, self.last_seq = n_features, last_seq


cdef class FastSocket:
    """The fields of a stream socket (``PicowsSocket``) that picows' callback reads per frame.

    ``inbox``: messages waiting for the coroutine; ``backlog``: those that came while a
    fast frame was in flight; ``fast_busy``: one is; ``_waiter``: the coroutine's future
    while it waits for a message. Stored here only (see ``FastStream``).
    """

    cdef public object transport, inbox, backlog, conn, _waiter
    cdef public bint fast_busy


cdef class FastConn:
    """The fields of a stream connection (``StreamConnection``) the frame path reads.

    ``ws``: its socket; ``s``: the open stream or None; ``_fast_s``: the open stream of
    the fast frame in flight; ``_last_message``: monotonic time of the latest message
    (the idle watchdog reads it). Stored here only (see ``FastStream``).
    """

    cdef public object ws, s, _fast_s, settings
    cdef public double _last_message


cdef bint _take(FastConn conn, FastSocket sock, const uint8_t* p, Py_ssize_t n, object data
                ) except -1:
    """Queue a binary message (n bytes at p) for the next tick, or return False.

    ``data``: the message as bytes, or None to copy it from p (picows' read buffer).
    """
    if conn.s is None:
        return False
    cdef FastStream s = <FastStream?>conn.s
    if s.mode != _STATEFUL:
        return False
    settings = conn.settings
    if n > <Py_ssize_t>settings.max_message_bytes or n < _HEAD:
        return False
    if memcmp(p, _MAGIC, 4) != 0 or p[4] != _KIND or p[5] != 0:
        return False
    cdef uint32_t width = <uint32_t>p[6] | (<uint32_t>p[7] << 8)
    cdef uint32_t rows = _u32(p + 16)
    if (width != <uint32_t>s.n_features or rows == 0
            or rows > <uint32_t>settings.max_rows_per_frame
            or <uint64_t>n != <uint64_t>_HEAD + 4 * <uint64_t>rows * width):
        return False
    seq = _u64(p + 8)  # a Python int: seq and last_seq are unbounded there (uint64 here)
    if seq <= s.last_seq:
        return False
    if data is None:
        data = PyBytes_FromStringAndSize(<const char*>p, n)
    cdef double t = _now()
    conn._last_message = t
    sock.fast_busy = True
    conn._fast_s = s
    engine = s.engine
    cdef list queue = engine._raw
    queue.append((s.slot, data, seq, conn, t))
    if len(queue) == 1:  # the first frame since the tick took the queue: wake it
        engine._kick()
    return True


cdef class FastListener(WSListener):
    """picows' listener of a stream socket: its plain binary frames never reach Python.

    The subclass (``StreamListener``) sets ``sock`` and implements ``on_other_frame``;
    ``_parts_kind`` is not None while it reassembles a fragmented message.
    """

    cdef public FastSocket sock
    cdef public object _parts_kind

    cpdef on_ws_frame(self, WSTransport transport, WSFrame frame):
        cdef FastSocket sock
        if frame.msg_type == WSMsgType.BINARY and frame.fin and self._parts_kind is None:
            sock = self.sock
            waiter = sock._waiter
            if not (sock.fast_busy or sock.inbox or sock.conn is None
                    or waiter is None or waiter.done()):
                if not _take(<FastConn?>sock.conn, sock, <const uint8_t*>frame.payload_ptr,
                             frame.payload_size, None):  # not the plain case: the coroutine's
                    sock._to_coroutine({"type": "websocket.receive",
                                        "bytes": frame.get_payload_as_bytes()})
                return
            sock.deliver_bytes(frame.get_payload_as_bytes())
            return
        self.on_other_frame(transport, frame)


def fast_frame(FastConn conn, bytes data) -> bool:
    """``FastCallbacks.fast_frame``: queue a binary message for the next tick; False: not taken.

    Called while the connection's coroutine waits for a message. Only the plain case is
    taken: an open stateful stream, a well-formed header without the FSR flag, the
    model's width, rows within the limit, seq after the last one; the tick decodes the
    rows and checks them for NaN/inf for all frames at once. Anything else goes to the
    coroutine, which gives the same answer or error as on the ASGI path
    (``decode_binary``, ``check_frame``).
    """
    return _take(conn, <FastSocket?>conn.ws, <const uint8_t*><const char*>data, len(data), data)


def fast_answer(FastConn conn, seq, message) -> bool:
    """``FastCallbacks.fast_answer``: write a fast frame's estimates (once per frame)."""
    cdef const uint8_t[::1] view = message
    return _answer(conn, seq, <char*>&view[0], view.shape[0], False)


cdef bint _answer(FastConn conn, seq, char* p, Py_ssize_t n, bint in_place) except -1:
    """Send the n-byte estimates message at p on the connection's socket, if still open.

    ``in_place``: p has at least 14 unused bytes in front (``kernels.HEADROOM``), and
    picows writes the frame header there and sends the message where it is; else it
    copies it.
    """
    cdef FastSocket ws = <FastSocket?>conn.ws
    cdef FastStream s
    cdef WSTransport t
    cdef bint sent = False
    if conn.s is conn._fast_s and conn.s is not None:  # still the same open stream
        s = <FastStream?>conn.s
        s.last_seq = seq
        t = ws.transport
        if t.is_disconnected or t.is_close_frame_sent:
            return False  # the peer left while its frame ran
        if in_place:
            t.send_reuse_external_buffer(WSMsgType.BINARY, p, n)
        else:
            t.send(WSMsgType.BINARY, PyMemoryView_FromMemory(p, n, PyBUF_READ))
        sent = True
    if ws.backlog:
        ws.fast_done()
    else:
        ws.fast_busy = False
    return sent


def answer_frames(list raw, list messages, const int64_t[:, ::1] where, dict errors,
                  rejected_type, log) -> list:
    """``VersionEngine._answer_raw``'s loop: answer each raw frame; the answered t0s.

    Frame i's message is in ``messages[where[i, 0]]`` (a buffer and its spans,
    ``_tick.answer_rows``); group −1: ``errors[i]``. An owner whose ``fast_answer`` is
    this module's gets the message sent in place, with no Python object per frame; any
    other owner's ``fast_answer`` gets a memoryview of it.
    """
    cdef list t0s = []
    cdef Py_ssize_t i, g, row, cur = -1
    cdef uint8_t[::1] buf
    cdef const int64_t[:, ::1] spans
    cdef int64_t a, b, free
    if where.shape[0] != len(raw) or where.shape[1] != 2:
        raise ValueError(f"answer_frames: where is {where.shape[0]}×{where.shape[1]}, "
                         f"expected {len(raw)}×2")
    for i in range(len(raw)):
        r = <tuple>raw[i]
        owner = r[3]
        try:
            g = where[i, 0]
            if g >= 0:
                if g != cur:
                    part = <tuple>messages[g]
                    buf, spans, cur = part[0], part[1], g
                row = where[i, 1]
                a, b = spans[row, 0], spans[row, 1]
                free = a - (spans[row - 1, 1] if row > 0 else 0)  # unused bytes before it
                if isinstance(owner, FastConn) and type(owner).fast_answer is fast_answer:
                    sent = _answer(<FastConn>owner, r[2], <char*>&buf[a], b - a, free >= 14)
                else:
                    sent = owner.fast_answer(r[2], memoryview(part[0])[a:b])
                if sent:
                    t0s.append(r[4])
            elif isinstance(errors[i], rejected_type):
                owner.fast_rejected(r[1])
            else:
                owner.fast_failed(errors[i])
        except Exception:  # one socket's failure is not the tick's
            log.exception("stream frame callback failed")
    return t0s


def group_raw(list raw):
    """Group a tick's raw frames by message length (all one length in practice).

    For ``VersionEngine._compute_raw``: per length, the frames' indices in ``raw``
    (int64), their rows as one contiguous (m, rows, width) float32 array (each frame's
    payload copied once, straight from its message: no joined copy, no strided view to
    copy again for ONNX Runtime), and their slots (int64) and seqs (uint64). ``_take``
    checked every header (width, rows, length).
    """
    import numpy as np

    cdef dict groups = {}
    cdef Py_ssize_t i, j, m, rows, payload
    cdef uint32_t width
    cdef const uint8_t* p
    for i in range(len(raw)):
        key = len(<bytes>(<tuple>raw[i])[1])
        members = groups.get(key)
        if members is None:
            groups[key] = [i]
        else:
            (<list>members).append(i)
    out = []
    cdef long long[::1] slots, index
    cdef unsigned long long[::1] seqs
    cdef uint8_t[::1] dst
    for key, members in groups.items():
        m = len(members)
        p = <const uint8_t*><const char*>(<bytes>(<tuple>raw[<Py_ssize_t>(<list>members)[0]])[1])
        width = <uint32_t>p[6] | (<uint32_t>p[7] << 8)
        payload = <Py_ssize_t>key - _HEAD
        rows = payload // (4 * width) if width else 0
        x_a = np.empty((m, rows, width), np.float32)
        index_a = np.empty(m, np.int64)
        slots_a = np.empty(m, np.int64)
        seqs_a = np.empty(m, np.uint64)
        index, slots, seqs = index_a, slots_a, seqs_a
        dst = x_a.reshape(-1).view(np.uint8)
        for j in range(m):
            index[j] = <Py_ssize_t>(<list>members)[j]
            r = <tuple>raw[index[j]]
            p = <const uint8_t*><const char*>(<bytes>r[1])
            if payload:
                memcpy(&dst[j * payload], p + _HEAD, payload)
            slots[j] = r[0]
            seqs[j] = r[2]
        out.append((index_a, x_a, slots_a, seqs_a))
    return out
