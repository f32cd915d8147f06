"""G, E, D (paper network table) at tiny sizes, the LatentModel helpers and checkpoints."""

import numpy as np
import pytest
import torch
from torch.nn.utils import parametrize

from latentcgan.config import ModelParams
from latentcgan.errors import InputError
from latentcgan.learning.models import build_model, build_networks, load_model, save_model
from latentcgan.world.scene import JOINT_LOWER, JOINT_UPPER

TINY = ModelParams(trunk=(8, 12, 16, 16, 16, 8, 8), conv_channels=(2, 2, 3, 3, 4), obs_width=10)


def _inputs(b=5, k=3, seed=0):
    g = torch.Generator().manual_seed(seed)
    return torch.rand(b, 6, generator=g), torch.rand(k, 1, 60, 80, generator=g), torch.arange(b) % k


def test_paper_sizes_match_the_network_table():
    g, e, d = build_networks(ModelParams())
    assert g.features.fc_obs0[0].in_features == 1120  # 16 x 7 x 10 after three avg-pools
    assert [lay.out_features for lay in g.layers] == [256, 512, 1024, 1024, 1024, 1024, 1024]
    assert [h[0].out_features for h in g.features.heads] == [1024, 1024, 1024]
    assert g.out.out_features == 6 and e.out.out_features == 6 and d.out.out_features == 1
    assert g.features is not e.features  # each network has its own feature extractor


def test_output_shapes_and_index_broadcast():
    g, e, d = build_networks(TINY)
    x, depth, index = _inputs()
    for net, width in ((g, 6), (e, 6), (d, 1)):
        net.eval()
        out = net(x, depth, index)
        assert out.shape == (5, width)
        # the same as computing each sample with its own condition image
        one = torch.cat([net(x[i : i + 1], depth[index[i] : index[i] + 1]) for i in range(5)])
        assert torch.allclose(out, one, atol=1e-5)
    with pytest.raises(ValueError, match="index"):
        g(x, depth)  # 3 images for 5 samples and no index


def test_spectral_norm_on_hidden_layers_only():
    g, _, d = build_networks(TINY)
    for net in (g, d):
        flags = [parametrize.is_parametrized(lay) for lay in net.layers]
        assert flags == [False] + [True] * 6
        assert not parametrize.is_parametrized(net.out)
    g2, _, _ = build_networks(ModelParams(**{**TINY.__dict__, "spectral_norm": False}))
    assert not any(parametrize.is_parametrized(lay) for lay in g2.layers)


def test_changing_the_condition_changes_the_outputs():
    g, e, d = build_networks(TINY, seed=3)
    a = torch.rand(2, 6, generator=torch.Generator().manual_seed(0))
    x = torch.cat([a, a])  # the same inputs under image 0 and image 1
    index = torch.tensor([0, 0, 1, 1])
    near_far = torch.stack([torch.zeros(1, 60, 80), torch.ones(1, 60, 80)])
    for net in (g, e, d):
        net.train()  # BN over the batch's images, as in training
        out = net(x, near_far, index)
        assert (out[:2] - out[2:]).abs().max() > 1e-3
        same = net(x, torch.zeros(2, 1, 60, 80), index)
        assert torch.allclose(same[:2], same[2:])
        # the gates are what carries the condition: all-ones gates make the images irrelevant
        ones = [torch.ones_like(t) for t in net.condition_features(near_far)]
        flat = net.forward_features(x, ones, index)
        assert torch.equal(flat[:2], flat[2:])


def test_latent_model_numpy_helpers_in_radians():
    model = build_model(seed=1)
    rng = np.random.default_rng(0)
    theta = rng.uniform(JOINT_LOWER, JOINT_UPPER, size=(7, 6))
    depth = rng.random((60, 80)).astype(np.float32)
    z = model.encode(theta, depth)
    assert z.shape == (7, 6) and z.dtype == np.float64
    out = model.generate(np.full((3, 6), 5.0), depth)  # z clamped to [0, 1]
    assert np.allclose(out, model.generate(np.ones((3, 6)), depth))
    assert np.all(out >= JOINT_LOWER - 1e-9) and np.all(out <= JOINT_UPPER + 1e-9)
    assert model.discriminator_logit(theta, depth).shape == (7,)
    with pytest.raises(InputError, match="depth image"):
        model.encode(theta, depth[:10])


def test_checkpoint_round_trip_reproduces_outputs_exactly(tmp_path):
    model = build_model(TINY, seed=2)
    model.step = 17
    path = tmp_path / "m" / "model.pt"
    save_model(path, model)
    again = load_model(path)
    rng = np.random.default_rng(1)
    z, depth = rng.random((9, 6)), rng.random((60, 80))
    theta = model.generate(z, depth)
    assert np.array_equal(again.generate(z, depth), theta)
    assert np.array_equal(again.encode(theta, depth), model.encode(theta, depth))
    assert again.step == 17 and again.params == TINY


def test_load_model_errors_name_the_file(tmp_path):
    with pytest.raises(InputError, match="no such model checkpoint"):
        load_model(tmp_path / "missing.pt")
    bad = tmp_path / "bad.pt"
    bad.write_bytes(b"not a checkpoint")
    with pytest.raises(InputError, match="bad.pt: not a readable torch checkpoint"):
        load_model(bad)
    other = tmp_path / "other.pt"
    torch.save({"weights": 1}, other)
    with pytest.raises(InputError, match="expected a latentcgan-model/1 checkpoint"):
        load_model(other)


def test_golden_tiny_model_outputs():
    """A regression on a tiny seeded model: init and forward must not drift silently."""
    model = build_model(seed=0)
    z = torch.linspace(0, 1, 12).reshape(2, 6)
    depth = torch.linspace(0, 1, 4800).reshape(1, 1, 60, 80)
    with torch.no_grad():
        out = model.generator(z, depth)
    assert torch.allclose(out, torch.tensor(GOLDEN), atol=1e-5), out.tolist()


GOLDEN = [
    [-0.197934, 0.008496, -0.108541, 0.115598, 0.188508, -0.263808],
    [-0.197838, 0.008448, -0.108525, 0.115502, 0.188319, -0.263681],
]


def test_without_batch_norm_and_with_standardised_depth(tmp_path):
    params = ModelParams(**{**TINY.__dict__, "batch_norm": False, "standardize_depth": True})
    model = build_model(params, seed=4)
    assert not any(isinstance(m, torch.nn.BatchNorm2d) for m in model.generator.modules())
    images = torch.rand(5, 60, 80)
    for net in (model.generator, model.encoder, model.discriminator):
        net.features.set_depth_statistics(images)
    assert torch.allclose(model.encoder.features.depth_mean[0, 0], images.mean(0))
    save_model(tmp_path / "m.pt", model)
    again = load_model(tmp_path / "m.pt")
    z, depth = np.full((2, 6), 0.3), images[0].numpy()
    assert np.array_equal(again.generate(z, depth), model.generate(z, depth))
    # train and eval mode agree without BN: one image's features do not depend on the batch
    x = torch.rand(2, 6)
    g = again.generator.train()
    alone = g(x, images[:1])
    batched = g(x, images[:3], torch.tensor([0, 0]))
    assert torch.allclose(alone, batched, atol=1e-6)
