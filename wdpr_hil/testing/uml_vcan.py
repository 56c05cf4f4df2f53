"""Run a command inside user-mode-linux (UML) with SocketCAN ``vcan`` interfaces up.

The kernels of our build machines have no CAN support, so ``ip link add ... type
vcan`` fails on the host.  Debian's ``user-mode-linux`` package ships a Linux kernel
as an ordinary program (``linux.uml``) plus its modules (``can.ko``, ``can-raw.ko``,
``can-bcm.ko``, ``can-dev.ko``, ``vcan.ko``) under ``/usr/lib/uml/modules/<version>/``.  Booted with the
host's ``/`` as its root file system (hostfs), the guest sees the host's files, so it
can load those modules, create ``vcan0`` and run the host's own Python with
python-can's ``socketcan`` interface.

``run_in_uml(cmd, cwd=...)`` writes an init script to a fresh temp directory, boots
UML with it, and returns the command's exit code and output (also streamed while it
runs).  The guest powers itself off when the command ends; on timeout the UML process
tree (ours only) is killed.  Install the system packages with ``bash scripts/install.sh``.

CLI::

    python3 -m wdpr_hil.cli.uml_vcan [--timeout S] [--no-fd] -- CMD ARGS...

Quirk handled here: UML 6.1 moves FP registers with a fixed-size XSAVE buffer (2696
bytes in Debian's build: x87/SSE/AVX/AVX-512/PKRU); on hosts whose XSAVE area is larger
(AMX: 11008 bytes) the host kernel rejects the short PTRACE_SETREGSET with EFAULT and
the guest dies at boot ("ptrace set fp regs failed, errno = 14").  A tiny LD_PRELOAD shim
(C source below, compiled once with the system C compiler and cached) widens those
transfers to the full host size and keeps each guest thread's extra state.
"""

from __future__ import annotations

import codecs
import contextlib
import dataclasses
import hashlib
import os
import re
import secrets
import shlex
import shutil
import signal
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path
from typing import Iterable, TextIO

import psutil

from wdpr_hil import defaults

INSTALL_HINT = "install the system packages with: bash scripts/install.sh"
UML_BINARY_CANDIDATES = ("/usr/bin/linux.uml", "/usr/bin/linux")
UML_MODULE_ROOTS = ("/usr/lib/uml/modules", "/usr/lib/uml/modules/lib/modules")
# can-bcm: the broadcast manager, python-can's cyclic sending on socketcan (canopen's
# heartbeat producers use it)
CAN_MODULES = ("can", "can-raw", "can-bcm", "can-dev", "vcan")
REQUIRED_MODULES = ("can", "can-raw", "can-bcm", "vcan")
GUEST_ENV_FLAG = "WDPR_UML_GUEST"
# Paths the guest covers with its own tmpfs/devtmpfs/proc: host files there are invisible.
GUEST_SHADOWED = ("/proc", "/sys", "/dev", "/run")
# Host variables that must not leak into the guest's command.
_ENV_DROP = {"LD_PRELOAD", "PWD", "OLDPWD", "SHLVL", "_"}
_MIN_MEM = 256 << 20
_SIZE_RE = re.compile(r"^\s*(\d+)\s*([kKmMgG]?)\s*$")
_ARPHRD_CAN = 280
_IFF_UP = 0x1


class UmlTimeoutError(TimeoutError):
    """The guest command did not finish within ``timeout_s``; the guest was killed.

    ``result`` holds what was collected so far (``returncode`` -9, partial output);
    ``umid`` is the UML instance id that was on the killed process's command line.
    """

    def __init__(self, message: str, result: "UmlResult", umid: str = ""):
        super().__init__(message)
        self.result = result
        self.umid = umid


@dataclasses.dataclass
class UmlResult:
    """Outcome of one ``run_in_uml`` call.

    returncode: the command's exit status inside the guest (128+N if killed by signal N).
    output: its stdout and stderr, interleaved, decoded as UTF-8.
    boot_s: seconds from launching UML until the command started (after vcan setup).
    wall_s: seconds from launching UML until it had powered off.
    """

    returncode: int
    output: str
    boot_s: float
    wall_s: float


# --------------------------------------------------------------------------- host side


def host_has_vcan(channel: str = "vcan0") -> bool:
    """True if this kernel has an up SocketCAN interface ``channel`` python-can can open."""
    net = Path("/sys/class/net") / channel
    try:
        if int((net / "type").read_text().strip()) != _ARPHRD_CAN:
            return False
        if not int((net / "flags").read_text().strip(), 16) & _IFF_UP:
            return False
    except (OSError, ValueError):
        return False
    try:
        import can

        bus = can.Bus(interface="socketcan", channel=channel)
        bus.shutdown()
    except Exception:  # noqa: BLE001 - any failure means "not usable"
        return False
    return True


