"""The world: aircraft plants, and the truth about what they flew (separations, incursions).

Never imports ``controller``.
"""
