"""Studies: grids and Monte Carlo draws over case fields, flown on an executor into a store.

A study is data plus a verb: :func:`load_study` reads and validates a study file into a
:class:`Study`, :class:`Plan` expands it into flights by index, :func:`study` flies them
(serial, threads, processes or Dask) and appends each finished flight's row to the
Parquet store in the output directory (:func:`read_table` reads it back).
"""

from slenderflight.study.plan import Flight, Plan, draw_values
from slenderflight.study.run import (
    EXECUTORS,
    SchedulerError,
    StudyResult,
    check_scheduler,
    fly_row,
    open_study,
    study,
)
from slenderflight.study.spec import Study, StudySpec, load_study, study_from_dict, study_from_toml
from slenderflight.study.store import DamagedPartWarning, StoreError, read_table

__all__ = [
    "EXECUTORS",
    "DamagedPartWarning",
    "Flight",
    "Plan",
    "SchedulerError",
    "StoreError",
    "Study",
    "StudyResult",
    "StudySpec",
    "check_scheduler",
    "draw_values",
    "fly_row",
    "load_study",
    "open_study",
    "read_table",
    "study",
    "study_from_dict",
    "study_from_toml",
]