def running_inside_uml() -> bool:
    """True when running inside a user-mode-linux guest (ours sets WDPR_UML_GUEST=1)."""
    if os.environ.get(GUEST_ENV_FLAG) == "1":
        return True
    try:
        return "User Mode Linux" in Path("/proc/cpuinfo").read_text(errors="replace")
    except OSError:
        return False


def find_uml_binary() -> str | None:
    """Path of the ``linux.uml`` kernel binary (PATH first, then well-known places)."""
    found = shutil.which("linux.uml")
    if found:
        return found
    for candidate in UML_BINARY_CANDIDATES:
        if os.access(candidate, os.X_OK) and _looks_like_uml(candidate):
            return candidate
    return None


def _looks_like_uml(binary: str) -> bool:
    """True if ``binary --version`` answers like a UML kernel (a bare version number)."""
    return _uml_version(binary) is not None


def _uml_version(binary: str) -> str | None:
    """Kernel release of a UML binary (``linux.uml --version`` prints e.g. ``6.1.176``)."""
    try:
        out = subprocess.run([binary, "--version"], capture_output=True, text=True,
                             timeout=20, stdin=subprocess.DEVNULL).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return None
    first = out.splitlines()[0].strip() if out else ""
    return first if re.fullmatch(r"\d+\.\d+[\w.+~-]*", first) else None


def find_module_dir(version: str | None) -> Path | None:
    """``/usr/lib/uml/modules/<version>`` (the one matching the kernel, else the only one)."""
    for root in map(Path, UML_MODULE_ROOTS):
        if not root.is_dir():
            continue
        if version and (root / version).is_dir():
            return root / version
        versions = sorted(p for p in root.iterdir() if (p / "kernel").is_dir())
        if len(versions) == 1 and version is None:
            return versions[0]
    return None


def _module_name(path: str) -> str:
    """Canonical module name of a .ko path (``can-raw.ko.xz`` -> ``can_raw``)."""
    base = os.path.basename(path)
    base = re.sub(r"\.ko(\.(xz|gz|zst))?$", "", base)
    return base.replace("-", "_")


def _read_modules_dep(module_dir: Path) -> dict[str, tuple[str, list[str]]]:
    """name -> (path, [dependency names]) from modules.dep, else from a file search."""
    table: dict[str, tuple[str, list[str]]] = {}
    dep_file = module_dir / "modules.dep"
    if dep_file.is_file():
        for line in dep_file.read_text().splitlines():
            if ":" not in line:
                continue
            path, deps = line.split(":", 1)
            full = str(module_dir / path.strip())
            table[_module_name(path)] = (full, [_module_name(d) for d in deps.split()])
    if not table:
        for ko in module_dir.rglob("*.ko*"):
            table[_module_name(str(ko))] = (str(ko), [])
    return table


def _builtin_modules(module_dir: Path) -> set[str]:
    """Names of modules compiled into the kernel (modules.builtin)."""
    try:
        return {_module_name(line) for line in (module_dir / "modules.builtin").read_text().split()}
    except OSError:
        return set()


def resolve_module_paths(module_dir: Path, wanted: Iterable[str] = CAN_MODULES) -> list[str]:
    """.ko paths to insmod, dependencies first, for the ``wanted`` modules that exist.

    Raises RuntimeError if one of REQUIRED_MODULES is neither a file nor built in.
    """
    table = _read_modules_dep(module_dir)
    builtin = _builtin_modules(module_dir)
    order: list[str] = []
    seen: set[str] = set()

    def visit(name: str) -> None:
        if name in seen or name in builtin:
            return
        seen.add(name)
        if name not in table:
            return
        for dep in table[name][1]:
            visit(dep)
        order.append(table[name][0])

    for module in wanted:
        name = module.replace("-", "_")
        if name not in table and name not in builtin:
            if module in REQUIRED_MODULES:
                raise RuntimeError(f"UML kernel module {module}.ko not found under "
                                   f"{module_dir}; {INSTALL_HINT}")
            continue
        visit(name)
    return order


