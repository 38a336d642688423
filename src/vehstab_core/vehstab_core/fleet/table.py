"""The scan table on disk: CSV (default) or Parquet (pyarrow), one row per episode, per log."""

from __future__ import annotations

import csv
import math
import os
from collections.abc import Sequence
from pathlib import Path

from ..errors import ConfigError
from .episodes import COLUMNS, Episode, LogSummaryRow, to_record

__all__ = ["write_table", "read_table"]


def write_table(rows: Sequence[Episode | LogSummaryRow], out: str | os.PathLike[str]) -> Path:
    """Write the rows to ``out`` (``.csv`` or ``.parquet``); returns the path."""
    path = Path(out)
    records = [to_record(r) for r in rows]
    if path.parent and not path.parent.exists():
        path.parent.mkdir(parents=True, exist_ok=True)
    if path.suffix == ".parquet":
        try:
            import pyarrow as pa  # reason: optional (parquet output only)
            import pyarrow.parquet as pq  # reason: optional (parquet output only)
        except ImportError:
            raise ConfigError("parquet output needs pyarrow (pip install pyarrow); or write "
                              ".csv") from None
        pq.write_table(pa.Table.from_pylist(records, schema=_schema(pa)), path)
        return path
    if path.suffix != ".csv":
        raise ConfigError(f"{path}: the table is written as .csv or .parquet")
    with open(path, "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(COLUMNS))
        w.writeheader()
        for rec in records:
            w.writerow({k: ("" if isinstance(v, float) and math.isnan(v) else v)
                        for k, v in rec.items()})
    return path


def _schema(pa):
    text = {"kind", "log", "topic", "worst_level", "reason", "status", "profile", "beta_source",
            "input_topics", "error"}
    ints = {"states", "episodes"}
    return pa.schema([(c, pa.string() if c in text else pa.int64() if c in ints
                       else pa.float64()) for c in COLUMNS])


def read_table(path: str | os.PathLike[str]) -> list[dict]:
    """The rows of a table written by :func:`write_table` (numbers as floats/ints)."""
    p = Path(path)
    if p.suffix == ".parquet":
        import pyarrow.parquet as pq  # reason: optional (parquet input only)

        return pq.read_table(p).to_pylist()
    with open(p, newline="") as fh:
        out = []
        for rec in csv.DictReader(fh):
            for k, v in rec.items():
                if k in ("states", "episodes"):
                    rec[k] = int(v)
                elif k.startswith(("share_", "min_", "max_", "start_", "end_", "duration")):
                    rec[k] = float(v) if v != "" else math.nan
            out.append(rec)
        return out
