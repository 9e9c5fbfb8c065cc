# Type stubs of the dbp package (the extension dbp._dbp, re-exported). Units are in the names:
# _m metres, _px pixels, _deg degrees. Arrays: depth images are float32 (H, W) metres.
import os
from typing import Any, Dict, Iterable, List, Mapping, Optional, Sequence, Tuple, Union

import numpy as np
import numpy.typing as npt

from . import sim as sim

__version__: str
has_sim: bool

ArrayLike = npt.ArrayLike
PathLike = Union[str, os.PathLike]
IntrinsicsLike = Union["Intrinsics", Mapping[str, float], npt.ArrayLike]
ConfigLike = Union[None, "PlannerOptions", Mapping[str, Any], PathLike]
AvoidLike = Union["AvoidPlace", Mapping[str, Any], Tuple[npt.ArrayLike, float]]

class IoError(OSError): ...

class Intrinsics:
    fx: float
    fy: float
    cx: float
    cy: float
    width: int
    height: int
    def __init__(self, *, fx: float, fy: float, cx: float, cy: float, width: int = ...,
                 height: int = ...) -> None: ...
    @property
    def K(self) -> np.ndarray: ...
    @staticmethod
    def from_value(value: IntrinsicsLike) -> Intrinsics: ...
    def validate(self) -> None: ...
    def to_dict(self) -> Dict[str, float]: ...

class AvoidPlace:
    p_C: np.ndarray
    radius_m: float
    def __init__(self, p_C: npt.ArrayLike, radius_m: float = ...) -> None: ...

class _Options:
    def validate(self) -> None: ...
    def to_dict(self) -> Dict[str, Any]: ...

class DepthFilterOptions(_Options):
    keep_fraction: float
    background_tolerance_m: float
    def __init__(self, *, keep_fraction: float = ..., background_tolerance_m: float = ...) -> None: ...

class DbscanOptions(_Options):
    eps_px: float
    min_samples: int
    def __init__(self, *, eps_px: float = ..., min_samples: int = ...) -> None: ...

class RegionOptions(_Options):
    top_band_m: float
    def __init__(self, *, top_band_m: float = ...) -> None: ...

class CandidateOptions(_Options):
    num_angles: int
    def __init__(self, *, num_angles: int = ...) -> None: ...

class DdiOptions(_Options):
    window: int
    def __init__(self, *, window: int = ...) -> None: ...

class GmmOptions(_Options):
    max_iterations: int
    tolerance: float
    variance_floor: float
    def __init__(self, *, max_iterations: int = ..., tolerance: float = ...,
                 variance_floor: float = ...) -> None: ...

class EvaluatorOptions(_Options):
    max_opening_m: float
    c_px: float
    c_fraction: float
    sample_step_px: float
    gmm_mode: str
    gmm: GmmOptions
    def __init__(self, *, max_opening_m: float = ..., c_px: float = ..., c_fraction: float = ...,
                 sample_step_px: float = ..., gmm_mode: str = ...,
                 gmm: Union[GmmOptions, Mapping[str, Any]] = ...) -> None: ...

class ModifierOptions(_Options):
    margin_m: float
    max_opening_m: float
    fixed_width_m: float
    skip_too_wide: bool
    def __init__(self, *, margin_m: float = ..., max_opening_m: float = ...,
                 fixed_width_m: float = ..., skip_too_wide: bool = ...) -> None: ...

class ReachOptions(_Options):
    k: float
    min_grip_depth_m: float
    max_grip_depth_m: float
    def __init__(self, *, k: float = ..., min_grip_depth_m: float = ...,
                 max_grip_depth_m: float = ...) -> None: ...

