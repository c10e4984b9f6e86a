"""Shared fixtures. The anny body model is built once per machine (cache folder)."""

from __future__ import annotations

import pytest
import torch


@pytest.fixture(scope="session")
def anny_body():
    from humanscene.body import load_body_model

    return load_body_model("anny")


@pytest.fixture
def rng() -> torch.Generator:
    return torch.Generator().manual_seed(0)
