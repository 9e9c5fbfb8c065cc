# Type stubs of dbp.sim, the Bullet validation world. Frames: world W (z up, floor at z = 0),
# camera C (OpenCV); poses are 4x4 homogeneous transforms (X_WC = camera in world).
import os
from typing import Any, Callable, Dict, List, Mapping, Optional, Sequence, Tuple, Union

import numpy as np
import numpy.typing as npt

from . import Grasp, Intrinsics, PlannerOptions, PlanResult

PathLike = Union[str, os.PathLike]
# (depth, intrinsics, mask[, background=, seed=]) -> a grasp, a list of them, a result or None.
PythonPlanner = Callable[..., Union[None, Grasp, Sequence[Grasp], PlanResult]]

def builtin_scenarios() -> List[str]: ...

class Scenario:
    name: str
    description: str
    source: str
    draw: int
    planner_yaml: str
    @property
    def pool_size(self) -> int: ...
    def build_scene(self, seed: int) -> Scene: ...

def load_scenario(name_or_path: PathLike) -> Scenario: ...

class Scene:
    name: str
    gripper_urdf: str
    @property
    def object_names(self) -> List[str]: ...
    @property
    def intrinsics(self) -> Intrinsics: ...
    @property
    def X_WC(self) -> np.ndarray: ...

class GripperModel:
    source: str
    @property
    def max_opening_m(self) -> float: ...
    @property
    def min_opening_m(self) -> float: ...
    @property
    def finger_length_below_palm_m(self) -> float: ...

def load_gripper(path: PathLike) -> GripperModel: ...
def scene_gripper(scene: Scene) -> GripperModel: ...

class Frame:
    @property
    def depth_m(self) -> np.ndarray: ...
    @property
    def ids(self) -> np.ndarray: ...
    @property
    def mask(self) -> np.ndarray: ...
    intrinsics: Intrinsics
    @property
    def X_WC(self) -> np.ndarray: ...

class WorldSnapshot:
    @property
    def present(self) -> List[bool]: ...

class World:
    def __init__(self, scene: Union[Scene, Scenario, PathLike], seed: int = ...) -> None: ...
    @property
    def scene(self) -> Scene: ...
    def populate(self, seed: int) -> Dict[str, Any]: ...
    def settle(self) -> Dict[str, Any]: ...
    def step(self, steps: int = ...) -> None: ...
    @property
    def object_count(self) -> int: ...
    def present_ids(self) -> List[int]: ...
    def is_present(self, id: int) -> bool: ...
    def remove_object(self, id: int) -> None: ...
    def object_pose(self, id: int) -> np.ndarray: ...
    def place_object(self, id: int, X_WO: npt.ArrayLike) -> None: ...
    def snapshot(self) -> WorldSnapshot: ...
    def restore(self, snapshot: WorldSnapshot) -> None: ...
    def rebuild(self) -> None: ...
    @property
    def container_interior(self) -> Tuple[np.ndarray, np.ndarray]: ...
    def render(self) -> Frame: ...

class WorldGrasp:
    p_WG: np.ndarray
    yaw_rad: float
    width_m: float
    def __init__(self, **fields: Any) -> None: ...
    def validate(self) -> None: ...
    def to_dict(self) -> Dict[str, Any]: ...

def to_world_grasp(grasp: Grasp, X_WC: npt.ArrayLike) -> WorldGrasp: ...

class TrialOptions:
    time_step_s: float
    descent_step_m: float
    start_clearance_m: float
    start_height_m: Optional[float]
    on_descent_contact: str
    descent_speed_mps: float
    push_force_limit_n: float
    floor_contact_height_m: float
    closing_speed_mps: float
    grip_force_n: float
    stall_speed_mps: float
    stall_steps: int
    max_close_time_s: float
    squeeze_time_s: float
    lift_height_m: float
    lift_time_s: float
    hold_time_s: float
    success_lift_m: float
    min_finger_gap_m: float
    dynamic_margin_m: float
    freeze_distant_objects: bool
    freeze_when_clear: bool
    clear_margin_m: float
    def __init__(self, **fields: Any) -> None: ...
    def validate(self) -> None: ...
    def to_dict(self) -> Dict[str, Any]: ...

class TrialResult:
    @property
    def outcome(self) -> str: ...
    @property
    def success(self) -> bool: ...
    reason: str
    held_ids: List[int]
    descent_blocked: bool
    start_z_m: float
    target_z_m: float
    stop_z_m: float
    steps: int
    wall_time_ms: float
    def to_dict(self) -> Dict[str, Any]: ...

def run_trial(world: World, grasp: Union[Grasp, WorldGrasp], *,
              options: Optional[TrialOptions] = ..., gripper: Union[None, GripperModel, PathLike] = ...,
              rebuild: bool = ...) -> TrialResult: ...

class RoundOptions:
    planner: PlannerOptions
    trial: TrialOptions
    noise: str
    max_attempts: int
    max_consecutive_failures: int
    failure_memory: bool
    avoid_radius_m: float
    forget: str
    use_background: bool
    rebuild_before_trial: bool
    def __init__(self, **fields: Any) -> None: ...
    def validate(self) -> None: ...
    def to_dict(self) -> Dict[str, Any]: ...

class Attempt:
    index: int
    grasp: Grasp
    world_grasp: WorldGrasp
    target_id: int
    trial: TrialResult
    removed_ids: List[int]
    objects_before: int
    render_ms: float
    plan_ms: float
    trial_ms: float
    settle_ms: float
    settle_steps: int

class RoundResult:
    @property
    def stop(self) -> str: ...
    message: str
    @property
    def method(self) -> str: ...
    seed: int
    attempts: List[Attempt]
    objects_at_start: int
    objects_left: int
    successes: int
    @property
    def success_rate(self) -> float: ...
    def to_dict(self) -> Dict[str, Any]: ...
    def to_json(self) -> str: ...
    def summary(self) -> str: ...

def run_round(world: World, options: Optional[RoundOptions] = ..., seed: int = ..., *,
              planner: Optional[PythonPlanner] = ...,
              gripper: Union[None, GripperModel, PathLike] = ...,
              on_attempt: Optional[Callable[[Attempt, Frame, PlanResult], Any]] = ...) -> RoundResult: ...

class SweepOptions:
    scenario: str
    methods: List[str]
    gmm_modes: List[str]
    seeds: str
    shard: str
    jobs: int
    noise: str
    config_path: str
    max_attempts: int
    max_consecutive_failures: int
    failure_memory: bool
    avoid_radius_m: float
    forget: str
    external_timeout_s: float
    descent: str
    push_force_limit_n: float
    freeze_when_clear: bool
    frames_dir: str
    def __init__(self, **fields: Any) -> None: ...
    def validate(self) -> None: ...
    def to_dict(self) -> Dict[str, Any]: ...

class SweepResult:
    @property
    def attempts(self) -> List[Dict[str, Any]]: ...
    @property
    def rounds(self) -> List[Dict[str, Any]]: ...
    @property
    def wall_time_s(self) -> float: ...
    @property
    def run_info(self) -> Dict[str, Any]: ...
    def summary(self) -> Dict[str, Any]: ...
    def summary_markdown(self) -> str: ...

def sweep(options: Optional[SweepOptions] = ..., *,
          planners: Optional[Mapping[str, PythonPlanner]] = ..., out: Optional[PathLike] = ...,
          command: str = ..., progress: Optional[Callable[[Dict[str, Any]], Any]] = ...,
          **fields: Any) -> SweepResult: ...
