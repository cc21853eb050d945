"""Sub-commands of the zerog CLI, one module each."""
