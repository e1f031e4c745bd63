"""Transition data: the parquet buffer schema and I/O, episode recording, training windows."""

from pipeline.data.buffer import COLUMNS, SCHEMA, BufferFileError, read_buffer, read_buffers, write_buffer

__all__ = ["COLUMNS", "SCHEMA", "BufferFileError", "read_buffer", "read_buffers", "write_buffer"]
