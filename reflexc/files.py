"""The files reflexc writes and reads back: atomic writes, whole folders, and a compiled folder's knowledge.json.

Every file reflexc writes goes through AtomicWriter: whole or not at all, with the mode a
plain open() would give it (0644 under the usual umask), so an interrupted command never
leaves a half-written file that looks whole. A folder whose files must agree (knowledge.json,
controller.py, the diagrams) is written through `updating_folder`: into a fresh folder first,
then moved into place together.
"""

from __future__ import annotations

import fnmatch
import gzip
import io
import os
import shutil
import signal
import tempfile
import threading
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from pathlib import Path
from typing import IO, Any

from reflexc.errors import ReflexcError
from reflexc.ir import Network
from reflexc.plan.store import parse_knowledge


class AtomicWriter:
    """Write a text file whole or not at all: a temp file beside the target, renamed on success.

    A `.gz` target is gzip-compressed with mtime 0, so its bytes are the same run to run.
    """

    def __init__(self, path: str | os.PathLike[str]):
        self.path = Path(path)
        self._tmp: str | None = None
        self._handle: IO[str] | None = None
        self._raw: IO[bytes] | None = None

    def __enter__(self) -> IO[str]:
        self._tmp, raw = _temp_beside(self.path)
        if self.path.suffix == ".gz":
            gz = gzip.GzipFile(filename="", mode="wb", fileobj=raw, mtime=0)
            self._raw = raw
            self._handle = io.TextIOWrapper(gz, encoding="utf-8", newline="\n")
        else:
            self._raw = None
            self._handle = io.TextIOWrapper(raw, encoding="utf-8", newline="\n")
        return self._handle

    def __exit__(self, exc_type: object, exc: object, tb: object) -> None:
        assert self._handle is not None and self._tmp is not None
        self._handle.close()
        if self._raw is not None:
            self._raw.close()
        if exc_type is None:
            _publish(self._tmp, self.path)
        else:
            os.unlink(self._tmp)


def _temp_beside(path: Path) -> tuple[str, IO[bytes]]:
    path.parent.mkdir(parents=True, exist_ok=True)
    # The name is cut so that a target name near the file system's 255-byte limit still gets a
    # temp file beside it.
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name[:80]}.", suffix=".part", dir=path.parent)
    return tmp, os.fdopen(fd, "wb")


def _publish(tmp: str, path: Path) -> None:
    # mkstemp makes the file private (0600); give it the mode a plain open() would.
    umask = os.umask(0)
    os.umask(umask)
    os.chmod(tmp, 0o666 & ~umask)
    os.replace(tmp, path)


def write_text_atomic(path: str | os.PathLike[str], text: str) -> None:
    """`text` as UTF-8 at `path`, whole or not at all."""
    with AtomicWriter(path) as handle:
        handle.write(text)


def write_bytes_atomic(path: str | os.PathLike[str], data: bytes) -> None:
    """`data` at `path`, whole or not at all."""
    target = Path(path)
    tmp, raw = _temp_beside(target)
    try:
        with raw:
            raw.write(data)
        _publish(tmp, target)
    except BaseException:
        os.unlink(tmp)
        raise


# Present in a folder while updating_folder moves its new files in; only a crash (SIGKILL, power)
# in that instant leaves it, and every reader of the folder then refuses it.
INCOMPLETE = ".reflexc-incomplete"


@contextmanager
def updating_folder(directory: str | os.PathLike[str], stale: Sequence[str] = ()) -> Iterator[Path]:
    """A fresh, empty folder inside `directory` to write a new version of its files in.

    When the block ends normally, every file written there replaces its namesake in
    `directory` (subfolders too), and files matching a `stale` pattern (e.g. "trees/*.svg")
    that the new version lacks are removed; SIGINT and SIGTERM wait until that is done. When
    the block raises (Ctrl-C included), `directory` keeps its earlier files untouched. Files
    of `directory` that the new version neither writes nor marks stale are left alone.
    """
    out = Path(directory)
    out.mkdir(parents=True, exist_ok=True)
    stage = Path(tempfile.mkdtemp(prefix=".reflexc-new-", dir=out))
    try:
        yield stage
        with _signals_held():
            _move_in(stage, out, stale)
    finally:
        shutil.rmtree(stage, ignore_errors=True)


@contextmanager
def _signals_held() -> Iterator[None]:
    # Signals reach the main thread only, and Windows has no signal masks.
    if threading.current_thread() is not threading.main_thread() or not hasattr(signal, "pthread_sigmask"):
        yield
        return
    held = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT, signal.SIGTERM})
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, held)


def _move_in(stage: Path, out: Path, stale: Sequence[str]) -> None:
    new = sorted(p.relative_to(stage) for p in stage.rglob("*") if p.is_file())
    marker = out / INCOMPLETE
    write_text_atomic(
        marker, "reflexc was moving new files into this folder and stopped part-way; write it again\n"
    )
    for rel in new:
        target = out / rel
        target.parent.mkdir(parents=True, exist_ok=True)
        os.replace(stage / rel, target)
    kept = {rel.as_posix() for rel in new}
    for pattern in stale:
        folder = (out / pattern).parent
        if not folder.is_dir():
            continue
        for old in sorted(folder.iterdir()):
            name = old.relative_to(out).as_posix()
            if old.is_file() and name not in kept and fnmatch.fnmatchcase(name, pattern):
                old.unlink()
    marker.unlink()


def read_knowledge(
    directory: str | os.PathLike[str], need_chain: bool = False
) -> tuple[dict[str, Any], Network]:
    """DIRECTORY/knowledge.json as its document and network, for every command that reads a
    compiled directory; each error names the file and says to compile first. With
    `need_chain`, a document without its chain section is refused too."""
    path = Path(directory) / "knowledge.json"
    again = f"run `reflexc compile SPEC -o {directory}` first"
    if (Path(directory) / INCOMPLETE).exists():
        raise ReflexcError(
            f"{Path(directory) / INCOMPLETE}: writing this folder stopped part-way, so its files may not "
            f"belong together; run `reflexc compile SPEC -o {directory}` again"
        )
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise ReflexcError(f"{path}: no such file; {again}") from None
    except IsADirectoryError:
        raise ReflexcError(f"{path}: is a directory, not a knowledge file; {again}") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise ReflexcError(f"{path}: cannot read it ({exc}); {again}") from None
    doc, network = parse_knowledge(text, str(path), again)
    chain = doc.get("chain")
    if need_chain and (not isinstance(chain, dict) or not isinstance(chain.get("steps"), list)):
        raise ReflexcError(f"{path}: not a reflexc knowledge file (no chain section); {again}")
    return doc, network
