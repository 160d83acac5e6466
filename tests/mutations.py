"""Hypothesis strategies that mutate a valid spec: shared by the CLI and spec fuzz tests."""

import copy

from hypothesis import strategies as st

DELETE = "__delete__"

def nest(depth: int, leaf=1):
    """``leaf`` inside ``depth`` nested lists."""
    v = leaf
    for _ in range(depth):
        v = [v]
    return v


#: values an adversary writes: integers beyond float range (str->int keeps to 4000 digits,
#: below Python's 4300-digit limit; longer literals are tested on YAML text), subnormal
#: and underflowing floats, nesting past the parser's depth limit, quantities that
#: overflow or underflow in SI units
HOSTILE = st.one_of(
    st.integers(min_value=-10**400, max_value=10**400),
    st.sampled_from([10**309, -10**309, 2**1024, 10**4000, 2**53 + 1, 10**21]),
    st.floats(min_value=-2.2250738585072014e-308, max_value=2.2250738585072014e-308),
    st.sampled_from([5e-324, -5e-324, 1e-310, 2.2250738585072014e-308, 1.7976931348623157e308]),
    st.integers(1, 120).map(nest),
    st.sampled_from(["1e-320 V", "1e400 V", "-1e-310 dB", "4e-324 V", "1e-300 nV", "1e308 kHz", "1e-9 sigma",
                     "1e-300 sigma", "0.999999999999999999", "-100 dBFS", "1e-320 deg", "1" + "0" * 400 + " V"]),
)

VALUES = st.one_of(
    HOSTILE,
    st.none(), st.booleans(), st.integers(-10**6, 10**6), st.floats(allow_nan=True, allow_infinity=True),
    st.text(max_size=12),
    st.sampled_from(["1 V", "-3 dB", "3 deg", "0 V", "-1 mV", "5 mV", "5 nV/sqrt(Hz)", "100 Hz", "1 sigma",
                     "3 sigma", "0.9973", "rotation", "max_amplitude", "2 arcsec", "-120 dB", "nan V",
                     "1e400 V", "..", "{from: 1}", "x"]),
    st.lists(st.sampled_from(["-80 dB", "-100 dB", 3, "x"]), max_size=3),
    st.dictionaries(st.sampled_from(["from", "to", "step", "num", "min", "max", "x"]),
                    st.sampled_from(["-80 dB", "-90 dB", "1 dB", 0, "1 V", 2]), max_size=4),
)


def key_paths(d, prefix=()):
    """Every key path of a nested mapping, parents before children."""
    for k, v in d.items():
        yield prefix + (k,)
        if isinstance(v, dict):
            yield from key_paths(v, prefix + (k,))


def mutations(paths, min_size=0):
    """Lists of (key path, new value or DELETE)."""
    return st.lists(st.tuples(st.sampled_from(list(paths) + [("extra",), ("target", "typo")]),
                              st.one_of(VALUES, st.just(DELETE))), min_size=min_size, max_size=3)


def apply(base: dict, muts) -> dict:
    """A deep copy of ``base`` with the mutations applied."""
    d = copy.deepcopy(base)
    for path, value in muts:
        node = d
        for p in path[:-1]:
            if not isinstance(node.get(p), dict):
                node[p] = {}
            node = node[p]
        if value == DELETE:
            node.pop(path[-1], None)
        else:
            node[path[-1]] = value
    return d
