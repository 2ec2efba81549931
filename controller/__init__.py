"""Outer-loop distributed NMPC for one aircraft of the formation (the paper's Section 3).

Never imports ``sim`` or ``bridge``: this package must fly a real aircraft.
"""
