import numpy as np

from intergen_phys.data.synthetic import walk
from intergen_phys.motion import canonical


def test_encode_decode_round_trip():
    joints = walk(60, heading=0.7, start=(1.0, -2.0))
    feats, yaw0, xz0 = canonical.encode(joints)
    assert feats.shape == (59, canonical.CANONICAL_DIM)
    back = canonical.decode(feats, yaw0, xz0)
    # float32 features of coordinates up to ~5 m: 5 * F32_EPS / 2 = 3e-7 per rounding, a few roundings
    # deep in decode's rotation -> ~1.2e-6 worst; 2e-6 (measured 1.5e-7 on AVX2 and scalar paths)
    np.testing.assert_allclose(back, joints[:-1], rtol=0, atol=2e-6)


def test_canonical_is_heading_invariant():
    a, _, _ = canonical.encode(walk(40, heading=0.0))
    b, _, _ = canonical.encode(walk(40, heading=2.0, start=(3.0, 1.0)))
    # the same canonical body from two headings: float rounding of the two rotations only (measured
    # 8e-16); 1e-5 would still fail a wrong heading by far (a 1 degree error moves joints ~1.7 cm)
    np.testing.assert_allclose(a[:, :67], b[:, :67], rtol=0, atol=1e-5)
