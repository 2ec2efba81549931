"""The mission every part of the system agrees on: reference point, formation slots, obstacles.

A real formation uploads the same mission plan to every aircraft and to the simulator, so
this package is shared by ``controller/`` (which flies it) and ``sim/`` (which judges it).
It imports neither of them.
"""
