"""The ``exo report`` page: gait-cycle plots of a processed bag and one HTML page."""
