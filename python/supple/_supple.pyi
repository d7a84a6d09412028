"""Types of supple's extension module (supple._supple); the package re-exports them."""

import os
from typing import Any, Callable, Dict, List, Literal, Mapping, Optional, Sequence, Tuple, Union, final

import numpy as np
import numpy.typing as npt

__all__ = [
    "ComponentData", "DataError", "Error", "EstimatorError", "FitError", "Gmr", "InputError", "Model", "PipelineError",
    "Policy", "RecordingError", "RunError", "__version__", "estimate_stiffness", "estimators", "fit", "load_model", "main",
    "read_recording_columns", "run", "validate",
]

__version__: str

_ArrayLike = npt.ArrayLike
_Path = Union[str, "os.PathLike[str]"]
#: a demonstration: a dict or object with ``t`` (N,), ``xi`` (N, D), ``A`` (N, P, D, D) or
#: (P, D, D), ``b`` (N, P, D) or (P, D), and optionally ``name``; or a CSV or MCAP file
_Demos = Union[_Path, Mapping[str, Any], Any, Sequence[Union[_Path, Mapping[str, Any], Any]]]

class Error(Exception):
    """Every error supple raises: the command's message, as it prints it."""

class InputError(Error):
    """Input supple refuses (the command's exit code 2): a shape, a NaN, an unknown variable, a bad option."""

class DataError(InputError):
    """A demonstration file or array that cannot be read: the file, row and column where known."""

class EstimatorError(Error):
    """An estimator failed or its stiffness broke the contract: the estimator and the component."""

class FitError(Error):
    """EM could not fit the data."""

class PipelineError(InputError):
    """A pipeline or staged file refused, with the positions of its diagnostics."""

class RecordingError(Error):
    """A recording that cannot be read."""

class RunError(Error):
    """A run that failed or was interrupted (the command's exit code)."""

@final
class ComponentData:
    """One component's data for a Python estimator (Rozo et al. 2013, Eq. 5:
    F_n ≈ KP_i (µ̂x_n,i − x_n), each step weighed by h_n,i). N is the number of steps."""

    #: the component's index i (0-based)
    component: int
    #: (N, 3) m: µ̂x_n,i − x_n, from the tool to component i's centre under step n's frames
    offsets: np.ndarray
    #: (N, 3) N: the force variables of ξ, along the offset for a spring pulling the tool to its attractor
    forces: np.ndarray
    #: (N,): the activations h_n,i (Eq. 2), in [0, 1]
    weights: np.ndarray
    #: (N, 3, 3) m²: the positional covariance Σ̂x_n,i under step n's frames (Eq. 1)
    covariances: np.ndarray

#: a stiffness estimator: one component's data → its 3×3 stiffness KP_i, N/m (symmetric,
#: positive semi-definite); keyword arguments come from ``estimator_params``
_Estimator = Callable[..., _ArrayLike]

@final
class Gmr:
    """Gaussian mixture regression of a model under one situation's frames."""

    #: the input variables' names
    inputs: List[str]
    #: the output variables' names, in order
    outputs: List[str]
    def predict(self, x: _ArrayLike) -> Tuple[np.ndarray, np.ndarray]:
        """The outputs' means and covariances at inputs ``x``: (I,) gives (O,) and (O, O);
        (M, I) gives (M, O) and (M, O, O)."""

@final
class Policy:
    """The impedance policy (Table 1, step 4): K = Σ h_i KP_i (eigenvalues clamped),
    F = Σ h_i KP_i (µ̂x_i − x) (bounded), the damping that goes with K."""

    def step(self, xi: _ArrayLike, A: _ArrayLike, b: _ArrayLike) -> Dict[str, np.ndarray]:
        """One control step at ξ (D,) under the frames A (P, D, D), b (P, D): ``stiffness``
        (3, 3) N/m, ``damping`` (3, 3) N·s/m, ``force`` (3,) N, ``activations`` (K,),
        ``attractors`` (K, 3) m."""
    def reset(self) -> None:
        """Forgets the filtered activations (a new reproduction)."""

