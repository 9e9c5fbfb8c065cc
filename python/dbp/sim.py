"""The Bullet validation world of dbp (dbp/sim/*.h): scenarios, worlds, rendering, trials, rounds
and sweeps."""
from ._dbp import sim as _sim

globals().update({k: v for k, v in vars(_sim).items() if not k.startswith("__")})
__all__ = [k for k in vars(_sim) if not k.startswith("_")]
