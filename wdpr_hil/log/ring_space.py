"""Room for a shared ring's file: chosen from what the host has, reserved before the run.

A ring (:class:`wdpr_hil.log.shared_ring.SharedRing`) is a file both processes map.  A
file on tmpfs (``/dev/shm``) is sparse: one created larger than the folder's free space
maps fine and the process dies of SIGBUS only later, when the ring first writes a page
that tmpfs cannot give (measured: a 100-s pitch test with its 64 MiB ring on Docker's
64 MB ``/dev/shm`` died at 58.6 s and wrote no summary).  So :func:`reserve_ring_file`
asks each candidate folder how much room it has (``os.statvfs``) and reserves the whole
file at once (``os.posix_fallocate``, which fails cleanly with ENOSPC instead).

Where it goes, in order:

1. the memory file system :data:`SHM_FOLDER`, the whole ring;
2. the temp folder (``tempfile.gettempdir()``, which honours ``TMPDIR``), the whole
   ring: a mapped file on disk is as fast to fill (its pages live in the page cache);
3. a smaller ring, of at least ``min_capacity`` bytes, in the roomier of the two,
   using at most half of its free space: the producer then waits for its consumer
   whenever the ring is full (back-pressure; :meth:`SharedRing.put` waits);
4. else :class:`wdpr_hil.errors.HostResourceError`, naming each folder and its room,
   before the run starts.

Whenever the ring is not where or as large as asked, :class:`RingFile` carries a
``note`` that names ``/dev/shm``, its free space, what was needed and what was done
instead; the caller shows it to the user.
"""

import dataclasses
import errno
import os
import tempfile

from wdpr_hil.errors import HostResourceError

# The memory file system a ring prefers (a module attribute: tests point it elsewhere).
SHM_FOLDER = "/dev/shm"
# Share of a folder's free space a smaller ring may take (the rest stays for others:
# the other process's ring, semaphores, other programs).
SMALLER_RING_SHARE = 0.5
# The reservation's granularity, bytes (tmpfs and most disks allocate in pages).
_PAGE = os.sysconf("SC_PAGE_SIZE") if hasattr(os, "sysconf") else 4096
# Errors of a folder that cannot hold the file (full, read-only, gone, refused).
_NO_ROOM = (errno.ENOSPC, errno.EDQUOT, errno.EFBIG, errno.ENOMEM, errno.EROFS,
            errno.ENOENT, errno.EACCES, errno.EPERM)


@dataclasses.dataclass
class RingFile:
    """A reserved ring file.

    Attributes
    ----------
    path : str
        The file, ``size`` bytes, its pages reserved.
    capacity : int
        Bytes of ring data it holds (``size`` minus the ring's header).
    note : str or None
        What differs from what was asked (another folder, a smaller ring), for the
        user; None when the whole ring is in :data:`SHM_FOLDER`.
    """

    path: str
    capacity: int
    note: str | None = None


def mib(n_bytes):
    """``n_bytes`` as text in MiB, e.g. ``"64.0 MiB"`` (GiB from 10 GiB on)."""
    if n_bytes >= 10 << 30:
        return f"{n_bytes / (1 << 30):.1f} GiB"
    return f"{n_bytes / (1 << 20):.1f} MiB"


def folder_space(folder):
    """(free, total) bytes of the file system holding ``folder`` (``os.statvfs``; what
    an unprivileged process may use); None when the folder does not exist."""
    try:
        st = os.statvfs(folder)
    except OSError:
        return None
    return st.f_bavail * st.f_frsize, st.f_blocks * st.f_frsize


def _describe(folder, space):
    if space is None:
        return f"{folder} is missing"
    free, total = space
    return f"{folder} has {mib(free)} free of {mib(total)}"


def _candidate_folders():
    """[(folder, space)]: the memory file system, then the temp folder unless it is the
    same folder (on one file system both say the same room: the second try is cheap)."""
    shm, temp = SHM_FOLDER, tempfile.gettempdir()
    folders = [(shm, folder_space(shm) if os.path.isdir(shm) else None)]
    if os.path.realpath(temp) != os.path.realpath(shm):
        folders.append((temp, folder_space(temp)))
    return folders


def _try_reserve(folder, size):
    """The path of a new file of ``size`` bytes in ``folder``, every page reserved, or
    None when the folder has no room for it."""
    try:
        fd, path = tempfile.mkstemp(prefix="wdpr-hil-ring-", dir=folder)
    except OSError as err:
        if err.errno in _NO_ROOM:
            return None
        raise
    try:
        os.posix_fallocate(fd, 0, size)
    except OSError as err:
        os.close(fd)
        os.remove(path)
        if err.errno in _NO_ROOM:
            return None
        raise
    os.close(fd)
    return path


def reserve_ring_file(capacity, min_capacity, header_bytes, what):
    """Create and reserve the file of a ring of ``capacity`` bytes (see the module
    docstring for where it goes).

    Parameters
    ----------
    capacity : int
        Ring data wanted, bytes.
    min_capacity : int
        The smallest ring that still works (it must hold the largest message), bytes.
    header_bytes : int
        Bytes of the file before the ring data.
    what : str
        What the ring is for, in messages, e.g. ``"the run log's ring"``.

    Returns
    -------
    RingFile

    Raises
    ------
    HostResourceError
        No folder has room even for ``min_capacity``; the message names each folder,
        its free space and what was needed.
    """
    min_capacity = min(min_capacity, capacity)
    folders = _candidate_folders()
    shm_text = _describe(*folders[0])
    need = f"{what} needs {mib(capacity)}"
    for k, (folder, space) in enumerate(folders):
        if space is None or space[0] < header_bytes + capacity:
            continue
        path = _try_reserve(folder, header_bytes + capacity)
        if path is not None:
            note = None if k == 0 else (f"{shm_text}; {need}: it is a file in {folder} "
                                        f"instead ({mib(space[0])} free there)")
            return RingFile(path, capacity, note)
    # a smaller ring with back-pressure, in the folder with the most room
    roomy = sorted((f for f in folders if f[1] is not None), key=lambda f: -f[1][0])
    for folder, (free, _) in roomy:
        smaller = int(SMALLER_RING_SHARE * free) // _PAGE * _PAGE - header_bytes
        if smaller < min_capacity:
            continue
        smaller = min(smaller, capacity)
        path = _try_reserve(folder, header_bytes + smaller)
        if path is not None:
            others = "; ".join(_describe(*f) for f in folders[1:])
            return RingFile(path, smaller, (
                f"{shm_text}" + (f" and {others}" if others else "") + f"; {need}: a "
                f"ring of {mib(smaller)} in {folder} instead (the loop waits for the log "
                "writer whenever that ring is full)"))
    rooms = "; ".join(_describe(*f) for f in folders)
    raise HostResourceError(
        f"no room for {what}: it needs {mib(capacity)} (at least {mib(min_capacity)}) "
        f"of a memory file system or the temp folder, and {rooms}; give the machine or "
        f"container a larger {SHM_FOLDER} (Docker: --shm-size=256m) or point TMPDIR at a "
        "folder with room")
