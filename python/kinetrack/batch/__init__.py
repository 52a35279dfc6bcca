"""Batch processing of a study: every recording in a folder tree through the pipeline with one
settings file, in parallel (local processes or a Dask cluster), resumable, with study-level
outputs. `run_batch(data_dir, out_dir, load_settings(toml))`."""

from .runner import run_batch, summary_table
from .settings import BatchSettings, load_settings, parse_settings

__all__ = ["BatchSettings", "load_settings", "parse_settings", "run_batch", "summary_table"]
