"""The built-in components. Each module registers through the same hooks a third party uses."""
