"""Text prompts of the video-generation stage.

Each :class:`~genhoi.objects.ObjectModel` carries an object-specific default prompt in the style
of the paper's appendix (fixed camera; the G1 walks to the object, bends, places its hands on
the named parts, lifts it and holds it; the object keeps its shape; no other people or objects).
:func:`task_prompt` is the hook every video source's caller uses: the user's override when given,
otherwise the object's default.
"""

from __future__ import annotations

from ..errors import InvalidInputError
from ..objects import ObjectModel


def task_prompt(model: ObjectModel, override: str | None = None) -> str:
    """The prompt for ``model``: ``override`` (stripped) if given, else ``model.prompt``."""
    if override is not None:
        text = override.strip()
        if not text:
            raise InvalidInputError("override: the prompt must not be empty")
        return text
    text = (model.prompt or "").strip()
    if not text:
        raise InvalidInputError(f"object '{model.name}': has no default prompt; pass one")
    return text


__all__ = ["task_prompt"]
