"""The one error boundary around every file the package writes, and the output folders.

Every result file is written atomically: into a temporary file beside it, then renamed over the
target. A full disk, a read-only folder, a name that is too long or an interruption therefore never
leaves a truncated file, and never destroys the file that was there before. Any ``OSError`` becomes
one :class:`~mpbft_mj.errors.OutputError` line naming the file and the reason.

Output folders: a folder that already holds files is refused unless the caller allows it
(``--overwrite``), so earlier results are never replaced without a word.
"""

from __future__ import annotations

import contextlib
import datetime
import errno
import json
import os
import threading
from pathlib import Path
from typing import Any, Callable, Iterator, Sequence

from .errors import OutputError
from .interrupts import deferred_interrupt  # noqa: F401 - the result writers' callers import it from here

#: the longest file-name component most file systems accept
_NAME_MAX = 255


def describe_os_error(exc: BaseException) -> str:
    """A short reason for an OS error (``no space left on device``, ``permission denied``...)."""
    if isinstance(exc, OSError):
        if exc.errno == errno.ENOSPC:
            return "no space left on device"
        if exc.errno == errno.ENAMETOOLONG:
            return "file name too long"
        if exc.strerror:
            return exc.strerror[0].lower() + exc.strerror[1:]
    return " ".join(str(exc).split()) or type(exc).__name__


def _short(path: Path | str) -> str:
    text = str(path)
    return text if len(text) <= 120 else text[:57] + "..." + text[-60:]


def output_error(path: Path | str, exc: BaseException, what: str = "write") -> OutputError:
    return OutputError(f"cannot {what} {_short(path)!r}: {describe_os_error(exc)}")


def _check_name(path: Path) -> None:
    if any(len(part.encode("utf-8", "surrogateescape")) > _NAME_MAX for part in path.parts):
        raise OutputError(f"cannot write {_short(path)!r}: file name too long (at most {_NAME_MAX} bytes a component)")


@contextlib.contextmanager
def atomic_path(path: Path | str) -> Iterator[Path]:
    """A temporary path beside ``path`` for a library to write to (``savefig``, ``write_table``);
    renamed over ``path`` when the block ends without an error, removed otherwise."""
    path = Path(path)
    _check_name(path)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.{threading.get_ident()}.tmp")
    try:
        yield tmp
        os.replace(tmp, path)
    except OSError as exc:
        raise output_error(path, exc) from None
    finally:
        with contextlib.suppress(OSError):
            tmp.unlink()


def write_bytes(path: Path | str, data: bytes) -> None:
    """``data`` into ``path``, atomically (and flushed to the disk before the rename)."""
    with atomic_path(path) as tmp:
        with open(tmp, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())


def write_text(path: Path | str, text: str) -> None:
    write_bytes(path, text.encode("utf-8"))


def write_json(obj: Any, path: Path | str, *, default: Callable[[Any], Any] | None = None) -> None:
    """JSON (strict: no NaN) into ``path``, atomically."""
    write_text(path, json.dumps(obj, indent=2, allow_nan=False, default=default) + "\n")


def writing(path: Path | str, write: Callable[[Path], None]) -> None:
    """``write(tmp)`` to a temporary path, then renamed over ``path`` (for libraries that write)."""
    with atomic_path(path) as tmp:
        try:
            write(tmp)
        except OSError as exc:
            raise output_error(path, exc) from None


def prepare_out_dir(out: str | Path | None, *, overwrite: bool = False, reuse: bool = False) -> Path:
    """Create (or accept) the output folder; ``None`` means a new ``runs/<timestamp>/``.

    A folder that already holds files is refused (:class:`OutputError`, naming ``--overwrite``)
    unless ``overwrite`` (the caller will replace its results) or ``reuse`` (the caller continues
    what is there, e.g. a resumed campaign). Refused before anything is flown or written.
    """
    if out is None:
        stamp = datetime.datetime.now().strftime("%Y%m%d-%H%M%S-%f")
        out = Path("runs") / stamp
    if isinstance(out, str) and not out.strip():
        raise OutputError("--out '': the output folder must be a non-empty path")
    path = Path(out)
    _check_name(path)
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise output_error(path, exc, "create output folder") from None
    if not path.is_dir() or not os.access(path, os.W_OK | os.X_OK):
        raise OutputError(f"output folder {_short(path)!r} is not a writable folder")
    if not (overwrite or reuse):
        try:
            held = sorted(p.name for p in path.iterdir() if not p.name.startswith("."))
        except OSError as exc:
            raise output_error(path, exc, "read output folder") from None
        if held:
            shown = ", ".join(held[:4]) + (", ..." if len(held) > 4 else "")
            raise OutputError(f"output folder {_short(path)!r} already holds results ({shown}); give --overwrite to "
                              "replace them, or another --out folder")
    return path


def remove_results(folder: Path | str, names: Sequence[str]) -> None:
    """The files ``names`` of an earlier result set removed from ``folder``, in that order, as a run
    begins to write its own set there (the folder given with ``--overwrite``): nothing of the earlier
    run (a figure this run does not draw, a recording it does not make) is left beside the new
    files. Other files in the folder are left alone. One :class:`OutputError` line naming a file
    that cannot be removed."""
    for name in names:
        target = Path(folder) / name
        try:
            target.unlink(missing_ok=True)
        except OSError as exc:
            raise output_error(target, exc, "replace") from None


def ensure_folder(path: Path | str) -> Path:
    """``path`` as a folder that exists (made with its parents when missing), or one
    :class:`OutputError` line naming it and the reason."""
    path = Path(path)
    _check_name(path)
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise output_error(path, exc, "create folder") from None
    if not path.is_dir():
        raise OutputError(f"cannot write into {_short(path)!r}: not a folder")
    return path


def save_figure(fig: Any, path: Path | str, *, dpi: int = 110) -> Path:
    """A matplotlib figure as a PNG, atomically."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    if fig.canvas is None or not isinstance(fig.canvas, FigureCanvasAgg):
        FigureCanvasAgg(fig)
    writing(path, lambda tmp: fig.savefig(tmp, dpi=dpi, format="png"))
    return Path(path)