def uml_available() -> tuple[bool, str]:
    """(True, "") if UML can boot with vcan here, else (False, what is missing and the fix)."""
    binary = find_uml_binary()
    if binary is None:
        return False, f"linux.uml not found (Debian package user-mode-linux); {INSTALL_HINT}"
    version = _uml_version(binary)
    module_dir = find_module_dir(version)
    if module_dir is None:
        return False, (f"no UML module directory for kernel {version} under "
                       f"{' or '.join(UML_MODULE_ROOTS)}; {INSTALL_HINT}")
    try:
        resolve_module_paths(module_dir)
    except RuntimeError as exc:
        return False, str(exc)
    for tool, package in (("insmod", "kmod"), ("ip", "iproute2")):
        if _which_sbin(tool) is None:
            return False, f"{tool} not found (Debian package {package}); {INSTALL_HINT}"
    if not _shim_possible() and _host_xsave_is_large():
        return False, ("this CPU's XSAVE area is larger than UML 6.1 handles and no C compiler "
                       f"is there to build the ptrace shim (gcc, libc6-dev); {INSTALL_HINT}")
    return True, ""


def _which_sbin(tool: str) -> str | None:
    """Find a tool also in the sbin directories a non-root PATH may lack."""
    path = os.environ.get("PATH", "") + ":/usr/local/sbin:/usr/sbin:/sbin:/usr/bin:/bin"
    return shutil.which(tool, path=path)


def _host_xsave_is_large() -> bool:
    """Guess from /proc/cpuinfo whether the XSAVE area exceeds UML's buffer (AMX state)."""
    try:
        text = Path("/proc/cpuinfo").read_text()
    except OSError:
        return False
    flags = set(re.findall(r"\b(amx_tile|amx_bf16|amx_int8)\b", text))
    return bool(flags)


# ------------------------------------------------------------------- the ptrace xstate shim

_XSTATE_SHIM_C = r"""
/* LD_PRELOAD shim for linux.uml (generated by wdpr_hil.testing.uml_vcan).
 * UML 6.1 moves FP state with PTRACE_{GET,SET}REGSET(NT_X86_XSTATE) and a fixed-size
 * buffer (2696 bytes, up to AVX-512 + PKRU); hosts with a larger XSAVE area (AMX) reject
 * the short SETREGSET with EFAULT.  We do full-size transfers and keep the part beyond
 * the caller's buffer in a side table keyed by the buffer's address (one buffer per UML
 * task), so each guest thread keeps its whole state.  Other requests pass through.
 */
#define _GNU_SOURCE
#include <cpuid.h>
#include <dlfcn.h>
#include <elf.h>
#include <errno.h>
#include <stdarg.h>
#include <stdint.h>
#include <string.h>
#include <sys/mman.h>
#include <sys/ptrace.h>
#include <sys/syscall.h>
#include <sys/uio.h>
#include <unistd.h>

#define BIG_SIZE (1 << 16)
#define SLOTS 4096
#define STRIDE (1 << 15)
#define XSTATE_BV_OFFSET 512

typedef long (*ptrace_fn)(int, pid_t, void *, void *);
static ptrace_fn real_ptrace;
static unsigned char big[BIG_SIZE] __attribute__((aligned(64)));
static size_t host_size;
static uintptr_t keys[SLOTS];
static uint32_t tail_len[SLOTS];
static unsigned char *tails;

__attribute__((constructor)) static void shim_init(void)
{
    real_ptrace = (ptrace_fn)dlsym(RTLD_NEXT, "ptrace");
    void *p = mmap(NULL, (size_t)SLOTS * STRIDE, PROT_READ | PROT_WRITE,
                   MAP_PRIVATE | MAP_ANONYMOUS | MAP_NORESERVE, -1, 0);
    tails = (p == MAP_FAILED) ? NULL : p;
}

static long raw_ptrace(long req, pid_t pid, void *addr, void *data)
{
    return syscall(SYS_ptrace, req, pid, addr, data);
}

static int slot_for(const void *key, int create)
{
    uintptr_t k = (uintptr_t)key;
    unsigned h = (unsigned)((k >> 6) * 2654435761u) & (SLOTS - 1);
    for (int i = 0; i < SLOTS; i++, h = (h + 1) & (SLOTS - 1)) {
        if (keys[h] == k)
            return (int)h;
        if (keys[h] == 0) {
            if (!create)
                return -1;
            keys[h] = k;
            return (int)h;
        }
    }
    return -1;
}

static long get_full(pid_t pid)
{
    struct iovec b = { big, BIG_SIZE };
    long r = raw_ptrace(PTRACE_GETREGSET, pid, (void *)NT_X86_XSTATE, &b);
    if (r == 0)
        host_size = b.iov_len;
    return r;
}

static long xstate_get(pid_t pid, struct iovec *iov)
{
    long r = get_full(pid);
    if (r != 0)
        return r;
    size_t n = iov->iov_len < host_size ? iov->iov_len : host_size;
    memcpy(iov->iov_base, big, n);
    iov->iov_len = n;
    size_t rest = host_size - n;
    if (rest > 0 && tails && rest <= STRIDE) {
        int s = slot_for(iov->iov_base, 1);
        if (s >= 0) {
            memcpy(tails + (size_t)s * STRIDE, big + n, rest);
            tail_len[s] = (uint32_t)rest;
        }
    }
    return 0;
}

/* Clear XSTATE_BV bits of components that do not fit in the first n bytes (-> init state). */
static void keep_fitting_features(unsigned char *buf, size_t n)
{
    uint64_t bv;
    memcpy(&bv, buf + XSTATE_BV_OFFSET, sizeof bv);
    for (unsigned i = 2; i < 64; i++) {
        if (!(bv & (1ull << i)))
            continue;
        unsigned a, b, c, d;
        __cpuid_count(0xd, i, a, b, c, d);
        if ((size_t)b + a > n)
            bv &= ~(1ull << i);
    }
    memcpy(buf + XSTATE_BV_OFFSET, &bv, sizeof bv);
}

static long xstate_set(pid_t pid, struct iovec *iov)
{
    if (host_size == 0 && get_full(pid) != 0)
        return -1;
    size_t n = iov->iov_len;
    if (n >= host_size || host_size > BIG_SIZE || n < XSTATE_BV_OFFSET + 8)
        return raw_ptrace(PTRACE_SETREGSET, pid, (void *)NT_X86_XSTATE, iov);
    size_t rest = host_size - n;
    memcpy(big, iov->iov_base, n);
    int s = tails ? slot_for(iov->iov_base, 0) : -1;
    if (s >= 0 && tail_len[s] == rest) {
        memcpy(big + n, tails + (size_t)s * STRIDE, rest);
    } else {
        memset(big + n, 0, rest);
        keep_fitting_features(big, n);
    }
    struct iovec b = { big, host_size };
    return raw_ptrace(PTRACE_SETREGSET, pid, (void *)NT_X86_XSTATE, &b);
}

long ptrace(enum __ptrace_request request, ...)
{
    va_list ap;
    va_start(ap, request);
    pid_t pid = va_arg(ap, pid_t);
    void *addr = va_arg(ap, void *);
    void *data = va_arg(ap, void *);
    va_end(ap);
    if ((uintptr_t)addr == NT_X86_XSTATE && data != NULL) {
        struct iovec *iov = data;
        if (request == PTRACE_GETREGSET && iov->iov_len < BIG_SIZE)
            return xstate_get(pid, iov);
        if (request == PTRACE_SETREGSET)
            return xstate_set(pid, iov);
    }
    if (!real_ptrace) {
        errno = ENOSYS;
        return -1;
    }
    return real_ptrace((int)request, pid, addr, data);
}
"""

