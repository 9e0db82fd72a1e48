"""Type stubs of the nullspace package (see the docstrings for the meaning)."""

from os import PathLike
from typing import Any, Dict, List, Optional, Sequence, Tuple, Union

import numpy as np
import numpy.typing as npt

__version__: str

Floats = npt.NDArray[np.floating[Any]]
Labels = npt.NDArray[np.integer[Any]]
Path = Union[str, "PathLike[str]"]
Dataset = Dict[str, np.ndarray]

def simulate(
    recipe: str,
    *,
    seed: int = 0,
    noise: float = 0.0,
    noise_kind: str = "policy",
    set: Optional[str] = None,
    poses: Optional[int] = None,
    trajectories: Optional[int] = None,
    steps: Optional[int] = None,
    constraints: Optional[int] = None,
    robot: Optional[str] = None,
) -> Dataset: ...
def load(path: Path) -> Dataset: ...
def save(path: Path, data: Dataset) -> None: ...
TASK_POINT_KEYS: Tuple[str, str, str]
def subset(data: Dataset, rows: Any) -> Dataset: ...
def learn(
    recordings: Sequence[Path],
    *,
    out: Optional[Path] = None,
    robot: Optional[str] = None,
    jacobian: str = "geometric",
    state_dependent: Optional[str] = None,
    task_features: Optional[str] = None,
    dim: Optional[int] = None,
    method: str = "lwcp",
    model: Optional[str] = None,
    scale: Optional[float] = None,
    seed: int = 0,
    window: int = 9,
    order: int = 3,
    velocity_at: str = "sample",
    jump_factor: float = 8.0,
    max_flip_rows: int = 3,
    columns: Optional[List[str]] = None,
    time_column: Optional[str] = None,
    topic: Optional[str] = None,
    joints: Optional[List[str]] = None,
    stamp: str = "header",
    velocity: str = "positions",
    split_on_gap: Optional[float] = None,
    task_frame: Optional[str] = None,
    task_topic: Optional[str] = None,
) -> Bundle: ...
def reproduce(
    name: str,
    *,
    trials: Optional[int] = None,
    seed: int = 1,
    policy_trials: Optional[int] = None,
    baseline_trials: Optional[int] = None,
    baseline_samples: Optional[int] = None,
) -> Dict[str, Any]: ...

class ConstraintLearner:
    def __init__(
        self,
        features: Optional[str] = None,
        *,
        dim: Optional[int] = None,
        method: str = "closed-form",
        robot: Optional[str] = None,
        task_features: Optional[str] = None,
        refine: bool = True,
        seed: int = 0,
    ) -> None: ...
    def fit(
        self,
        X: Floats,
        U: Floats,
        groups: Optional[Labels] = None,
        Phi_A: Optional[Floats] = None,
        U_full: Optional[Floats] = None,
        Phi_b: Optional[Floats] = None,
    ) -> ConstraintLearner: ...
    def projection(
        self, X: Floats, group: Union[int, Labels, None] = None, Phi_A: Optional[Floats] = None
    ) -> npt.NDArray[np.float64]: ...
    def error(
        self,
        X: Floats,
        U: Floats,
        groups: Optional[Labels] = None,
        Phi_A: Optional[Floats] = None,
        Pi: Optional[Floats] = None,
    ) -> float: ...
    def score(
        self,
        X: Floats,
        U: Floats,
        groups: Optional[Labels] = None,
        Phi_A: Optional[Floats] = None,
        Pi: Optional[Floats] = None,
    ) -> float: ...
    @property
    def groups_(self) -> List[int]: ...
    @property
    def dims_(self) -> Dict[int, int]: ...
    @property
    def spectrum_(self) -> Dict[int, npt.NDArray[np.float64]]: ...
    @classmethod
    def load(cls, path: Path) -> ConstraintLearner: ...
    @classmethod
    def from_json(cls, text: str) -> ConstraintLearner: ...
    def get_params(self, deep: bool = True) -> Dict[str, Any]: ...
    def set_params(self, **params: Any) -> Any: ...
    def set_fit_request(self, **requests: Any) -> Any: ...
    def set_score_request(self, **requests: Any) -> Any: ...
    def save(self, path: Path) -> None: ...
    def to_json(self) -> str: ...
    def partial_statistics(
        self,
        X: Floats,
        U: Floats,
        groups: Optional[Labels] = None,
        Phi_A: Optional[Floats] = None,
        U_full: Optional[Floats] = None,
        Phi_b: Optional[Floats] = None,
    ) -> Any: ...
    def fit_statistics(self, stats: Any) -> ConstraintLearner: ...

