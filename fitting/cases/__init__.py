"""Worked cases built on the fitting library; nothing in the library imports them.

* :mod:`fitting.cases.quetzal1` -- Quetzal-1's effective rod moment from its first week's rate
  decay (``python -m fitting.cases.quetzal1 --quetzal1``).
"""
