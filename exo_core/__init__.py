"""What every exo package shares: the error base and the names of joints, feet and legs."""
