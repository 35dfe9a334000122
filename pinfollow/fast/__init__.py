"""The compiled twins of the law: numba kernels of the control tick, and float arithmetic.

:mod:`.kernels` runs the hot path of eq. 4-6 (the intent filter's tick, the paper
leader's, the safety stage's checks) as numba functions on packed buffers when numba is
installed; :mod:`.smallmath` does the same small linear algebra on Python floats. Both are
checked against the NumPy reference of :mod:`pinfollow.law` (tests/fast/).

Layer: the lowest of the package after :mod:`pinfollow.errors`; it imports nothing of
pinfollow.
"""
