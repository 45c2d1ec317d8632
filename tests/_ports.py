"""Free port blocks on 127.0.0.1 for tests: the one rule lives in ``fomuav_link.launch.ports``."""

from __future__ import annotations

from fomuav_link.launch.ports import free_port_block

__all__ = ["free_port_block"]
