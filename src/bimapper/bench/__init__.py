"""Benchmarks behind ``bimapper bench``: medians measured side by side in one process."""

from bimapper.bench.model import count_macs, model_report, parameter_table, time_model, time_trunks

__all__ = ["count_macs", "model_report", "parameter_table", "time_model", "time_trunks"]
