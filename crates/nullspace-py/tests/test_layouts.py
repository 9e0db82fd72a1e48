"""Array layouts numpy produces: misaligned views are read like aligned copies, strided views are
refused with a ValueError (never a PanicException)."""

import numpy as np
import pytest

import nullspace as ns


def misaligned(a):
    """`a` in a buffer at an odd byte offset (as np.frombuffer of a packed record gives)."""
    buf = np.zeros(a.nbytes + 1, dtype=np.uint8)
    m = np.frombuffer(buf[1:].data, dtype=a.dtype).reshape(a.shape)
    m[...] = a
    assert not m.flags.aligned
    return m


@pytest.mark.parametrize("key", ["X", "U", "constraint"])
def test_misaligned_arrays_give_the_aligned_answer(t32, key):
    data = {k: t32[k] for k in ("X", "U", "constraint")}
    want = ns.ConstraintLearner("identity", dim=2).fit(data["X"], data["U"], groups=data["constraint"])
    data[key] = misaligned(data[key])
    got = ns.ConstraintLearner("identity", dim=2).fit(data["X"], data["U"], groups=data["constraint"])
    x = t32["X"][:5]
    g = int(t32["constraint"][0])
    assert np.array_equal(got.projection(x, group=g), want.projection(x, group=g))


def test_strided_views_are_a_value_error(t32):
    with pytest.raises(ValueError, match="not contiguous"):
        ns.ConstraintLearner("identity", dim=2).fit(t32["X"][:, ::2], t32["U"][:, ::2], groups=t32["constraint"])
    with pytest.raises(ValueError):
        ns.ConstraintLearner("identity", dim=2).fit(t32["X"], t32["U"], groups=t32["constraint"][::2])
