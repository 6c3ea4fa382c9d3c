"""MATLAB Fuzzy Logic Toolbox ``.fis`` files (Sugeno systems) and an ``evalfis``-style evaluator.

A ``.fis`` file is plain text in sections: ``[System]`` (``Name``, ``Type``, ``Version``, ``NumInputs``,
``NumOutputs``, ``NumRules``, ``AndMethod``, ``OrMethod``, ``ImpMethod``, ``AggMethod``, ``DefuzzMethod``), one
``[InputK]`` per input (``Name``, ``Range=[lo hi]``, ``NumMFs``, ``MFi='label':'gaussmf',[σ c]`` …), one
``[OutputK]`` per output (``MFi='label':'linear',[p₁ … p_n r]`` or ``'constant',[r]``) and ``[Rules]``, one rule a
line, ``1 2, 3 (1) : 1``: the MF index on each input (0 = the input is absent from the rule, −k = NOT MF k), the
output MF index on each output (0 = the rule says nothing about that output), the rule weight and the connection
(1 = AND, 2 = OR). :class:`FIS` holds exactly that; :func:`read_fis` / :func:`write_fis` convert between files,
:class:`FIS` and :class:`~neurofuzzy.anfis.model.ANFIS`.

**Sugeno inference** (what MATLAB's ``evalfis`` computes, and :func:`evaluate` re-implements without the model):

    μ_{r,j}  = μ_{A_{r,j}}(x_j)            (1 − μ for a NOT; inputs absent from rule r are skipped)
    w_r      = ω_r · AND_j μ_{r,j}         AND = prod (Π) or min;  OR rules: max or probor (a + b − ab)
    z_{r,o}  = p_{r,o} · x + q_{r,o}       (linear output MF; a constant MF is p = 0)
    y_o      = Σ_r w_r z_{r,o} / Σ_r w_r   (DefuzzMethod ``wtaver``; ``wtsum``: Σ_r w_r z_{r,o})

the sums running over the rules whose consequent on output o is not 0. Where Σ_r w_r = 0 (no rule fires) ``wtaver``
returns the middle of the output's range, as ``evalfis`` does. ``ImpMethod``/``AggMethod`` play no part in a Sugeno
system (the implication is the product w_r z_r and the aggregation the sum) and are kept only to be written back.

**Mapping onto ANFIS.** The project's model is y = Σ_r w̄_r f_r(x) with w̄ = w / Σ w, one membership family for every
premise, prod or min AND, all rules of weight 1 over the same premise inputs, and consequents affine in all inputs
(:mod:`neurofuzzy.anfis.model`). A file that is a full grid (every combination of the inputs' MFs, the first input
varying slowest: what ``genfis1``/``genfis(…, genfisOptions('GridPartition'))`` and ``anfis`` write) becomes a
``partition="grid"`` model with the MFs shared as in the file; any other list of AND rules that all name the same
inputs becomes a ``partition="cluster"`` model in which each rule owns a copy of its MFs (fine-tuning may then move
copies of a shared MF apart). Constant outputs in a file with linear ones become linear consequents with zero
slopes. What the model cannot express is refused with a ``ValueError`` naming the feature and the file (OR rules,
NOT, weights ≠ 1, inputs absent from some rules, ``wtsum``, mixed MF families, MFs outside the model's parameter
domain); ``read_fis(path, as_fis=True)`` still loads such a file as a :class:`FIS` that :func:`evaluate` runs.
Mamdani systems and MF types outside MATLAB's eleven classic ones are refused in both modes. Input/output names,
ranges and MF labels travel in ``model.config().extra["fis"]`` so that a read model writes back the same file.

Parameter orders are MATLAB's throughout (``gaussmf [σ c]``, ``gbellmf [a b c]``, ``trimf [a b c]``,
``trapmf [a b c d]``, ``sigmf [a c]``, ``gauss2mf [σ₁ c₁ σ₂ c₂]``, ``dsigmf``/``psigmf [a₁ c₁ a₂ c₂]``,
``smf``/``zmf [a b]``, ``pimf [a b c d]``); :meth:`~neurofuzzy.anfis.membership.MembershipFunction.natural` uses
the same order. MATLAB's ``dsigmf`` is |f₁ − f₂| while the project's is max(f₁ − f₂, 0); they agree where
f₁ ≥ f₂, and a ``dsigmf`` MF is converted (either way) only if they differ by at most :data:`DSIGMF_TOLERANCE` on
its input's range.

Shape:
    ``evaluate``: X ``(batch, inputs)`` (or ``(inputs,)`` for one sample) → ``(batch, outputs)`` (``(outputs,)``).
"""

from __future__ import annotations

import itertools
import math
import os
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Dict, List, Optional, Sequence, Tuple, Union

import numpy as np
import torch
from torch import Tensor

from neurofuzzy.anfis.config import ANFISConfig
from neurofuzzy.anfis.constraints import MIN_WIDTH
from neurofuzzy.anfis.membership import MEMBERSHIP_FUNCTIONS
from neurofuzzy.anfis.rulebase import DEFAULT_MAX_RULES
from neurofuzzy.utils import atomic_write_bytes
from neurofuzzy.utils.validate import one_each

__all__ = ["FIS", "FISMembership", "FISVariable", "FISRule", "read_fis", "write_fis", "evaluate"]

#: MATLAB's input MF types and their parameter counts (those :func:`evaluate` implements)
MF_PARAM_COUNTS: Dict[str, int] = {"trimf": 3, "trapmf": 4, "gbellmf": 3, "gaussmf": 2, "gauss2mf": 4, "sigmf": 2,
                                   "dsigmf": 4, "psigmf": 4, "smf": 2, "zmf": 2, "pimf": 4}
