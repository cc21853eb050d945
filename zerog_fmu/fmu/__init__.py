"""Diagram -> FMU: model description, C generation, compilation and packaging."""
