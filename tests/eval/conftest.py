"""Fixtures for evaluation tests."""

from __future__ import annotations

import pytest

from evalcase import make_protocol
from gcs.eval.protocol import Protocol


@pytest.fixture
def protocol() -> Protocol:
    return make_protocol()
