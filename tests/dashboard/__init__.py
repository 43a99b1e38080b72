"""A package, so that its demo (conftest.py) stops when this folder's tests are done, not at the end of the suite."""
