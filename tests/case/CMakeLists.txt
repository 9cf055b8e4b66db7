# tests/case: filled in by its owner
