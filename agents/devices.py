"""``--device`` checked before a run starts: torch would otherwise fail late, or SB3 fall back to the CPU silently."""

from __future__ import annotations

from typing import Any

DEVICE_KINDS = ("cpu", "cuda", "mps", "auto")


def check_device(device: Any, where: str = "--device") -> str:
    """``device`` if torch can use it now; ``ValueError`` naming ``where`` and what is available otherwise.

    Accepted: ``cpu``, ``auto`` (SB3's choice: CUDA when present), ``cuda``,
    ``cuda:<index>`` below the number of visible GPUs, and ``mps`` where
    Apple's backend is available.
    """
    import torch

    if not isinstance(device, str) or not device:
        raise ValueError(f"{where} must be one of {list(DEVICE_KINDS)} (or cuda:<index>), got {device!r}")
    if device == "auto":
        return device
    try:
        parsed = torch.device(device)
    except (RuntimeError, ValueError):
        raise ValueError(f"{where} must be one of {list(DEVICE_KINDS)} (or cuda:<index>), got {device!r}") from None
    if parsed.type == "cpu":
        return device
    if parsed.type == "cuda":
        count = torch.cuda.device_count() if torch.cuda.is_available() else 0
        if count == 0:
            raise ValueError(f"{where} {device!r}: no CUDA GPU is available to torch here; use --device cpu")
        if parsed.index is not None and parsed.index >= count:
            raise ValueError(f"{where} {device!r}: only {count} CUDA GPU(s) visible (indices 0–{count - 1})")
        return device
    if parsed.type == "mps":
        mps = getattr(torch.backends, "mps", None)
        if mps is None or not mps.is_available():
            raise ValueError(f"{where} {device!r}: Apple's MPS backend is not available here; use --device cpu")
        return device
    raise ValueError(f"{where} must be one of {list(DEVICE_KINDS)} (or cuda:<index>), got {device!r}")


__all__ = ["DEVICE_KINDS", "check_device"]
