"""The predictor's argument checks, shared by its scripted methods and by its ``torch.export`` program.

Every check raises ``ValueError`` with one line that names the argument (``x0``, ``x``, ``u``, ``u0``, ``p``,
``alphas``), says what was expected and what was got. In TorchScript the ``ValueError`` reaches the caller as a
``torch.jit.Error`` whose last line is ``builtins.ValueError: <that line>`` (TorchScript prefixes its own
traceback). A ``torch.export`` program keeps no Python: while exporting, each check that depends on the data (dtype,
NaN/inf, a batch of 0) becomes an operation of the graph that raises ``RuntimeError`` with the same kind of line
when the program runs (``aten._assert_tensor_metadata`` for the dtype, ``aten._assert_async`` for the others);
checks of sizes become the program's own input guards.

Shape:
    t (batch, ...) any tensor the predictor takes; names (columns,) the names of its last dimension
"""

from typing import List

import torch

__all__ = ["check_dtype", "check_finite", "check_batch", "dtype_name", "shape_text"]


def dtype_name(d: torch.dtype) -> str:
    """A dtype's short name ("float32"), TorchScript-compatible."""
    if d == torch.float32:
        return "float32"
    if d == torch.float64:
        return "float64"
    if d == torch.float16:
        return "float16"
    if d == torch.bfloat16:
        return "bfloat16"
    if d == torch.int64:
        return "int64"
    if d == torch.int32:
        return "int32"
    if d == torch.bool:
        return "bool"
    return "a non-float dtype"


def _cast_hint(d: torch.dtype) -> str:
    if d == torch.float32:
        return ".float()"
    if d == torch.float64:
        return ".double()"
    return ".to(" + dtype_name(d) + ")"


def shape_text(t: torch.Tensor) -> str:
    """``(5, 12)``."""
    return "(" + ", ".join([str(n) for n in t.shape]) + ")"


def check_dtype(t: torch.Tensor, want: torch.dtype, name: str) -> None:
    """``t`` has the predictor's dtype ``want``."""
    if not torch.jit.is_scripting():
        if torch.compiler.is_exporting():  # a program specialises on dtypes: keep the check as a graph op
            torch.ops.aten._assert_tensor_metadata.default(t, dtype=want)  # "Tensor dtype mismatch!"
    if t.dtype != want:
        raise ValueError(name + ": expected " + dtype_name(want) + " (the predictor's dtype), got "
                         + dtype_name(t.dtype) + "; call " + name + _cast_hint(want))


def check_finite(t: torch.Tensor, name: str, noun: str, names: List[str]) -> None:
    """No NaN or inf in ``t``; the message gives the first bad entry's index and its column's name (``noun``
    ``names[column]``: "state u")."""
    tail = "; the predictor needs finite values (a NaN would run through the model into NaN states)"
    if not torch.jit.is_scripting():
        if torch.compiler.is_exporting():  # data-dependent: an assertion the program runs
            torch._assert_async(torch.isfinite(t).all(), name + " holds NaN or inf" + tail)
            return
    bad = ~torch.isfinite(t)
    if bool(bad.any()):
        at = torch.nonzero(bad)[0]  # (t.dim(),) the first bad entry
        index = ", ".join([str(int(at[k])) for k in range(at.shape[0])])
        column = int(at[-1])
        label = names[column] if column < len(names) else str(column)
        raise ValueError(name + "[" + index + "] (" + noun + " " + label + ") is " + str(float(t[bad][0])) + tail)


def check_batch(t: torch.Tensor, name: str) -> None:
    """At least one row (vehicle)."""
    what = name + " has a batch of 0 vehicles; give at least one row"
    if not torch.jit.is_scripting():
        if torch.compiler.is_exporting():
            # the program's batch dimension is declared >= 1 but torch does not check that when it runs (a batch
            # of 0 goes through); the element count as data is checked instead (the other sizes are
            # fixed and positive)
            torch._assert_async(torch.ones_like(t).sum() > 0, what)
            return
    if t.shape[0] == 0:
        raise ValueError(what)