OUTPUT_TYPES = ("linear", "constant")
AND_METHODS = ("prod", "min")
OR_METHODS = ("max", "probor")
DEFUZZ_METHODS = ("wtaver", "wtsum")


# ---- the file's contents ----------------------------------------------------------------------------------------
@dataclass(frozen=True)
class FISMembership:
    """One MF: its label, MATLAB type (``'gaussmf'`` …, or ``'linear'``/``'constant'`` on an output) and
    parameters in MATLAB's order."""

    name: str
    type: str
    params: Tuple[float, ...]


@dataclass(frozen=True)
class FISVariable:
    """An input or output: name, range [lo, hi] and its MFs (MATLAB numbers them from 1)."""

    name: str
    range: Tuple[float, float]
    mfs: Tuple[FISMembership, ...]


@dataclass(frozen=True)
class FISRule:
    """``antecedent[j]``: MF number on input j (0 absent, −k NOT k); ``consequent[o]``: MF number on output o
    (0 none); ``weight`` in [0, 1]; ``connection`` 1 = AND, 2 = OR."""

    antecedent: Tuple[int, ...]
    consequent: Tuple[int, ...]
    weight: float = 1.0
    connection: int = 1


@dataclass(frozen=True)
class FIS:
    """A Sugeno fuzzy inference system as stored in a ``.fis`` file; validated on construction.

    ``source`` (the file it came from) only labels error messages."""

    name: str
    inputs: Tuple[FISVariable, ...]
    outputs: Tuple[FISVariable, ...]
    rules: Tuple[FISRule, ...]
    and_method: str = "prod"
    or_method: str = "probor"
    imp_method: str = "prod"
    agg_method: str = "sum"
    defuzz_method: str = "wtaver"
    version: str = "2.0"
    source: str = field(default="<FIS>", compare=False)

    def __post_init__(self) -> None:
        src = self.source
        for what, value, valid in (("AndMethod", self.and_method, AND_METHODS), ("OrMethod", self.or_method,
                                   OR_METHODS), ("DefuzzMethod", self.defuzz_method, DEFUZZ_METHODS)):
            if value not in valid:
                raise ValueError(f"{src}: {what}={value!r} is not supported; valid: {list(valid)}")
        if not self.inputs or not self.outputs:
            raise ValueError(f"{src}: a Sugeno system needs at least one input and one output, got "
                             f"{len(self.inputs)} and {len(self.outputs)}")
        n = len(self.inputs)
        for var in self.inputs:
            for mf in var.mfs:
                count = MF_PARAM_COUNTS.get(mf.type)
                if count is None:
                    raise ValueError(f"{src}: input {var.name!r} MF {mf.name!r}: membership type {mf.type!r} is not "
                                     f"supported; valid: {sorted(MF_PARAM_COUNTS)}")
                if len(mf.params) != count:
                    raise ValueError(f"{src}: input {var.name!r} MF {mf.name!r}: {mf.type} takes {count} parameters, "
                                     f"got {len(mf.params)}")
        for var in self.outputs:
            for mf in var.mfs:
                if mf.type not in OUTPUT_TYPES:
                    raise ValueError(f"{src}: output {var.name!r} MF {mf.name!r}: type {mf.type!r} is not a Sugeno "
                                     f"output; valid: {list(OUTPUT_TYPES)}")
                count = n + 1 if mf.type == "linear" else 1
                if len(mf.params) != count:
                    raise ValueError(f"{src}: output {var.name!r} MF {mf.name!r}: {mf.type} takes {count} "
                                     f"parameters for {n} inputs, got {len(mf.params)}")
        if not self.rules:
            raise ValueError(f"{src}: the system has no rules")
        for k, rule in enumerate(self.rules, 1):
            self._check_rule(k, rule)

    def _check_rule(self, k: int, rule: FISRule) -> None:
        src = self.source
        if len(rule.antecedent) != len(self.inputs) or len(rule.consequent) != len(self.outputs):
            raise ValueError(f"{src}: rule {k} has {len(rule.antecedent)} antecedent(s) and {len(rule.consequent)} "
                             f"consequent(s); the system has {len(self.inputs)} input(s), {len(self.outputs)} output(s)")
        for idx, var in zip(rule.antecedent, self.inputs):
            if abs(idx) > len(var.mfs):
                raise ValueError(f"{src}: rule {k} names MF {idx} of input {var.name!r}, which has {len(var.mfs)}")
        for idx, var in zip(rule.consequent, self.outputs):
            if not 0 <= idx <= len(var.mfs):
                raise ValueError(f"{src}: rule {k} names MF {idx} of output {var.name!r}, which has "
                                 f"{len(var.mfs)} (a NOT on a Sugeno output is not defined)")
        if not any(rule.antecedent):
            raise ValueError(f"{src}: rule {k} has no antecedent (every input index is 0)")
        if not 0.0 <= rule.weight <= 1.0:
            raise ValueError(f"{src}: rule {k} has weight {rule.weight}; MATLAB rule weights lie in [0, 1]")
        if rule.connection not in (1, 2):
            raise ValueError(f"{src}: rule {k} has connection {rule.connection}; valid: 1 (AND), 2 (OR)")

    @property
    def n_inputs(self) -> int:
        return len(self.inputs)

    @property
    def n_outputs(self) -> int:
        return len(self.outputs)

    # ---- text ---------------------------------------------------------------------------------------------------
    @classmethod
    def from_text(cls, text: str, source: str = "<string>") -> "FIS":
        """Parse the text of a ``.fis`` file (``source`` names it in errors)."""
        return _parse(text, source)

    def to_text(self) -> str:
        """The ``.fis`` text, numbers with 17 significant digits (exact float64 round trip)."""
        return _format(self)

    # ---- to and from the model -------------------------------------------------------------------------------
    def to_model(self, dtype: torch.dtype = torch.float64, device=None):
        """The equivalent :class:`~neurofuzzy.anfis.model.ANFIS`; ``ValueError`` naming the first feature the
        model cannot express (see the module docstring)."""
        return _to_model(self, dtype, device)

    @classmethod
    def from_model(cls, model, *, name: Optional[str] = None, input_names: Optional[Sequence[str]] = None,
                   output_names: Optional[Sequence[str]] = None,
                   input_ranges: Optional[Sequence[Sequence[float]]] = None,
                   output_ranges: Optional[Sequence[Sequence[float]]] = None) -> "FIS":
        """The FIS of an ANFIS model (names, ranges and MF labels from ``model.config().extra["fis"]`` when the
        model was read from a file, else ``input1``…, ``output1``… and ranges from the MFs; see
        :func:`write_fis`)."""
        return _from_model(model, name, input_names, output_names, input_ranges, output_ranges)


