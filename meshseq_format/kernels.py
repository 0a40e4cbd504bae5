"""Numba kernels: compiled on first use, cached in a per-user directory.

Every kernel of the format is declared with this module's ``njit`` (same arguments as
``numba.njit``).  Until the first kernel is called, numba is not imported at all, so
``import meshseq_format`` (and ``meshseq --help`` or ``meshseq info``) does not pay
for it.  The first call imports numba and turns every kernel declared so far into a
numba dispatcher, also where modules hold them as globals (kernels call kernels).

The compiled code is cached (``cache=True``) under ``cache_dir()``: ``$NUMBA_CACHE_DIR``
if set, else ``meshseq/numba/<package version>-<digest>`` in the per-user cache directory
(``$XDG_CACHE_HOME``, ``~/.cache``, ``~/Library/Caches`` or ``%LOCALAPPDATA%``), never
beside the installed sources: a ``__pycache__`` left in ``site-packages/meshseq_format``
by numba is not in pip's record of the package, outlives ``pip uninstall`` and turns the
folder into a namespace package that shadows a later editable install.  numba itself
falls back to that ``__pycache__`` when the cache directory cannot be written, so then
the kernels are cached in a private temporary directory for the run instead.  numba
keeps each source folder's entries apart, so installs in several environments do not
mix; the caches of every version stay until ``clear_cache()`` (``meshseq cache
--clear``) removes them.

numba invalidates a kernel's cache entry when the kernel's own file changes, not when a
kernel it calls or inlines from another module does.  The modules whose kernels others
use (``SHARED_KERNEL_MODULES``; ``tests/test_kernels.py`` checks the list) are therefore
part of the folder's name, as a digest of their sources: edit one in a checkout and the
next run compiles afresh instead of running the old machine code.
"""

from __future__ import annotations

import atexit
import hashlib
import os
import shutil
import sys
import tempfile
from collections.abc import Callable
from pathlib import Path

from . import __version__

__all__ = ["njit", "cache_root", "cache_dir", "is_cached", "clear_cache", "on_compile"]

#: The modules whose kernels are called or inlined by kernels of other modules.
SHARED_KERNEL_MODULES = ("connectivity", "quantize", "rangecoder")

_KERNELS: list[_Kernel] = []
_compile_listeners: list[Callable[[], None]] = []
_numba_njit: Callable | None = None


def cache_root() -> Path:
    """The per-user folder of meshseq's kernel caches, one sub-folder per package version
    (and content of the shared kernels)."""
    if os.environ.get("XDG_CACHE_HOME"):
        base = Path(os.environ["XDG_CACHE_HOME"])
    elif sys.platform == "win32" and os.environ.get("LOCALAPPDATA"):
        base = Path(os.environ["LOCALAPPDATA"])
    elif sys.platform == "darwin":
        base = Path.home() / "Library" / "Caches"
    else:
        base = Path.home() / ".cache"
    return base / "meshseq" / "numba"


def cache_dir() -> Path:
    """Where this version's compiled kernels are cached (``$NUMBA_CACHE_DIR`` if set)."""
    if os.environ.get("NUMBA_CACHE_DIR"):
        return Path(os.environ["NUMBA_CACHE_DIR"])
    return cache_root() / f"{__version__}-{_shared_kernels_digest()}"


def _shared_kernels_digest() -> str:
    """12 hex digits of SHA-256 over the sources of ``SHARED_KERNEL_MODULES`` ("nosource"
    where they are not files to read)."""
    digest = hashlib.sha256()
    try:
        for name in SHARED_KERNEL_MODULES:
            digest.update((Path(__file__).parent / f"{name}.py").read_bytes())
    except OSError:
        return "nosource"
    return digest.hexdigest()[:12]


def is_cached() -> bool:
    """Whether ``cache_dir()`` holds compiled kernels (after an install or an upgrade it
    holds none: the first run compiles them)."""
    try:
        return next(cache_dir().rglob("*.nbi"), None) is not None
    except OSError:
        return False


def clear_cache() -> int:
    """Remove ``cache_root()`` (the caches of every version); the bytes freed.  A
    ``$NUMBA_CACHE_DIR`` chosen by the user is not touched."""
    root = cache_root()
    if not root.is_dir():
        return 0
    freed = sum(p.stat().st_size for p in root.rglob("*") if p.is_file() and not p.is_symlink())
    shutil.rmtree(root)
    return freed


def _writable_cache_dir() -> Path:
    """``cache_dir()`` if it can be created and written, else a private temporary
    directory removed at exit (numba's own fallback is the ``__pycache__`` beside the
    sources)."""
    path = cache_dir()
    try:
        path.mkdir(parents=True, exist_ok=True)
        tempfile.TemporaryFile(dir=path).close()
        return path
    except OSError:
        private = tempfile.mkdtemp(prefix="meshseq-numba-")
        atexit.register(shutil.rmtree, private, ignore_errors=True)
        return Path(private)


def on_compile(callback: Callable[[], None]) -> None:
    """Call ``callback()`` when numba starts compiling a kernel (a cache miss: the first
    run after an install or a change), so that a command can say why it is slow."""
    if callback not in _compile_listeners:
        _compile_listeners.append(callback)


class _Kernel:
    """A kernel not compiled yet: forwards calls and attributes to its dispatcher."""

    def __init__(self, func: Callable, options: dict) -> None:
        self.py_func = func
        self.options = options
        self.dispatcher = None
        self.__name__, self.__qualname__ = func.__name__, func.__qualname__
        self.__module__, self.__doc__ = func.__module__, func.__doc__

    def __call__(self, *args, **kwargs):
        return _materialise(self)(*args, **kwargs)

    def __getattr__(self, name: str):
        return getattr(_materialise(self), name)


def njit(*args, **options):
    """``numba.njit``, deferred until a kernel is first called."""
    if args and callable(args[0]):
        return njit(**options)(args[0])

    def decorate(func: Callable):
        if _numba_njit is not None:
            return _numba_njit(**options)(func)
        kernel = _Kernel(func, options)
        _KERNELS.append(kernel)
        return kernel

    return decorate


def _materialise(kernel: _Kernel):
    if kernel.dispatcher is None:
        _import_numba()
        for pending in _KERNELS:
            pending.dispatcher = _numba_njit(**pending.options)(pending.py_func)
        # numba resolves the kernels a kernel calls from its module's globals
        for module_name, module in list(sys.modules.items()):
            if module_name.partition(".")[0] != __package__:
                continue
            names = vars(module)
            for name, value in list(names.items()):
                if isinstance(value, _Kernel) and value.dispatcher is not None:
                    names[name] = value.dispatcher
    return kernel.dispatcher


def _import_numba() -> None:
    global _numba_njit
    if _numba_njit is not None:
        return
    already = "numba" in sys.modules
    os.environ["NUMBA_CACHE_DIR"] = str(_writable_cache_dir())
    import numba
    from numba.core import config, event

    if already:            # numba read its settings when it was imported; read them again
        config.reload_config()

    class _Listener(event.Listener):
        def on_start(self, _event) -> None:
            for callback in _compile_listeners:
                callback()

        def on_end(self, _event) -> None:
            pass

    event.register("numba:compile", _Listener())
    _numba_njit = numba.njit
