"""The ``exo`` command line."""
