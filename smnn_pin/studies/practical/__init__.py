"""The practical-SMNN comparison (run by ``smnn-pin paper``; see docs/studies/practical.md)."""

from .study import (
    CONDITIONS,
    ENCODER_COUNTS,
    LOST_ERROR,
    TABLE_CONDITIONS,
    TABLE_CONTROLLERS,
    TORQUE_LIMIT,
    VELOCITY_NOISE,
    Job,
    format_table,
    jobs,
    practical_figure,
    practical_table,
    run_record,
    run_records,
    summarize,
)

__all__ = [
    "CONDITIONS",
    "ENCODER_COUNTS",
    "LOST_ERROR",
    "TABLE_CONDITIONS",
    "TABLE_CONTROLLERS",
    "TORQUE_LIMIT",
    "VELOCITY_NOISE",
    "Job",
    "format_table",
    "jobs",
    "practical_figure",
    "practical_table",
    "run_record",
    "run_records",
    "summarize",
]
