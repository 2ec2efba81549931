"""The NMPC agent process: one aircraft's controller flying it over MAVLink, hearing its neighbours over UDP.

The only place where the controller meets sockets, clocks and pymavlink. Imports ``controller``,
``mission`` and ``mavlink``; never ``sim`` or ``bridge``.
"""
