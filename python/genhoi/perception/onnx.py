"""Opening a user-supplied ONNX image network with onnxruntime (imported only here, on first use)."""

from __future__ import annotations

from importlib import import_module
from pathlib import Path
from typing import Any

from ..errors import InvalidInputError


def open_image_network(
    model_path: str | Path, what: str, providers: list[str] | None = None
) -> tuple[Any, str, list[Any]]:
    """An onnxruntime session of the ONNX file ``model_path`` (``what`` names the network in errors), checked to
    take one ``(1, 3, H, W)`` image input. Returns ``(session, input name, input shape)`` (symbolic dimensions
    are strings)."""
    path = Path(model_path)
    if not path.is_file():
        raise InvalidInputError(f"model_path: no {what} ONNX file at {path}")
    onnxruntime = import_module("onnxruntime")
    session = onnxruntime.InferenceSession(str(path), providers=providers or ["CPUExecutionProvider"])
    inputs = session.get_inputs()
    if len(inputs) != 1 or len(inputs[0].shape) != 4:
        raise InvalidInputError(
            f"model_path: expected one (1, 3, H, W) input, got {[(i.name, i.shape) for i in inputs]}"
        )
    return session, inputs[0].name, list(inputs[0].shape)


__all__ = ["open_image_network"]
