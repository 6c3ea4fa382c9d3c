"""The structure of an ANFIS model as a frozen, self-validating dataclass (everything but the learned values).

``ANFIS(config)`` builds an empty model of that structure and ``load_state_dict`` fills it, so a checkpoint needs
only ``config.to_dict()`` (plain TOML-able values) beside the weights.

- ``partition="grid"``: ``mfs_per_input`` MFs on each premise input, rules = Π mfs (refused above ``max_rules``);
- ``partition="cluster"``: ``n_rules`` rules, each with its own MF on every premise input;
- ``premise_inputs``: the input columns the premises look at (default: all); consequents always use all inputs;
- ``order``: 0 (constant consequents) or 1 (affine in all inputs); ``tnorm``: ``"prod"`` or ``"min"``.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from typing import Any, Dict, Optional, Tuple, Union

from neurofuzzy.anfis.membership import MEMBERSHIP_FUNCTIONS
from neurofuzzy.anfis.rulebase import DEFAULT_MAX_RULES, check_grid
from neurofuzzy.anfis.tnorms import get_tnorm

__all__ = ["ANFISConfig", "PARTITIONS", "as_config", "mf_key"]

PARTITIONS = ("grid", "cluster")


def mf_key(name: str) -> str:
    """The registry key of a membership family (``"gbell"`` -> ``"gbellmf"``); raises for an unknown name."""
    return MEMBERSHIP_FUNCTIONS.key(name)


@dataclass(frozen=True)
class ANFISConfig:
    """Structure of a TSK/ANFIS model; see the module docstring. Validated on construction."""

    n_inputs: int
    n_outputs: int = 1
    partition: str = "cluster"
    n_rules: int = 0
    mfs_per_input: Union[int, Tuple[int, ...]] = ()
    premise_inputs: Optional[Tuple[int, ...]] = None
    mf: str = "gaussmf"
    order: int = 1
    tnorm: str = "prod"
    max_rules: int = DEFAULT_MAX_RULES
    extra: Dict[str, Any] = field(default_factory=dict, compare=False)

    def __post_init__(self) -> None:
        def put(name, value):
            object.__setattr__(self, name, value)

        if int(self.n_inputs) < 1:
            raise ValueError(f"n_inputs must be at least 1, got {self.n_inputs}")
        if int(self.n_outputs) < 1:
            raise ValueError(f"n_outputs must be at least 1, got {self.n_outputs}")
        put("n_inputs", int(self.n_inputs))
        put("n_outputs", int(self.n_outputs))
        if self.partition not in PARTITIONS:
            raise ValueError(f"partition must be one of {PARTITIONS}, got {self.partition!r}")
        prem = tuple(range(self.n_inputs)) if self.premise_inputs is None else tuple(int(i) for i in self.premise_inputs)
        bad = [i for i in prem if not 0 <= i < self.n_inputs]
        if bad:
            raise ValueError(f"premise_inputs {bad} out of range for {self.n_inputs} inputs (valid 0..{self.n_inputs - 1})")
        if len(set(prem)) != len(prem):
            raise ValueError(f"premise_inputs has repeated entries: {list(prem)}")
        put("premise_inputs", prem)
        put("mf", mf_key(self.mf))
        get_tnorm(self.tnorm)
        if self.order not in (0, 1):
            raise ValueError(f"order must be 0 (constant) or 1 (linear) consequents, got {self.order}")
        if self.partition == "grid":
            mfs = self.mfs_per_input
            mfs = (int(mfs),) * len(prem) if isinstance(mfs, int) else tuple(int(m) for m in mfs)
            if len(mfs) != len(prem):
                raise ValueError(f"mfs_per_input has {len(mfs)} entries for {len(prem)} premise inputs")
            n = check_grid(mfs, self.max_rules)
            if self.n_rules not in (0, n):
                raise ValueError(f"a grid with MFs {list(mfs)} has {n} rules, not n_rules={self.n_rules}")
            put("mfs_per_input", mfs)
            put("n_rules", n)
        else:
            if self.mfs_per_input not in ((), 0):
                raise ValueError("mfs_per_input applies to partition='grid' only; clustered rules use n_rules")
            put("mfs_per_input", ())
            if int(self.n_rules) < 1:
                raise ValueError(f"a clustered rule base needs n_rules >= 1, got {self.n_rules}")
            if not prem and self.n_rules != 1:
                raise ValueError("a model without premise inputs can only have 1 rule")
            put("n_rules", int(self.n_rules))

    def to_dict(self) -> Dict[str, Any]:
        """Plain values (lists, no None), suitable for TOML/JSON."""
        d = asdict(self)
        d["mfs_per_input"] = list(self.mfs_per_input)
        d["premise_inputs"] = list(self.premise_inputs)
        return d

    @classmethod
    def from_dict(cls, d: Dict[str, Any]) -> "ANFISConfig":
        known = set(cls.__dataclass_fields__)
        unknown = set(d) - known
        if unknown:
            raise ValueError(f"unknown ANFIS config keys {sorted(unknown)}; valid: {sorted(known)}")
        d = dict(d)
        for k in ("mfs_per_input", "premise_inputs"):
            if isinstance(d.get(k), list):
                d[k] = tuple(d[k])
        return cls(**d)

    @property
    def n_premise(self) -> int:
        return len(self.premise_inputs)  # type: ignore[arg-type]


def as_config(config: Union[ANFISConfig, Dict[str, Any], None], **kwargs) -> ANFISConfig:
    if config is None:
        return ANFISConfig(**kwargs)
    if kwargs:
        raise TypeError("pass either a config or keyword arguments, not both")
    if isinstance(config, ANFISConfig):
        return config
    if isinstance(config, dict):
        return ANFISConfig.from_dict(config)
    raise TypeError(f"expected an ANFISConfig or a dict, got {type(config).__name__}")