_shim_lock = threading.Lock()


def _shim_cache_dir() -> Path:
    """Per-user cache folder for the compiled shim."""
    return defaults.cache_dir()


def _shim_name() -> str:
    """File name of the compiled shim (changes with its source)."""
    digest = hashlib.sha256(_XSTATE_SHIM_C.encode()).hexdigest()[:16]
    return f"uml-xstate-shim-{digest}.so"


def _shim_disabled() -> bool:
    """WDPR_UML_NO_SHIM=1 boots UML without the shim (for hosts where it is not wanted)."""
    return os.environ.get("WDPR_UML_NO_SHIM") == "1"


def _compiler() -> str | None:
    """The system C compiler, if any."""
    return shutil.which("cc") or shutil.which("gcc")


def _shim_possible() -> bool:
    """True if the shim is cached already or a C compiler can build it."""
    if _shim_disabled():
        return False
    return (_shim_cache_dir() / _shim_name()).is_file() or _compiler() is not None


def _xstate_shim_path(fallback_dir: Path | None = None) -> Path | None:
    """Path of the compiled xstate shim, compiling it first if needed (None if impossible).

    It is cached in ~/.cache/wdpr-hil (or $XDG_CACHE_HOME), else built in ``fallback_dir``.
    """
    if _shim_disabled() or sys.platform != "linux":
        return None
    name = _shim_name()
    dirs = [_shim_cache_dir()] + ([fallback_dir] if fallback_dir else [])
    for folder in dirs:
        if (folder / name).is_file():
            return folder / name
    compiler = _compiler()
    if compiler is None:
        return None
    with _shim_lock:
        for folder in dirs:
            try:
                return _compile_shim(compiler, folder, name)
            except OSError:
                continue
    return None


