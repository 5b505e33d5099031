# Type stub of the pkmx package (docs/python.md).
import os
from typing import Any, Optional, Sequence, Tuple, Union

import numpy as np
import numpy.typing as npt

__version__: str

_Path = Union[str, os.PathLike[str]]
_Triples = npt.ArrayLike  # (N, 3) or (3,) float64

class Design:
    @property
    def offsets(self) -> Tuple[float, float, float]: ...
    @property
    def strokes(self) -> Tuple[float, float, float]: ...
    @property
    def crank_lengths(self) -> Tuple[float, float, float]: ...
    @property
    def coupler_lengths(self) -> Tuple[float, float, float]: ...
    @property
    def bases(self) -> npt.NDArray[np.float64]: ...  # (3, 2)
    @property
    def platform_joints(self) -> npt.NDArray[np.float64]: ...  # (3, 2)

class Job:
    @property
    def file(self) -> str: ...
    @property
    def modes(self) -> list[str]: ...
    @property
    def studies(self) -> list[str]: ...
    @property
    def text(self) -> str: ...
    def design(self, offsets: Optional[Sequence[float]] = None) -> Design: ...

def load_job(path: _Path) -> Job: ...
def inverse_kinematics(
    design: Design, poses: _Triples, mode: str = "-++", *, threads: Optional[int] = None
) -> dict[str, npt.NDArray[Any]]: ...
def evaluate(
    design: Design,
    p: _Triples,
    pdot: Optional[_Triples] = None,
    pddot: Optional[_Triples] = None,
    mode: str = "-++",
    axis_vel: Optional[_Triples] = None,
    axis_acc: Optional[_Triples] = None,
    *,
    threads: Optional[int] = None,
) -> dict[str, npt.NDArray[Any]]: ...
def buildable(
    design: Design,
    p: _Triples,
    pdot: Optional[_Triples] = None,
    pddot: Optional[_Triples] = None,
    mode: str = "-++",
    moving: Sequence[bool] = (False, False, False),
) -> dict[str, Any]: ...
def explore(
    job: _Path, out: _Path, threads: Optional[int] = None, *, block: int = 4096, deflate: int = 1, resume: bool = False
) -> str: ...
def optimise(job: _Path, out: _Path, threads: Optional[int] = None, seed: Optional[int] = None) -> str: ...
def summary(path: _Path) -> list[dict[str, Any]]: ...
