"""Pure computation: body model, cameras, rendering, likelihood, Interval Particle Filtering, gait.

Arrays in, arrays out: nothing here opens a file, a socket or a database.
"""
