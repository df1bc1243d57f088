"""Reachable parts worked out ahead of the search, on the machine's other core (layer: core).

The contact search asks for its patches' reachable parts (exposure.py, issue 12 item 3)
largest patch first, nearly: a set's bound is the smallest of its patches' diameters, so
the ranking reaches a patch after (nearly) every larger one (on the bench's meshes the
22-91 patches it reached were all among the largest 24-93).  Working one out takes 1-3 ms
on a mesh of a thousand triangles, a fifth to a quarter of the search.  So while the search
solves sets, a helper process forked from it works out the next patches in that order and
sends each one back as WKB (the same coordinates to the bit: the same code on the same
data); the search takes a patch from the helper when it has arrived, waits for it when the
helper is on it, and otherwise works it out itself and tells the helper to skip it.  Either
way a patch's reachable part is the one the search would have worked out alone, so the
search and its candidates are unchanged; only where the time goes moves.

The helper runs only where it can gain: on a target of at least ``MIN_PATCHES`` patches,
when the machine has a core to spare at that moment (``spare_core``), on a system with
``fork``, and with ``SynthesisConfig.reach_ahead`` and ``ENABLED`` (a batch worker keeps
to its core).  It stays at most ``LEAD`` patches ahead of the search and then waits, so
that it does little the search will not use and leaves the other core idle most of the
time (two busy processes slow each other's every step on these machines: a helper that
also made the sets' starts cost the search what it saved it, docs/real_objects.md).  It
is killed when the search returns.  If it dies, stalls or fails, the search works the
patches out itself.
"""

from __future__ import annotations

import gc
import os
import select
import signal
import struct
import threading
import time

import shapely

MIN_PATCHES = 64  # a planar polyhedron's few faces are worked out in a few ms: no helper
LEAD = 16  # patches the helper works out beyond the furthest one the search has asked for
WAIT_S = 2.0  # the longest the search waits for a patch the helper is working on
IDLE_EXIT_S = 30.0  # a helper that hears nothing from the search this long exits

_BEGIN, _RESULT, _ASKED, _SKIP = b"B", b"R", b"A", b"S"
_INT = struct.Struct("<i")  # the value of every message but a result: a rank or a patch index
_SHORT = 1 + _INT.size  # such a message: its kind and its value
# a result: patch index, geometry failed, the grid its geometry carries (m), WKB bytes
_HEAD = struct.Struct("<iBdi")


ENABLED = True  # a process that keeps its core to itself (a batch worker) sets this False


def spare_core() -> bool:
    """Whether the machine has a core to spare now: fewer tasks running or ready to run
    (this one among them, from /proc/loadavg) than cores.  A snapshot, not the 1-minute
    load average, which still counts a load a minute after it ended."""
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)
    try:
        with open("/proc/loadavg") as f:
            running = int(f.read().split()[3].split("/")[0])
    except (OSError, ValueError, IndexError):
        return False
    return running < cores


