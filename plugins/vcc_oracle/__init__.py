"""Backends that need only the collision oracle: the ``oracle-zo`` inflator."""