# ---- parsing ----------------------------------------------------------------------------------------------------
_SECTION = re.compile(r"^\[(System|Input(\d+)|Output(\d+)|Rules)\]$", re.IGNORECASE)
_MF = re.compile(r"^'(?P<name>[^']*)'\s*:\s*'(?P<type>[^']*)'\s*,\s*\[(?P<params>[^\]]*)\]$")
_RULE = re.compile(r"^(?P<ante>[^,]*),(?P<cons>[^(]*)\((?P<weight>[^)]*)\)\s*:\s*(?P<conn>\S+)$")


def _numbers(text: str, where: str) -> List[float]:
    try:
        return [float(t) for t in text.replace(",", " ").split()]
    except ValueError:
        raise ValueError(f"{where}: expected numbers, got {text.strip()!r}") from None


def _integers(text: str, where: str) -> List[int]:
    values = _numbers(text, where)
    if any(v != int(v) for v in values):
        raise ValueError(f"{where}: expected integer MF indices, got {text.strip()!r}")
    return [int(v) for v in values]


def _unquote(value: str) -> str:
    value = value.strip()
    return value[1:-1] if len(value) >= 2 and value[0] == value[-1] == "'" else value


def _sections(text: str, source: str) -> List[Tuple[str, int, List[Tuple[int, str]]]]:
    """``[(section header, its line number, [(line number, line), …]), …]``; blank and % / # lines dropped."""
    out: List[Tuple[str, int, List[Tuple[int, str]]]] = []
    for number, raw in enumerate(text.splitlines(), 1):
        line = raw.strip()
        if not line or line[0] in "%#":
            continue
        if _SECTION.match(line):
            out.append((line[1:-1], number, []))
        elif not out:
            raise ValueError(f"{source}: line {number}: expected a [System] section first, got {line!r}")
        else:
            out[-1][2].append((number, line))
    return out


def _keys(lines: List[Tuple[int, str]], source: str) -> Dict[str, Tuple[int, str]]:
    d: Dict[str, Tuple[int, str]] = {}
    for number, line in lines:
        key, eq, value = line.partition("=")
        if not eq:
            raise ValueError(f"{source}: line {number}: expected key=value, got {line!r}")
        d[key.strip()] = (number, value.strip())
    return d


def _need(d: Dict[str, Tuple[int, str]], key: str, section: str, source: str) -> Tuple[int, str]:
    if key not in d:
        raise ValueError(f"{source}: [{section}] has no {key}=")
    return d[key]


def _variable(section: str, lines: List[Tuple[int, str]], source: str) -> FISVariable:
    d = _keys(lines, source)
    name = _unquote(_need(d, "Name", section, source)[1])
    number, text = _need(d, "Range", section, source)
    rng = _numbers(text.strip("[]"), f"{source}: line {number}")
    if len(rng) != 2:
        raise ValueError(f"{source}: line {number}: Range needs [low high], got {text!r}")
    count = _integers(_need(d, "NumMFs", section, source)[1], f"{source}: [{section}] NumMFs")[0]
    mfs = []
    for i in range(1, count + 1):
        number, text = _need(d, f"MF{i}", section, source)
        m = _MF.match(text)
        if m is None:
            raise ValueError(f"{source}: line {number}: expected MF{i}='label':'type',[params], got {text!r}")
        params = tuple(_numbers(m["params"], f"{source}: line {number}"))
        mfs.append(FISMembership(m["name"], m["type"].strip(), params))
    return FISVariable(name, (rng[0], rng[1]), tuple(mfs))


def _rules(lines: List[Tuple[int, str]], n_in: int, n_out: int, source: str) -> List[FISRule]:
    rules = []
    for number, line in lines:
        where = f"{source}: line {number}"
        m = _RULE.match(line)
        if m is None:
            raise ValueError(f"{where}: expected a rule like '1 2, 1 (1) : 1', got {line!r}")
        ante, cons = _integers(m["ante"], where), _integers(m["cons"], where)
        if len(ante) != n_in or len(cons) != n_out:
            raise ValueError(f"{where}: rule has {len(ante)} input and {len(cons)} output indices; the system has "
                             f"{n_in} input(s) and {n_out} output(s)")
        weight = _numbers(m["weight"], where)
        conn = _integers(m["conn"], where)
        if len(weight) != 1 or len(conn) != 1:
            raise ValueError(f"{where}: expected one weight in (…) and one connection after ':', got {line!r}")
        rules.append(FISRule(tuple(ante), tuple(cons), weight[0], conn[0]))
    return rules


