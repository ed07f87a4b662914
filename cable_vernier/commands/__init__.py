"""Subcommands of ``cable-vernier``: thin wiring of core and adapters, one module each."""
