"""Test tables made whole: every column groundrun writes, of its type, as ``read_output_table`` requires."""

from __future__ import annotations

import numpy as np
import pandas as pd

from pipeline.schemas import load_schema


def as_written(frame: pd.DataFrame, table: str) -> pd.DataFrame:
    """``frame`` with the other columns of ``table`` added, and missing values where none may be filled.

    A test builds the columns it is about; the rest get a value of their schema's type (the
    first allowed value, an empty text, NaN where a missing value is allowed, False, 1).
    """
    frame = frame.copy()
    for column, spec in load_schema(f"{table}.schema.json")["properties"].items():
        kinds = spec.get("type")
        kinds = {kinds} if isinstance(kinds, str) else set(kinds or [])
        if "enum" in spec:
            default = spec["enum"][0]
        elif "string" in kinds:
            default = ""
        elif "null" in kinds:
            default = np.nan
        elif "boolean" in kinds:
            default = False
        else:
            default = 1
        if column not in frame:
            frame[column] = default
        elif "null" not in kinds and frame[column].isna().any():
            frame[column] = frame[column].astype(object).where(frame[column].notna(), default)
    return frame
