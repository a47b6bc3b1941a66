"""The chapter-8 experiments (one module per id)."""
