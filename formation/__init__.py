"""The bench itself: scenarios, runners, metrics, plots and the ``formation`` command.

This package wires ``controller`` and ``sim`` together the way the network would; it is
the only place that imports both.
"""
