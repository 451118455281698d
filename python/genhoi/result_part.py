"""A public function that returns one part of another function's result (``retarget`` of
``retarget_with_result``): the parameters, their defaults and the checks are written once, on the full
function, and the short form cannot drift from it."""

from __future__ import annotations

import functools
import inspect
from collections.abc import Callable
from typing import ParamSpec, TypeVar

Parameters = ParamSpec("Parameters")
Full = TypeVar("Full")
Part = TypeVar("Part")


def returning_part(
    full: Callable[Parameters, Full],
    part: Callable[[Full], Part],
    *,
    name: str,
    returns: str,
    doc: str,
) -> Callable[Parameters, Part]:
    """The function ``name(*args, **kwargs) = part(full(*args, **kwargs))``.

    Args:
        full: the function with the full result (its module, parameters and defaults are kept).
        part: picks the part returned (e.g. ``lambda result: result.trajectory``).
        name: the new function's ``__name__`` (and ``__qualname__``).
        returns: its return annotation as shown by :func:`inspect.signature` (e.g. ``"Trajectory"``).
        doc: its docstring.
    """

    @functools.wraps(full)
    def call(*args: Parameters.args, **kwargs: Parameters.kwargs) -> Part:
        return part(full(*args, **kwargs))

    call.__name__ = name
    call.__qualname__ = name
    call.__doc__ = doc
    setattr(call, "__signature__", inspect.signature(full).replace(return_annotation=returns))  # noqa: B010
    return call
