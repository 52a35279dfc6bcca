"""Readers of the files research wearables write (Axivity, ActiGraph, GENEActiv, Matrix,
ActiLife CSV, generic CSV / Parquet with a column map). `open_device_file(path)` detects the
format from the content and returns a DeviceRecording: `.meta` (device, serial, rate, range,
start instant in UTC, zone), `.iter_chunks(max_samples)` (SI-unit chunks, bounded memory),
`.to_pandas()`, and `.issues` (damaged blocks met while reading)."""

from .base import DeviceChunk, DeviceMeta, DeviceRecording
from .registry import FORMATS, UnknownFormatError, detect_format, open_device_file
from .table import ColumnMap

__all__ = [
    "FORMATS",
    "ColumnMap",
    "DeviceChunk",
    "DeviceMeta",
    "DeviceRecording",
    "UnknownFormatError",
    "detect_format",
    "open_device_file",
]
