"""DBP: depth-difference-image bin picking (Jo & Song 2020) in Python.

The planner and each of its stages on numpy arrays, and (dbp.sim) the Bullet validation world.
Everything is implemented by the C++ library; this package is its binding (dbp._dbp).
"""
from ._dbp import *  # noqa: F401,F403
from ._dbp import __version__, has_sim  # noqa: F401
