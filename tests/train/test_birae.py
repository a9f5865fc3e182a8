from __future__ import annotations

import pytest

torch = pytest.importorskip("torch")

from imocap.train.birae import BiRAE, gaussian_nll  # noqa: E402


def test_shapes_and_sizes():
    m = BiRAE(hidden=16, layers=2)
    mu, ls = m.eval()(torch.zeros(3, 11, 30))
    assert mu.shape == ls.shape == (3, 11, 45)
    assert m.lstm.num_layers == 2 and m.lstm.bidirectional
    assert BiRAE(hidden=8, layers=3).lstm.num_layers == 3


def test_ones_mask_equals_eval_and_dropout_differs():
    torch.manual_seed(0)
    m = BiRAE(hidden=16, p=0.2)
    x = torch.randn(2, 9, 30)
    with torch.no_grad():
        mu_e, ls_e = m.eval()(x)
        mu_1, ls_1 = m(x, torch.ones(2, 9, 16))
        assert torch.equal(mu_e, mu_1) and torch.equal(ls_e, ls_1)
        mu_d, _ = m.train()(x)  # fresh mask in train mode
        assert not torch.allclose(mu_d, mu_e)
        g = torch.Generator().manual_seed(3)
        mask = m.dropout_mask((2, 9), generator=g)
        assert set(torch.unique(mask).tolist()) <= {0.0, 1.0 / 0.8}


def test_nll_weight_ignores_padding():
    mu, ls, y = torch.zeros(1, 4, 45), torch.zeros(1, 4, 45), torch.zeros(1, 4, 45)
    y[0, 3] = 100.0
    w = torch.tensor([[1.0, 1.0, 1.0, 0.0]])
    assert float(gaussian_nll(mu, ls, y, w)) == 0.0


def test_overfit_tiny_batch():
    torch.manual_seed(0)
    torch.set_num_threads(1)
    m = BiRAE(hidden=16, p=0.0)
    x, y = torch.randn(2, 20, 30), 0.3 * torch.randn(2, 20, 45)
    opt = torch.optim.Adam(m.parameters(), lr=1e-2)
    losses = []
    for _ in range(20):
        mu, ls = m(x)
        loss = gaussian_nll(mu, ls, y)
        opt.zero_grad()
        loss.backward()
        opt.step()
        losses.append(loss.item())
    assert losses[-1] < losses[0] - 0.3
