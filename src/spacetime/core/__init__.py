"""What every layer may use: the error types, registries by name, the hooks through which
the package's top level gives low layers their convenience methods, and the machine's cores."""