def _parse(text: str, source: str) -> FIS:
    sections = _sections(text, source)
    by_name = {s[0].lower(): s for s in sections}
    if "system" not in by_name:
        raise ValueError(f"{source}: no [System] section; is this a MATLAB .fis file?")
    system = _keys(by_name["system"][2], source)
    kind = _unquote(system.get("Type", (0, "sugeno"))[1]).lower()
    if kind != "sugeno":
        raise ValueError(f"{source}: Type={kind!r}: only Sugeno systems are supported (the project's models are "
                         f"Takagi-Sugeno); a Mamdani system has fuzzy outputs")
    counts = {k: _integers(_need(system, k, "System", source)[1], f"{source}: [System] {k}")[0]
              for k in ("NumInputs", "NumOutputs")}
    inputs = tuple(_variable(f"Input{i}", _need_section(by_name, f"Input{i}", source), source)
                   for i in range(1, counts["NumInputs"] + 1))
    outputs = tuple(_variable(f"Output{i}", _need_section(by_name, f"Output{i}", source), source)
                    for i in range(1, counts["NumOutputs"] + 1))
    rules = _rules(by_name["rules"][2] if "rules" in by_name else [], len(inputs), len(outputs), source)
    if "NumRules" in system:
        declared = _integers(system["NumRules"][1], f"{source}: [System] NumRules")[0]
        if declared != len(rules):
            raise ValueError(f"{source}: NumRules={declared} but [Rules] lists {len(rules)}")
    methods = {key: _unquote(system[name][1]) for key, name in
               (("and_method", "AndMethod"), ("or_method", "OrMethod"), ("imp_method", "ImpMethod"),
                ("agg_method", "AggMethod"), ("defuzz_method", "DefuzzMethod")) if name in system}
    return FIS(name=_unquote(system.get("Name", (0, Path(source).stem))[1]), inputs=inputs, outputs=outputs,
               rules=tuple(rules), version=system.get("Version", (0, "2.0"))[1], source=source, **methods)


def _need_section(by_name, section: str, source: str) -> List[Tuple[int, str]]:
    if section.lower() not in by_name:
        raise ValueError(f"{source}: the [System] counts call for a [{section}] section, which is missing")
    return by_name[section.lower()][2]


# ---- writing ----------------------------------------------------------------------------------------------------
def _num(v: float) -> str:
    """Shortest text that reads back as the same float64 (``1`` rather than ``1.0``, as MATLAB writes)."""
    v = float(v)
    if not math.isfinite(v):
        return "Inf" if v > 0 else "-Inf" if v < 0 else "NaN"
    return str(int(v)) if v.is_integer() and abs(v) < 1e15 else repr(v)


def _nums(values: Sequence[float]) -> str:
    return " ".join(_num(v) for v in values)


def _format(fis: FIS) -> str:
    lines = ["[System]", f"Name='{fis.name}'", "Type='sugeno'", f"Version={fis.version}",
             f"NumInputs={fis.n_inputs}", f"NumOutputs={fis.n_outputs}", f"NumRules={len(fis.rules)}",
             f"AndMethod='{fis.and_method}'", f"OrMethod='{fis.or_method}'", f"ImpMethod='{fis.imp_method}'",
             f"AggMethod='{fis.agg_method}'", f"DefuzzMethod='{fis.defuzz_method}'", ""]
    for stem, variables in (("Input", fis.inputs), ("Output", fis.outputs)):
        for i, var in enumerate(variables, 1):
            lines += [f"[{stem}{i}]", f"Name='{var.name}'", f"Range=[{_nums(var.range)}]", f"NumMFs={len(var.mfs)}"]
            lines += [f"MF{k}='{mf.name}':'{mf.type}',[{_nums(mf.params)}]" for k, mf in enumerate(var.mfs, 1)]
            lines.append("")
    lines.append("[Rules]")
    for rule in fis.rules:
        weight = f"{rule.weight:g}" if float(rule.weight) in (0.0, 1.0) else _num(rule.weight)
        lines.append(f"{' '.join(map(str, rule.antecedent))}, {' '.join(map(str, rule.consequent))} ({weight}) : "
                     f"{rule.connection}")
    return "\n".join(lines) + "\n"


# ---- FIS -> ANFIS ----------------------------------------------------------------------------------------------
def _refuse(fis: FIS, feature: str) -> ValueError:
    return ValueError(f"{fis.source}: {feature}, which the ANFIS model cannot express; "
                      f"read_fis(path, as_fis=True) loads it for evaluate()")


def _model_params(fis: FIS, var: FISVariable, mf: FISMembership) -> Tuple[float, ...]:
    """MATLAB's parameters as the project's MF takes them (|σ| for Gaussians, |a| for the bell); raises where the
    project's parametrisation would change the function."""
    p, t = list(mf.params), mf.type
    where = f"input {var.name!r} MF {mf.name!r} ({t} {list(mf.params)})"
    ordered = {"trimf": (0, 1, 2), "trapmf": (0, 1, 2, 3), "pimf": (0, 1, 2, 3), "smf": (0, 1), "zmf": (0, 1),
               "gauss2mf": (1, 3)}
    if t in ordered and any(p[i] > p[j] for i, j in zip(ordered[t], ordered[t][1:])):
        raise _refuse(fis, f"{where} has unordered corners")
    if t in ("gaussmf", "gauss2mf", "gbellmf"):
        for i in ((0,) if t != "gauss2mf" else (0, 2)):
            p[i] = abs(p[i])  # the formulas use σ² and |(x − c)/a|: the sign of σ or a does not matter
            if p[i] < MIN_WIDTH:
                raise _refuse(fis, f"{where} has a width below the model's floor {MIN_WIDTH:g}")
    if t == "gbellmf" and p[1] < MIN_WIDTH:
        raise _refuse(fis, f"{where} has slope b below the model's floor {MIN_WIDTH:g}")
    gap = _dsigmf_gap(p, var.range) if t == "dsigmf" else 0.0
    if gap > DSIGMF_TOLERANCE:
        raise _refuse(fis, f"{where} is MATLAB's |f1 - f2| and differs from the model's max(f1 - f2, 0) by up to "
                           f"{gap:.3g} on the input's range")
    return tuple(p)


