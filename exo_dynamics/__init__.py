"""The lower-limb model: anthropometry, URDF, contact, inverse dynamics, ground reaction."""
