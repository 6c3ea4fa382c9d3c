"""One registry helper for every pluggable family: one duplicate policy, errors that list the valid names."""

import importlib

import pytest

from neurofuzzy.utils.registry import Registry, UnknownNameError

#: every registry of the package: (module, attribute, a registered name)
REGISTRIES = [
    ("neurofuzzy.dynamics.integrators", "INTEGRATORS", "rk4"),
    ("neurofuzzy.dynamics.maneuvers", "MANEUVERS", "turn_dive"),
    ("neurofuzzy.dynamics.library", "KINDS", "prbs"),
    ("neurofuzzy.fuzzy.samplers", "SAMPLERS", "grid"),
    ("neurofuzzy.infosets.methods", "ELLIPSOID_METHODS", "mvee"),
    ("neurofuzzy.anfis.membership", "MEMBERSHIP_FUNCTIONS", "gaussmf"),
    ("neurofuzzy.anfis.tnorms", "TNORMS", "prod"),
    ("neurofuzzy.anfis.clustering", "RULE_INITIALISERS", "kmeans"),
]


def test_register_get_and_errors():
    r = Registry("widget", check=callable, expected="a callable")
    f = r.register("a", len)

    @r.register("b")
    def b():
        return 2

    assert f is len and r.get("b") is b and list(r) == ["a", "b"] and "a" in r and len(r) == 2
    with pytest.raises(ValueError, match=r"^unknown widget 'c'; valid: a, b$"):
        r.get("c")
    with pytest.raises(KeyError):  # Mapping semantics too
        r["c"]
    with pytest.raises(ValueError, match=r"^widget 'a' is already registered \(pass overwrite=True to replace it\)$"):
        r.register("a", len)
    assert r.register("a", abs, overwrite=True) is abs and r["a"] is abs
    with pytest.raises(TypeError, match=r"^widget 'z': expected a callable, got int$"):
        r.register("z", 3)
    with pytest.raises(ValueError, match="non-empty string"):
        r.register("", len)
    assert r.unregister("b") is b and list(r) == ["a"]
    assert str(UnknownNameError("plain text")) == "plain text"


def test_aliases():
    r = Registry("membership function", aliases=lambda n: n + "mf")
    r.register("gaussmf", object)
    assert r.key("gauss") == "gaussmf" and r.get("gauss") is object
    with pytest.raises(ValueError, match="unknown membership function 'cauchy'; valid: gaussmf"):
        r.get("cauchy")


@pytest.mark.parametrize("module, name, known", REGISTRIES, ids=lambda v: v if isinstance(v, str) else None)
def test_every_family_uses_the_one_registry(module, name, known):
    reg = getattr(importlib.import_module(module), name)
    assert isinstance(reg, Registry), f"{module}.{name} is a {type(reg).__name__}, not a Registry"
    assert known in reg
    with pytest.raises(ValueError, match=rf"^unknown {reg.kind} 'no-such-name'; valid: .*{known}"):
        reg.get("no-such-name")
    with pytest.raises(ValueError, match=rf"^{reg.kind} '{known}' is already registered"):
        reg.register(known, reg[known])
