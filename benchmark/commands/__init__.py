"""One module per ``benchmark`` verb; each has ``register(subparsers, common)``."""
