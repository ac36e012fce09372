"""Evaluation parity: the metrics against metrics.npz, InterCLIP against evaluator.npz."""

import ast

import numpy as np
import pytest
import torch
from numeric import EVALUATOR_REL, METRICS_REL, assert_close

from intergen_phys.evaluation import metrics as M
from intergen_phys.evaluation.interclip import InterCLIP, InterCLIPConfig, load_evaluator, save_evaluator
from intergen_phys.model.checkpoint import CheckpointError


@pytest.mark.parity
def test_metrics_match_official(reference):
    r = reference("metrics")
    dist = M.euclidean_distance_matrix(r["text_emb"], r["motion_emb"])
    assert dist.dtype == np.float32
    assert_close("metrics/dist_mat", dist, r["dist_mat"], METRICS_REL)
    # Exact where the reference's ranks are: the embeddings' distances are far apart compared with
    # float32 rounding here; a near tie would need its own rule.
    np.testing.assert_array_equal(np.argsort(dist, axis=1), r["argsort"])
    np.testing.assert_array_equal(M.calculate_top_k(r["argsort"], 3), r["top_k_mat"])
    np.testing.assert_array_equal(M.calculate_R_precision(r["text_emb"], r["motion_emb"], 3), r["R_precision_mat"])
    counts = M.calculate_R_precision(r["text_emb"], r["motion_emb"], 3, sum_all=True)
    np.testing.assert_array_equal(counts, r["R_precision_count"])
    np.testing.assert_allclose(counts / 96, r["R_precision"], rtol=0)
    assert_close("metrics/mm_dist", np.trace(dist) / 96, float(r["mm_dist"]), METRICS_REL)
    assert_close("metrics/matching_score_vec", M.calculate_matching_score(r["text_emb"], r["motion_emb"]),
                 r["matching_score_vec"], METRICS_REL)
    assert_close("metrics/matching_score_sum", M.calculate_matching_score(r["text_emb"], r["motion_emb"], True),
                 float(r["matching_score_sum"]), METRICS_REL)
    for who in ("gen", "real"):
        mu, cov = M.calculate_activation_statistics(r[f"{who}_act"])  # emb_scale 6 applied
        assert_close(f"metrics/{who}_mu", mu, r[f"{who}_mu"], METRICS_REL)
        assert_close(f"metrics/{who}_cov", cov, r[f"{who}_cov"], METRICS_REL)
    fid = M.calculate_frechet_distance(r["real_mu"], r["real_cov"], r["gen_mu"], r["gen_cov"])
    assert_close("metrics/fid", fid, float(r["fid"]), METRICS_REL)  # rank-deficient: N 300 < D 512
    assert_close("metrics/fid_gen_first", M.calculate_frechet_distance(r["gen_mu"], r["gen_cov"], r["real_mu"],
                                                                       r["real_cov"]),
                 float(r["fid_gen_first"]), METRICS_REL)


@pytest.mark.parity
def test_random_draws_follow_numpys_global_generator(reference):
    r = reference("metrics")
    np.random.seed(int(r["diversity_seed"]))
    assert_close("metrics/diversity", M.calculate_diversity(r["gen_act"], int(r["diversity_times"])),
                 float(r["diversity"]), METRICS_REL)
    np.random.seed(int(r["diversity_seed"]))
    first = np.random.choice(300, 200, replace=False)
    np.testing.assert_array_equal(first, r["diversity_first_indices"])
    np.random.seed(int(r["multimodality_seed"]))
    assert_close("metrics/multimodality", M.calculate_multimodality(r["mm_act"], int(r["multimodality_times"])),
                 float(r["multimodality"]), METRICS_REL)
    # the rng= way gives the same value for the same draws
    rng = np.random.RandomState(int(r["multimodality_seed"]))
    assert_close("metrics/multimodality_rng", M.calculate_multimodality(r["mm_act"], 10, rng=rng),
                 float(r["multimodality"]), METRICS_REL)
    with pytest.raises(ValueError, match="N > 300"):
        M.calculate_diversity(r["gen_act"], 300)


def test_metric_statistics():
    mean, interval = M.get_metric_statistics(np.array([1.0, 2.0, 3.0, 4.0]), 4)
    assert mean == 2.5 and interval == pytest.approx(1.96 * np.std([1, 2, 3, 4]) / 2)


@pytest.fixture
def evaluator(reference):
    r = reference("evaluator")
    cfg = ast.literal_eval(str(r["config"]))
    config = InterCLIPConfig(latent_dim=cfg["LATENT_DIM"], ff_size=cfg["FF_SIZE"], num_layers=cfg["NUM_LAYERS"],
                             num_heads=cfg["NUM_HEADS"], text_layers=1)
    state = {k[len("state/"):]: torch.from_numpy(r[k]) for k in r.files if k.startswith("state/")}
    return InterCLIP(config).load_official(state).eval(), r, state


