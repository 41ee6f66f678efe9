"""Built-in plugin module (to be filled)."""
