"""series.npz written piece by piece (ours): a run of any length holds one piece in memory.

:class:`SeriesWriter` takes the run's series in pieces (quad_offline.closed_loop.ClosedLoop.run's
``into``), appends each field's rows to a raw file beside the target, and at :meth:`close` writes
the same file TimeSeries.save writes: one compressed ``.npy`` member per field, streamed from the
raw files, less the scenario truth fields that held their undisturbed values throughout.
"""
from __future__ import annotations

import shutil
import tempfile
import zipfile
from dataclasses import fields
from pathlib import Path

import numpy as np

from quad_offline.analysis.metrics import SCENARIO_FIELDS, TimeSeries

_COPY = 1 << 20  # bytes moved at a time from a raw file into the archive


class SeriesWriter:
    """series.npz at ``path``, from the pieces given to :meth:`add`."""

    def __init__(self, path: Path) -> None:
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._dir = Path(tempfile.mkdtemp(prefix=".series-", dir=self.path.parent))
        self._files = {f.name: open(self._dir / f.name, "wb") for f in fields(TimeSeries)}
        self._widths: dict[str, tuple[int, ...]] = {}
        self._rows = 0
        self._disturbed = {name: False for name in SCENARIO_FIELDS}

    def add(self, piece: TimeSeries) -> None:
        """The next ticks of the run (copied out at once: the piece may be reused)."""
        for name, file in self._files.items():
            values = np.ascontiguousarray(getattr(piece, name), dtype=np.float64)
            self._widths.setdefault(name, values.shape[1:])
            file.write(values.tobytes())
        for name in SCENARIO_FIELDS:
            self._disturbed[name] = self._disturbed[name] or not np.array_equal(getattr(piece, name),
                                                                                piece.undisturbed(name))
        self._rows += len(piece.t)

    def close(self) -> None:
        """Write series.npz and remove the raw files."""
        try:
            for file in self._files.values():
                file.close()
            with zipfile.ZipFile(self.path, "w", compression=zipfile.ZIP_DEFLATED, allowZip64=True) as archive:
                for name in self._files:
                    if name in SCENARIO_FIELDS and not self._disturbed[name]:
                        continue
                    header = {"descr": np.lib.format.dtype_to_descr(np.dtype(np.float64)), "fortran_order": False,
                              "shape": (self._rows, *self._widths.get(name, ()))}
                    with archive.open(f"{name}.npy", "w", force_zip64=True) as member, \
                            open(self._dir / name, "rb") as raw:
                        np.lib.format.write_array_header_1_0(member, header)
                        shutil.copyfileobj(raw, member, _COPY)
        finally:
            shutil.rmtree(self._dir, ignore_errors=True)
