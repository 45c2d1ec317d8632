"""Shared helpers of the co-simulation tests: free port blocks on 127.0.0.1."""

from __future__ import annotations

import pytest
from _ports import free_port_block


@pytest.fixture
def port_block():
    return free_port_block