def _compile_shim(compiler: str, folder: Path, name: str) -> Path:
    """Compile the shim into folder/name atomically; OSError if that fails."""
    target = folder / name
    if target.is_file():
        return target
    folder.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(dir=folder, prefix=".shim-build-") as build:
        src = Path(build) / "shim.c"
        src.write_text(_XSTATE_SHIM_C)
        out = Path(build) / name
        proc = subprocess.run([compiler, "-O2", "-shared", "-fPIC", "-o", str(out), str(src), "-ldl"],
                              capture_output=True, text=True, stdin=subprocess.DEVNULL)
        if proc.returncode != 0:
            raise OSError(f"compiling the UML xstate shim failed: {proc.stderr.strip()}")
        os.replace(out, target)
    return target


# ------------------------------------------------------------------------ guest set-up


def _parse_size(text: str) -> int:
    """Bytes of a UML size like ``2G``, ``512M``."""
    match = _SIZE_RE.match(str(text))
    if not match:
        raise ValueError(f"bad memory size {text!r} (use e.g. 2G or 512M)")
    scale = {"": 1, "k": 1 << 10, "m": 1 << 20, "g": 1 << 30}[match.group(2).lower()]
    return int(match.group(1)) * scale


def _free_bytes(path: str) -> int:
    """Free bytes on the file system holding ``path`` (0 if unknown)."""
    try:
        st = os.statvfs(path)
    except OSError:
        return 0
    return st.f_bavail * st.f_frsize


def _mount_options(path: str) -> tuple[str, set[str]] | None:
    """(fstype, options) of the mount that holds ``path``, from /proc/mounts."""
    best: tuple[str, str, set[str]] | None = None
    try:
        lines = Path("/proc/mounts").read_text().splitlines()
    except OSError:
        return None
    real = os.path.realpath(path)
    for line in lines:
        parts = line.split()
        if len(parts) < 4:
            continue
        point = parts[1].replace("\\040", " ")
        if real == point or real.startswith(point.rstrip("/") + "/"):
            if best is None or len(point) >= len(best[0]):
                best = (point, parts[2], set(parts[3].split(",")))
    return (best[1], best[2]) if best else None


def choose_memory_dir(mem_bytes: int, disk_dir: Path) -> tuple[str, int]:
    """(folder for UML's memory file, memory size to boot with).

    UML keeps guest RAM in a sparse, unlinked file in $TMPDIR.  Prefer /dev/shm (tmpfs,
    fast) when it is exec-mountable and has room for all of ``mem_bytes``; else the disk
    folder ``disk_dir``.  If neither has room, shrink the memory to fit (at least 256 MiB).
    """
    shm = "/dev/shm"
    info = _mount_options(shm) if os.path.isdir(shm) else None
    if info and info[0] == "tmpfs" and "noexec" not in info[1]:
        if _free_bytes(shm) >= mem_bytes + (256 << 20):
            return shm, mem_bytes
    disk_free = _free_bytes(str(disk_dir))
    if disk_free >= mem_bytes + (256 << 20):
        return str(disk_dir), mem_bytes
    fitted = max(_MIN_MEM, int(disk_free * 0.8) >> 20 << 20)
    return str(disk_dir), min(mem_bytes, fitted)


def _guest_visible(path: Path) -> bool:
    """False for host paths the guest hides under its own /proc, /sys, /dev, /run."""
    real = os.path.realpath(path)
    return not any(real == p or real.startswith(p + "/") for p in GUEST_SHADOWED)


def _make_run_dir() -> Path:
    """A fresh host temp folder that the guest also sees through hostfs."""
    base = Path(tempfile.gettempdir())
    if not _guest_visible(base) or re.search(r"\s", str(base)):
        base = Path("/var/tmp")  # the kernel command line cannot hold spaces
    return Path(tempfile.mkdtemp(prefix="wdpr-uml-", dir=base))


def guest_environment(env: dict[str, str] | None) -> dict[str, str]:
    """Environment of the guest command: the host's, plus ``env``, plus the guest flag.

    The host Python's folder goes first on PATH so ``python3`` is the same interpreter
    (with the same site-packages) as the caller's; sbin folders are appended for ip etc.
    """
    merged = {k: v for k, v in os.environ.items() if k not in _ENV_DROP}
    py_dir = os.path.dirname(os.path.realpath(sys.executable)) if sys.executable else ""
    path = [p for p in merged.get("PATH", "").split(":") if p]
    if py_dir:
        path = [py_dir] + [p for p in path if p != py_dir]
    for extra in ("/usr/local/sbin", "/usr/local/bin", "/usr/sbin", "/usr/bin", "/sbin", "/bin"):
        if extra not in path:
            path.append(extra)
    merged["PATH"] = ":".join(path)
    merged.setdefault("HOME", os.path.expanduser("~"))
    merged.setdefault("LANG", "C.UTF-8")
    merged["PYTHONUNBUFFERED"] = "1"
    if env:
        merged.update(env)
    merged[GUEST_ENV_FLAG] = "1"
    return merged