@pytest.mark.parity
def test_interclip_matches_official(evaluator):
    model, r, _ = evaluator
    texts = list(r["texts"])
    assert torch.equal(model.tokenize(texts), torch.from_numpy(r["tokens"]))
    m1, m2 = torch.from_numpy(r["motion1"]), torch.from_numpy(r["motion2"])
    with torch.no_grad():
        text = model.encode_text(texts)
        motion = model.encode_motion(torch.cat([m1, m2], -1), r["motion_lens"])
        loss = float(model.clip_loss(text, motion))
    assert_close("evaluator/direct_text_emb", text.numpy(), r["direct_text_emb"], EVALUATOR_REL)
    assert_close("evaluator/direct_motion_emb", motion.numpy(), r["direct_motion_emb"], EVALUATOR_REL)
    assert_close("evaluator/clip_loss_total", loss, float(r["clip_loss_total"]), EVALUATOR_REL)
    np.testing.assert_array_equal(model.length_order(r["motion_lens"]), r["align_idx"])
    co_text, co_motion = model.co_embeddings(texts, m1, m2, r["motion_lens"])  # the official sorted order
    assert_close("evaluator/co_text_emb", co_text.numpy(), r["co_text_emb"], EVALUATOR_REL)
    assert_close("evaluator/co_motion_emb", co_motion.numpy(), r["co_motion_emb"], EVALUATOR_REL)
    assert_close("evaluator/motion_only_emb", model.motion_embeddings(m1, m2, r["motion_lens"]).numpy(),
                 r["motion_only_emb"], EVALUATOR_REL)
    in_text, in_motion = model.co_embeddings(texts, m1, m2, r["motion_lens"], input_order=True)
    assert_close("evaluator/input_order_motion_emb", in_motion.numpy(), r["direct_motion_emb"], EVALUATOR_REL)
    assert_close("evaluator/input_order_text_emb", in_text.numpy(), r["direct_text_emb"], EVALUATOR_REL)


def test_masked_frames_do_not_count(evaluator):
    model, r, _ = evaluator
    motions = torch.cat([torch.from_numpy(r["motion1"]), torch.from_numpy(r["motion2"])], -1)
    changed = motions.clone()
    changed[1, 57:] = 5.0  # beyond item 1's length of 57
    with torch.no_grad():
        a, b = model.encode_motion(motions, r["motion_lens"]), model.encode_motion(changed, r["motion_lens"])
    assert torch.allclose(a, b, atol=1e-6)
    changed[1, 56] = 5.0  # inside it
    with torch.no_grad():
        assert not torch.allclose(a[1], model.encode_motion(changed, r["motion_lens"])[1], atol=1e-3)


def test_official_lightning_checkpoint_loads_strictly(evaluator, tmp_path):
    model, r, state = evaluator
    path = tmp_path / "interclip.ckpt"
    torch.save({"epoch": 3, "global_step": 10, "pytorch-lightning_version": "1.9.1",
                "state_dict": {"model." + k: v for k, v in state.items()},
                "lr_schedulers": [{"_last_lr": [np.float64(1e-4)]}]}, path)
    loaded = load_evaluator(path, model.config)
    texts = list(r["texts"])
    with torch.no_grad():
        assert torch.equal(loaded.encode_text(texts), model.encode_text(texts))
    # sizes from the tensors when no config is given (heads 8 officially; the reduced file uses 4)
    inferred = load_evaluator(path)
    assert inferred.config.latent_dim == 64 and inferred.config.num_layers == 2 and inferred.config.text_layers == 1
    own = tmp_path / "own.pt"
    save_evaluator(own, model, info={"steps": 0})
    assert load_evaluator(own).config == model.config


def test_foreign_and_mismatched_evaluators_are_refused(evaluator, tmp_path):
    model, r, state = evaluator
    foreign = tmp_path / "foreign.ckpt"
    torch.save({"state_dict": {"model.decoder.net.motion_embed.weight": torch.zeros(2, 2)}}, foreign)
    with pytest.raises(CheckpointError, match="foreign.ckpt: not an InterCLIP evaluator"):
        load_evaluator(foreign)
    partial = tmp_path / "partial.ckpt"
    torch.save({"state_dict": {k: v for k, v in state.items() if not k.startswith("out.")}}, partial)
    with pytest.raises(CheckpointError, match="partial.ckpt: .*missing out.bias"):
        load_evaluator(partial, model.config)
    with pytest.raises(CheckpointError, match="sizes do not match"):
        InterCLIP(InterCLIPConfig(latent_dim=64, ff_size=256, num_layers=2, num_heads=4, text_layers=1)) \
            .load_official(state, "x.ckpt")