class PolicyLearner:
    def __init__(
        self,
        objective: str = "lwcp",
        *,
        model: Optional[str] = None,
        scale: Optional[float] = None,
        centres: Optional[Floats] = None,
        var: Optional[float] = None,
        normalised_weights: bool = False,
        initial_centres: Optional[int] = None,
        min_weight: Optional[float] = None,
        rtol: Optional[float] = None,
        ridge: Optional[float] = None,
        robot: Optional[str] = None,
        seed: int = 0,
    ) -> None: ...
    def fit(
        self,
        X: Floats,
        U: Floats,
        projections: Optional[Floats] = None,
        constraint_model: Union[ConstraintLearner, Path, None] = None,
        groups: Optional[Labels] = None,
        Phi_A: Optional[Floats] = None,
        task_points: Optional[Dataset] = None,
    ) -> PolicyLearner: ...
    def partial_statistics(
        self,
        X: Floats,
        U: Floats,
        projections: Optional[Floats] = None,
        constraint_model: Union[ConstraintLearner, Path, None] = None,
        groups: Optional[Labels] = None,
        Phi_A: Optional[Floats] = None,
        max_action_norm: Optional[float] = None,
    ) -> Any: ...
    def fit_statistics(self, stats: Any) -> PolicyLearner: ...
    def predict(self, X: Floats) -> npt.NDArray[np.float64]: ...
    def error(self, X: Floats, U: Floats, Pi: Optional[Floats] = None, N: Optional[Floats] = None) -> float: ...
    def score(self, X: Floats, U: Floats, Pi: Optional[Floats] = None, N: Optional[Floats] = None) -> float: ...
    @property
    def n_models_(self) -> int: ...
    @property
    def centres_(self) -> npt.NDArray[np.float64]: ...
    @property
    def var_(self) -> float: ...
    @property
    def model_(self) -> str: ...
    @property
    def selection_(self) -> Optional[List[Dict[str, Any]]]: ...
    @classmethod
    def load(cls, path: Path) -> PolicyLearner: ...
    @classmethod
    def from_json(cls, text: str) -> PolicyLearner: ...
    def get_params(self, deep: bool = True) -> Dict[str, Any]: ...
    def set_params(self, **params: Any) -> Any: ...
    def set_fit_request(self, **requests: Any) -> Any: ...
    def set_score_request(self, **requests: Any) -> Any: ...
    def save(self, path: Path) -> None: ...
    def to_json(self) -> str: ...

class Bundle:
    def predict(self, X: Floats, Phi_A: Optional[Floats] = None) -> npt.NDArray[np.float64]: ...
    def projections(self, X: Floats, Phi_A: Optional[Floats] = None) -> npt.NDArray[np.float64]: ...
    @property
    def groups(self) -> List[int]: ...
    @property
    def constraint(self) -> ConstraintLearner: ...
    @property
    def policy(self) -> PolicyLearner: ...
    @property
    def report(self) -> Optional[Dict[str, Any]]: ...
    def save(self, path: Path) -> None: ...
    @staticmethod
    def load(path: Path) -> Bundle: ...

class Robot:
    @staticmethod
    def load(path: Path, tip: Optional[str] = None, base: Optional[str] = None) -> Robot: ...
    @property
    def name(self) -> str: ...
    @property
    def dof(self) -> int: ...
    @property
    def joint_names(self) -> List[str]: ...
    @property
    def limits(self) -> npt.NDArray[np.float64]: ...
    def forward(self, q: Floats) -> Tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]: ...
    def jacobian(self, q: Floats) -> npt.NDArray[np.float64]: ...
