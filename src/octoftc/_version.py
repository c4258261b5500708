"""The package version (a module of its own so that nothing inside the package imports the
package root, which is the top of the layering: tests/test_layering.py)."""

__version__ = "0.1.0"