#: largest difference between MATLAB's |f₁ − f₂| and the model's max(f₁ − f₂, 0) accepted for a dsigmf MF
DSIGMF_TOLERANCE = 1e-9


def _dsigmf_gap(p: Sequence[float], rng: Sequence[float]) -> float:
    """max over [lo, hi] (20001 points) of |f₁ − f₂| − max(f₁ − f₂, 0) = max(f₂ − f₁, 0)."""
    x = np.linspace(float(rng[0]), float(rng[1]), 20001)
    with np.errstate(over="ignore"):
        f1, f2 = (1.0 / (1.0 + np.exp(-a * (x - c))) for a, c in ((p[0], p[1]), (p[2], p[3])))
    return float(np.clip(f2 - f1, 0.0, None).max())


def _premises(fis: FIS) -> Tuple[List[int], str]:
    """(premise input indices, partition) of the model that can express ``fis``; raises otherwise."""
    for k, rule in enumerate(fis.rules, 1):
        if rule.connection != 1:
            raise _refuse(fis, f"rule {k} is an OR rule")
        if any(i < 0 for i in rule.antecedent):
            raise _refuse(fis, f"rule {k} uses NOT (a negative MF index)")
        if rule.weight != 1.0:
            raise _refuse(fis, f"rule {k} has weight {rule.weight:g}")
        if not all(rule.consequent):
            raise _refuse(fis, f"rule {k} has no consequent on some output (index 0)")
    used = [j for j in range(fis.n_inputs) if any(r.antecedent[j] for r in fis.rules)]
    for k, rule in enumerate(fis.rules, 1):
        missing = [fis.inputs[j].name for j in used if rule.antecedent[j] == 0]
        if missing:
            raise _refuse(fis, f"rule {k} leaves out input(s) {missing} that other rules use")
    mfs = [len(fis.inputs[j].mfs) for j in used]
    grid = [tuple(i + 1 for i in combo) for combo in itertools.product(*[range(m) for m in mfs])]
    rows = [tuple(r.antecedent[j] for j in used) for r in fis.rules]
    return used, "grid" if rows == grid else "cluster"


def _to_model(fis: FIS, dtype, device):
    from neurofuzzy.anfis.model import ANFIS

    if fis.defuzz_method != "wtaver":
        raise _refuse(fis, f"DefuzzMethod={fis.defuzz_method!r} (the model normalises its firing strengths)")
    types = sorted({mf.type for j, var in enumerate(fis.inputs) for mf in var.mfs
                    if any(r.antecedent[j] for r in fis.rules)})
    if len(types) != 1:
        raise _refuse(fis, f"it mixes membership types {types} (the model uses one family for every premise)")
    if types[0] not in MEMBERSHIP_FUNCTIONS:
        raise _refuse(fis, f"membership type {types[0]!r} is not registered")
    used, partition = _premises(fis)
    n, n_rules = fis.n_inputs, len(fis.rules)
    order = 1 if any(mf.type == "linear" for var in fis.outputs for mf in var.mfs) else 0
    cfg = ANFISConfig(n_inputs=n, n_outputs=fis.n_outputs, partition=partition, n_rules=n_rules,
                      mfs_per_input=tuple(len(fis.inputs[j].mfs) for j in used) if partition == "grid" else (),
                      premise_inputs=tuple(used), mf=types[0], order=order, tnorm=fis.and_method,
                      max_rules=max(DEFAULT_MAX_RULES, n_rules), extra={"fis": _metadata(fis)})
    model = ANFIS(cfg, dtype=dtype, device=device)
    if partition == "grid":  # the flat table: input by input, MF by MF
        table = [_model_params(fis, fis.inputs[j], mf) for j in used for mf in fis.inputs[j].mfs]
        values = torch.tensor(table, dtype=torch.float64)  # (K, params)
    else:  # each rule's own copy: (rules, P, params)
        values = torch.tensor([[_model_params(fis, fis.inputs[j], fis.inputs[j].mfs[r.antecedent[j] - 1])
                                for j in used] for r in fis.rules], dtype=torch.float64)
    names = type(model.mf).PARAMS
    model.mf.set_natural(**{k: values[..., i] for i, k in enumerate(names)})
    theta = torch.zeros(n_rules, model.n_terms, fis.n_outputs, dtype=torch.float64)  # (rules, terms, outputs)
    for r, rule in enumerate(fis.rules):
        for o, idx in enumerate(rule.consequent):
            mf = fis.outputs[o].mfs[idx - 1]
            if mf.type == "linear":
                theta[r, :, o] = torch.tensor(mf.params, dtype=torch.float64)
            else:
                theta[r, -1, o] = mf.params[0]
    with torch.no_grad():
        model.consequent.copy_(theta.to(model.consequent))
    return model


def _metadata(fis: FIS) -> Dict[str, Any]:
    """What the model does not hold but a written file should: names, ranges, MF labels (TOML/JSON-able)."""
    var = lambda v: {"name": v.name, "range": [float(v.range[0]), float(v.range[1])],  # noqa: E731
                     "mf_names": [m.name for m in v.mfs]}
    return {"name": fis.name, "inputs": [var(v) for v in fis.inputs], "outputs": [var(v) for v in fis.outputs],
            "or_method": fis.or_method,
            "imp_method": fis.imp_method, "agg_method": fis.agg_method, "version": fis.version}