class ReachAhead:
    """A helper process working out ``faces[k].exposed`` for k = 0, 1, ... (the search's
    order), at most LEAD beyond the furthest the search has asked for.  ``fill(face)``
    before reading ``face.exposed`` puts in what has arrived; ``close()`` ends the helper."""

    def __init__(self, faces: list):
        if not _ACTIVE.acquire(blocking=False):
            raise OSError("a helper is already working for another search of this process")
        self._lock = threading.Lock()
        self.faces = faces
        self.rank = {f.index: k for k, f in enumerate(faces)}
        self.asked = -1  # the furthest rank the search has asked for (told to the helper)
        self.begun = -1  # the rank the helper said it is working on
        self.taken = 0  # patches the search took from the helper
        self.ready: dict[int, tuple] = {}  # patch index -> (reachable part, geometry failed) not yet asked for
        fds: list[int] = []
        try:
            down_r, down_w = os.pipe()  # search -> helper
            fds += (down_r, down_w)
            up_r, up_w = os.pipe()  # helper -> search
            fds += (up_r, up_w)
            pid = os.fork()
        except OSError:
            for fd in fds:
                os.close(fd)
            _ACTIVE.release()
            raise
        if pid == 0:  # the helper
            code = 1
            try:
                os.close(down_w)
                os.close(up_r)
                # Ctrl-C and a node's handlers are the search's: the helper only ever exits.
                for sig in (signal.SIGINT, signal.SIGTERM):
                    try:
                        signal.signal(sig, signal.SIG_DFL)
                    except ValueError:  # not the main thread (a fork from a thread other than the first)
                        pass
                # A collection would write to every object the two processes share, copying
                # their pages; the helper lives a second and frees nothing it must.
                gc.disable()
                _serve(faces, down_r, up_w)
                code = 0
            finally:
                os._exit(code)  # never the search's atexit handlers, buffers or ROS context
        os.close(down_r)
        os.close(up_w)
        self.pid: int | None = pid
        self.down, self.up = down_w, up_r
        self._buffer = b""
        for f in faces:
            f._ahead = self

    def fill(self, face) -> None:
        """Put the helper's answer for ``face`` in, waiting for it if the helper is on it;
        tell the helper the search has come this far (or to skip it)."""
        with self._lock:  # (another thread's request on the same scene may read these patches too)
            self._fill(face)

    def _fill(self, face) -> None:
        k = self.rank.get(face.index)
        if k is None or self.pid is None:
            return
        if k > self.asked:
            self.asked = k
            self._send(_ASKED + _INT.pack(k))
        self._receive(0.0)
        if face.index not in self.ready and self.begun == k:
            until = time.monotonic() + WAIT_S
            while face.index not in self.ready and self.pid is not None and self.begun == k and time.monotonic() < until:
                self._receive(until - time.monotonic())
        if face.index in self.ready:
            # Only now, as the search asks: a patch the helper worked out and the search never
            # reached stays not worked out (what the result reports as never needed).
            face._exposed, face.geometry_failed = self.ready.pop(face.index)
            self.taken += 1
        else:
            self._send(_SKIP + _INT.pack(face.index))

    def close(self) -> None:
        """End the helper (killed: what it is working on is not needed any more)."""
        with self._lock:
            self._close()

    def _close(self) -> None:
        for f in self.faces:
            f._ahead = None
        if self.pid is None:
            return
        _ACTIVE.release()
        pid, self.pid = self.pid, None
        for fd in (self.down, self.up):
            os.close(fd)
        try:
            os.kill(pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
        # Reaped by a thread of its own, not waited for here: tearing a forked copy's memory
        # down takes the kernel several ms, which the search need not spend.
        threading.Thread(target=_reap, args=(pid,), name="reach-ahead-reaper", daemon=True).start()

    def _send(self, msg: bytes) -> None:
        try:
            os.write(self.down, msg)  # 5 bytes, far below a pipe's buffer: never blocks for long
        except OSError:
            self._lost()

    def _receive(self, timeout: float) -> None:
        """Read what the helper sent within ``timeout`` s (0: only what is there)."""
        if self.pid is None:
            return
        ready, _, _ = select.select([self.up], [], [], max(0.0, timeout))
        while ready:
            try:
                chunk = os.read(self.up, 1 << 16)
            except OSError:
                chunk = b""
            if not chunk:
                self._lost()
                return
            self._buffer += chunk
            self._parse()
            ready, _, _ = select.select([self.up], [], [], 0.0)

    def _parse(self) -> None:
        buf = self._buffer
        while True:
            if len(buf) >= _SHORT and buf[:1] == _BEGIN:
                self.begun = _INT.unpack(buf[1:_SHORT])[0]
                buf = buf[_SHORT:]
                continue
            if len(buf) >= 1 + _HEAD.size and buf[:1] == _RESULT:
                index, failed, grid, n = _HEAD.unpack(buf[1:1 + _HEAD.size])
                start = 1 + _HEAD.size
                end = start + n
                if len(buf) < end:
                    break
                # WKB keeps every coordinate but not the grid GEOS attached to the geometry (later
                # overlays work on it): put back, point by point (the points are on it already).
                geom = shapely.from_wkb(buf[start:end])
                # (GEOS makes an empty polygon put back point by point a ring: kept a polygon)
                geom = shapely.set_precision(geom, grid, mode="valid_output" if geom.is_empty else "pointwise")
                self.ready[index] = (geom, bool(failed))
                buf = buf[end:]
                continue
            break
        self._buffer = buf

    def _lost(self) -> None:
        """The helper is gone or its pipe broke: the search goes on alone."""
        if self.pid is not None:
            self._close()


_ACTIVE = threading.Lock()  # held while a helper works: one per process (searches in other threads go alone)


def _reap(pid: int) -> None:
    """Wait for the killed helper ``pid`` to end (no zombie left behind)."""
    try:
        os.waitpid(pid, 0)
    except ChildProcessError:  # reaped already
        pass


def _serve(faces: list, down: int, up: int) -> None:
    """The helper's loop: work out the faces in order, as far as LEAD beyond the search."""
    asked, skip, buf = -1, set(), b""

    def hear(timeout: float) -> bool:
        nonlocal asked, buf
        ready, _, _ = select.select([down], [], [], timeout)
        if not ready:
            return True
        chunk = os.read(down, 1 << 16)
        if not chunk:
            return False  # the search closed its end
        buf += chunk
        while len(buf) >= _SHORT:
            kind, value = buf[:1], _INT.unpack(buf[1:_SHORT])[0]
            if kind == _ASKED:
                asked = max(asked, value)
            elif kind == _SKIP:
                skip.add(value)
            buf = buf[_SHORT:]
        return True

    for k, face in enumerate(faces):
        if not hear(0.0):
            return
        quiet_since = time.monotonic()
        while k > asked + LEAD:  # far enough ahead: wait for the search
            if not hear(1.0):
                return
            if time.monotonic() - quiet_since > IDLE_EXIT_S:
                return
        if face.index in skip or face._exposed is not None:
            continue
        os.write(up, _BEGIN + _INT.pack(k))
        exposed = face.exposed
        wkb = shapely.to_wkb(exposed)
        head = _HEAD.pack(face.index, int(face.geometry_failed), float(shapely.get_precision(exposed)), len(wkb))
        os.write(up, _RESULT + head + wkb)
