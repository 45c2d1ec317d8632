"""Test-suite wide helpers: this folder is on sys.path, so ``_ports`` imports everywhere."""
