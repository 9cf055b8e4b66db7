# tests/engine: filled in by its owner
