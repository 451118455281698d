"""Secrets come from environment variables only and never leave the process in text genhoi
writes: :func:`redact` replaces every known secret in a message (error messages, log lines) by
``***`` — services and proxies may echo a request's ``Authorization`` header in their errors."""

from __future__ import annotations

import os
from collections.abc import Iterable

#: The environment variables that hold API keys (Seedance, the key-frame VLM).
SECRET_ENVIRONMENT_VARIABLES = ("ARK_API_KEY", "GENHOI_VLM_API_KEY", "OPENAI_API_KEY")
#: Shorter values are not treated as secrets (redacting "a" would garble every message).
MIN_SECRET_LENGTH = 6
MASK = "***"


def environment_secrets() -> tuple[str, ...]:
    """The values of :data:`SECRET_ENVIRONMENT_VARIABLES` that are set (and long enough to mask)."""
    values = (os.environ.get(name, "") for name in SECRET_ENVIRONMENT_VARIABLES)
    return tuple(value for value in values if len(value) >= MIN_SECRET_LENGTH)


def redact(text: str, secrets: Iterable[str | None] = ()) -> str:
    """``text`` with every occurrence of ``secrets`` and of the environment's API keys replaced by ``***``."""
    for secret in sorted({*(s for s in secrets if s and len(s) >= MIN_SECRET_LENGTH), *environment_secrets()},
                         key=len, reverse=True):  # fmt: skip
        text = text.replace(secret, MASK)
    return text


__all__ = ["MASK", "SECRET_ENVIRONMENT_VARIABLES", "environment_secrets", "redact"]
