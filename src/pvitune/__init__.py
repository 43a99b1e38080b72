"""pvitune: phase-variable impedance (PVIC) and hybrid volitional (PVI-HVC) control of a powered ankle."""

__version__ = "0.1.0"
