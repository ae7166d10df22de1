"""Writes checksummed.parquet: a paired file (x, y, z, F in nT) whose pages carry CRC-32
checksums, as pyarrow writes them with write_page_checksum=True (polars writes none).

Run with pyarrow 26: python3 make_checksummed.py
"""

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

ROWS = 3000
FIELD_NT = 50_000.0

angle = np.linspace(0.0, 12.0 * np.pi, ROWS)
tilt = np.linspace(-1.2, 1.2, ROWS)
table = pa.table(
    {
        "x": FIELD_NT * np.cos(tilt) * np.cos(angle),
        "y": FIELD_NT * np.cos(tilt) * np.sin(angle),
        "z": FIELD_NT * np.sin(tilt),
        "F": np.full(ROWS, FIELD_NT),
    }
)
pq.write_table(
    table,
    "checksummed.parquet",
    compression="none",
    use_dictionary=False,
    data_page_size=4096,
    write_page_checksum=True,
)