def build_init_script(run_dir: Path, command: list[str], cwd: Path, env: dict[str, str],
                      modules: list[str], channels: Iterable[str], fd_mtu: bool) -> str:
    """Text of the guest's /sbin/init replacement (a POSIX sh script).

    It mounts proc, sys, devtmpfs, tmpfs on /dev/shm and /run, brings up ``lo``, loads
    the CAN modules (``modules``, dependencies first), creates and raises each vcan
    channel (mtu 72 for CAN FD, else 16), marks the start time, runs ``command`` in
    ``cwd`` with exactly ``env`` and its output in ``output``, stores its exit code in
    ``rc``, and powers the guest off (sysrq 'o'; poweroff -f / halt -f as fallbacks).
    Set-up errors are written to ``setup_failed`` and also power off.
    """
    q = shlex.quote
    d = q(str(run_dir))
    lines = [
        "#!/bin/sh",
        "# generated by wdpr_hil.testing.uml_vcan: init of a user-mode-linux guest",
        f"D={d}",
        'exec >"$D/init.log" 2>&1 </dev/null',
        "export PATH=/usr/local/sbin:/usr/local/bin:/usr/sbin:/usr/bin:/sbin:/bin",
        'fail() { echo "$*" >"$D/setup_failed"; off; }',
        "off() {",
        "  sync",
        "  echo o >/proc/sysrq-trigger 2>/dev/null; sleep 2",
        "  poweroff -f 2>/dev/null; halt -f 2>/dev/null; sleep 5",
        "}",
        "mount -t proc proc /proc || fail 'mount /proc failed'",
        "mount -t sysfs sysfs /sys || fail 'mount /sys failed'",
        "[ -e /dev/null ] || mount -t devtmpfs devtmpfs /dev || fail 'mount /dev failed'",
        "mkdir -p /dev/shm /dev/pts",
        "mount -t tmpfs -o mode=1777 tmpfs /dev/shm || fail 'mount /dev/shm failed'",
        "mount -t devpts -o mode=620,ptmxmode=666 devpts /dev/pts || true",
        "mount -t tmpfs -o mode=755 tmpfs /run || fail 'mount /run failed'",
        "ip link set lo up || fail 'ip link set lo up failed'",
    ]
    for ko in modules:
        name = _module_name(ko)
        lines.append(f"insmod {q(ko)} || grep -q '^{name} ' /proc/modules "
                     f"|| fail {q('insmod ' + ko + ' failed')}")
    for ch in channels:
        c = q(ch)
        lines.append(f"ip link add dev {c} type vcan || fail {q('ip link add ' + ch + ' failed')}")
        mtu = 72 if fd_mtu else 16  # vcan's own default is 72 on recent kernels
        lines.append(f"ip link set {c} mtu {mtu} || fail {q(f'mtu {mtu} on {ch} failed')}")
        lines.append(f"ip link set {c} up || fail {q('ip link set ' + ch + ' up failed')}")
    env_args = " ".join(q(f"{k}={v}") for k, v in sorted(env.items()))
    cmd = " ".join(q(part) for part in command)
    lines += [
        f"cd {q(str(cwd))} || fail {q('cd ' + str(cwd) + ' failed')}",
        'date +%s.%N >"$D/started"',
        f'env -i {env_args} {cmd} >"$D/output" 2>&1 </dev/null',
        'echo $? >"$D/rc.tmp" && mv "$D/rc.tmp" "$D/rc"',
        "off",
        "",
    ]
    return "\n".join(lines)


def uml_command_line(binary: str, run_dir: Path, mem_bytes: int, umid: str) -> list[str]:
    """argv of linux.uml: hostfs root, our init, kernel log only to UML's stdout.

    ``quiet`` keeps warnings and panics; with ``con0=null,fd:1`` they land in boot.log
    (UML's stdout) and nothing reads or changes the host's terminal.
    """
    return [
        binary,
        f"mem={mem_bytes >> 20}M",
        "rootfstype=hostfs", "rw",
        f"init={run_dir / 'init'}",
        "quiet",
        # console 0 writes to UML's stdout (boot.log), reads nothing; no other consoles
        "con=null", "con0=null,fd:1", "ssl=null",
        f"uml_dir={run_dir}", f"umid={umid}",
    ]


# ------------------------------------------------------------------------ running it