class PlannerOptions(_Options):
    method: str
    seed: int
    grasps_per_cluster: int
    filter: DepthFilterOptions
    dbscan: DbscanOptions
    regions: RegionOptions
    candidates: CandidateOptions
    ddi: DdiOptions
    evaluator: EvaluatorOptions
    modifier: ModifierOptions
    reach: ReachOptions
    def __init__(self, *, method: str = ..., seed: int = ..., grasps_per_cluster: int = ...,
                 filter: Union[DepthFilterOptions, Mapping[str, Any]] = ...,
                 dbscan: Union[DbscanOptions, Mapping[str, Any]] = ...,
                 regions: Union[RegionOptions, Mapping[str, Any]] = ...,
                 candidates: Union[CandidateOptions, Mapping[str, Any]] = ...,
                 ddi: Union[DdiOptions, Mapping[str, Any]] = ...,
                 evaluator: Union[EvaluatorOptions, Mapping[str, Any]] = ...,
                 modifier: Union[ModifierOptions, Mapping[str, Any]] = ...,
                 reach: Union[ReachOptions, Mapping[str, Any]] = ...) -> None: ...
    def to_yaml(self) -> str: ...
    @staticmethod
    def from_yaml(text: str, source: str = ...) -> PlannerOptions: ...
    @staticmethod
    def load(path: PathLike) -> PlannerOptions: ...

class CostTerms:
    @property
    def p(self) -> np.ndarray: ...
    @property
    def h_m(self) -> np.ndarray: ...
    @property
    def x_px(self) -> np.ndarray: ...
    d_p: float
    d_h: float
    w_c: float
    x_d: float
    e: float
    num_samples: int
    gmm_iterations: int
    gmm_converged: bool

class Grasp(_Options):
    cluster_id: int
    angle_index: int
    center_px: np.ndarray
    angle_deg: float
    width_px: float
    width_m: float
    reach_depth_m: float
    position_m: np.ndarray
    rotation: np.ndarray
    score: float
    terms: CostTerms
    def __init__(self, **fields: Any) -> None: ...
    @staticmethod
    def top_down(center_px: npt.ArrayLike, angle_deg: float, width_m: float,
                 reach_depth_m: float, intrinsics: IntrinsicsLike, score: float = ...) -> Grasp: ...

class PixelSet:
    width: int
    height: int
    threshold_m: float
    num_valid: int
    @property
    def pixels(self) -> np.ndarray: ...
    @property
    def depth_m(self) -> np.ndarray: ...
    def __len__(self) -> int: ...
    def to_mask(self) -> np.ndarray: ...

class Clusters:
    num_clusters: int
    num_noise: int
    @property
    def labels(self) -> np.ndarray: ...
    @property
    def is_core(self) -> np.ndarray: ...

class Region:
    id: int
    num_pixels: int
    median_depth_m: float
    min_depth_m: float
    max_depth_m: float
    @property
    def centroid_px(self) -> np.ndarray: ...
    @property
    def bbox(self) -> Tuple[int, int, int, int]: ...
    @property
    def members(self) -> np.ndarray: ...

class Candidate:
    region_index: int
    cluster_id: int
    angle_index: int
    angle_deg: float
    width_px: float
    @property
    def center_px(self) -> np.ndarray: ...

class ScoredCandidate:
    candidate: Candidate
    x_l_px: float
    terms: CostTerms

class Profile:
    def __init__(self, t_px: Sequence[float], ddi_m: Sequence[float]) -> None: ...
    @property
    def t_px(self) -> np.ndarray: ...
    @property
    def ddi_m(self) -> np.ndarray: ...

class GaussianComponent:
    weight: float
    mean: np.ndarray
    covariance: np.ndarray

class GmmFit:
    components: List[GaussianComponent]
    log_likelihood_history: List[float]
    log_likelihood: float
    iterations: int
    converged: bool
    @property
    def assignment(self) -> np.ndarray: ...

class ModifiedGrasp:
    extent_px: float
    width_px: float
    width_m: float
    clamped: bool
    @property
    def center_px(self) -> np.ndarray: ...

class PlanResult:
    @property
    def status(self) -> str: ...
    @property
    def ok(self) -> bool: ...
    @property
    def message(self) -> str: ...
    @property
    def method(self) -> str: ...
    @property
    def timing_ms(self) -> Dict[str, float]: ...
    @property
    def grasps(self) -> List[Grasp]: ...
    @property
    def total_grasps(self) -> int: ...
    @staticmethod
    def from_grasps(grasps: Sequence[Grasp], method: str = ..., message: str = ...) -> PlanResult: ...
    def to_json(self, indent: int = ...) -> str: ...
    @property
    def kept(self) -> PixelSet: ...
    @property
    def kept_mask(self) -> Optional[np.ndarray]: ...
    @property
    def labels(self) -> Optional[np.ndarray]: ...
    @property
    def ddi(self) -> Optional[np.ndarray]: ...
    @property
    def clusters(self) -> Clusters: ...
    @property
    def regions(self) -> List[Region]: ...
    @property
    def candidates(self) -> List[ScoredCandidate]: ...

