"""Type stubs of the fes extension module (python/py_*.c).

Units: time ms, force N, current mA, width us; gains alpha per N, per pulse
(with ref_angle=True per degree); the knee's angle deg, velocity deg/s, torque N m.
"""
from typing import Any, Mapping, Sequence, Tuple, Union

import numpy as np
import numpy.typing as npt

__version__: str

ArrayLike = npt.ArrayLike
Array = npt.NDArray[np.float64]
# A preset name ('paper', 'ding2003', ...), a model JSON file, or a dict
# {"params": {"A", "tau1", "tau2", "Km", "R0", "tau_c"}, ...}.
Model = Union[str, Mapping[str, Any]]
Joint = Union[str, Mapping[str, Any], None]
# A SPEC string ("cft30:1000,rest:500") or {"t_ms": ..., "alpha" | "current_ma": ...,
# "width_us": ..., "end_ms": float}.
Train = Union[str, Mapping[str, Any]]
# A REF string ("80@1000,130@1000") or {"t_ms": ..., "ref_n": ...}.
Ref = Union[str, Mapping[str, ArrayLike]]
# (Kp, Ki, Kd), a dict with Kp, Ki, Kd (a tune result), "KP,KI,KD" or a file.
Gains = Union[Tuple[float, float, float], Sequence[float], Mapping[str, Any], str]
Record = Union[Tuple[ArrayLike, ArrayLike, Train], Tuple[ArrayLike, ArrayLike, Train, str]]
Named = Union[str, Mapping[str, Any]]

class Error(ValueError):
    """Bad input: the library's message ("source:line: what")."""
    code: int

def presets() -> list[str]: ...
def joint_presets() -> list[str]: ...
def model(model: Model, *, joint: Joint = None) -> dict[str, Any]: ...
def simulate(model: Model, train: Train, sample_ms: float = 1, until_ms: float | None = None,
             *, dt: float = 0, noise: float = 0, seed: int = 1, joint: Joint = None,
             angle: float | None = None, i_ident: float = 50) -> dict[str, Array]: ...
def identify(data: Sequence[Record], *, model: Model | None = None,
             free: int | str | Sequence[str] = 4, fix: Named | None = None,
             bounds: Named | None = None, pso: str = "constriction", runs: int = 10,
             swarm: int = 10, iters: int = 100, seed: int = 1, refine: str = "lm",
             space: str | None = None, threads: int = 0, fresh_ms: float = 2000,
             dt: float = 0, baseline: str | float | None = None,
             joint: Joint = None) -> dict[str, Any]: ...
def validate(model: Model, data: Sequence[Record], *,
             baseline: str | float | None = None, joint: Joint = None) -> dict[str, Any]: ...
def tune(model: Model, period_ms: float, refs: Ref | Sequence[Ref], *, runs: int = 1,
         swarm: int = 10, iters: int = 100, seed: int = 1, pso: str = "ldiw",
         bounds: Named | None = None, effort: float = 0, threads: int = 1,
         noise_seed: int | None = None, refine: str | None = None, refine_evals: int = 300,
         alpha_max: float | None = None, alpha_min: float = 0,
         anti_windup: str = "clamp", kb: float = 1, derivative: str = "measurement",
         integral: str = "sum", i_ident: float = 50, i_max: float = 130,
         rate_max: float = 0, soft_start: int = 0, delay: int = 0, noise: float = 0,
         dt: float = 0, actuate: str = "current", current: float | None = None,
         width_min: float = 20, width_max: float = 500, joint: Joint = None,
         ref_angle: bool = False, angle_min: float = 0) -> dict[str, Any]: ...
def control(model: Model, gains: Gains | None, period_ms: float, ref: Ref, *, seed: int = 1,
            volts_per_ma: float | None = None, pulse_width: float | None = None,
            controller: str = "pid", horizon: int | None = None, plant: Model | None = None,
            alpha_max: float | None = None, alpha_min: float = 0,
            anti_windup: str = "clamp", kb: float = 1, derivative: str = "measurement",
            integral: str = "sum", i_ident: float = 50, i_max: float = 130,
            rate_max: float = 0, soft_start: int = 0, delay: int = 0, noise: float = 0,
            dt: float = 0, actuate: str = "current", current: float | None = None,
            width_min: float = 20, width_max: float = 500, w_rate: float | None = None,
            w_effort: float = 0, joint: Joint = None, ref_angle: bool = False,
            angle_min: float = 0) -> dict[str, Any]: ...
def population(model: Model, spread: Mapping[str, float], subjects: int, seed: int = 1,
               gains: Gains | None = None, tune: bool = False, nmpc: bool = False,
               ref: str = "80@1000,130@1000,180@1000", period_ms: float = 20,
               client: Any = None, fatigue: bool = True, chunk: int = 0, threads: int = 0,
               corr: Mapping[Any, float] | None = None,
               resample: Mapping[str, ArrayLike] | None = None, joint: Joint = None,
               ref_angle: bool = False, angle_min: float = 0) -> dict[str, Any]: ...

class Sim:
    """One simulated muscle for custom loops."""
    def __init__(self, model: Model, dt: float = 0, *, joint: Joint = None) -> None: ...
    def advance(self, t_ms: float) -> float: ...
    def pulse(self, scale: float | None = 1.0, width_us: float | None = None,
              current_ma: float | None = None) -> None: ...
    def reset(self) -> None: ...
    def hold_angle(self, theta_deg: float) -> None: ...
    @property
    def force(self) -> float: ...
    @property
    def cn(self) -> float: ...
    @property
    def t_ms(self) -> float: ...
    @property
    def stim(self) -> float: ...
    @property
    def n_pulses(self) -> int: ...
    @property
    def theta_deg(self) -> float: ...
    @property
    def omega_deg_s(self) -> float: ...
    @property
    def torque_nm(self) -> float: ...
    @property
    def activation(self) -> float: ...
    @property
    def fitness(self) -> float: ...
