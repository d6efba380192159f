"""Models built on mesa-rtd, each a folder in Mesa's example layout."""
