"""Property tests over the public pinnpce.pinn builders: a library error or a correct result.

Three entry points a config or a caller reaches: the ``pinn`` section
(:func:`pinnpce.pinn.pinn_config_from_params`), the network description
(:class:`pinnpce.pinn.network.NetworkConfig`, what ``make_network`` and the model file
build) and the collocation pools (:func:`pinnpce.pinn.collocation.build_pools`). Each test
draws arguments that mix valid values with junk (None, strings, NaN/inf, negative,
fractional or absurd sizes, wrong shapes, unknown keys) and requires either the package's
own error (PinnConfigError / NetworkConfigError, one line naming the key) or a result that
passes a check: the config holds the values given, the network has the stated widths and a
finite output, the pools have their documented shapes, lie in the box, and sit at the
nodes. Any other exception fails the test. Derandomized: the same examples on every run.
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest
import torch
from hypothesis import Phase, event, given, settings
from hypothesis import strategies as st

from pinnpce.pdes import get_case
from pinnpce.pinn import PinnConfigError, pinn_config_from_params
from pinnpce.pinn.collocation import build_pools
from pinnpce.pinn.network import NetworkConfig, NetworkConfigError, ParametricMLP

PHASES = (Phase.explicit, Phase.generate)
SETTINGS = settings(max_examples=80, deadline=None, derandomize=True, database=None,
                    phases=PHASES)
FEW = settings(max_examples=40, deadline=None, derandomize=True, database=None, phases=PHASES)


class _Junk:
    def __repr__(self) -> str:
        return "<junk>"


JUNK = st.one_of(
    st.none(), st.text(max_size=3), st.sampled_from([float("nan"), float("inf"), -float("inf")]),
    st.integers(-10**6, 0), st.integers(10**9, 10**15), st.just(2.5), st.just(1 + 2j),
    st.just(_Junk()), st.just([3, [4]]), st.just({}), st.booleans(),
)

#: A few valid values per pinn key (every one of them alone gives a valid section).
VALID = {
    "hidden": [[8], [16, 8], (4, 4, 4)], "activation": ["tanh", "silu", "sin"],
    "fourier_modes": [1, 4], "bc": ["fourier", "penalty"], "steps": [1, 10],
    "n_interior": [10, 400], "n_ic": [5], "n_bc": [0, 20], "batch_interior": [64],
    "lr": [1e-3, 0.5], "lr_min": [0.0, 1e-6], "node_fraction": [0.0, 0.5, 1.0],
    "xi_sampling": ["mixed", "nodes"], "dtype": ["float32", "float64"], "patience": [0, 5],
    "time_limit_seconds": [0.0, 60.0], "lm_damping": [1e-3], "lm_average": [0.0, 0.9],
    "causal_bins": [0, 4], "val_nx": [2, 16], "ic_time_scale": [0.1, 2.0],
}


def or_junk(valid):
    """``valid`` three times in four, else :data:`JUNK` (nested one_of would flatten to
    mostly junk)."""
    return st.integers(0, 3).flatmap(lambda i: valid if i else JUNK)


def library_error_or(call, errors, *prefixes: str):
    """``call()``'s result, or ``None`` after checking a one-line ``errors`` exception whose
    message starts with one of ``prefixes``."""
    try:
        result = call()
    except errors as exc:
        message = str(exc)
        assert "\n" not in message, message
        assert message.startswith(prefixes), message
        event("refused")
        return None
    event("result")
    return result


@SETTINGS
@given(st.data())
def test_pinn_section_is_refused_with_the_key_or_read_as_given(data) -> None:
    keys = data.draw(st.lists(st.sampled_from([*VALID, "hiden", "n_interiour"]), max_size=4,
                              unique=True))
    section = {}
    for key in keys:
        valid = VALID.get(key, [1])
        section[key] = data.draw(or_junk(st.sampled_from(valid)))
    cfg = library_error_or(lambda: pinn_config_from_params(section, "burgers.pinn"),
                           PinnConfigError, "burgers.pinn", "pinn.")
    if cfg is None:
        return
    for key, value in section.items():
        got = getattr(cfg, key)
        expected = tuple(value) if key == "hidden" else value
        assert got == expected and isinstance(got, bool) == isinstance(value, bool), (key, got)
        assert not isinstance(got, float) or np.isfinite(got), (key, got)


def _network_kwargs(draw) -> dict:
    kwargs = {
        "lengths": draw(or_junk(st.one_of(st.just((4.0,)), st.just((1.0, 2.0))))),
        "T": draw(or_junk(st.just(1.0))),
        "n_outputs": draw(or_junk(st.sampled_from([1, 3]))),
        "hidden": draw(or_junk(st.sampled_from([(8, 4), (6,), (0, 3), (10**9, 10**9)]))),
        "activation": draw(or_junk(st.sampled_from(["tanh", "sin"]))),
        "fourier_modes": draw(or_junk(st.sampled_from([1, 3]))),
        "bc": draw(or_junk(st.sampled_from(["fourier", "penalty"]))),
        "xi_scale": draw(or_junk(st.one_of(st.just(1.0), st.just(3.0)))),
    }
    drop = draw(st.lists(st.sampled_from(sorted(kwargs)[1:]), max_size=3, unique=True))
    return {k: v for k, v in kwargs.items() if k not in drop or k == "lengths"}


@SETTINGS
@given(st.data())
def test_network_config_is_refused_with_the_key_or_builds_a_finite_network(data) -> None:
    kwargs = _network_kwargs(data.draw)
    kwargs.setdefault("T", 1.0)
    kwargs.setdefault("n_outputs", 1)
    fields = tuple(NetworkConfig.__dataclass_fields__)
    cfg = library_error_or(lambda: NetworkConfig(**kwargs), NetworkConfigError, "pinn.",
                           *fields)
    if cfg is None:
        return
    torch.manual_seed(0)
    model = ParametricMLP(cfg).double()
    inputs = torch.rand(5, cfg.n_space + 2, dtype=torch.float64)
    out = model(inputs)
    assert out.shape == (5, cfg.n_outputs) and bool(torch.isfinite(out).all())
    widths = [layer.out_features for layer in model.layers]
    assert widths == [*cfg.hidden, cfg.n_raw_outputs]


@FEW
@given(st.data())
def test_collocation_pools_are_refused_with_the_key_or_lie_in_the_box(data) -> None:
    case = get_case(data.draw(st.sampled_from(["burgers", "ns"])))
    nodes = data.draw(or_junk(st.sampled_from([
        np.polynomial.legendre.leggauss(3)[0], np.array([0.0]), np.array([0.0, np.nan]),
        np.zeros((0,)), np.ones((2, 2))])))
    sizes = {name: data.draw(or_junk(st.sampled_from([0, 1, 7, 40])))
             for name in ("n_interior", "n_ic", "n_bc")}
    xi_sampling = data.draw(or_junk(st.sampled_from(["mixed", "nodes"])))
    node_fraction = data.draw(or_junk(st.sampled_from([0.0, 0.5, 1.0])))
    seed = data.draw(or_junk(st.integers(0, 5)))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # nodes outside the fitted interval: a warning
        pools = library_error_or(
            lambda: build_pools(case, nodes, sizes["n_interior"], sizes["n_ic"], sizes["n_bc"],
                                xi_sampling, node_fraction, seed),
            PinnConfigError, "pinn.", "nodes", "seed")
    if pools is None:
        return
    n_s, width = len(nodes), len(case.lengths) + 2
    for name, count in (("interior", sizes["n_interior"]), ("ic", sizes["n_ic"]),
                        ("bc_low", sizes["n_bc"]), ("bc_high", sizes["n_bc"])):
        points = getattr(pools, name)
        assert points.shape == (n_s * count, width), (name, points.shape)
        assert np.all(np.isfinite(points))
        assert np.all(points[:, :-2] >= 0) and np.all(points[:, :-2] <= np.array(case.lengths))
        assert np.all((points[:, -2] >= 0) & (points[:, -2] <= case.T))
        if xi_sampling == "nodes":
            assert np.all(np.isin(points[:, -1], nodes)), name
    assert pools.ic_targets.shape == (n_s * sizes["n_ic"], len(case.ic_components))
    assert np.all(np.isfinite(pools.ic_targets)) and np.all(pools.ic[:, -2] == 0)


def test_an_absurd_pool_is_refused_before_allocation() -> None:
    """10^12 points per node would need terabytes: refused, naming the key, at once."""
    with pytest.raises(PinnConfigError, match=r"^pinn\.n_interior"):
        build_pools(get_case("burgers"), np.zeros(3), 10**12, 1, 0)
