"""Family names are case-insensitive everywhere: register, look up, save and load."""

from __future__ import annotations

import numpy as np
import pytest

from pinnpce import pce


def _uniform_family(name: str) -> pce.OrthonormalFamily:
    """U[-1, 1] again, under another name (the Legendre recurrence)."""
    legendre = pce.get_family("legendre")
    return pce.OrthonormalFamily(name=name, distribution="U[-1, 1]",
                                 recurrence=legendre.recurrence, support=(-1.0, 1.0),
                                 sampler=legendre.sampler)


@pytest.fixture
def my_uniform():
    family = pce.register_family(_uniform_family("MyUniform"))
    yield family
    pce.FAMILIES.pop(pce.family_key("MyUniform"))


@pytest.mark.parametrize("spelling", ["MyUniform", "myuniform", "MYUNIFORM", " MyUniform "])
def test_a_family_registered_with_capitals_is_found_in_any_case(my_uniform, spelling) -> None:
    assert pce.get_family(spelling) is my_uniform
    rule = pce.gauss_rule([spelling, "Legendre"], n=3)
    basis = pce.total_degree(["myuniform", "LEGENDRE"], order=2)
    assert rule.family_names == basis.family_names == ("MyUniform", "legendre")
    pce.project(np.ones(rule.n_nodes), rule, basis)  # the families match whatever the spelling


def test_an_expansion_saved_with_a_registered_family_loads_again(my_uniform, tmp_path) -> None:
    rule = pce.gauss_rule(["MyUniform", "hermite"], n=4)
    basis = pce.total_degree(["MyUniform", "hermite"], order=3)
    values = np.cos(rule.nodes @ [0.7, 0.3])[:, None] * np.arange(1.0, 4.0)
    pc = pce.project(values, rule, basis)
    path = tmp_path / "pc.h5"
    pc.save(path)
    loaded = pce.PolynomialChaos.load(path)
    assert loaded.families == ("MyUniform", "hermite")
    assert loaded.basis.families[0] is my_uniform
    np.testing.assert_array_equal(loaded.coefficients, pc.coefficients)
    xi = np.array([[0.3, -1.2], [-0.9, 0.4]])
    np.testing.assert_array_equal(loaded(xi), pc(xi))


def test_an_expansion_saved_with_an_askey_family_loads_in_a_fresh_registry(tmp_path) -> None:
    """The saved name carries the shape parameters, so loading rebuilds the family."""
    families = ["jacobi(alpha=0.5,beta=2.0)", "laguerre(shape=3.0)"]
    rule = pce.gauss_rule(families, n=5)
    basis = pce.total_degree(families, order=4)
    pc = pce.project(np.exp(-0.1 * rule.nodes.sum(axis=1)), rule, basis)
    path = tmp_path / "askey.h5"
    pc.save(path)
    pce.families._BUILT.clear()  # as in a new process: nothing built yet
    loaded = pce.PolynomialChaos.load(path)
    assert loaded.families == tuple(families)
    np.testing.assert_array_equal(loaded.coefficients, pc.coefficients)
    np.testing.assert_array_equal(loaded(rule.nodes), pc(rule.nodes))


def test_parametrised_names_are_canonical() -> None:
    canonical = "jacobi(alpha=1.0,beta=2.0)"
    for spelling in ["jacobi(alpha=1,beta=2)", " JACOBI( beta = 2.0 , alpha = 1 ) ",
                     "Jacobi(alpha=1e0,beta=2)"]:
        assert pce.family_key(spelling) == canonical
        assert pce.get_family(spelling) is pce.jacobi_family(1, 2)
    assert pce.jacobi_family(1, 2).name == canonical
    assert pce.laguerre_family(2).name == "laguerre(shape=2.0)"
    assert pce.jacobi_family(-0.0, 0.1).name == "jacobi(alpha=0.0,beta=0.1)"


def test_names_differing_only_in_case_cannot_both_be_registered(my_uniform) -> None:
    with pytest.raises(pce.PCEError, match=r"family: 'myUNIFORM' is already registered \(as "
                                           r"'MyUniform'; names are case-insensitive\)"):
        pce.register_family(_uniform_family("myUNIFORM"))
    replaced = pce.register_family(_uniform_family("myuniform"), replace=True)
    assert pce.get_family("MyUniform") is replaced
    assert pce.FAMILIES[pce.family_key("MyUniform")] is replaced


@pytest.mark.parametrize("name", ["Jacobi", "laguerre(shape=2.0)", "LAGUERRE"])
def test_parametrised_prefixes_are_reserved(name) -> None:
    with pytest.raises(pce.PCEError, match=r"is reserved for the parametrised (jacobi|laguerre) "
                                           r"family"):
        pce.register_family(_uniform_family(name))


@pytest.mark.parametrize("name", ["", "   "])
def test_an_empty_family_name_is_refused(name) -> None:
    with pytest.raises(pce.PCEError, match="family: name must be a non-empty string"):
        pce.register_family(_uniform_family(name))


def test_the_constructor_and_register_family_keep_their_positional_form() -> None:
    """OrthonormalFamily(name, distribution, recurrence, support, sampler) as before."""
    legendre = pce.get_family("legendre")
    family = pce.OrthonormalFamily("positional_test", "U[-1, 1]", legendre.recurrence,
                                   (-1.0, 1.0), legendre.sampler)
    assert family.quantile is None
    pce.register_family(family, True)
    try:
        assert pce.get_family("Positional_Test") is family
    finally:
        pce.FAMILIES.pop("positional_test")