class _OutputFollower(threading.Thread):
    """Copies new bytes of the guest's output file to ``stream`` while the guest runs."""

    def __init__(self, path: Path, stream: TextIO | None, poll_s: float = 0.05):
        super().__init__(daemon=True)
        self.path, self.stream, self.poll_s = path, stream, poll_s
        self._done = threading.Event()
        self._decoder = codecs.getincrementaldecoder("utf-8")(errors="replace")
        self._offset = 0

    def run(self) -> None:
        while not self._done.is_set():
            self._pump()
            self._done.wait(self.poll_s)
        self._pump(final=True)

    def _pump(self, final: bool = False) -> None:
        try:
            with open(self.path, "rb") as fh:
                fh.seek(self._offset)
                data = fh.read()
        except FileNotFoundError:
            data = b""
        self._offset += len(data)
        text = self._decoder.decode(data, final=final)
        if text and self.stream is not None:
            try:
                self.stream.write(text)
                self.stream.flush()
            except (OSError, ValueError):
                self.stream = None

    def finish(self) -> None:
        self._done.set()
        self.join(timeout=10)


def _descendants(pid: int) -> list[psutil.Process]:
    """All live descendants of ``pid`` (psutil; empty if ``pid`` is gone).

    psutil's Process objects remember each process's start time, so a later signal
    never reaches another process that reused the pid.
    """
    try:
        return psutil.Process(pid).children(recursive=True)
    except psutil.NoSuchProcess:
        return []


def _kill_tree(proc: subprocess.Popen) -> None:
    """SIGKILL our UML process, its process group and every descendant of it.

    Only processes this runner started are signalled: ``proc`` (by its Popen), its
    descendants (by pid, through psutil) and the session's process group (``proc`` was
    started with ``start_new_session``, so the group is ours alone).
    """
    victims = _descendants(proc.pid)
    with contextlib.suppress(ProcessLookupError):
        os.kill(proc.pid, signal.SIGKILL)
    for child in victims:
        with contextlib.suppress(psutil.NoSuchProcess):
            child.kill()
    try:
        os.killpg(proc.pid, signal.SIGKILL)  # the group we created with start_new_session
    except (ProcessLookupError, PermissionError):
        pass
    try:
        proc.wait(timeout=10)
    except subprocess.TimeoutExpired:
        pass
    _wait_gone(victims)


def _wait_gone(processes: list[psutil.Process], timeout_s: float = 10.0) -> None:
    """Wait until each process has exited (gone or a zombie); SIGKILL is asynchronous.

    A zombie counts as gone: it holds nothing, and its reaper (the nearest subreaper or
    init, not this process) may take its time.  ``psutil.wait_procs`` would wait for
    the reaping too, hence this loop over ``Process.status()``.
    """
    deadline = time.monotonic() + timeout_s
    for process in processes:
        while time.monotonic() < deadline:
            try:
                if process.status() in (psutil.STATUS_ZOMBIE, psutil.STATUS_DEAD):
                    break
            except psutil.NoSuchProcess:
                break
            time.sleep(0.02)


def _read(path: Path) -> str:
    """Text of a file, '' if missing."""
    try:
        return path.read_text(errors="replace")
    except OSError:
        return ""


_STACK_LINE = re.compile(r"^\s*(\[<[0-9a-f]+>\]|([0-9a-f]{8,}\s*)+$|Stack:|Call Trace:)")


def _tail(text: str, lines: int = 25) -> str:
    """Last lines of a log without kernel stack dumps, indented for an error message."""
    kept = [line for line in text.strip().splitlines() if not _STACK_LINE.match(line)]
    return "\n".join("    " + line for line in kept[-lines:])


def _boot_failure(run_dir: Path, exit_code: int | None) -> RuntimeError:
    """A RuntimeError saying why the guest never started the command."""
    boot_log, init_log = _read(run_dir / "boot.log"), _read(run_dir / "init.log")
    setup = _read(run_dir / "setup_failed").strip()
    if setup:
        head = f"UML guest set-up failed: {setup}"
    elif "ptrace set fp regs failed" in boot_log:
        head = ("UML could not boot: the host's XSAVE area is larger than UML 6.1 supports "
                "and the ptrace shim was not used (needs a C compiler: gcc, libc6-dev)")
    else:
        head = f"UML did not boot (linux.uml exit code {exit_code})"
    parts = [f"{head}; {INSTALL_HINT}"]
    if init_log.strip():
        parts.append("guest init log:\n" + _tail(init_log))
    if boot_log.strip():
        parts.append("kernel log:\n" + _tail(boot_log))
    return RuntimeError("\n".join(parts))


def _boot_seconds(run_dir: Path, t0_epoch: float, wall_s: float) -> float:
    """Seconds from launch to the command's start, from the guest's 'started' stamp.

    UML's clock starts from the host's real-time clock, so the stamp is comparable.
    """
    try:
        stamp = float(_read(run_dir / "started").strip())
    except ValueError:
        return wall_s
    return min(max(stamp - t0_epoch, 0.0), wall_s)


