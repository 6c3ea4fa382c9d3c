"""One silencer for torch 2.13's deprecation warnings of ``torch.jit.*``, where we call TorchScript on purpose."""

import contextlib
import warnings
from typing import Iterator

__all__ = ["quiet_jit"]


@contextlib.contextmanager
def quiet_jit() -> Iterator[None]:
    """Ignore the ``torch.jit`` DeprecationWarning/FutureWarning inside the block (other warnings still show)."""
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", category=DeprecationWarning, message=r".*torch\.jit.*")
        warnings.filterwarnings("ignore", category=FutureWarning, message=r".*torch\.jit.*")
        warnings.filterwarnings("ignore", category=DeprecationWarning, module=r"torch\.jit.*")
        yield
