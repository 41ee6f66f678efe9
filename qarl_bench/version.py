"""The package's version: in a module of its own, so that the host's modules (the manifest) read it
without importing the facade, which sits above them all."""

__version__ = "0.1.0"
