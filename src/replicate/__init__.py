"""A replication of Bettinger & Cootes, *A model of facial behaviour* (FG 2004)."""

__version__ = "0.1.0"
