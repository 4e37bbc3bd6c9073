from os import PathLike
from typing import Any, Iterable, Mapping, Optional, Sequence, Union

import numpy as np
import numpy.typing as npt

Path = Union[str, "PathLike[str]"]
Plan = dict[str, Any]

class Planner:
    def __init__(self, model: Optional[Path] = ..., samples: Optional[int] = ...) -> None: ...
    def plan(
        self,
        points: npt.ArrayLike,
        segments: npt.ArrayLike,
        labels: Mapping[int, str],
        goal: str,
        env: Iterable[int] = ...,
        camera: Optional[Sequence[float]] = ...,
        seed: int = ...,
        samples: Optional[int] = ...,
        top: Optional[int] = ...,
        retries: Optional[int] = ...,
        settle: Optional[bool] = ...,
        move: Optional[Iterable[str]] = ...,
        up: Optional[Sequence[float]] = ...,
        camera_to_world: Optional[npt.ArrayLike] = ...,
    ) -> Plan: ...
    def plan_file(
        self,
        path: Path,
        goal: str,
        seed: int = ...,
        samples: Optional[int] = ...,
        top: Optional[int] = ...,
        retries: Optional[int] = ...,
        settle: Optional[bool] = ...,
        move: Optional[Iterable[str]] = ...,
        up: Optional[Sequence[float]] = ...,
        camera_to_world: Optional[npt.ArrayLike] = ...,
    ) -> Plan: ...

def read_ply(path: Path) -> dict[str, Any]: ...
