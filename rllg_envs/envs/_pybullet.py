"""pybullet, imported and connected quietly, and a client that is safe to leave unclosed.

pybullet's C code writes straight to the process's file descriptors: a "pybullet build
time" banner on stderr when the module is imported, and ``argv[0]=`` on stdout when a
server is connected with options.  :func:`quiet_fds` sends fds 1 and 2 to ``/dev/null``
around those two calls only (and restores them, even on error), so nothing the user
prints is lost.

:class:`BulletClient` replaces ``pybullet_utils.bullet_client.BulletClient``: it injects
its ``physicsClientId`` into every pybullet function in the same way, but disconnects
through a :func:`weakref.finalize`, which runs at the latest at interpreter exit while
the modules are still intact, and never raises (pybullet_utils' ``__del__`` can print
``Exception ignored in: BulletClient.__del__ ... TypeError`` at shutdown).
"""

from __future__ import annotations

import contextlib
import ctypes
import functools
import os
import sys
import weakref

__all__ = ["BulletClient", "pb", "quiet_fds"]

try:
    _libc = ctypes.CDLL(None)
    _c_fflush = _libc.fflush
except (OSError, AttributeError, TypeError):  # e.g. Windows: no process-wide libc handle
    _c_fflush = None


def _flush_all() -> None:
    for stream in (sys.stdout, sys.stderr):
        if stream is not None:
            try:
                stream.flush()
            except (OSError, ValueError):
                pass
    if _c_fflush is not None:
        _c_fflush(None)  # C stdio buffers (printf output waiting in the stdout buffer)


@contextlib.contextmanager
def quiet_fds():
    """Send file descriptors 1 and 2 to ``/dev/null`` for the duration of the block.

    Python's and C's buffered output is flushed on the way in (so it is not swallowed)
    and on the way out (so what the block wrote goes to ``/dev/null``, not later to the
    real stdout).  Where the fds cannot be duplicated (no real fds, e.g. a closed
    stdout), the block runs unchanged.
    """
    try:
        _flush_all()
        devnull = os.open(os.devnull, os.O_WRONLY)
    except OSError:
        yield
        return
    saved: list[tuple[int, int]] = []
    try:
        for fd in (1, 2):
            try:
                saved.append((fd, os.dup(fd)))
            except OSError:  # fd not open: nothing to silence
                continue
            os.dup2(devnull, fd)
        yield
    finally:
        try:
            _flush_all()
        finally:
            for fd, copy in saved:
                os.dup2(copy, fd)
                os.close(copy)
            os.close(devnull)


with quiet_fds():
    import pybullet as pb


def _disconnect(client: int, pid: int, _disconnect=pb.disconnect, _error=pb.error, _getpid=os.getpid) -> None:
    """Disconnect ``client`` unless this is a forked child (the server is the parent's)."""
    if client < 0 or _getpid() != pid:
        return
    try:
        _disconnect(physicsClientId=client)
    except _error:  # already disconnected
        pass


class BulletClient:
    """One pybullet physics server; ``client.f(...)`` is ``pybullet.f(..., physicsClientId=id)``.

    The bound functions are cached on the instance, so a call costs one attribute
    lookup.  :meth:`disconnect` (or :meth:`close`) is idempotent; a client that is never
    closed is disconnected when it is collected or at interpreter exit, silently.
    """

    def __init__(self, connection_mode: int | None = None):
        mode = pb.DIRECT if connection_mode is None else connection_mode
        with quiet_fds():
            client = pb.connect(mode)
        if client < 0:
            raise RuntimeError(f"pybullet: cannot connect (mode {mode})")
        self._client = client
        self._finalizer = weakref.finalize(self, _disconnect, client, os.getpid())

    @property
    def client_id(self) -> int:
        """The ``physicsClientId``; -1 once disconnected."""
        return self._client

    def __getattr__(self, name: str):
        # Only reached for names not yet cached in the instance dict.
        if name.startswith("_"):
            raise AttributeError(name)
        attribute = getattr(pb, name)
        if callable(attribute) and not isinstance(attribute, type):
            attribute = functools.partial(attribute, physicsClientId=self._client)
            self.__dict__[name] = attribute
        return attribute

    def disconnect(self) -> None:
        """Disconnect from the server (idempotent)."""
        if self._client >= 0:
            self._client = -1
            # Drop the cached functions bound to the old id.
            for name in [k for k, v in self.__dict__.items() if isinstance(v, functools.partial)]:
                del self.__dict__[name]
            self._finalizer()

    close = disconnect

    def __reduce__(self):
        raise TypeError("a pybullet client cannot be pickled; pickle the env instead")
