"""Tables of the reproduction: merged metrics, paper comparison, scaling and timing tables.

Reads artifacts only (metrics JSON files, Snakemake benchmark files, the
paper-values YAML); imports nothing of the package but :mod:`pinnpce.io`.

* :func:`merge_metrics`: every ``results/<case>/<stage>/metrics.json`` → one flat object.
* :func:`load_paper_values` + :func:`compare_with_paper` + :func:`write_paper_comparison`:
  ``paper_comparison.{md,csv,tex}``.
* :func:`scaling_rows` + :func:`write_scaling_table`: ``scaling_parameters.{md,tex}``.
* :func:`read_benchmarks` + :func:`write_timing_table`: ``timing.md``.
"""

from __future__ import annotations

from pinnpce.reporting.derived_metrics import derived_metrics
from pinnpce.reporting.metrics_merge import (
    MergedMetrics,
    MetricsMergeError,
    merge_metrics,
    validate_metrics_object,
)
from pinnpce.reporting.paper_comparison import (
    ComparisonRow,
    compare_with_paper,
    write_paper_comparison,
)
from pinnpce.reporting.paper_values import PaperClaim, PaperValuesError, load_paper_values
from pinnpce.reporting.scaling_table import (
    ScalingRow,
    ScalingTableError,
    scaling_metrics,
    scaling_rows,
    write_scaling_table,
)
from pinnpce.reporting.timing_table import (
    StageTiming,
    TimingError,
    read_benchmarks,
    timing_metrics,
    write_timing_table,
)

__all__ = [
    "ComparisonRow", "MergedMetrics", "MetricsMergeError", "PaperClaim", "PaperValuesError",
    "ScalingRow", "ScalingTableError", "StageTiming", "TimingError", "compare_with_paper",
    "derived_metrics", "load_paper_values", "merge_metrics", "read_benchmarks",
    "scaling_metrics", "scaling_rows", "timing_metrics", "validate_metrics_object",
    "write_paper_comparison", "write_scaling_table", "write_timing_table",
]
