"""The ``spacetime`` command."""
