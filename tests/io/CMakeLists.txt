# tests/io: filled in by its owner
