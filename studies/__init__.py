"""The shipped scenes: example scenes and the contact validation's cases, as TOML files.

Installed as the package ``validation.studies`` (pyproject.toml maps this directory) and read
through :mod:`validation.scenes` with ``importlib.resources``, so a wheel finds them from any
working directory: ``postarray scenes list``, ``postarray scenes copy NAME [DEST]``.
"""
