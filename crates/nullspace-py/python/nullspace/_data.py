"""Dataset dicts (what ``load`` and ``simulate`` return): per-sample arrays and the task-point map."""

from __future__ import annotations

from typing import Any, Mapping

#: The task-point map of a Dataset (not per sample): the state columns holding the point's
#: coordinates (K), its origin (3) and one axis per coordinate (K×3), base frame.
TASK_POINT_KEYS = ("task_point_columns", "task_point_origin", "task_point_axes")


def subset(data: Mapping[str, Any], rows) -> dict:
    """The samples ``rows`` (indices or a boolean mask) of a Dataset dict: every per-sample array
    sliced, the task-point map kept whole. E.g. ``subset(d, d["constraint"] != 7)``."""
    return {k: (v if k in TASK_POINT_KEYS else v[rows]) for k, v in data.items()}
