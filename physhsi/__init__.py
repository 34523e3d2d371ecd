"""physhsi: physically simulated character-scene interaction (InterPhys) training service."""

__version__ = "0.1.0"
