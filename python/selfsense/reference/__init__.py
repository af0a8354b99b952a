"""Pure-Python reference implementations of every fast path in :mod:`selfsense._core`.

Plain loops over :mod:`math` and :mod:`cmath`, no numpy inside the kernels: slow, but
short enough to read against the equations. The tests check the core against them.
"""
