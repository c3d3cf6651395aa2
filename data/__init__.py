"""Data shipped with pmp_shoot (installed as the package ``pmp_shoot.data``)."""