@final
class Model:
    """A TP-GMM: K components of P frames over D variables (Eqs. 1–3), with one 3×3
    stiffness per component (Eq. 5) where an estimator made them."""

    components: int
    frames: int
    dim: int
    variables: List[str]
    frame_names: List[str]
    #: π_i, (K,)
    priors: np.ndarray
    #: µ_i,j in frame j's coordinates, (K, P, D)
    centers: np.ndarray
    #: Σ_i,j in frame j's coordinates, (K, P, D, D)
    covariances: np.ndarray
    #: KP_i, (K, 3, 3) N/m, or None
    stiffness: Optional[np.ndarray]
    #: the fit's summary (the JSON fields ``supple fit`` prints), or None for a loaded model
    summary: Optional[Dict[str, Any]]
    def save(self, path: _Path) -> None:
        """Writes the model: JSON for a ``.json`` name, the command's RON otherwise;
        atomically, its folder made where missing."""
    def log_likelihood(
        self,
        demos: _Demos,
        *,
        pose_topic: str = "/lwr/tool",
        wrench_topic: str = "/ft/wrench",
        frame_topics: Sequence[str] = ...,
        sample_hz: Optional[float] = None,
        max_frame_age: Optional[float] = None,
    ) -> float:
        """The mean log-likelihood per point of demonstrations under the model's density
        for each step's frames."""
    def gmr(self, A: _ArrayLike, b: _ArrayLike, inputs: Optional[Sequence[str]] = None) -> Gmr:
        """The regression of the other variables on ``inputs`` (names, ``xi_C`` or indices;
        the first variable by default) under frames A (P, D, D), b (P, D)."""
    def policy(
        self,
        *,
        k_min: float = 10.0,
        k_max: float = 3000.0,
        f_max: float = 40.0,
        damping_ratio: float = 0.7,
        mass: float = 5.0,
        activation_tau_s: float = 0.0,
        step_s: float = 0.001,
    ) -> Policy:
        """The reproduction policy of a model with stiffness, with its limits."""

def fit(
    demos: _Demos,
    components: Union[int, range, Tuple[int, int], str],
    *,
    frames: Optional[int] = None,
    select: Literal["bic", "cv"] = "bic",
    init: Literal["kmeans", "time"] = "kmeans",
    restarts: int = 1,
    seed: int = 0,
    reg: float = 1e-6,
    tol: float = 1e-6,
    min_iter: int = 5,
    max_iter: int = 200,
    threads: int = 0,
    estimator: Union[None, str, _Estimator] = None,
    estimator_params: str = "()",
    max_stiffness: Optional[float] = None,
    force_vars: Tuple[int, int, int] = ...,  # (3, 4, 5)
    load: Sequence[_Path] = ...,  # ()
    pose_topic: str = "/lwr/tool",
    wrench_topic: str = "/ft/wrench",
    frame_topics: Sequence[str] = ...,
    sample_hz: Optional[float] = None,
    max_frame_age: Optional[float] = None,
) -> Model:
    """Fits a TP-GMM as ``supple fit`` does (the same model, byte for byte, for the same
    inputs). ``demos``: arrays (dicts, :class:`supple.Demo`) or CSV/MCAP files; with
    files, ``frames`` defaults to 1 + len(frame_topics). ``components``: K, or a range
    chosen by ``select``. ``estimator``: a name (``wls-higham``, ``sdp``,
    ``inverse-covariance``, a ``load``ed plugin's, ``py:module:function``) or a Python
    function of a :class:`ComponentData`; ``estimator_params`` (RON) are its parameters
    (keyword arguments for a Python one). The interpreter is released while it fits;
    Ctrl-C stops EM at its next iteration and raises KeyboardInterrupt."""

def estimate_stiffness(
    estimator: Union[str, _Estimator],
    offsets: _ArrayLike,
    forces: _ArrayLike,
    weights: _ArrayLike,
    covariances: _ArrayLike,
    *,
    params: str = "()",
    max_stiffness: Optional[float] = None,
) -> np.ndarray:
    """One component's stiffness (3, 3) from its data by an estimator, held to the contract."""

def estimators() -> List[str]:
    """The estimators a fit can name here (the ``py:`` form last)."""

def load_model(path: _Path) -> Model:
    """Reads a model file (the command's RON, or JSON for a ``.json`` name)."""

def read_recording_columns(path: _Path, topics: Optional[List[str]] = None) -> Tuple[Dict[str, Dict[str, Any]], Optional[str]]:
    """The columns behind :func:`supple.read_recording`, and why the file is unfinished."""

def validate(pipeline: _Path, set: Optional[Mapping[str, Any]] = None) -> Dict[str, Any]:
    """Checks a pipeline or staged file with its overrides; returns its plan (``kind``,
    ``name``, ``nodes`` or ``stages``, ``links``, ``rate_hz``, ``hosts``) or raises
    :class:`PipelineError` with the command's positioned diagnostics."""

def run(pipeline: _Path, set: Optional[Mapping[str, Any]] = None, out: Optional[_Path] = None) -> Dict[str, Any]:
    """Runs a pipeline or staged file as ``supple run --quiet`` does, after
    :func:`validate`; returns ``{"out": folder, "stats": stats.json (stages.json)}``."""

def main(argv: List[str]) -> int:
    """Runs the command line ``argv`` (argv[0] the program's name); returns its exit code."""
