"""supple from Python: the learning core of Rozo, Calinon, Caldwell, Jiménez and Torras,
*Learning Collaborative Impedance-based Robot Behaviors* (AAAI 2013), on NumPy arrays.

- :func:`fit` learns a task-parameterized GMM (and each component's stiffness) from
  demonstrations given as arrays or as the CSV and MCAP files ``supple fit`` reads; the
  :class:`Model` it returns has its parameters as arrays, saves in the command's formats,
  regresses (:meth:`Model.gmr`) and commands (:meth:`Model.policy`).
- an estimator of the stiffness can be a Python function of a :class:`ComponentData`,
  held to the same contract as a library plugin's; ``py:module:function`` names it on
  the command line (``python -m supple fit ... --estimator py:my_lab.est:wls``).
- :func:`read_recording` gives a recording's topics as columns of arrays.
- :func:`validate` and :func:`run` check and run pipelines and staged files.

Everything is supple's Rust crates: the same numbers, messages and refusals as the command.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from typing import Any, Dict, Iterable, Optional, Union

import numpy as np

from . import _supple
from ._supple import (
    ComponentData,
    DataError,
    Error,
    EstimatorError,
    FitError,
    Gmr,
    InputError,
    Model,
    PipelineError,
    Policy,
    RecordingError,
    RunError,
    __version__,
    estimate_stiffness,
    estimators,
    fit,
    load_model,
    main,
    run,
    validate,
)

__all__ = [
    "ComponentData",
    "DataError",
    "Demo",
    "Error",
    "EstimatorError",
    "FitError",
    "Gmr",
    "InputError",
    "Model",
    "PipelineError",
    "Policy",
    "Recording",
    "RecordingError",
    "RunError",
    "Table",
    "__version__",
    "estimate_stiffness",
    "estimators",
    "fit",
    "load_model",
    "main",
    "read_recording",
    "run",
    "validate",
]


@dataclass
class Demo:
    """One demonstration as arrays: ``t`` (N,), ``xi`` (N, D), and its P frames, either
    per step (``A`` (N, P, D, D), ``b`` (N, P, D)) or constant over it (``A`` (P, D, D),
    ``b`` (P, D)). A point seen from frame j is ``A[j]⁻¹ (xi − b[j])``. A dict with the
    same keys serves as well."""

    t: Any
    xi: Any
    A: Any
    b: Any
    name: Optional[str] = None


class Table(dict):
    """One topic of a recording: its columns as NumPy arrays, one row per message.

    Every table has ``log_time`` and ``stamp`` (seconds: when the message was recorded,
    and its header's stamp); then the message's fields: ``position`` (N, 3) and
    ``orientation`` (N, 4, x y z w) of a pose, ``force`` and ``torque`` (N, 3) of a
    wrench, ``stiffness`` and ``damping`` (N, 3, 3), ``force`` (N, 3), ``activations``
    (N, K) and ``safe_mode`` (N,) of an impedance command, ``position``, ``velocity`` and
    ``effort`` (N, J) of joint states (with ``names``). ``type`` names the message type.
    """

    def to_pandas(self):
        """The table as a pandas DataFrame, a column per scalar (``position.x``,
        ``stiffness.0`` … ``stiffness.8``), indexed by ``log_time``; needs pandas."""
        import pandas as pd

        axes = {3: "xyz", 4: "xyzw"}
        columns: Dict[str, np.ndarray] = {}
        for name, values in self.items():
            if not isinstance(values, np.ndarray) or name == "log_time":
                continue
            if values.ndim == 1:
                columns[name] = values
                continue
            flat = values.reshape(len(values), -1)
            labels = axes.get(flat.shape[1]) if values.ndim == 2 and name in ("position", "orientation", "force", "torque") else None
            for i in range(flat.shape[1]):
                columns[f"{name}.{labels[i] if labels else i}"] = flat[:, i]
        return pd.DataFrame(columns, index=pd.Index(self["log_time"], name="log_time"))


class Recording(dict):
    """A recording's topics by name, each a :class:`Table`. ``unfinished`` says why the
    file ends early (a ``.mcap.tmp`` whose process was killed, read up to its last whole
    chunk), or is None for a finished recording."""

    unfinished: Optional[str] = None


def read_recording(path: Union[str, os.PathLike], topics: Optional[Iterable[str]] = None) -> Recording:
    """Reads an MCAP recording of supple's (finished, or an unfinished ``.mcap.tmp`` up to
    its last whole chunk) into a :class:`Recording`: every topic, or those of ``topics``
    (the others are not decoded). Raises :class:`RecordingError` naming the file and what
    is wrong, and for a topic that is not there, the topics it has."""
    tables, unfinished = _supple.read_recording_columns(os.fspath(path), None if topics is None else list(topics))
    rec = Recording({name: Table(cols) for name, cols in tables.items()})
    rec.unfinished = unfinished
    return rec
