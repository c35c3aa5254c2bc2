"""Shared fixtures: a render-device probe and small task configurations."""

from __future__ import annotations

import functools
import warnings

import pytest


@functools.cache
def render_device_available() -> bool:
    """True when SAPIEN can create a scene with a Vulkan render device."""
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            import sapien

            sapien.Scene()
        return True
    except Exception:
        return False


requires_render = pytest.mark.skipif(
    not render_device_available(), reason="no Vulkan render device (run `make setup`)"
)