def plan(depth: ArrayLike, intrinsics: IntrinsicsLike, *,
         roi: Optional[Tuple[int, int, int, int]] = ..., mask: Optional[ArrayLike] = ...,
         background: Optional[ArrayLike] = ..., method: Optional[str] = ...,
         config: ConfigLike = ..., seed: Optional[int] = ..., top: int = ...,
         depth_scale: float = ..., avoid: Optional[Iterable[AvoidLike]] = ...) -> PlanResult: ...

def filter_depth(depth: ArrayLike, *, roi: Optional[Tuple[int, int, int, int]] = ...,
                 mask: Optional[ArrayLike] = ..., background: Optional[ArrayLike] = ...,
                 options: Optional[DepthFilterOptions] = ..., depth_scale: float = ...) -> PixelSet: ...
def dbscan(points: Union[PixelSet, ArrayLike], width: Optional[int] = ...,
           height: Optional[int] = ..., options: Optional[DbscanOptions] = ...) -> Clusters: ...
def describe_regions(pixels: PixelSet, clusters: Clusters) -> List[Region]: ...
def label_image(pixels: PixelSet, clusters: Clusters) -> np.ndarray: ...
def keep_cluster_tops(pixels: PixelSet, clusters: Clusters, band_m: float) -> PixelSet: ...
def grow_cluster_tops(pixels: PixelSet, clusters: Clusters, candidates: PixelSet,
                      band_m: float) -> PixelSet: ...
def generate_candidates(regions: Sequence[Region],
                        options: Optional[CandidateOptions] = ...) -> List[Candidate]: ...
def ddi(depth: ArrayLike, options: Optional[DdiOptions] = ...,
        depth_scale: float = ...) -> np.ndarray: ...
def sample_profile(ddi: ArrayLike, center_px: ArrayLike, angle_deg: float, length_px: float,
                   step_px: float = ...) -> Profile: ...
def evaluate_profile(profile: Profile, x_l_px: float,
                     options: Optional[EvaluatorOptions] = ...) -> CostTerms: ...
def evaluate(ddi: ArrayLike, regions: Sequence[Region], candidates: Sequence[Candidate],
             fx: float, options: Optional[EvaluatorOptions] = ...) -> List[ScoredCandidate]: ...
def width_index(x_d_px: float, c_px: float, x_l_px: float) -> float: ...
def fit_gmm_2d(points: ArrayLike, k: int, options: Optional[GmmOptions] = ...) -> GmmFit: ...
def fit_gmm_1d_weighted(x: Sequence[float], w: Sequence[float], k: int,
                        options: Optional[GmmOptions] = ...) -> GmmFit: ...
def modify_grasp(labels: ArrayLike, region: Region, center_px: ArrayLike, angle_deg: float,
                 fx: float, options: Optional[ModifierOptions] = ...) -> ModifiedGrasp: ...
def reach_depth(region: Region, options: Optional[ReachOptions] = ...) -> float: ...
def pca_angle_deg(pixels: PixelSet, region: Region) -> float: ...
def random_angle_deg(seed: int) -> float: ...
def back_project(intrinsics: IntrinsicsLike, uv: ArrayLike, z_m: float) -> np.ndarray: ...

def load_depth(path: PathLike, depth_scale: float = ...) -> np.ndarray: ...
def load_mask(path: PathLike) -> np.ndarray: ...
def load_intrinsics(path: PathLike) -> Intrinsics: ...
def save_png(path: PathLike, image: np.ndarray) -> None: ...
def save_npy(path: PathLike, image: ArrayLike) -> None: ...
def draw_overlay(depth: ArrayLike, intrinsics: IntrinsicsLike, result: PlanResult, *,
                 top_n: int = ..., draw_candidates: bool = ...,
                 depth_scale: float = ...) -> np.ndarray: ...
