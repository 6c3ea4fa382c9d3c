"""Rules as text: ``if x1 is A2 and x3 is C1 then y = 0.12*x1 - 0.5*x2 + 0.3``.

Premise input j (1-based input number, named ``x<j>`` unless names are given) uses the letter of its input
(A for x1, B for x2, …) and the MF number: the table entry of that input for grid rules (MATLAB's numbering), the
rule number for clustered rules (each rule owns its MF). :func:`membership_table` lists each MF's parameters, in
MATLAB's order (``gaussmf(sigma, c)``, ``gbellmf(a, b, c)`` …).

A grid model read from a MATLAB ``.fis`` file (:func:`~neurofuzzy.anfis.fis.read_fis`) keeps the file's names:
its inputs and outputs are named as there unless names are given, and its MFs carry the file's labels
(``if service is poor and food is rancid then tip = …``).
"""

from __future__ import annotations

import string
from typing import List, Optional, Sequence

__all__ = ["rules_to_text", "membership_table"]


def _letters(j: int) -> str:
    letters = string.ascii_uppercase
    return letters[j] if j < 26 else letters[j // 26 - 1] + letters[j % 26]


def _names(given: Optional[Sequence[str]], n: int, stem: str) -> List[str]:
    if given is None:
        return [f"{stem}{i + 1}" for i in range(n)] if n > 1 or stem == "x" else [stem]
    if len(given) != n:
        raise ValueError(f"expected {n} {stem} names, got {len(given)}")
    return list(given)


def _fis(model, key: str, n: int) -> Optional[List[dict]]:
    """The ``extra["fis"][key]`` entries (inputs or outputs) of a model read from a .fis file, if they fit."""
    meta = model.config().extra.get("fis") if isinstance(model.config().extra, dict) else None
    entries = meta.get(key) if isinstance(meta, dict) else None
    return entries if isinstance(entries, list) and len(entries) == n else None


def _grid_label(model, k: int, i: int) -> str:
    """Label of MF i (0-based) of premise position k of a grid model: the file's, else letter + number."""
    j = model.premise_inputs[k]
    inputs = _fis(model, "inputs", model.n_inputs)
    names = inputs[j].get("mf_names", []) if inputs else []
    return names[i] if len(names) == model.config().mfs_per_input[k] else f"{_letters(j)}{i + 1}"


def _default_names(model, given, key: str, n: int, stem: str) -> List[str]:
    entries = _fis(model, key, n) if given is None else None
    return [e.get("name", f"{stem}{i + 1}") for i, e in enumerate(entries)] if entries else _names(given, n, stem)


def _labels(model) -> List[List[str]]:
    """labels[r][k]: the MF label of rule r on its k-th premise input."""
    prem = model.premise_inputs
    table = model.rule_table.tolist()
    if model.config().partition == "grid":
        offsets, acc = [], 0
        for m in model.config().mfs_per_input:
            offsets.append(acc)
            acc += m
        return [[_grid_label(model, k, e - offsets[k]) for k, e in enumerate(row)] for row in table]
    return [[f"{_letters(prem[k])}{r + 1}" for k in range(len(prem))] for r in range(model.n_rules)]


def rules_to_text(model, input_names: Optional[Sequence[str]] = None, output_names: Optional[Sequence[str]] = None,
                  precision: int = 4) -> str:
    """One line per rule (and per output for several outputs)."""
    xin = _default_names(model, input_names, "inputs", model.n_inputs, "x")
    yout = _default_names(model, output_names, "outputs", model.n_outputs, "y")
    theta = model.consequent.detach().cpu().double()  # (rules, terms, outputs)
    labels, prem = _labels(model), model.premise_inputs
    lines = []
    for r in range(model.n_rules):
        cond = " and ".join(f"{xin[j]} is {labels[r][k]}" for k, j in enumerate(prem)) or "always"
        for o in range(model.n_outputs):
            terms = []
            if model.order == 1:
                terms = [(float(theta[r, i, o]), f"*{xin[i]}") for i in range(model.n_inputs)]
            terms.append((float(theta[r, -1, o]), ""))
            expr = ""
            for i, (v, sym) in enumerate(terms):
                s = f"{abs(v):.{precision}g}{sym}"
                expr += (("-" if v < 0 else "") + s) if i == 0 else ((" - " if v < 0 else " + ") + s)
            lines.append(f"rule {r + 1}: if {cond} then {yout[o]} = {expr}")
    return "\n".join(lines)


def membership_table(model, input_names: Optional[Sequence[str]] = None, precision: int = 4) -> str:
    """One line per membership function: label, family and MATLAB parameters."""
    xin = _default_names(model, input_names, "inputs", model.n_inputs, "x")
    nat = {k: v.cpu().double() for k, v in model.mf.natural().items()}
    prem, cfg = model.premise_inputs, model.config()
    lines = []
    fmt = lambda idx: ", ".join(f"{k}={float(v[idx]):.{precision}g}" for k, v in nat.items())  # noqa: E731
    if cfg.partition == "grid":
        entry = 0
        for k, m in enumerate(cfg.mfs_per_input):
            for i in range(m):
                lines.append(f"{xin[prem[k]]}: {_grid_label(model, k, i)} = {cfg.mf}({fmt((entry,))})")
                entry += 1
    else:
        for r in range(model.n_rules):
            for k, j in enumerate(prem):
                lines.append(f"{xin[j]}: {_letters(j)}{r + 1} = {cfg.mf}({fmt((r, k))})")
    return "\n".join(lines)
