import numpy as np
import pytest
import torch

from intergen_phys.errors import DatasetError
from intergen_phys.motion.normalizer import Normalizer


def test_official_normalizer_round_trip(reference, tmp_path):
    ref = reference("normalizer")
    np.save(tmp_path / "global_mean.npy", ref["mean"])
    np.save(tmp_path / "global_std.npy", ref["std"])
    norm = Normalizer.load_official(tmp_path / "global_mean.npy", tmp_path / "global_std.npy")
    x = np.random.default_rng(0).normal(size=(5, 2, 262)).astype(np.float32)
    # element-wise (a subtraction and a division): two float32 roundings, 2 * F32_EPS / 2 = 1.2e-7
    # relative; rtol 1e-6 allows a division done as a multiplication by the reciprocal (one more)
    np.testing.assert_allclose(norm.normalize(x), (x - ref["mean"]) / ref["std"], rtol=1e-6)
    # the round trip: four roundings on values up to |x| + |mean| ~ 6: 4 * 6 * 6e-8 = 1.4e-6 (measured
    # 4.8e-7); 1e-5 leaves a margin and still fails a wrong std (std >= 7.4e-3 here, errors of 1e-2)
    np.testing.assert_allclose(norm.denormalize(norm.normalize(x)), x, rtol=0, atol=1e-5)
    xt = torch.from_numpy(x)
    np.testing.assert_allclose(norm.normalize(xt).numpy(), norm.normalize(x), rtol=1e-6)  # as above
    # The official statistics are left/right symmetric: mirroring x negates mean x-components.
    assert ref["mean"].shape == (262,)


def test_fit_save_load(tmp_path):
    rng = np.random.default_rng(1)
    data = [rng.normal(2.0, 3.0, size=(50, 262)), rng.normal(2.0, 3.0, size=(40, 2, 262))]
    data[0][:, 258] = 1.0  # a constant dim gets std 1
    data[1][..., 258] = 1.0
    norm = Normalizer.fit(data)
    assert norm.std[258] == 1.0
    frames = np.concatenate([data[0], data[1].reshape(-1, 262)])  # every person-frame counts once
    # float32 statistics of 130 values against numpy's float64 ones: a sum of N = 130 terms,
    # N * F32_EPS = 1.6e-5 at worst, sqrt(N) * F32_EPS = 1.4e-6 typically (pairwise: less); std takes a
    # square root of a variance (half the relative error) of values of mean 2, std 3
    np.testing.assert_allclose(norm.mean, frames.mean(axis=0), rtol=1e-5)
    np.testing.assert_allclose(norm.std[:258], frames[:, :258].std(axis=0), rtol=1e-5)
    assert np.all(np.abs(norm.std[:258] - 3.0) < 0.6)
    norm.save(tmp_path / "n.npz")
    again = Normalizer.load(tmp_path / "n.npz")
    np.testing.assert_array_equal(again.mean, norm.mean)
    np.testing.assert_array_equal(again.std, norm.std)


def test_bad_normalizer_files(tmp_path):
    np.save(tmp_path / "short.npy", np.zeros(10))
    np.save(tmp_path / "ok.npy", np.ones(262))
    with pytest.raises(DatasetError, match="262"):
        Normalizer.load_official(tmp_path / "short.npy", tmp_path / "ok.npy")
    with pytest.raises(DatasetError, match="not found"):
        Normalizer.load_official(tmp_path / "missing.npy", tmp_path / "ok.npy")
    (tmp_path / "junk.npz").write_bytes(b"not a zip")
    with pytest.raises(DatasetError, match="junk.npz"):
        Normalizer.load(tmp_path / "junk.npz")