def run_in_uml(command: list[str], *, cwd: str | Path, env: dict[str, str] | None = None,
               timeout_s: float = 900, channels=("vcan0",), fd_mtu=True, mem="2G",
               stream=None) -> UmlResult:
    """Boot UML with ``channels`` up as vcan interfaces, run ``command`` in ``cwd``.

    env: extra variables on top of the host's environment (see ``guest_environment``).
    fd_mtu: mtu 72 (CAN FD) on each channel, else 16 (classic only).  mem: guest RAM (UML size syntax).
    stream: a text stream (e.g. sys.stdout) that gets the output while it runs.
    Returns a UmlResult.  Raises UmlTimeoutError after ``timeout_s`` (the guest is
    killed first) and RuntimeError if UML is missing or cannot boot.
    """
    if isinstance(command, (str, bytes)) or not command:
        raise ValueError("command must be a non-empty list of arguments")
    ok, why = uml_available()
    if not ok:
        raise RuntimeError(f"user-mode-linux is not usable: {why}")
    cwd = Path(cwd).resolve()
    if not cwd.is_dir() or not _guest_visible(cwd):
        raise ValueError(f"cwd {cwd} is not a folder the UML guest can see")
    binary = find_uml_binary()
    module_dir = find_module_dir(_uml_version(binary))
    modules = resolve_module_paths(module_dir)
    run_dir = _make_run_dir()
    try:
        return _boot_and_run(binary, run_dir, [str(c) for c in command], cwd,
                             guest_environment(env), modules, tuple(channels), fd_mtu,
                             _parse_size(mem), timeout_s, stream)
    finally:
        shutil.rmtree(run_dir, ignore_errors=True)


def _boot_and_run(binary: str, run_dir: Path, command: list[str], cwd: Path,
                  env: dict[str, str], modules: list[str], channels: tuple[str, ...],
                  fd_mtu: bool, mem_bytes: int, timeout_s: float, stream) -> UmlResult:
    """Write the init script, launch UML, follow its output, and collect the result."""
    init = run_dir / "init"
    init.write_text(build_init_script(run_dir, command, cwd, env, modules, channels, fd_mtu))
    init.chmod(0o755)
    mem_dir, mem_bytes = choose_memory_dir(mem_bytes, run_dir)
    host_env = {k: v for k, v in os.environ.items() if k != "LD_PRELOAD"}
    host_env.update(TMPDIR=mem_dir, TMP=mem_dir, TEMP=mem_dir)
    shim = _xstate_shim_path(fallback_dir=run_dir)
    if shim is not None:
        host_env["LD_PRELOAD"] = str(shim)
    umid = "wdpr-" + secrets.token_hex(6)
    argv = uml_command_line(binary, run_dir, mem_bytes, umid)
    follower = _OutputFollower(run_dir / "output", stream)
    t0_epoch, t0 = time.time(), time.monotonic()
    with open(run_dir / "boot.log", "wb") as boot_log:
        proc = subprocess.Popen(argv, stdin=subprocess.DEVNULL, stdout=boot_log,
                                stderr=subprocess.STDOUT, env=host_env, cwd=str(run_dir),
                                start_new_session=True)
    follower.start()
    timed_out = False
    try:
        proc.wait(timeout=timeout_s)
    except subprocess.TimeoutExpired:
        timed_out = True
    finally:
        if proc.poll() is None or timed_out:
            _kill_tree(proc)
        else:
            _reap_leftovers(proc)
        follower.finish()
    wall_s = time.monotonic() - t0
    output = _read(run_dir / "output")
    boot_s = _boot_seconds(run_dir, t0_epoch, wall_s)
    if timed_out:
        result = UmlResult(-signal.SIGKILL, output, boot_s, wall_s)
        started = (run_dir / "started").exists()
        raise UmlTimeoutError(
            f"command {shlex.join(command)} timed out after {timeout_s:g} s in UML "
            f"({'it had started' if started else 'the guest had not finished booting'}); "
            f"the guest was killed", result, umid)
    rc_text = _read(run_dir / "rc").strip()
    if not rc_text.isdigit():
        raise _boot_failure(run_dir, proc.returncode)
    return UmlResult(int(rc_text), output, boot_s, wall_s)


def _reap_leftovers(proc: subprocess.Popen) -> None:
    """After a clean power-off, kill any host helper UML left in our session."""
    try:
        os.killpg(proc.pid, signal.SIGKILL)
    except (ProcessLookupError, PermissionError):
        pass