# ---- ANFIS -> FIS ----------------------------------------------------------------------------------------------
def _span(kind: str, p: Sequence[float]) -> Tuple[float, float]:
    """An interval where an MF does most of its work (to choose a Range when the model has none)."""
    if kind in ("gaussmf",):
        return p[1] - 3 * p[0], p[1] + 3 * p[0]
    if kind == "gbellmf":
        return p[2] - 3 * p[0], p[2] + 3 * p[0]
    if kind == "gauss2mf":
        return p[1] - 3 * p[0], p[3] + 3 * p[2]
    if kind in ("sigmf",):
        return p[1] - 4 / max(abs(p[0]), 1e-12), p[1] + 4 / max(abs(p[0]), 1e-12)
    if kind in ("dsigmf", "psigmf"):
        a = max(min(abs(p[0]), abs(p[2])), 1e-12)
        return min(p[1], p[3]) - 4 / a, max(p[1], p[3]) + 4 / a
    return min(p), max(p)


def _range(spans: List[Tuple[float, float]]) -> Tuple[float, float]:
    if not spans:
        return (0.0, 1.0)
    lo, hi = min(s[0] for s in spans), max(s[1] for s in spans)
    return (lo, hi) if hi > lo else (lo - 1.0, hi + 1.0)


def _from_model(model, name, input_names, output_names, input_ranges, output_ranges) -> FIS:
    cfg = model.config()
    kind = cfg.mf
    if kind not in MF_PARAM_COUNTS:
        raise ValueError(f"membership family {kind!r} has no MATLAB .fis type; valid: {sorted(MF_PARAM_COUNTS)}")
    meta = cfg.extra.get("fis", {}) if isinstance(cfg.extra, dict) else {}
    nat = model.mf.natural()
    params = torch.stack([nat[k].detach().to("cpu", torch.float64) for k in type(model.mf).PARAMS], -1)
    prem, n = list(cfg.premise_inputs), cfg.n_inputs
    per_input: List[List[Tuple[float, ...]]] = [[] for _ in range(n)]
    antecedent = [[0] * n for _ in range(model.n_rules)]
    table = model.rule_table.tolist()
    if cfg.partition == "grid":
        offsets = [0] + list(itertools.accumulate(cfg.mfs_per_input))[:-1]
        for k, j in enumerate(prem):
            per_input[j] = [tuple(params[offsets[k] + i].tolist()) for i in range(cfg.mfs_per_input[k])]
            for r in range(model.n_rules):
                antecedent[r][j] = table[r][k] - offsets[k] + 1
    else:
        for k, j in enumerate(prem):
            per_input[j] = [tuple(params[r, k].tolist()) for r in range(model.n_rules)]
            for r in range(model.n_rules):
                antecedent[r][j] = r + 1
    theta = model.consequent.detach().to("cpu", torch.float64)  # (rules, terms, outputs)
    same = bool(meta) and len(meta.get("inputs", [])) == n and len(meta.get("outputs", [])) == cfg.n_outputs
    in_meta = meta["inputs"] if same else [{} for _ in range(n)]
    out_meta = meta["outputs"] if same else [{} for _ in range(cfg.n_outputs)]
    in_names = one_each(input_names, n, "input_names", per="input",
                        default=[m.get("name", f"input{j + 1}") for j, m in enumerate(in_meta)])
    out_names = one_each(output_names, cfg.n_outputs, "output_names", per="output",
                         default=[m.get("name", f"output{o + 1}") for o, m in enumerate(out_meta)])
    in_ranges = one_each(input_ranges, n, "input_ranges", per="input", default=[
        tuple(m["range"]) if "range" in m else _range([_span(kind, p) for p in per_input[j]])
        for j, m in enumerate(in_meta)])
    out_ranges = one_each(output_ranges, cfg.n_outputs, "output_ranges", per="output", default=[
        tuple(m["range"]) if "range" in m else _range([(float(theta[:, -1, o].min()), float(theta[:, -1, o].max()))])
        for o, m in enumerate(out_meta)])
    if kind == "dsigmf":
        for j, var_params in enumerate(per_input):
            for p in var_params:
                gap = _dsigmf_gap(p, in_ranges[j])
                if gap > DSIGMF_TOLERANCE:
                    raise ValueError(f"a dsigmf MF on input {j + 1} with parameters {list(p)} is max(f1 - f2, 0) in "
                                     f"the model but |f1 - f2| in MATLAB: they differ by up to {gap:.3g} on the "
                                     f"input's range {list(in_ranges[j])}, so it cannot be written")
    inputs = []
    for j in range(n):
        labels = in_meta[j].get("mf_names", [])
        labels = labels if len(labels) == len(per_input[j]) else [f"in{j + 1}mf{i + 1}" for i in range(len(per_input[j]))]
        inputs.append(FISVariable(in_names[j], tuple(float(v) for v in in_ranges[j]),
                                  tuple(FISMembership(lab, kind, p) for lab, p in zip(labels, per_input[j]))))
    outputs = []
    for o in range(cfg.n_outputs):
        labels = out_meta[o].get("mf_names", [])
        labels = labels if len(labels) == model.n_rules else [f"out{o + 1}mf{r + 1}" for r in range(model.n_rules)]
        mfs = tuple(FISMembership(labels[r], "linear", tuple(theta[r, :, o].tolist())) if model.order == 1 else
                    FISMembership(labels[r], "constant", (float(theta[r, 0, o]),)) for r in range(model.n_rules))
        outputs.append(FISVariable(out_names[o], tuple(float(v) for v in out_ranges[o]), mfs))
    rules = tuple(FISRule(tuple(antecedent[r]), (r + 1,) * cfg.n_outputs) for r in range(model.n_rules))
    return FIS(name=name or meta.get("name", "anfis"), inputs=tuple(inputs), outputs=tuple(outputs), rules=rules,
               and_method=cfg.tnorm, or_method=meta.get("or_method", "probor"),
               imp_method=meta.get("imp_method", "prod"), agg_method=meta.get("agg_method", "sum"),
               version=str(meta.get("version", "2.0")))


