"""A sweep's ``--output``: a local directory, a shared mount, or a filesystem URI Tune's ``storage_path`` accepts.

Tune writes every trial's results and checkpoints to its storage through pyarrow's
filesystems (``s3://``, ``gs://``, ``hdfs://``, ``file://``, ... and plain paths). The few files
the CLI itself reads and writes there -- the run's plan (``sweep_plan.json``) and the report
-- go through the same filesystem here; the report is built on a local copy of the
experiment (checkpoints left out) and uploaded beside it.
"""

from __future__ import annotations

import contextlib
import os
import posixpath
import shutil
import tempfile
from collections.abc import Iterator

__all__ = ["is_uri", "join", "read_text", "write_text", "local_copy", "upload_dir"]


def is_uri(location: str) -> bool:
    """``location`` names a filesystem by scheme (``s3://...``), not a local path."""
    return "://" in location


def join(base: str, *parts: str) -> str:
    """``base/part/...`` for a local path or a URI (a URI's query string stays last)."""
    if not is_uri(base):
        return os.path.join(base, *parts)
    head, _, query = base.partition("?")
    return posixpath.join(head, *parts) + (f"?{query}" if query else "")


def _fs(location: str):
    import pyarrow.fs

    return pyarrow.fs.FileSystem.from_uri(location)


def read_text(location: str) -> str | None:
    """The file's text, or None if there is none."""
    if not is_uri(location):
        if not os.path.isfile(location):
            return None
        with open(location) as handle:
            return handle.read()
    import pyarrow.fs

    fs, path = _fs(location)
    if fs.get_file_info(path).type != pyarrow.fs.FileType.File:
        return None
    with fs.open_input_stream(path) as stream:
        return stream.read().decode()


def write_text(location: str, text: str) -> None:
    """Write ``text`` to the file (parent directories created; a local file through a temporary file and a rename)."""
    if not is_uri(location):
        os.makedirs(os.path.dirname(location) or ".", exist_ok=True)
        tmp = f"{location}.tmp{os.getpid()}"
        try:
            with open(tmp, "w") as handle:
                handle.write(text)
            os.replace(tmp, location)  # atomic: a full disk or a crash never leaves half a file in its place
        finally:
            if os.path.exists(tmp):
                os.remove(tmp)
        return
    fs, path = _fs(location)
    fs.create_dir(posixpath.dirname(path), recursive=True)
    with fs.open_output_stream(path) as stream:
        stream.write(text.encode())


@contextlib.contextmanager
def local_copy(experiment: str) -> Iterator[str]:
    """A local directory with the experiment's files but its checkpoints (the experiment itself if it is local)."""
    if not is_uri(experiment):
        yield experiment
        return
    import pyarrow.fs

    fs, root = _fs(experiment)
    if fs.get_file_info(root).type != pyarrow.fs.FileType.Directory:
        raise FileNotFoundError(f"{experiment!r} holds no sweep (no such directory in its filesystem)")
    local = tempfile.mkdtemp(prefix="rllib_moeguide-report-")
    try:
        for info in fs.get_file_info(pyarrow.fs.FileSelector(root, recursive=True)):
            relative = posixpath.relpath(info.path, root)
            if info.type != pyarrow.fs.FileType.File or "checkpoint_" in relative or relative.startswith("report/"):
                continue
            target = os.path.join(local, *relative.split("/"))
            os.makedirs(os.path.dirname(target), exist_ok=True)
            with fs.open_input_stream(info.path) as stream, open(target, "wb") as handle:
                shutil.copyfileobj(stream, handle)
        yield local
    finally:
        shutil.rmtree(local, ignore_errors=True)


def upload_dir(local: str, location: str) -> None:
    """Copy the local directory's files to ``location`` (a URI), replacing files of the same name."""
    import pyarrow.fs

    fs, path = _fs(location)
    fs.create_dir(path, recursive=True)
    pyarrow.fs.copy_files(local, path, source_filesystem=pyarrow.fs.LocalFileSystem(), destination_filesystem=fs)
