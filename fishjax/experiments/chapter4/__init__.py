"""The chapter-4 experiments (one module per id)."""
