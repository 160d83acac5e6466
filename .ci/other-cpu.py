"""Print the numpy SIMD targets this machine runs beyond numpy's baseline (for
NPY_DISABLE_CPU_FEATURES), or nothing where there are none or numpy does not say."""

try:
    from numpy._core._multiarray_umath import __cpu_dispatch__, __cpu_features__
except ImportError:  # another numpy layout: nothing to disable
    __cpu_dispatch__, __cpu_features__ = [], {}
print(" ".join(x for x in __cpu_dispatch__ if __cpu_features__.get(x)))
