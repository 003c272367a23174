"""A proposer plugin whose module fails on import (the bad-input corpus)."""

raise RuntimeError("this plugin needs a licence server")
