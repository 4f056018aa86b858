"""tcpe-cli: Triangular Cosserat Point Element soft-tissue-artefact compensation."""

__version__ = "0.1.0"
