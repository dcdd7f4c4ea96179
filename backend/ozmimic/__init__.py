"""ozmimic: a Wizard-of-Oz console that learns the wizard's dialog policy."""

__version__ = "0.1.0"
