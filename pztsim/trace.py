"""The samples of one run, spooled to disk as they are made: memory does not grow with the run's length.

The master hands ``Trace.append`` its samples in blocks of rows; they go to an anonymous temporary file
(``tempfile.TemporaryFile``: unlinked at once, so nothing is ever left in the temporary folder, not even by
a killed process).  After the run the samples are read back as numpy arrays: ``column(name)`` one column,
``data`` every column (a read-only memory map of the spool), ``structured()`` the CSV's record array.
Columns computed after the run from others (the X-Y contour error) are added with ``add_column``.
"""

from __future__ import annotations

import io
import tempfile

import numpy as np

CSV_FORMAT = "%.12g"
BLOCK_ROWS = 4096  # rows per block handed over by the master and read back when writing


class Trace:
    def __init__(self, columns):
        self._spooled = list(columns)
        self._extra: dict = {}
        self._file = tempfile.TemporaryFile(prefix="pztsim-trace-")
        self.n_rows = 0
        self._map = None

    @property
    def columns(self) -> list:
        return [*self._spooled, *self._extra]

    def append(self, rows: np.ndarray) -> None:
        """Add samples: a 2-D float array, one column per spooled column."""
        rows = np.ascontiguousarray(rows, dtype=np.float64)
        if rows.ndim != 2 or rows.shape[1] != len(self._spooled):
            raise ValueError(f"expected rows of {len(self._spooled)} columns, got shape {rows.shape}")
        self._file.seek(0, io.SEEK_END)
        self._file.write(rows.tobytes())
        self.n_rows += len(rows)
        self._map = None

    def add_column(self, name: str, values) -> None:
        """A column computed from the others after the run (one value per sample)."""
        values = np.asarray(values, dtype=np.float64)
        if values.shape != (self.n_rows,):
            raise ValueError(f"column {name}: expected {self.n_rows} values, got shape {values.shape}")
        self._extra[name] = values

    def _spool(self) -> np.ndarray:
        if self._map is None:
            self._file.flush()
            if self.n_rows == 0:
                self._map = np.empty((0, len(self._spooled)))
            else:
                self._map = np.memmap(self._file, dtype=np.float64, mode="r", shape=(self.n_rows, len(self._spooled)))
        return self._map

    def blocks(self, rows: int = BLOCK_ROWS):
        """The samples of every column (the added ones last) in blocks of at most ``rows`` rows, read from the
        spool (not through the memory map: writing a long run does not make it resident)."""
        width = len(self._spooled)
        self._file.flush()
        for start in range(0, self.n_rows, rows):
            n = min(rows, self.n_rows - start)
            self._file.seek(start * width * 8)
            block = np.frombuffer(self._file.read(n * width * 8), dtype=np.float64).reshape(n, width)
            if self._extra:
                block = np.column_stack([block, *(v[start:start + n] for v in self._extra.values())])
            yield block

    def column(self, name: str) -> np.ndarray:
        """One column as a 1-D array (a copy)."""
        if name in self._extra:
            return self._extra[name]
        try:
            j = self._spooled.index(name)
        except ValueError:
            raise KeyError(f"no column {name!r}; the columns are {self.columns}") from None
        out = np.empty(self.n_rows)
        for start, block in zip(range(0, self.n_rows, BLOCK_ROWS), self.blocks(BLOCK_ROWS)):
            out[start:start + len(block)] = block[:, j]
        return out

    @property
    def data(self) -> np.ndarray:
        """Every sample: ``data[k, j]`` is column ``columns[j]`` at sample k (SI)."""
        spool = self._spool()
        if not self._extra:
            return spool
        return np.column_stack([spool, *self._extra.values()])

    def structured(self) -> np.ndarray:
        """The samples as a numpy structured array, one float field per column (the CSV's columns)."""
        dtype = np.dtype([(c, np.float64) for c in self.columns])
        return np.ascontiguousarray(self.data).view(dtype).reshape(-1)

    def write_csv(self, path) -> None:
        """The CSV file of the samples: a header line of the column names, then one row per sample."""
        with open(path, "w") as f:
            f.write(",".join(self.columns) + "\n")
            for block in self.blocks():
                np.savetxt(f, block, delimiter=",", fmt=CSV_FORMAT)
