from typing import Any, Callable, Optional, Sequence, Tuple, Union

import numpy as np
import numpy.typing as npt

__version__: str

ArrayLike = npt.ArrayLike
Fresnel = Union[str, Tuple[ArrayLike, ArrayLike], Tuple[str, ArrayLike]]

def models() -> list[str]: ...
def dielectric_models() -> list[str]: ...
def direction(theta_deg: ArrayLike, phi_deg: ArrayLike) -> npt.NDArray[np.float32]: ...

class Bsdf:
    def __init__(
        self,
        model: str = "cui2023",
        alpha: Union[float, Tuple[float, float]] = 0.5,
        distribution: str = "ggx",
        fresnel: Fresnel = "one",
        max_bounces: int = 10,
        estimator: Optional[str] = None,
        mis_pdf: Optional[str] = None,
        sampler: Optional[str] = None,
        uncorrelated: bool = False,
    ) -> None: ...
    @property
    def name(self) -> str: ...
    @property
    def is_stochastic(self) -> bool: ...
    @property
    def transmits(self) -> bool: ...
    def eval(self, wi: ArrayLike, wo: ArrayLike, seed: Union[int, ArrayLike] = 0, mode: str = "radiance", orders: int = 0) -> npt.NDArray[np.float32]: ...
    def pdf(self, wi: ArrayLike, wo: ArrayLike) -> npt.NDArray[np.float32]: ...
    def eval_pdf(self, wi: ArrayLike, wo: ArrayLike, seed: Union[int, ArrayLike] = 0, mode: str = "radiance") -> Tuple[npt.NDArray[np.float32], npt.NDArray[np.float32]]: ...
    def sample(self, wi: ArrayLike, u: Optional[ArrayLike] = None, seed: Union[int, ArrayLike] = 0, mode: str = "radiance") -> dict: ...
    def eval_spectral(self, wi: ArrayLike, wo: ArrayLike, eta: ArrayLike, k: ArrayLike, seed: Any = 0, mode: str = "radiance") -> npt.NDArray[np.float32]: ...
    def albedo(self, theta_deg: ArrayLike, samples: int = 100000, seed: int = 0) -> Tuple[npt.NDArray[np.float32], npt.NDArray[np.float32]]: ...

def render(
    scene: str = "spheres",
    spp: Optional[int] = None,
    model: Optional[str] = None,
    resolution: Optional[Tuple[int, int]] = None,
    seed: int = 1,
    max_depth: Optional[int] = None,
    client: Optional[Any] = None,
    passes_per_task: Optional[int] = None,
    progress: Optional[Callable[[int, int], None]] = None,
    color: Optional[str] = None,
) -> npt.NDArray[np.float32]: ...
def render_part(
    scene: str,
    first: int,
    end: int,
    model: Optional[str] = None,
    resolution: Optional[Tuple[int, int]] = None,
    seed: int = 1,
    max_depth: Optional[int] = None,
    color: Optional[str] = None,
) -> bytes: ...
def merge_parts(parts: Sequence[bytes]) -> Tuple[npt.NDArray[np.float32], int]: ...
def tables(
    families: Sequence[str] = ("conductor", "dielectric", "lobe"),
    quick: bool = False,
    effort: float = 1.0,
    seed: int = 1,
    client: Optional[Any] = None,
    jobs_per_task: Optional[int] = None,
    progress: Optional[Callable[[int, int], None]] = None,
) -> dict[str, Tuple[npt.NDArray[np.float32], npt.NDArray[np.float32]]]: ...
