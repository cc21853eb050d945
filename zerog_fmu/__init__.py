"""zerog-fmu: block diagrams compiled to FMUs, and the fixed-step runtime that runs them."""

__version__ = "0.1.0"