# ---- files ------------------------------------------------------------------------------------------------------
def read_fis(path: Union[str, os.PathLike], *, as_fis: bool = False, dtype: torch.dtype = torch.float64,
             device=None):
    """Read a MATLAB Sugeno ``.fis`` file.

    Returns:
        an :class:`~neurofuzzy.anfis.model.ANFIS` of ``dtype`` (evaluate it, train it, export it, or write it back
        with :func:`write_fis`); with ``as_fis=True`` the :class:`FIS` itself, for files that use what the model
        cannot express (OR, NOT, rule weights, inputs left out of some rules, mixed MF types, ``wtsum``), which
        :func:`evaluate` runs and :func:`write_fis` writes back.
    Raises:
        ValueError: a syntax error (with its line), a Mamdani system, an unsupported MF type, or (without
        ``as_fis``) a feature the model cannot express, each naming the file.
    """
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"no such FIS file: {path}")
    try:
        text = path.read_text(encoding="utf-8", errors="replace")
    except OSError as exc:
        raise ValueError(f"{path}: cannot read ({exc.strerror or exc})") from None
    fis = _parse(text, str(path))
    return fis if as_fis else fis.to_model(dtype=dtype, device=device)


def write_fis(model_or_fis, path: Union[str, os.PathLike], *, name: Optional[str] = None,
              input_names: Optional[Sequence[str]] = None, output_names: Optional[Sequence[str]] = None,
              input_ranges: Optional[Sequence[Sequence[float]]] = None,
              output_ranges: Optional[Sequence[Sequence[float]]] = None) -> Path:
    """Write an ANFIS model (or a :class:`FIS`) as a MATLAB Sugeno ``.fis`` file, atomically; returns the path.

    A grid model writes its shared MF table and the rules ``i j … , r (1) : 1``; a clustered one gives input j one
    MF per rule and rule r the antecedents ``r r … r``. Output r of each output is rule r's consequent
    (``linear [θ_{r,1} … θ_{r,n} θ_{r,0}]``, ``constant [θ_{r,0}]`` for order 0). Names, ranges and labels default
    to those read from a file (``model.config().extra["fis"]``), else ``input1``…; an input range defaults to
    where its MFs lie (centre ± 3σ …), an output range to the span of the rules' constant terms (MATLAB uses it
    only when no rule fires). Numbers are written with 17 significant digits, so reading the file back gives the
    same model to rounding.
    """
    if isinstance(model_or_fis, FIS):
        fis = model_or_fis
    elif hasattr(model_or_fis, "config") and hasattr(model_or_fis, "consequent"):
        fis = FIS.from_model(model_or_fis, name=name, input_names=input_names, output_names=output_names,
                             input_ranges=input_ranges, output_ranges=output_ranges)
    else:
        raise TypeError(f"write_fis needs an ANFIS model or a FIS, got {type(model_or_fis).__name__}")
    return atomic_write_bytes(path, fis.to_text().encode("utf-8"))


# ---- evalfis ----------------------------------------------------------------------------------------------------
def _sig(a: float, c: float, x: Tensor) -> Tensor:
    return 1.0 / (1.0 + torch.exp(-a * (x - c)))


def _s_shape(a: float, b: float, x: Tensor, rising: bool) -> Tensor:
    """MATLAB's smf (rising) / zmf: a step at (a + b)/2 when a ≥ b, else the two-piece quadratic spline."""
    mid = 0.5 * (a + b)
    if a >= b:
        return (x >= mid if rising else x <= mid).to(x.dtype)
    t_up, t_down = (x - a) / (b - a), (b - x) / (b - a)
    up = torch.where(x <= a, torch.zeros_like(x), torch.where(x <= mid, 2 * t_up ** 2,
                     torch.where(x <= b, 1 - 2 * t_down ** 2, torch.ones_like(x))))
    return up if rising else 1.0 - up


def _mf_value(kind: str, p: Sequence[float], x: Tensor) -> Tensor:
    """μ(x) by MATLAB's definitions (written here apart from :mod:`~neurofuzzy.anfis.membership`)."""
    zero, one = torch.zeros_like(x), torch.ones_like(x)
    if kind == "trimf":
        a, b, c = p
        y = zero.clone()
        if a != b:
            y = torch.where((a < x) & (x < b), (x - a) / (b - a), y)
        if b != c:
            y = torch.where((b < x) & (x < c), (c - x) / (c - b), y)
        return torch.where(x == b, one, y)
    if kind == "trapmf":
        a, b, c, d = p
        left = torch.where(x < a, zero, one)
        if a != b:
            left = torch.where((a <= x) & (x < b), (x - a) / (b - a), left)
        right = torch.where(x > d, zero, one)
        if c != d:
            right = torch.where((c < x) & (x <= d), (d - x) / (d - c), right)
        return torch.minimum(left, right)
    if kind == "gaussmf":
        s, c = p
        return torch.exp(-((x - c) ** 2) / (2 * s * s))
    if kind == "gbellmf":
        a, b, c = p
        return 1.0 / (1.0 + (((x - c) / a) ** 2) ** b)
    if kind == "gauss2mf":
        s1, c1, s2, c2 = p
        left = torch.where(x <= c1, torch.exp(-((x - c1) ** 2) / (2 * s1 * s1)), one)
        right = torch.where(x >= c2, torch.exp(-((x - c2) ** 2) / (2 * s2 * s2)), one)
        return left * right
    if kind == "sigmf":
        return _sig(p[0], p[1], x)
    if kind == "dsigmf":
        return (_sig(p[0], p[1], x) - _sig(p[2], p[3], x)).abs()
    if kind == "psigmf":
        return _sig(p[0], p[1], x) * _sig(p[2], p[3], x)
    if kind == "smf":
        return _s_shape(p[0], p[1], x, True)
    if kind == "zmf":
        return _s_shape(p[0], p[1], x, False)
    if kind == "pimf":
        return _s_shape(p[0], p[1], x, True) * _s_shape(p[2], p[3], x, False)
    raise ValueError(f"membership type {kind!r} is not supported; valid: {sorted(MF_PARAM_COUNTS)}")


