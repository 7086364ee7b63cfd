"""The batch folder: ``frame_000123.png|exr`` files and ``manifest.jsonl``, and what --resume trusts.

The manifest has one JSON line per finished frame: ``frame``, ``values`` (the varied fields), ``file``,
``sha256`` (of the file's bytes), ``key`` (a hash of the frame's scene data and format: the same key
means the same frame), ``render_s``, ``write_s`` and ``worker``.  Lines are appended as frames finish
(so an interrupted batch keeps what it did), and the whole manifest is rewritten in frame order when
the batch ends.  ``--resume`` keeps a frame when its manifest line has the frame's key and the file
on disk has that SHA-256; every other frame is rendered again.

Frames are written atomically (images/write.py; the bytes a Ray actor returns by the same
temporary-file-and-rename route here), and the folder's stale temporary files are removed once
when the batch starts, not on every write (that scan is O(folder)); when the batch ends, those
of workers that died during it are removed too.
"""

from __future__ import annotations

import contextlib
import json
import os
from pathlib import Path

from wgpu_illum.batch.job import Outcome, sha256_file
from wgpu_illum.batch.sweep import Sweep
from wgpu_illum.core.errors import InputError
from wgpu_illum.images.write import check_output_path, remove_stale_temps, temp_name

MANIFEST = "manifest.jsonl"


def write_bytes(path: Path, data: bytes) -> None:
    """``data`` to ``path`` atomically: a temporary file in the same folder, fsynced, renamed over it."""
    tmp = path.parent / temp_name()
    try:
        with open(tmp, "xb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise


def read_manifest(path: Path) -> dict[int, dict]:
    """The manifest's records by frame (the last line of a frame wins); a line cut short by a killed
    batch, or not a record, is skipped."""
    out: dict[int, dict] = {}
    try:
        text = path.read_text(encoding="utf-8")
    except (FileNotFoundError, UnicodeDecodeError):
        return out
    for line in text.splitlines():
        try:
            rec = json.loads(line)
        except json.JSONDecodeError:
            continue
        if isinstance(rec, dict) and isinstance(rec.get("frame"), int):
            out[rec["frame"]] = rec
    return out


class BatchFolder:
    """The output folder of one sweep: what is done already (``--resume``), the manifest, the frames."""

    def __init__(self, folder, sweep: Sweep, resume: bool = False):
        self.folder = Path(folder)
        self.sweep = sweep
        try:
            self.folder.mkdir(parents=True, exist_ok=True)
        except OSError as e:
            raise InputError(str(self.folder), "-o", f"cannot make the folder: {e.strerror}") from None
        check_output_path(self.path(0))                 # writable, names fit: before any frame renders
        remove_stale_temps(self.folder)
        self.manifest = self.folder / MANIFEST
        self.records: dict[int, dict] = {}
        if resume:
            self.records = self._trusted(read_manifest(self.manifest))
        self.resumed = sorted(self.records)
        self._rewrite()
        self._log = open(self.manifest, "a", encoding="utf-8")

    def path(self, index: int) -> Path:
        return self.folder / self.sweep.file_name(index)

    def _trusted(self, old: dict[int, dict]) -> dict[int, dict]:
        keep = {}
        for f in self.sweep.frames:
            rec = old.get(f.index)
            if rec is None or rec.get("key") != f.key or rec.get("file") != self.sweep.file_name(f.index):
                continue
            try:
                if sha256_file(self.path(f.index)) == rec.get("sha256"):
                    keep[f.index] = rec
            except OSError:
                continue
        return keep

    def todo(self) -> list:
        """The frames still to render, in frame order."""
        return [f for f in self.sweep.frames if f.index not in self.records]

    def record(self, out: Outcome) -> dict:
        """A finished frame: its bytes written (when they came back as bytes), its manifest line appended."""
        frame = self.sweep.frames[out.frame]
        path = self.path(out.frame)
        if out.data is not None:
            write_bytes(path, out.data)
        rec = {"frame": out.frame, "values": frame.values, "file": path.name, "sha256": out.sha256,
               "key": frame.key, "render_s": round(out.render_s, 6), "write_s": round(out.write_s, 6),
               "worker": out.worker}
        self.records[out.frame] = rec
        self._log.write(json.dumps(rec) + "\n")
        self._log.flush()
        return rec

    def _rewrite(self) -> None:
        tmp = self.folder / temp_name()
        with open(tmp, "w", encoding="utf-8") as f:
            for k in sorted(self.records):
                f.write(json.dumps(self.records[k]) + "\n")
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, self.manifest)

    def finish(self, dead_pids=()) -> None:
        """The manifest rewritten in frame order; the temporary files of workers that died removed."""
        self._log.close()
        self._rewrite()
        if dead_pids:
            remove_stale_temps(self.folder, set(dead_pids))
