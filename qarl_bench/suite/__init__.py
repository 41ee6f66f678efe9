"""Reading a suite: YAML with locations -> validated Suite -> resolved components -> frozen trials."""
