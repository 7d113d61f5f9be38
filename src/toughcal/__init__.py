"""toughcal: calibrate the tensile strength of tensile-strength fracture models to a toughness."""

__version__ = "0.1.0"
