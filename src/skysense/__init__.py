"""skysense: electro-optical cloud detection for UAV sense and avoid.

The top level holds only the version; import the subpackages you need
(``skysense.inference``, ``skysense.geometry`` ...). Importing skysense does no I/O.
"""

__version__ = "0.1.0"
__all__ = ["__version__"]
