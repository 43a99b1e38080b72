"""The suite is one package, so that a folder with an `__init__.py` scopes its package fixtures to itself."""