def _evaluate(fis: FIS, x: Tensor) -> Tensor:
    """Sugeno inference (module docstring) on ``x (batch, inputs)`` float64 → ``(batch, outputs)``."""
    batch, n_rules = x.shape[0], len(fis.rules)
    mu = [torch.stack([_mf_value(mf.type, mf.params, x[:, j]) for mf in var.mfs], 1) if var.mfs else
          x.new_zeros(batch, 0) for j, var in enumerate(fis.inputs)]  # each (batch, mfs_j)
    is_or = torch.tensor([r.connection == 2 for r in fis.rules])  # (rules,)
    deg = x.new_empty(batch, n_rules, fis.n_inputs)  # (batch, rules, inputs)
    for j in range(fis.n_inputs):
        idx = torch.tensor([r.antecedent[j] for r in fis.rules])  # (rules,)
        col = mu[j].index_select(1, (idx.abs() - 1).clamp_min(0)) if mu[j].shape[1] else x.new_zeros(batch, n_rules)
        col = torch.where(idx < 0, 1.0 - col, col)
        absent = torch.where(is_or, 0.0, 1.0).to(x.dtype)  # the neutral element of OR / AND
        deg[:, :, j] = torch.where(idx == 0, absent, col)
    and_w = deg.prod(-1) if fis.and_method == "prod" else deg.amin(-1)
    or_w = deg.amax(-1) if fis.or_method == "max" else 1.0 - (1.0 - deg).prod(-1)
    w = torch.where(is_or, or_w, and_w) * torch.tensor([r.weight for r in fis.rules], dtype=x.dtype)  # (batch, rules)
    xe = torch.cat([x, torch.ones_like(x[:, :1])], 1)  # (batch, inputs + 1)
    out = []
    for o, var in enumerate(fis.outputs):
        coef = x.new_zeros(n_rules, fis.n_inputs + 1)  # (rules, inputs + 1): z_r = coef_r · (x, 1)
        for r, rule in enumerate(fis.rules):
            idx = rule.consequent[o]
            if idx:
                mf = var.mfs[idx - 1]
                coef[r] = torch.tensor(mf.params if mf.type == "linear" else (0.0,) * fis.n_inputs + mf.params,
                                       dtype=x.dtype)
        wo = w * torch.tensor([rule.consequent[o] != 0 for rule in fis.rules], dtype=x.dtype)  # (batch, rules)
        num = (wo * (xe @ coef.T)).sum(1)  # (batch,)
        if fis.defuzz_method == "wtsum":
            out.append(num)
            continue
        den = wo.sum(1)
        middle = torch.full_like(num, 0.5 * (var.range[0] + var.range[1]))
        out.append(torch.where(den > 0, num / torch.where(den > 0, den, torch.ones_like(den)), middle))
    return torch.stack(out, 1)


def evaluate(fis_or_model, X):
    """MATLAB's ``evalfis``: the outputs of a Sugeno system (a :class:`FIS`, an ANFIS model, or a path to a
    ``.fis`` file) for the rows of X.

    The formula of the module docstring, computed in float64 from the MF parameters (for a model: those of
    :meth:`FIS.from_model`), independently of the model's own ``forward``.

    Args:
        X: ``(batch, inputs)`` (one sample a row, one input a column; a 1-D array of length ``inputs`` is one
           sample), a numpy array, a nested list or a torch tensor.
    Returns:
        ``(batch, outputs)`` (``(outputs,)`` for a 1-D X): a torch tensor of X's floating dtype and device for a
        tensor X, else a float64 numpy array.
    """
    if isinstance(fis_or_model, (str, os.PathLike)):
        fis_or_model = read_fis(fis_or_model, as_fis=True)
    if isinstance(fis_or_model, FIS):
        fis = fis_or_model
    elif hasattr(fis_or_model, "config") and hasattr(fis_or_model, "consequent"):
        fis = FIS.from_model(fis_or_model)
    else:
        raise TypeError(f"evaluate needs a FIS, an ANFIS model or a .fis path, got {type(fis_or_model).__name__}")
    is_tensor = isinstance(X, Tensor)
    if not is_tensor:
        arr = np.asarray(X)
        if arr.dtype.kind not in "biuf":
            raise TypeError(f"evaluate needs numeric X, got an array of dtype {arr.dtype}")
    x = (X.detach() if is_tensor else torch.from_numpy(np.asarray(X, dtype=np.float64))).to(torch.float64)
    one = x.dim() == 1
    if one:
        x = x.unsqueeze(0)
    if x.dim() != 2 or x.shape[1] != fis.n_inputs:
        raise ValueError(f"X must have shape (batch, {fis.n_inputs}) (one column per input of {fis.name!r}), got "
                         f"{tuple(X.shape) if is_tensor else np.shape(X)}")
    y = _evaluate(fis, x.cpu())
    y = y[0] if one else y
    if is_tensor:
        return y.to(device=X.device, dtype=X.dtype if X.is_floating_point() else torch.float64)
    return y.numpy()
