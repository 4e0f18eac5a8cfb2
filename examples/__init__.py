"""Examples of the Python API (``python examples/NAME.py`` or ``python -m examples.NAME``)."""
